"""Robot namespaces and ROS 2 topic names (no DDS needed here).

Each robot of a scenario talks on ``<ns>/odom`` and ``<ns>/cmd_vel``, ``<ns>`` its ROS 2
namespace: by default ``/<robot name>``, else set with ``--ns name=/ns,...`` or in a small
TOML file given with ``--namespaces FILE``::

    [ros]
    domain = 0                  # optional: the DDS domain id (ROS_DOMAIN_ID)
    rate = 20                   # optional: control rate, Hz (phalanx ros)
    timeout = 0.5               # optional: odometry timeout, s (phalanx ros)

    [ros.namespaces]            # robot name -> ROS 2 namespace
    leader = "/tb3_0"
    follower1 = "/tb3_1"

(The scenario format has no ``[ros]`` table: the loader rejects unknown tables, so the
namespaces live in their own file.)  Command-line options override the file.  On the wire a
ROS 2 topic ``/a/b`` is the DDS topic ``rt/a/b``.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

__all__ = ["normalize_namespace", "parse_ns_option", "read_namespaces_file", "namespaces",
           "topic", "dds_topic", "ROS_FILE_KEYS"]

#: Keys of the [ros] table of a --namespaces file.
ROS_FILE_KEYS = ("namespaces", "domain", "rate", "timeout")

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
    mapping = {}
    for name, ns in table.items():
        _check_robot(name, names, f"{path}: ros.namespaces")
        mapping[name] = normalize_namespace(ns, f"{path}: ros.namespaces.{name}")
    ros["namespaces"] = mapping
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
