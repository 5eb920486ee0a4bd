"""Path references: the virtual leader drives a planar curve p(t), forward or in reverse.

For a path with time derivatives pdot, pddot, pdddot, the leader's state is

    v = |pdot|,  theta = atan2(ydot, xdot),  omega = (pdot x pddot)/|pdot|^2,
    vdot = (pdot . pddot)/|pdot|,
    omegadot = (pdot x pdddot)/|pdot|^2 - 2 (pdot x pddot)(pdot . pddot)/|pdot|^4,

(x the planar cross product), exact when the derivatives are.  The built-in shapes are written
once as formulas in t and differentiated exactly with Taylor jets (:mod:`.jets`); a user
callable is differentiated by finite differences (:class:`FunctionPath`).

``direction = "reverse"`` drives the same path backward: the leader faces against its motion
(theta + pi), with v and vdot negated; omega is unchanged.  A placement rotates the local curve
by ``rotation`` (rad) and moves it by ``center`` (m).  Headings are continuous (not wrapped):
each reference keeps a fine table of its unwrapped heading over one period and picks the
2 pi branch nearest to it.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..finite_differences import central_differences
from ..kinematics import wrap_angle
from .base import LeaderState
from .jets import Jet, sin_cos

__all__ = ["PathReference", "Circle", "Lemniscate", "Sinusoid", "Lissajous", "FunctionPath",
           "HeadingTable", "DIRECTIONS"]

DIRECTIONS = ("forward", "reverse")
_STILL = 1e-12  # m/s: below this speed the heading comes from the acceleration's direction


class HeadingTable:
    """Continuous heading of a curve from its wrapped values, at any parameter value.

    ``raw(s)`` gives the wrapped heading at parameter s in [lo, hi].  The table samples it
    finely enough that neighbouring samples differ by < 0.5 rad, unwraps it, and for a
    periodic curve records the winding per period, so that ``table(s, raw(s))`` is the
    continuous heading at any s: the 2 pi branch of raw(s) nearest the table.
    """

    def __init__(self, raw, lo: float, hi: float, periodic: bool, n: int = 2048):
        self.lo, self.hi, self.periodic = float(lo), float(hi), bool(periodic)
        while True:
            grid = np.linspace(self.lo, self.hi, n + 1)
            table = np.unwrap(raw(grid))
            if np.max(np.abs(np.diff(table)), initial=0.0) < 0.5 or n >= 1 << 21:
                break
            n *= 4
        self.table, self.step = table, (self.hi - self.lo) / n
        turns = (table[-1] - table[0]) / (2.0 * np.pi)
        self.winding = 2.0 * np.pi * np.round(turns) if periodic else 0.0

    def __call__(self, s, raw):
        s = np.asarray(s, dtype=float)
        if self.periodic:
            span = self.hi - self.lo
            laps = np.floor((s - self.lo) / span)
            tau = s - laps * span
        else:
            laps, tau = 0.0, np.clip(s, self.lo, self.hi)
        j = np.clip(np.rint((tau - self.lo) / self.step).astype(int), 0, len(self.table) - 1)
        base = self.table[j]
        return base + wrap_angle(raw - base) + laps * self.winding


class PathReference:
    """Base class of path references: subclasses give the local curve and its derivatives.

    Subclasses implement ``_derivatives(t) -> (p, pdot, pddot, pdddot)``, each a pair (x, y)
    of arrays shaped like t, in the local frame, and set ``self._headings`` (a
    :class:`HeadingTable` over t).
    """

    def __init__(self, *, center=(0.0, 0.0), rotation: float = 0.0,
                 direction: str = "forward"):
        if direction not in DIRECTIONS:
            raise ParameterError(f"must be 'forward' or 'reverse', got {direction!r}",
                                 "direction")
        if np.shape(center) != (2,) or not np.all(np.isfinite(np.asarray(center, float))):
            raise ParameterError(f"expected [x, y], two finite numbers, got {center!r}",
                                 "center")
        self.center = (float(center[0]), float(center[1]))
        self.rotation = float(rotation)
        self.direction = direction

    # -- subclass API -------------------------------------------------------------------------
    def _derivatives(self, t):
        raise NotImplementedError

    def _raw_heading(self, t):
        _, d1, d2, _ = self._derivatives(t)
        return _tangent(d1, d2)

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """Smooth curves have none."""
        return np.empty(0)

    # -- evaluation -----------------------------------------------------------------------------
    def evaluate(self, t, side: str = "right") -> LeaderState:
        """The leader's pose, velocities and rates at times t (s); exact for smooth curves."""
        t = np.asarray(t, dtype=float)
        (x, y), d1, d2, d3 = self._derivatives(t)
        raw = _tangent(d1, d2)
        theta = self._headings(t, raw)
        v, w, vd, wd = _rates(d1, d2, d3)
        return place(x, y, theta, v, w, vd, wd, self.center, self.rotation, self.direction)


