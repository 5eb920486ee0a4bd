"""The paper's reference: constant-(v, omega) segments, evaluated in closed form."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..kinematics import sinc, unicycle_step, wrap_angle
from .base import LeaderState

__all__ = ["Segment", "SegmentsReference"]


@dataclass(frozen=True)
class Segment:
    """Constant (v, omega) held for ``duration`` seconds: v in m/s, omega in rad/s."""

    duration: float
    v: float
    omega: float


def _compose(a, b):
    """SE(2) composition a o b of poses given as (x, y, theta) tuples of arrays."""
    ax, ay, at = a
    bx, by, bt = b
    c, s = np.cos(at), np.sin(at)
    return ax + c * bx - s * by, ay + s * bx + c * by, at + bt


def _power(pose, k):
    """The k-th SE(2) power of a pose (x, y, theta), k >= 0 an integer array, in closed form.

    The translation of ``pose^k`` is ``sum_{j<k} R(j theta) d``.  With Theta = theta wrapped to
    (-pi, pi], that sum is ``R((k-1) Theta/2) d  sin(k Theta/2)/sin(Theta/2)``, evaluated as
    ``k sinc(k Theta/2)/sinc(Theta/2)`` so that it stays exact as Theta -> 0 (a pure
    translation, as after a closed figure-8).  The heading is k theta, not wrapped.
    """
    dx, dy, dth = pose
    k = np.asarray(k, dtype=float)
    big = wrap_angle(dth)
    gain = k * sinc(0.5 * k * big) / sinc(0.5 * big)
    ang = 0.5 * (k - 1.0) * big
    c, s = np.cos(ang), np.sin(ang)
    return gain * (c * dx - s * dy), gain * (s * dx + c * dy), k * dth


class SegmentsReference:
    """Virtual leader driving a list of constant-(v, omega) segments from a start pose.

    Evaluated in closed form at any time (no integration, so no accumulated error): the pose
    at each segment's start is the exact arc of eq. (1) from the previous one, and within a
    segment the pose is the exact arc from that start.  After the last segment the leader
    stands still (v = omega = 0), unless ``repeat`` is true, in which case the list starts
    over from where it ended; repetitions are composed in closed form too (see
    :func:`_power`), so the pose after k laps carries no k-fold rounding.

    Parameters
    ----------
    start : (x, y, theta), m and rad.
    segments : sequence of :class:`Segment` (or ``(duration, v, omega)`` triples).
    repeat : bool.
    """

    def __init__(self, start, segments, repeat: bool = False):
        segs = [s if isinstance(s, Segment) else Segment(*s) for s in segments]
        if not segs:
            raise ParameterError("at least one segment is required", "segments")
        self.start = tuple(float(c) for c in start)
        if len(self.start) != 3:
            raise ParameterError("expected (x, y, theta)", "start")
        self.segments = tuple(segs)
        self.repeat = bool(repeat)
        dur = np.array([s.duration for s in segs], dtype=float)
        if not np.all(np.isfinite(dur)) or np.any(dur <= 0):
            raise ParameterError("every duration must be finite and > 0", "segments")
        self._dur = dur
        self._v = np.array([s.v for s in segs], dtype=float)
        self._w = np.array([s.omega for s in segs], dtype=float)
        self._t0 = np.concatenate([[0.0], np.cumsum(dur)])  # segment start times
        self.period = float(self._t0[-1])
        # Poses at segment starts, relative to the start frame: exact arcs, one per segment.
        rel = [(0.0, 0.0, 0.0)]
        for d, v, w in zip(dur, self._v, self._w, strict=True):
            rel.append(tuple(float(c) for c in unicycle_step(*rel[-1], v, w, d)))
        self._rel = np.array(rel)  # (n_segments + 1, 3)

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """Segment boundaries strictly inside (t0, t1), s."""
        if self.repeat:
            laps = np.arange(max(0.0, np.floor(t0 / self.period)), np.ceil(t1 / self.period) + 1)
            b = (laps[:, None] * self.period + self._t0[None, :-1]).ravel()
        else:
            b = self._t0
        b = np.unique(b)
        return b[(b > t0) & (b < t1)]

    def evaluate(self, t, side: str = "right") -> LeaderState:
        """Pose, v, omega and their rates (zero: piecewise constant) at times ``t`` (s)."""
        if side not in ("left", "right"):
            raise ParameterError(f"expected 'left' or 'right', got {side!r}", "side")
        t = np.asarray(t, dtype=float)
        n = len(self._dur)
        if self.repeat:
            lap = np.floor(t / self.period)
            tau = t - lap * self.period
            if side == "left":  # at a lap boundary the left limit is the previous lap's end
                at_start = (tau == 0.0) & (t > 0.0)
                lap = np.where(at_start, lap - 1.0, lap)
                tau = np.where(at_start, self.period, tau)
            lap = np.maximum(lap, 0.0)
            tau = np.where(t < 0.0, 0.0, tau)
        else:
            lap = np.zeros_like(t)
            tau = np.clip(t, 0.0, None)
        # Index of the segment that holds tau; n means "after the end" (standing still).
        idx = np.searchsorted(self._t0, tau, side=side) - 1
        idx = np.clip(idx, 0, n)
        moving = idx < n
        if self.repeat:
            moving = np.ones_like(moving)
            idx = np.minimum(idx, n - 1)
        seg = np.minimum(idx, n - 1)
        s = np.where(moving, tau - self._t0[idx], 0.0)
        v = np.where(moving, self._v[seg], 0.0)
        w = np.where(moving, self._w[seg], 0.0)
        base = self._rel[idx]
        rel = unicycle_step(base[..., 0], base[..., 1], base[..., 2], v, w, s)
        if self.repeat:
            rel = _compose(_power(tuple(self._rel[-1]), lap), rel)
        x, y, th = _compose(self.start, rel)
        zero = np.zeros_like(t)
        return LeaderState(x, y, th, v + zero, w + zero, zero, zero.copy())
