"""Waypoint references: a C^2 spline through the points, driven at a constant or trapezoidal
speed; checked against geometry, closed forms and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from phalanx.references.waypoints import WaypointsReference

POINTS = [[0.0, 0.0], [2.0, 1.0], [4.0, 0.0], [5.0, 2.0], [3.0, 4.0]]
LOOP = [[0.0, 0.0], [5.0, 0.0], [7.0, 2.5], [5.0, 5.0], [0.0, 5.0], [-2.0, 2.5]]  # CCW
H = 1e-3  # s


def fd(f, t, h=H):
    return (f(t - 2 * h) - 8 * f(t - h) + 8 * f(t + h) - f(t + 2 * h)) / (12 * h)


def field(ref, name):
    return lambda tt: getattr(ref.evaluate(tt), name)


def polyline_length(ref, t0, t1, n=50_001):
    s = ref.evaluate(np.linspace(t0, t1, n))
    return float(np.hypot(np.diff(s.x), np.diff(s.y)).sum())


def velocity(s):
    c, n = np.cos(s.theta), np.sin(s.theta)
    return np.array([s.v * c, s.v * n])


def acceleration(s):
    """d/dt of v (cos theta, sin theta) = vdot (cos, sin) + v omega (-sin, cos)."""
    c, n = np.cos(s.theta), np.sin(s.theta)
    return np.array([s.v_dot * c - s.v * s.omega * n, s.v_dot * n + s.v * s.omega * c])


def closest_time(ref, point, grid):
    """Time of closest approach of the trajectory to ``point``, and the distance."""
    s = ref.evaluate(grid)
    d = np.hypot(s.x - point[0], s.y - point[1])
    k = int(np.argmin(d))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]

    def dist2(t):  # squared: smooth at the minimum, so Brent's method converges fast
        e = ref.evaluate(t)
        return float((e.x - point[0]) ** 2 + (e.y - point[1]) ** 2)

    res = minimize_scalar(dist2, bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-13})
    return res.x, np.sqrt(res.fun)


REFS = {
    "constant": lambda: WaypointsReference(POINTS, 0.5),
    "trapezoidal": lambda: WaypointsReference(POINTS, 0.5, profile="trapezoidal", accel=0.2),
    "closed": lambda: WaypointsReference(LOOP, 0.25, closed=True, laps=2,
                                         profile="trapezoidal", accel=0.05),
    "placed-reverse": lambda: WaypointsReference(POINTS, 0.4, center=(1.0, -1.0),
                                                 rotation=0.6, direction="reverse"),
}


def world_points(ref, points):
    c, s = np.cos(ref.rotation), np.sin(ref.rotation)
    p = np.asarray(points, dtype=float)
    return np.column_stack([ref.center[0] + c * p[:, 0] - s * p[:, 1],
                            ref.center[1] + s * p[:, 0] + c * p[:, 1]])


@pytest.mark.parametrize("name", ["constant", "trapezoidal", "placed-reverse"])
def test_passes_through_every_waypoint_at_a_knot_time(name):
    ref = REFS[name]()
    bps = ref.breakpoints(-1.0, ref.duration + 1.0)
    grid = np.linspace(0.0, ref.duration, 20001)
    pts = world_points(ref, POINTS)
    # The ends: the first point at t = 0, the last at the end of the path.
    start, end = ref.evaluate(0.0), ref.evaluate(ref.duration)
    assert np.hypot(start.x - pts[0, 0], start.y - pts[0, 1]) < 1e-12
    assert np.hypot(end.x - pts[-1, 0], end.y - pts[-1, 1]) < 1e-9
    times = [0.0]
    for p in pts[1:-1]:
        t, dist = closest_time(ref, p, grid)
        assert dist < 1e-8
        # The passing time is a reported breakpoint (a knot time) ...
        j = int(np.argmin(np.abs(bps - t)))
        assert abs(bps[j] - t) < 1e-5
        # ... and at that breakpoint the leader is exactly on the waypoint.
        e = ref.evaluate(bps[j])
        assert np.hypot(e.x - p[0], e.y - p[1]) < 1e-9
        times.append(t)
    times.append(ref.duration)
    assert np.all(np.diff(times) > 0)  # in order


def test_closed_loop_passes_every_waypoint_on_every_lap():
    ref = REFS["closed"]()
    bps = ref.breakpoints(0.0, ref.duration)
    hits = []
    for p in LOOP:
        s = ref.evaluate(bps)
        hits.append(np.sum(np.hypot(s.x - p[0], s.y - p[1]) < 1e-9))
    # Each interior knot is passed once per lap (t = 0 and t = duration are not in (t0, t1)).
    assert hits == [1] + [2] * (len(LOOP) - 1)


@pytest.mark.parametrize("name", list(REFS))
def test_spline_is_c2_across_knots(name):
    ref = REFS[name]()
    eps = 1e-7
    knots = ref.breakpoints(0.0, ref.duration)
    if ref.profile == "trapezoidal":  # the profile's own breakpoints: vdot jumps by design
        ends = [ref.speed / ref.accel, ref.duration - ref.speed / ref.accel]
        knots = knots[np.min(np.abs(knots[:, None] - np.array(ends)), axis=1) > 1e-6]
    assert len(knots) >= 3
    left, right = ref.evaluate(knots - eps), ref.evaluate(knots + eps)
    assert np.allclose(left.x, right.x, atol=1e-6) and np.allclose(left.y, right.y, atol=1e-6)
    assert np.allclose(velocity(left), velocity(right), atol=1e-6)
    assert np.allclose(acceleration(left), acceleration(right), atol=1e-5)
    # Independently of the reported rates: one-sided second-order differences of the
    # position give the same velocity and acceleration from both sides of each knot.
    h = 1e-3

    def pos(t):
        e = ref.evaluate(t)
        return np.array([e.x, e.y])

    f = [pos(knots + k * h) for k in range(4)]
    b = [pos(knots - k * h) for k in range(4)]
    vel_r = (-3 * f[0] + 4 * f[1] - f[2]) / (2 * h)
    vel_l = (3 * b[0] - 4 * b[1] + b[2]) / (2 * h)
    acc_r = (2 * f[0] - 5 * f[1] + 4 * f[2] - f[3]) / h**2
    acc_l = (2 * b[0] - 5 * b[1] + 4 * b[2] - b[3]) / h**2
    assert np.allclose(vel_l, vel_r, atol=1e-5)
    assert np.allclose(acc_l, acc_r, atol=1e-3)
    # The test is not vacuous: the accelerations are of order 0.01-0.1 m/s^2.
    assert np.abs(acceleration(left)).max() > 1e-2


def test_arc_length_of_a_spline_through_a_circle_converges_to_the_circumference():
    R = 2.0
    errors = []
    for k in (12, 24):
        a = 2 * np.pi * np.arange(k) / k
        ref = WaypointsReference(np.column_stack([R * np.cos(a), R * np.sin(a)]), 0.5,
                                 closed=True)
        errors.append(abs(ref.length / (2 * np.pi * R) - 1))
        # The reported length is the length of the driven curve.
        assert polyline_length(ref, 0.0, ref.duration) == pytest.approx(ref.length, rel=1e-8)
        assert ref.duration == pytest.approx(ref.length / 0.5, rel=1e-12)
    assert errors[0] < 1e-3
    assert errors[1] < errors[0] / 8  # a cubic spline: fourth order in the spacing


def test_constant_profile_drives_at_speed_then_stands_still():
    ref = REFS["constant"]()
    assert polyline_length(ref, 0.0, ref.duration) == pytest.approx(ref.length, rel=1e-8)
    t = np.linspace(0.0, ref.duration, 2001)[:-1]
    s = ref.evaluate(t)
    assert np.allclose(s.v, 0.5, rtol=1e-13) and np.allclose(s.v_dot, 0.0)
    after = ref.evaluate(np.linspace(ref.duration, ref.duration + 20.0, 50))
    assert np.all(after.v == 0) and np.all(after.omega == 0)
    assert np.all(after.v_dot == 0) and np.all(after.omega_dot == 0)
    assert np.allclose(after.x, POINTS[-1][0], atol=1e-9)
    assert np.allclose(after.y, POINTS[-1][1], atol=1e-9)
    assert np.ptp(after.theta) == 0  # the heading stays put too
    # Before the start it waits at the first point.
    before = ref.evaluate(np.array([-5.0, -1.0]))
    assert np.all(before.v == 0)
    assert np.allclose(before.x, 0.0) and np.allclose(before.y, 0.0)


def test_trapezoidal_profile():
    speed, a = 0.5, 0.2
    ref = WaypointsReference(POINTS, speed, profile="trapezoidal", accel=a)
    L = polyline_length(ref, 0.0, ref.duration)
    assert L == pytest.approx(ref.length, rel=1e-8)
    assert speed**2 / a < L  # long enough to cruise
    assert ref.duration == pytest.approx(2 * speed / a + (L - speed**2 / a) / speed, rel=1e-8)
    t = np.linspace(0.0, ref.duration, 20001)
    s = ref.evaluate(t)
    assert s.v[0] == 0 and ref.evaluate(ref.duration, side="left").v == pytest.approx(0.0)
    assert np.all(np.abs(s.v_dot) <= a * (1 + 1e-12))
    assert np.all(s.v >= 0) and s.v.max() == pytest.approx(speed, rel=1e-12)
    # Phases: accelerate at a for speed/a s, cruise, brake at a for the last speed/a s.
    t1, t3 = speed / a, ref.duration
    acc, cruise = t < t1 - 1e-9, (t > t1 + 1e-9) & (t < t3 - t1 - 1e-9)
    dec = (t > t3 - t1 + 1e-9) & (t < t3)
    assert np.allclose(s.v[acc], a * t[acc]) and np.allclose(s.v_dot[acc], a)
    assert np.allclose(s.v[cruise], speed) and np.allclose(s.v_dot[cruise], 0.0)
    assert np.allclose(s.v[dec], a * (t3 - t[dec])) and np.allclose(s.v_dot[dec], -a)
    bps = ref.breakpoints(0.0, ref.duration + 1.0)
    for tb in (t1, t3 - t1, t3):
        assert np.min(np.abs(bps - tb)) < 1e-9


def test_trapezoidal_becomes_a_triangle_when_too_short():
    speed, a = 1.0, 0.1
    ref = WaypointsReference([[0.0, 0.0], [1.0, 0.5], [2.0, 0.0]], speed,
                             profile="trapezoidal", accel=a)
    L = polyline_length(ref, 0.0, ref.duration)
    assert speed**2 / a > L
    assert ref.duration == pytest.approx(2 * np.sqrt(L / a), rel=1e-8)
    s = ref.evaluate(np.linspace(0.0, ref.duration, 4001))
    assert s.v.max() == pytest.approx(np.sqrt(a * L), rel=1e-6)
    assert s.v.max() < speed
    assert np.all(np.abs(s.v_dot) <= a * (1 + 1e-12))
    assert s.v[0] == 0 and ref.evaluate(ref.duration, side="left").v == pytest.approx(0.0)


@pytest.mark.parametrize(("points", "turns"), [(LOOP, 2), (LOOP[::-1], -2)])
def test_closed_loop_two_laps_returns_to_start_with_two_turns(points, turns):
    ref = WaypointsReference(points, 0.25, closed=True, laps=2, profile="trapezoidal",
                             accel=0.05)
    assert ref.total_length == pytest.approx(2 * ref.length)
    start, end = ref.evaluate(0.0), ref.evaluate(ref.duration, side="left")
    assert (start.x, start.y) == pytest.approx(tuple(points[0]), abs=1e-9)
    assert (end.x, end.y) == pytest.approx(tuple(points[0]), abs=1e-9)
    assert end.theta - start.theta == pytest.approx(turns * 2 * np.pi, abs=1e-9)
    t = np.linspace(0.0, ref.duration, 40001)
    s = ref.evaluate(t)
    assert np.abs(np.diff(s.theta)).max() < 0.05  # continuous through the seam and laps
    # Half way the leader is on its second lap at the start point, at cruise speed.
    mid = ref.evaluate(ref.duration / 2)
    assert (mid.x, mid.y) == pytest.approx(tuple(points[0]), abs=1e-9)
    assert mid.v == pytest.approx(0.25)
    assert mid.theta - start.theta == pytest.approx(np.sign(turns) * 2 * np.pi, abs=1e-9)


@pytest.mark.parametrize("name", list(REFS))
def test_rates_match_finite_differences_away_from_breakpoints(name):
    ref = REFS[name]()
    t = np.linspace(0.0, ref.duration, 6001)
    bps = np.concatenate([[0.0, ref.duration], ref.breakpoints(0.0, ref.duration)])
    t = t[np.min(np.abs(t[:, None] - bps[None, :]), axis=1) > 3 * H]
    s = ref.evaluate(t)
    xd, yd = fd(field(ref, "x"), t), fd(field(ref, "y"), t)
    assert np.allclose(xd, s.v * np.cos(s.theta), atol=1e-9)
    assert np.allclose(yd, s.v * np.sin(s.theta), atol=1e-9)
    assert np.allclose(fd(field(ref, "theta"), t), s.omega, atol=1e-8)
    assert np.allclose(fd(field(ref, "v"), t), s.v_dot, atol=1e-8)
    assert np.allclose(fd(field(ref, "omega"), t), s.omega_dot, atol=1e-7)
    assert np.abs(s.omega_dot).max() > 1e-3  # the curvature does change


def test_reverse_is_the_same_path_backward():
    fwd = WaypointsReference(POINTS, 0.4, center=(1.0, -1.0), rotation=0.6)
    rev = REFS["placed-reverse"]()
    t = np.linspace(0.0, fwd.duration, 501)
    f, r = fwd.evaluate(t), rev.evaluate(t)
    assert np.allclose(r.x, f.x) and np.allclose(r.y, f.y)
    assert np.allclose(r.theta, f.theta + np.pi)
    assert np.allclose(r.v, -f.v) and np.allclose(r.omega, f.omega)
    assert np.allclose(r.v_dot, -f.v_dot) and np.allclose(r.omega_dot, f.omega_dot)


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"points": [[0.0, 0.0]]}, "points"),
    ({"points": []}, "points"),
    ({"points": [[0.0, 0.0], [1.0, 1.0]], "closed": True}, "points"),
    ({"points": [[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]]}, "points"),
    ({"points": [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]}, "points"),
    ({"points": [[0.0, 0.0], [1.0, float("nan")]]}, "points"),
    ({"speed": 0.0}, "speed"),
    ({"speed": -1.0}, "speed"),
    ({"speed": float("inf")}, "speed"),
    ({"profile": "linear"}, "profile"),
    ({"profile": "trapezoidal"}, "accel"),
    ({"profile": "trapezoidal", "accel": -0.1}, "accel"),
    ({"laps": 2}, "laps"),
    ({"closed": True, "laps": 0}, "laps"),
    ({"closed": True, "laps": 1.5}, "laps"),
])
def test_bad_input_raises_value_error_naming_the_parameter(kwargs, name):
    args = {"points": POINTS, "speed": 0.5, **kwargs}
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        WaypointsReference(args.pop("points"), args.pop("speed"), **args)


def test_bad_direction_raises_value_error():
    with pytest.raises(ValueError, match=r"\bdirection\b"):
        WaypointsReference(POINTS, 0.5, direction="backward")
