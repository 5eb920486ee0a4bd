"""The ROS 2 environment variables, with their ROS 2 Jazzy meanings, as CycloneDDS settings.

ROS 2 nodes read these variables (rcl) and rmw_cyclonedds turns them into CycloneDDS
configuration; phalanx does the same, so that the bridge and the simulator discover exactly
the nodes a ROS 2 node in the same shell discovers:

* ``ROS_DOMAIN_ID`` -- the DDS domain (``--domain`` and the namespaces file override it);
* ``ROS_AUTOMATIC_DISCOVERY_RANGE`` -- ``SUBNET`` (the default: multicast discovery on the
  network), ``LOCALHOST`` (discovery among the processes of this computer only: no
  multicast, unicast discovery to ``localhost``), ``OFF`` (no discovery of other
  processes, not even on this computer), ``SYSTEM_DEFAULT`` (CycloneDDS's own settings,
  untouched).  Another value is warned about and taken as ``LOCALHOST``, as rcl does;
* ``ROS_STATIC_PEERS`` -- ``;``-separated host names or addresses discovered by unicast in
  addition to the range (not with ``OFF``);
* ``ROS_LOCALHOST_ONLY=1`` -- deprecated in Jazzy but still honoured, and then it wins over
  the two above (rcl ignores them with a warning): discovery and traffic on the loopback
  interface only.

The settings are XML fragments put before ``CYCLONEDDS_URI``'s, so a CycloneDDS file of the
user's still overrides them, as with rmw_cyclonedds.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

__all__ = ["RANGES", "DiscoveryEnv", "discovery_env", "cyclonedds_config"]

RANGES = ("SUBNET", "LOCALHOST", "OFF", "SYSTEM_DEFAULT")

#: Participants per host that unicast discovery reaches (rmw_cyclonedds uses 32).
MAX_PARTICIPANTS = 32


@dataclass(frozen=True)
class DiscoveryEnv:
    """What the ROS 2 environment asks for: the discovery range, the static peers, whether
    ROS_LOCALHOST_ONLY=1 is set, and warnings to print (one line each)."""

    range: str = "SUBNET"
    static_peers: tuple = ()
    localhost_only: bool = False
    warnings: tuple = ()


def discovery_env(environ=None) -> DiscoveryEnv:
    """Read ``ROS_AUTOMATIC_DISCOVERY_RANGE``, ``ROS_STATIC_PEERS`` and
    ``ROS_LOCALHOST_ONLY`` from ``environ`` (default ``os.environ``) as ROS 2 Jazzy's rcl
    reads them."""
    env = os.environ if environ is None else environ
    warnings = []
    raw = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip()
    if not raw:
        rng = "SUBNET"
    elif raw in RANGES:
        rng = raw
    else:
        warnings.append(f"ROS_AUTOMATIC_DISCOVERY_RANGE: invalid value {raw!r} (one of "
                        f"{', '.join(RANGES)}): assuming LOCALHOST, as ROS 2 does")
        rng = "LOCALHOST"
    peers = tuple(p.strip() for p in env.get("ROS_STATIC_PEERS", "").split(";") if p.strip())
    local = env.get("ROS_LOCALHOST_ONLY", "").strip() == "1"
    if local:
        if raw or peers:
            warnings.append("ROS_LOCALHOST_ONLY=1 (deprecated) wins: "
                            "ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_STATIC_PEERS are ignored")
        rng, peers = "LOCALHOST", ()
    elif rng == "OFF" and peers:
        warnings.append("ROS_AUTOMATIC_DISCOVERY_RANGE=OFF: ROS_STATIC_PEERS ignored")
        peers = ()
    return DiscoveryEnv(rng, peers, local, tuple(warnings))


def _escape(text: str) -> str:
    return (text.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
            .replace(">", "&gt;"))


def cyclonedds_config(d: DiscoveryEnv) -> str | None:
    """The CycloneDDS XML fragment for ``d`` (None: nothing to change)."""
    general, discovery = [], []
    peers = list(d.static_peers)
    if d.localhost_only:
        general.append('<Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>')
    if d.range in ("LOCALHOST", "OFF"):
        general.append("<AllowMulticast>false</AllowMulticast>")
    if d.range == "LOCALHOST":
        peers = ["localhost" if not d.localhost_only else "127.0.0.1", *peers]
    if d.range == "OFF":
        # No multicast, no peers, and this participant alone on its ports: nobody is found.
        discovery.append("<ParticipantIndex>none</ParticipantIndex>")
    elif peers:
        # Unicast discovery needs well-known ports: a participant index per process.
        discovery.append("<ParticipantIndex>auto</ParticipantIndex>"
                         f"<MaxAutoParticipantIndex>{MAX_PARTICIPANTS}</MaxAutoParticipantIndex>")
        discovery.append("<Peers>" + "".join(f'<Peer address="{_escape(p)}"/>' for p in peers)
                         + "</Peers>")
    if not general and not discovery:
        return None
    body = ""
    if general:
        body += "<General>" + "".join(general) + "</General>"
    if discovery:
        body += "<Discovery>" + "".join(discovery) + "</Discovery>"
    return f'<CycloneDDS><Domain Id="any">{body}</Domain></CycloneDDS>'


def domain_config(environ=None) -> tuple[str | None, DiscoveryEnv]:
    """The configuration string for a CycloneDDS domain: the ROS 2 environment's fragment,
    then ``CYCLONEDDS_URI``'s own (which overrides it); None when neither says anything."""
    env = os.environ if environ is None else environ
    d = discovery_env(env)
    ours = None if d.range == "SYSTEM_DEFAULT" and not d.localhost_only else (
        cyclonedds_config(d))
    uri = env.get("CYCLONEDDS_URI", "").strip()
    parts = [p for p in (ours, uri) if p]
    return (",".join(parts) if parts else None), d
