"""Robot namespaces and ROS 2 topic names (no DDS needed here).

Each robot of a scenario talks on ``<ns>/odom`` and ``<ns>/cmd_vel``, ``<ns>`` its ROS 2
namespace: by default ``/<robot name>``, else set with ``--ns name=/ns,...`` or in a small
TOML file given with ``--namespaces FILE``::

    [ros]
    domain = 0                  # optional: the DDS domain id (ROS_DOMAIN_ID)
    rate = 20                   # optional: control rate, Hz (phalanx ros)
    timeout = 0.5               # optional: odometry timeout, s (phalanx ros)
    cmd_vel = "auto"            # optional: auto | twist | stamped (the command's type)
    odom_topic = "{ns}/odom"    # optional: topic templates ({ns}: the robot's namespace)
    cmd_vel_topic = "{ns}/cmd_vel"
    frame_id = "{ns}/base_link" # optional: TwistStamped's header.frame_id

    [ros.namespaces]            # robot name -> ROS 2 namespace, or a table of its own
    leader = "/tb3_0"
    follower1 = {ns = "/tb4_1", cmd_vel_topic = "{ns}/diff_drive_controller/cmd_vel"}

(The scenario format has no ``[ros]`` table: the loader rejects unknown tables, so the
namespaces live in their own file.)  Command-line options override the file.  On the wire a
ROS 2 topic ``/a/b`` is the DDS topic ``rt/a/b``.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

__all__ = ["scenario_topics", "normalize_namespace", "parse_ns_option", "read_namespaces_file",
           "namespaces", "topic", "dds_topic", "resolve_topic", "frame", "ROS_FILE_KEYS",
           "ROBOT_KEYS", "CMD_VEL_KINDS", "RobotTopics", "robot_topics", "ROBOT_DEFAULTS"]

#: Per-robot settings: at the top of the [ros] table (for every robot) or in a robot's
#: inline table of [ros.namespaces] (``leader = {ns = "/tb4", cmd_vel = "stamped"}``).
ROBOT_KEYS = ("odom_topic", "cmd_vel_topic", "cmd_vel", "frame_id")

#: Keys of the [ros] table of a --namespaces file.
ROS_FILE_KEYS = ("namespaces", "domain", "rate", "timeout", *ROBOT_KEYS)

#: Message type of the command topic: read from the subscribers DDS discovery reports,
#: geometry_msgs/msg/Twist, geometry_msgs/msg/TwistStamped.
CMD_VEL_KINDS = ("auto", "twist", "stamped")

_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def normalize_namespace(ns: str, what: str = "namespace") -> str:
    """``ns`` as an absolute ROS 2 namespace: ``"tb3_0"`` and ``"/tb3_0/"`` give ``"/tb3_0"``,
    ``""`` and ``"/"`` the root namespace ``""``.  Each part must be a ROS 2 name token
    (letters, digits, underscores, not starting with a digit); ValueError naming ``what``
    otherwise."""
    if not isinstance(ns, str):
        raise ValueError(f"{what}: expected a string, got {ns!r}")
    parts = [p for p in ns.strip().strip("/").split("/")]
    if parts == [""]:
        return ""
    for p in parts:
        if not _TOKEN.fullmatch(p):
            raise ValueError(f"{what}: {ns!r} is not a valid ROS 2 namespace (each part: "
                             "letters, digits, '_', not starting with a digit)")
    return "/" + "/".join(parts)


def topic(ns: str, name: str) -> str:
    """The ROS 2 topic ``<ns>/<name>`` (``/odom`` in the root namespace)."""
    return f"{ns}/{name}"


def dds_topic(ns: str, name: str) -> str:
    """The DDS topic of the ROS 2 topic ``<ns>/<name>``: ``rt<ns>/<name>``."""
    return "rt" + topic(ns, name)


def resolve_topic(template: str, ns: str, what: str = "topic") -> str:
    """The absolute ROS 2 topic of ``template`` for the namespace ``ns``: ``{ns}`` is
    replaced by the namespace, and a relative name (not starting with ``/``) is taken in the
    namespace, as ROS 2 resolves names: ``"cmd_vel"`` and ``"{ns}/cmd_vel"`` both give
    ``/tb3_0/cmd_vel`` in ``/tb3_0``; ``"/cmd_vel"`` is ``/cmd_vel`` for every robot.
    ValueError naming ``what`` for a name that is not a valid ROS 2 topic."""
    if not isinstance(template, str) or not template.strip():
        raise ValueError(f"{what}: expected a topic name such as '{{ns}}/cmd_vel', got "
                         f"{template!r}")
    text = template.strip()
    rest = text.replace("{ns}", "")
    if "{" in rest or "}" in rest:
        raise ValueError(f"{what}: {template!r}: the only placeholder is {{ns}}")
    name = text.replace("{ns}", ns)
    if not name.startswith("/"):
        name = f"{ns}/{name}"
    parts = name.strip("/").split("/")
    if name.endswith("/") or not all(_TOKEN.fullmatch(p) for p in parts):
        raise ValueError(f"{what}: {template!r} gives {name!r}, not a valid ROS 2 topic name "
                         "(parts: letters, digits, '_', not starting with a digit)")
    return "/" + "/".join(parts)


def frame(template: str, ns: str, what: str = "--frame-id") -> str:
    """A TF frame id from ``template`` (``{ns}`` replaced by the namespace without its
    leading slash): ``"{ns}/base_link"`` gives ``tb3_0/base_link`` in ``/tb3_0`` and
    ``base_link`` in the root namespace."""
    if not isinstance(template, str) or not template.strip():
        raise ValueError(f"{what}: expected a frame id such as '{{ns}}/base_link', got "
                         f"{template!r}")
    out = template.strip().replace("{ns}", ns.strip("/")).strip("/")
    out = "/".join(p for p in out.split("/") if p)
    if not out or "{" in out or "}" in out:
        raise ValueError(f"{what}: {template!r} is not a valid frame id (placeholder: {{ns}})")
    return out


def parse_ns_option(text: str, names) -> dict:
    """``--ns name=/ns,name2=/ns2`` -> {name: namespace}; ValueError naming ``--ns``."""
    out = {}
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        if "=" not in item:
            raise ValueError(f"--ns: expected name=/namespace pairs separated by commas, got "
                             f"{item!r}")
        name, ns = (s.strip() for s in item.split("=", 1))
        _check_robot(name, names, "--ns")
        if name in out:
            raise ValueError(f"--ns: robot {name!r} given twice")
        out[name] = normalize_namespace(ns, f"--ns {name}")
    return out


def _check_robot(name, names, what):
    if name not in names:
        raise ValueError(f"{what}: no robot named {name!r}; robots: {', '.join(names)}")


def read_namespaces_file(path, names) -> dict:
    """Read a ``--namespaces`` TOML file: returns its ``[ros]`` table checked, with
    ``namespaces`` normalized ({robot name: namespace}); ValueError naming the file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"--namespaces: cannot read {path}: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: invalid TOML: {exc}") from None
    extra = [k for k in data if k != "ros"]
    if extra or "ros" not in data or not isinstance(data["ros"], dict):
        raise ValueError(f"{path}: expected one [ros] table (keys: "
                         f"{', '.join(ROS_FILE_KEYS)})"
                         + (f", got {', '.join(map(repr, extra))}" if extra else ""))
    ros = dict(data["ros"])
    for key in ros:
        if key not in ROS_FILE_KEYS:
            raise ValueError(f"{path}: ros.{key}: unknown key; allowed: "
                             f"{', '.join(ROS_FILE_KEYS)}")
    table = ros.get("namespaces", {})
    if not isinstance(table, dict):
        raise ValueError(f"{path}: ros.namespaces: expected a table robot name = "
                         "\"/namespace\"")
    mapping, robots = {}, {}
    for key in ROBOT_KEYS:
        if key in ros:
            ros[key] = _robot_value(key, ros[key], f"{path}: ros.{key}")
    for name, ns in table.items():
        _check_robot(name, names, f"{path}: ros.namespaces")
        where = f"{path}: ros.namespaces.{name}"
        if isinstance(ns, dict):
            entry = dict(ns)
            for key in entry:
                if key not in ("ns", *ROBOT_KEYS):
                    raise ValueError(f"{where}.{key}: unknown key; allowed: ns, "
                                     f"{', '.join(ROBOT_KEYS)}")
            if "ns" in entry:
                mapping[name] = normalize_namespace(entry.pop("ns"), f"{where}.ns")
            robots[name] = {k: _robot_value(k, v, f"{where}.{k}") for k, v in entry.items()}
        else:
            mapping[name] = normalize_namespace(ns, where)
    ros["namespaces"] = mapping
    ros["robots"] = robots
    if "domain" in ros:
        ros["domain"] = check_domain(ros["domain"], f"{path}: ros.domain")
    for key in ("rate", "timeout"):
        if key in ros:
            value = ros[key]
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    math.isfinite(value) and value > 0):
                raise ValueError(f"{path}: ros.{key}: expected a positive number, got "
                                 f"{value!r}")
            ros[key] = float(value)
    return ros


