"""``phalanx ros-sim``: kinematic unicycles that pose as the robots of a scenario over DDS.

Per robot it publishes ``<ns>/odom`` (nav_msgs/msg/Odometry, in the scenario's world frame,
``frame_id`` "world") at a fixed rate and obeys ``<ns>/cmd_vel`` (geometry_msgs/msg/Twist:
``linear.x`` = v, ``angular.z`` = omega; the other components are ignored, as a
differential-drive base does).  Each robot starts at its scenario start pose and, between
ticks, moves along the exact arc of eq. (1) (:func:`~phalanx.kinematics.unicycle_step`) with
its newest command held; a robot that never received a command stands still.  Time is real
(wall-clock) time.

At the end (``duration``, Ctrl-C or SIGTERM) it returns, and writes as JSON to ``out``, the
final poses and commands and the tracking errors of eq. (9): against the virtual robots at the
formation time ``t_formation``, the time since the first cmd_vel was written (its DDS source
timestamp; ``phalanx ros`` writes its first command at the formation's t = 0), with the
virtual robots' heading state carried from t = 0 as the bridge's controller carries it
(:meth:`~phalanx.controller.FormationController.advance`).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from ..kinematics import unicycle_step
from ..simulation import initial_poses
from ._dds import Robots, StopFlag, sleep_until
from .names import topic

__all__ = ["run_sim"]


def _stderr(line: str) -> None:
    sys.stderr.write(f"phalanx ros-sim: {line}\n")
    sys.stderr.flush()


def _json_list(a):
    return [None if not math.isfinite(x) else float(x) for x in np.ravel(a)]


def run_sim(scenario, namespaces: dict, *, rate: float = 50.0, domain: int = 0,
            duration: float | None = None, mute_after: float | None = None,
            stamped: bool = False, out=None, log=_stderr) -> dict:
    """Run the simulated robots for ``duration`` s (None: until a signal).

    ``mute_after``: stop publishing odometry after that many seconds (the robots still obey
    cmd_vel), to test a controller's safety stop.  ``stamped``: cmd_vel is
    geometry_msgs/msg/TwistStamped instead of Twist.  Returns the final state (see the module
    docstring), also written as JSON to ``out`` if given.
    """
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"--rate: must be a positive number of Hz, got {rate!r}")
    for key, value in (("--duration", duration), ("--mute-after", mute_after)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{key}: must be a number of seconds >= 0, got {value!r}")
    from .types import (  # needs cyclonedds
        Header,
        Odometry,
        Point,
        Pose,
        PoseWithCovariance,
        Twist,
        TwistStamped,
        TwistWithCovariance,
        Vector3,
        quaternion_of,
        stamp,
    )

    names = scenario.names
    if set(namespaces) != set(names):
        raise ValueError("namespaces: expected one namespace per robot: "
                         f"{', '.join(names)}")
    ns = {name: namespaces[name] for name in names}
    n = len(names)
    x, y, th = (np.array(a, dtype=float) for a in initial_poses(scenario))
    v, w = np.zeros(n), np.zeros(n)
    received = np.zeros(n, dtype=int)
    first_cmd_ns = None  # DDS source timestamp of the first command, ns since the epoch
    published = 0
    children = [f"{ns[name].strip('/')}/base_link".lstrip("/") for name in names]
    robots = Robots(domain, ns, ("cmd_vel", TwistStamped if stamped else Twist),
                    ("odom", Odometry))
    period = 1.0 / rate
    reason = "duration"
    start = last = time.monotonic()
    wall = time.time()
    with StopFlag() as stop:
        try:
            log(f"{n} simulated robots on DDS domain {domain}, odometry at {rate:g} Hz"
                + (f", for {duration:g} s" if duration is not None else ""))
            for name in names:
                log(f"  {name}: {topic(ns[name], 'cmd_vel')} -> {topic(ns[name], 'odom')}")
            k, muted = 0, False
            while not stop.stopped:
                now, wall = time.monotonic(), time.time()
                x, y, th = unicycle_step(x, y, th, v, w, now - last)
                last = now
                elapsed = now - start
                for i, msg in enumerate(robots.take_latest()):
                    if msg is None:
                        continue
                    tw = msg.twist if stamped else msg
                    v[i], w[i] = tw.linear.x, tw.angular.z
                    received[i] += 1
                    src = msg.sample_info.source_timestamp
                    if first_cmd_ns is None or src < first_cmd_ns:
                        first_cmd_ns = src
                if duration is not None and elapsed >= duration:
                    break
                if mute_after is None or elapsed < mute_after:
                    head = stamp(wall)
                    for i, writer in enumerate(robots.writers):
                        writer.write(Odometry(
                            header=Header(stamp=head, frame_id="world"),
                            child_frame_id=children[i],
                            pose=PoseWithCovariance(pose=Pose(
                                position=Point(float(x[i]), float(y[i]), 0.0),
                                orientation=quaternion_of(float(th[i])))),
                            twist=TwistWithCovariance(twist=Twist(
                                linear=Vector3(float(v[i]), 0.0, 0.0),
                                angular=Vector3(0.0, 0.0, float(w[i]))))))
                    published += 1
                elif not muted:
                    muted = True
                    log(f"t = {elapsed:.2f} s: odometry muted (--mute-after)")
                k += 1
                if start + k * period < time.monotonic() - period:  # overran: skip ticks
                    k = int((time.monotonic() - start) / period) + 1
                sleep_until(start + k * period, stop)
            if stop.stopped:
                reason = stop.signal or "signal"
        finally:
            robots.close()
    # The poses are those of the last tick, at wall-clock time `wall`.
    t_form = None if first_cmd_ns is None else wall - first_cmd_ns * 1e-9
    info = {"scenario": scenario.name, "robots": list(names), "namespaces": ns,
            "domain": domain, "rate": rate, "stamped": bool(stamped), "stop": reason,
            "t": last - start,
            "t_formation": t_form, "odometry_published": published,
            "commands_received": [int(c) for c in received],
            "poses": [_json_list(p) for p in np.column_stack([x, y, th])],
            "commands": {"v": _json_list(v), "omega": _json_list(w)}, "errors": None}
    if t_form is not None:
        from ..controller import FormationController

        ctrl = FormationController(scenario, timeout=math.inf)
        ctrl.advance(t_form)  # the heading state the bridge's controller carried up to t_form
        ctrl.update(t_form, np.column_stack([x, y, th]))
        e = ctrl.error
        info["errors"] = {"e_x": _json_list(e.e_x), "e_y": _json_list(e.e_y),
                          "e_theta": _json_list(e.e_theta),
                          "position": _json_list(ctrl.position_error)}
    log(f"stopped ({reason}) after {info['t']:.2f} s")
    if out is not None:
        Path(out).write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")
    return info