def _tangent(d1, d2):
    """Wrapped heading of the velocity; of the acceleration where the curve stands still."""
    dx, dy = d1
    still = np.hypot(dx, dy) <= _STILL
    return np.where(still, np.arctan2(d2[1], d2[0]), np.arctan2(dy, dx))


def _rates(d1, d2, d3):
    """(v, omega, vdot, omegadot) from the first three time derivatives of the path."""
    (dx, dy), (ddx, ddy), (d3x, d3y) = d1, d2, d3
    speed2 = dx * dx + dy * dy
    speed = np.sqrt(speed2)
    still = speed <= _STILL
    s2 = np.where(still, 1.0, speed2)
    cross1 = dx * ddy - dy * ddx
    dot1 = dx * ddx + dy * ddy
    cross3 = dx * d3y - dy * d3x
    omega = np.where(still, 0.0, cross1 / s2)
    v_dot = np.where(still, np.hypot(ddx, ddy), dot1 / np.sqrt(s2))
    omega_dot = np.where(still, 0.0, cross3 / s2 - 2.0 * cross1 * dot1 / (s2 * s2))
    return speed, omega, v_dot, omega_dot


def place(x, y, theta, v, omega, v_dot, omega_dot, center, rotation, direction) -> LeaderState:
    """Apply the placement (rotation, then translation) and the driving direction."""
    c, s = np.cos(rotation), np.sin(rotation)
    xw = center[0] + c * x - s * y
    yw = center[1] + s * x + c * y
    theta = theta + rotation
    if direction == "reverse":
        theta, v, v_dot = theta + np.pi, -v, -v_dot
    return LeaderState(xw, yw, theta, v, omega, v_dot, omega_dot)


class _JetPath(PathReference):
    """A path given as a formula in t, differentiated exactly with jets."""

    period: float

    def _curve(self, t: Jet) -> tuple[Jet, Jet]:
        raise NotImplementedError

    def _derivatives(self, t):
        x, y = self._curve(Jet.variable(t))
        dx, dy = x.derivatives(), y.derivatives()
        return (dx[0], dy[0]), (dx[1], dy[1]), (dx[2], dy[2]), (dx[3], dy[3])

    def _setup_headings(self):
        self._headings = HeadingTable(self._raw_heading, 0.0, self.period, periodic=True)


def _positive(name, value):
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ParameterError(f"must be a finite number > 0, got {value!r}", name)
    return value


class Circle(_JetPath):
    """Circle of ``radius`` (m) about the origin, one lap per ``period`` (s), starting at polar
    angle ``phase`` (rad); counter-clockwise unless ``clockwise``.  Speed 2 pi radius/period."""

    def __init__(self, radius, period, phase=0.0, clockwise=False, **placement):
        super().__init__(**placement)
        self.radius, self.period = _positive("radius", radius), _positive("period", period)
        self.phase, self.clockwise = float(phase), bool(clockwise)
        self._setup_headings()

    @property
    def rate(self) -> float:
        """Angular rate about the centre, rad/s (negative when clockwise)."""
        return (-1.0 if self.clockwise else 1.0) * 2.0 * np.pi / self.period

    def _curve(self, t):
        s, c = sin_cos(t * self.rate + self.phase)
        return c * self.radius, s * self.radius

    def evaluate(self, t, side: str = "right") -> LeaderState:
        """Closed form: the heading turns at the constant rate, v and omega are constants
        (2 pi radius/period and +-2 pi/period) and their rates are exactly zero."""
        t = np.asarray(t, dtype=float)
        angle = self.phase + self.rate * t
        heading = angle + np.copysign(0.5 * np.pi, self.rate)
        zero = np.zeros_like(t)
        return place(self.radius * np.cos(angle), self.radius * np.sin(angle), heading,
                     zero + self.radius * abs(self.rate), zero + self.rate, zero, zero.copy(),
                     self.center, self.rotation, self.direction)