def _robot_value(key, value, what):
    if not isinstance(value, str):
        raise ValueError(f"{what}: expected a string, got {value!r}")
    if key == "cmd_vel" and value not in CMD_VEL_KINDS:
        raise ValueError(f"{what}: expected one of {', '.join(CMD_VEL_KINDS)}, got {value!r}")
    if key.endswith("_topic"):
        resolve_topic(value, "/ns", what)
    if key == "frame_id":
        frame(value, "/ns", what)
    return value


def check_domain(value, what: str = "--domain") -> int:
    """A DDS domain id: an integer in 0..232 (the range whose ports fit the DDS mapping)."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 232:
        raise ValueError(f"{what}: expected an integer domain id in 0..232, got {value!r}")
    return value


def namespaces(names, *, file_map: dict | None = None, option: str | None = None) -> dict:
    """Namespace of every robot: ``--ns`` over the file over the default ``/<name>``.

    Raises ValueError when two robots would share a namespace (they would share topics)."""
    names = tuple(names)
    out = {name: normalize_namespace(name, f"robot name {name!r} as a namespace (set "
                                     "one with --ns)") if _TOKEN.fullmatch(name) else None
           for name in names}
    out.update(file_map or {})
    if option:
        out.update(parse_ns_option(option, names))
    missing = [n for n, ns in out.items() if ns is None]
    if missing:
        raise ValueError(f"robot name {missing[0]!r} is not a valid ROS 2 namespace; set one "
                         f"with --ns {missing[0]}=/ns or --namespaces FILE")
    seen = {}
    for name, ns in out.items():
        if ns in seen:
            raise ValueError(f"robots {seen[ns]!r} and {name!r} share the namespace "
                             f"{ns or '/'!r}")
        seen[ns] = name
    return out


@dataclass(frozen=True)
class RobotTopics:
    """One robot's ROS 2 interface: its namespace, odometry topic, command topic, command
    type (``auto``, ``twist``, ``stamped``) and TwistStamped frame id."""

    ns: str
    odom: str
    cmd_vel: str
    kind: str = "auto"
    frame_id: str = "base_link"


#: Defaults of the per-robot settings.
ROBOT_DEFAULTS = {"odom_topic": "{ns}/odom", "cmd_vel_topic": "{ns}/cmd_vel",
                  "cmd_vel": "auto", "frame_id": "{ns}/base_link"}


def robot_topics(namespaces_: dict, *, file: dict | None = None, options: dict | None = None,
                 defaults: dict | None = None) -> dict:
    """Every robot's :class:`RobotTopics`, each setting (:data:`ROBOT_KEYS`) taken from the
    command line (``options``, None entries skipped) over the robot's own entry in the
    namespaces file over the file's [ros] table over ``defaults`` over
    :data:`ROBOT_DEFAULTS`."""
    file = file or {}
    opts = {k: v for k, v in (options or {}).items() if v is not None}
    for key, value in opts.items():
        if key not in ROBOT_KEYS:
            raise ValueError(f"robot setting: unknown key {key!r}")
        opts[key] = _robot_value(key, value, "--" + key.replace("_", "-"))
    base = {**ROBOT_DEFAULTS, **(defaults or {}),
            **{k: file[k] for k in ROBOT_KEYS if k in file}}
    out = {}
    for name, ns in namespaces_.items():
        s = {**base, **file.get("robots", {}).get(name, {}), **opts}
        out[name] = RobotTopics(
            ns=ns, odom=resolve_topic(s["odom_topic"], ns, f"{name}: odom topic"),
            cmd_vel=resolve_topic(s["cmd_vel_topic"], ns, f"{name}: cmd_vel topic"),
            kind=s["cmd_vel"], frame_id=frame(s["frame_id"], ns, f"{name}: frame id"))
    seen = {}
    for name, rt in out.items():
        for t in (rt.odom, rt.cmd_vel):
            if t in seen and seen[t] != name:
                raise ValueError(f"robots {seen[t]!r} and {name!r} share the topic {t}")
            seen[t] = name
    return out


def scenario_topics(scenario, namespaces_: dict, topics: dict | None, cmd_vel, stamped: bool,
                    kinds=CMD_VEL_KINDS, defaults: dict | None = None):
    """The robots' names, namespaces and :class:`RobotTopics` (in scenario order) of a bridge
    or simulator: ``--stamped`` as an alias of ``--cmd-vel stamped``, ``cmd_vel`` one of
    ``kinds`` (None: each robot's own), one namespace per robot, and ``topics`` (from the
    namespaces file, or None for :func:`robot_topics` with ``defaults``).  Returns
    ``(names, ns, topics_in_order, cmd_vel)``."""
    if stamped:
        if cmd_vel not in (None, "stamped"):
            raise ValueError(f"--stamped: conflicts with --cmd-vel {cmd_vel}")
        cmd_vel = "stamped"
    if cmd_vel is not None and cmd_vel not in kinds:
        raise ValueError(f"--cmd-vel: expected one of {', '.join(kinds)}, got {cmd_vel!r}")
    names = scenario.names
    if set(namespaces_) != set(names):
        raise ValueError("namespaces: expected one namespace per robot: "
                         f"{', '.join(names)}")
    ns = {name: namespaces_[name] for name in names}
    if topics is None:
        topics = robot_topics(ns, options={"cmd_vel": cmd_vel}, defaults=defaults)
    elif cmd_vel is not None:
        topics = {k: replace(v, kind=cmd_vel) for k, v in topics.items()}
    return names, ns, [topics[name] for name in names], cmd_vel
