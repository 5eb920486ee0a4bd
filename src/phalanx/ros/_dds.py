"""The DDS entities both ends use: participant, topics, readers and writers with ROS 2 QoS."""

from __future__ import annotations

import math
import os
import signal
import threading
import time

from . import require_cyclonedds
from .names import dds_topic

__all__ = ["Robots", "StopFlag", "latest", "sleep_until"]

#: Depth of the keep-last histories (ROS 2's default QoS profile: reliable, keep last 10,
#: volatile).
DEPTH = 10


def _qos(reliable: bool):
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration

    return Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)) if reliable
        else Policy.Reliability.BestEffort,
        Policy.History.KeepLast(DEPTH),
        Policy.Durability.Volatile,
        Policy.DataRepresentation(use_cdrv0_representation=True),  # XCDR1, as ROS 2
    )


class Robots:
    """One DomainParticipant and, per robot, a reader and a writer.

    ``read``/``write`` name the ROS 2 topic suffix and the type of each side, e.g. the bridge
    reads ("odom", Odometry) and writes ("cmd_vel", Twist).  Readers are best-effort (they
    match reliable and best-effort publishers alike), writers reliable (they match both
    kinds of subscribers).
    """

    def __init__(self, domain: int, namespaces: dict, read, write):
        require_cyclonedds()
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        self.names = tuple(namespaces)
        self.namespaces = dict(namespaces)
        from cyclonedds.core import DDSException

        try:
            self.participant = DomainParticipant(domain)
        except DDSException as exc:
            uri = os.environ.get("CYCLONEDDS_URI")
            raise ValueError(f"DDS: cannot join domain {domain}: {exc}"
                             + (f" (check CYCLONEDDS_URI={uri})" if uri else "")) from None
        (rname, rtype), (wname, wtype) = read, write
        self.readers, self.writers = [], []
        for name in self.names:
            ns = self.namespaces[name]
            rt = Topic(self.participant, dds_topic(ns, rname), rtype)
            wt = Topic(self.participant, dds_topic(ns, wname), wtype)
            self.readers.append(DataReader(self.participant, rt, qos=_qos(False)))
            self.writers.append(DataWriter(self.participant, wt, qos=_qos(True)))

    def take_latest(self) -> list:
        """Per robot, the newest valid sample received since the last call, or None."""
        return [latest(r) for r in self.readers]

    def wait_for_acks(self, seconds: float) -> None:
        """Wait (at most ``seconds`` in all) until reliable subscribers acknowledged what was
        written."""
        deadline = time.monotonic() + seconds
        for w in self.writers:
            left = deadline - time.monotonic()
            if left <= 0:
                return
            try:
                w.wait_for_acks(int(left * 1e9))
            except Exception:  # noqa: BLE001 - a timeout (cyclonedds raises oddly); go on
                pass

    def close(self) -> None:
        """Delete every entity (the participant deletes its children)."""
        self.readers, self.writers = [], []
        participant, self.participant = self.participant, None
        if participant is not None:
            del participant


def latest(reader):
    """The newest valid sample in ``reader`` (taking them all), or None."""
    from cyclonedds.internal import InvalidSample

    newest = None
    while True:
        batch = reader.take(N=64)
        for sample in batch:
            if not isinstance(sample, InvalidSample):
                newest = sample
        if len(batch) < 64:
            return newest


class StopFlag:
    """Set by SIGINT (Ctrl-C) and SIGTERM while installed (a ``with`` block in the main
    thread); the loops check it between ticks, so a stop is always clean."""

    def __init__(self):
        self.stopped = False
        self.signal = None
        self._old = {}

    def __call__(self, signum, frame):
        self.stopped = True
        self.signal = signal.Signals(signum).name

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self)
        return self

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}
        return False


def sleep_until(deadline: float, stop: StopFlag) -> None:
    """Sleep until ``time.monotonic()`` reaches ``deadline`` or ``stop`` is set (a signal
    interrupts the sleep; the check runs every 50 ms at most)."""
    while not stop.stopped:
        left = deadline - time.monotonic()
        if left <= 0 or not math.isfinite(left):
            return
        time.sleep(min(left, 0.05))