class Lemniscate(_JetPath):
    """Figure-8 of half-width ``size`` (m), one loop per ``period`` (s), at parameter phase
    ``phase`` (rad).  ``kind="gerono"``: (a sin u, a sin u cos u); ``kind="bernoulli"``:
    (a cos u, a sin u cos u)/(1 + sin^2 u); with u = 2 pi t/period + phase."""

    KINDS = ("gerono", "bernoulli")

    def __init__(self, size, period, kind="gerono", phase=0.0, **placement):
        super().__init__(**placement)
        if kind not in self.KINDS:
            raise ParameterError(f"must be 'gerono' or 'bernoulli', got {kind!r}", "kind")
        self.size, self.period = _positive("size", size), _positive("period", period)
        self.kind, self.phase = kind, float(phase)
        self._setup_headings()

    def _curve(self, t):
        s, c = sin_cos(t * (2.0 * np.pi / self.period) + self.phase)
        a = self.size
        if self.kind == "gerono":
            return s * a, s * c * a
        den = s * s + 1.0
        return c * a / den, s * c * a / den


class Sinusoid(_JetPath):
    """A wave along x: x = wavelength t/period, y = amplitude sin(2 pi t/period + phase);
    amplitude and wavelength in m, period in s (the time to cover one wavelength)."""

    def __init__(self, amplitude, wavelength, period, phase=0.0, **placement):
        super().__init__(**placement)
        self.amplitude = _positive("amplitude", amplitude)
        self.wavelength = _positive("wavelength", wavelength)
        self.period, self.phase = _positive("period", period), float(phase)
        self._setup_headings()

    def _curve(self, t):
        s, _ = sin_cos(t * (2.0 * np.pi / self.period) + self.phase)
        return t * (self.wavelength / self.period), s * self.amplitude


class Lissajous(_JetPath):
    """x = A sin(a u + phase), y = B sin(b u), u = 2 pi t/period; amplitudes (A, B) in m,
    frequencies (a, b) positive integers, so the curve closes after one period (s)."""

    def __init__(self, amplitudes, frequencies, period, phase=0.0, **placement):
        super().__init__(**placement)
        self.amplitudes = tuple(_positive("amplitudes", a) for a in amplitudes)
        freqs = tuple(frequencies)
        if len(self.amplitudes) != 2 or len(freqs) != 2 or not all(
                float(f).is_integer() and f > 0 for f in freqs):
            raise ParameterError("expected two positive integers [a, b] and "
                             f"amplitudes two numbers [A, B], got {frequencies!r}, "
                             f"{amplitudes!r}", "frequencies")
        self.frequencies = tuple(int(f) for f in freqs)
        self.period, self.phase = _positive("period", period), float(phase)
        self._setup_headings()

    def _curve(self, t):
        u = t * (2.0 * np.pi / self.period)
        sx, _ = sin_cos(u * self.frequencies[0] + self.phase)
        sy, _ = sin_cos(u * self.frequencies[1])
        return sx * self.amplitudes[0], sy * self.amplitudes[1]


class FunctionPath(PathReference):
    """A user path ``fn(t) -> (x, y)`` (vectorized over an array t, in m), differentiated by
    central finite differences of fourth order with step ``step`` (s).

    Accuracy: for a path of size L (m) that varies on a time scale of about 1 s, with the
    default step 2e-3 s, the errors are about 1e-12 L per s in the velocity, 1e-10 L per s^2 in
    the acceleration and 5e-8 L per s^3 in the jerk (rounding, which dominates the
    truncation error h^4), so v and omega are accurate to about 1e-10 relative and omega_dot
    to about 1e-7.  Scale ``step`` with the path's time scale.

    ``period`` (s), if the path is periodic, lets headings be continuous for all t; otherwise
    they are tabulated over [0, t_max] (s) and continuous there.
    """

    def __init__(self, fn, *, period=None, t_max: float = 1000.0, step: float = 2e-3,
                 **placement):
        super().__init__(**placement)
        if not callable(fn):
            raise ParameterError("expected a callable t -> (x, y)", "fn")
        self.fn, self.step = fn, _positive("step", step)
        hi = _positive("period", period) if period is not None else _positive("t_max", t_max)
        self._headings = HeadingTable(self._raw_heading, 0.0, hi, periodic=period is not None)

    def _xy(self, t):
        x, y = self.fn(t)
        return (np.broadcast_to(np.asarray(x, dtype=float), np.shape(t)),
                np.broadcast_to(np.asarray(y, dtype=float), np.shape(t)))

    def _derivatives(self, t):
        x = central_differences(lambda tt: self._xy(tt)[0], t, self.step)
        y = central_differences(lambda tt: self._xy(tt)[1], t, self.step)
        return tuple(zip(x, y, strict=True))
