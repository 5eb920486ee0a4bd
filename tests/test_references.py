"""Virtual-leader references: SegmentsReference, closed form vs. eq. (1)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from phalanx.references import LeaderState, Segment, SegmentsReference

V, W = 0.1, 0.4
T1 = 2 * np.pi / W  # one loop of the figure-8
START = (0.0, 0.0, np.pi / 2)


def fl(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, allow_subnormal=False)


# -- independent SE(2) helpers (homogeneous matrices) ----------------------------------------

def mat(x, y, th):
    c, s = np.cos(th), np.sin(th)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def arc(v, w, s):
    """Displacement in the body frame after driving (v, w) for s seconds (textbook form)."""
    if w == 0.0:
        return v * s, 0.0, 0.0
    r, phi = v / w, w * s
    return r * np.sin(phi), r * (1.0 - np.cos(phi)), phi


def pose_of(m):
    return m[0, 2], m[1, 2], np.arctan2(m[1, 0], m[0, 0])


def angle_diff(a, b):
    d = np.asarray(a) - np.asarray(b)
    return np.abs(np.arctan2(np.sin(d), np.cos(d)))


def figure8_closed_form(t):
    """The paper's figure-8 by hand: a left circle about (-0.25, 0), then a right circle
    about (0.25, 0), radius 0.25 m, starting at the origin facing +y."""
    t = np.asarray(t, dtype=float)
    s1 = np.clip(t, 0, T1)
    s2 = np.clip(t - T1, 0, T1)
    x = np.where(t < T1, -0.25 + 0.25 * np.cos(W * s1), 0.25 - 0.25 * np.cos(W * s2))
    y = np.where(t < T1, 0.25 * np.sin(W * s1), 0.25 * np.sin(W * s2))
    th = np.pi / 2 + W * s1 - W * s2
    return x, y, th


# -- the paper's figure-8 --------------------------------------------------------------------

def test_figure8_returns_to_its_start(paper_reference):
    ref = paper_reference
    assert ref.period == pytest.approx(2 * T1, rel=1e-15)
    for side in ("left", "right"):
        end = ref.evaluate(2 * T1, side=side)
        assert abs(end.x - START[0]) <= 1e-12
        assert abs(end.y - START[1]) <= 1e-12
        assert abs(end.theta - START[2]) <= 1e-12
    # After the first loop the leader is back at the origin too, heading pi/2 + 2 pi.
    mid = ref.evaluate(T1)
    assert abs(mid.x) <= 1e-12 and abs(mid.y) <= 1e-12
    assert abs(mid.theta - (np.pi / 2 + 2 * np.pi)) <= 1e-12
    # Halfway round the left loop it is at (-0.5, 0) facing -y.
    half = ref.evaluate(T1 / 2)
    assert (half.x, half.y) == pytest.approx((-0.5, 0.0), abs=1e-14)
    assert half.theta == pytest.approx(3 * np.pi / 2, abs=1e-14)


def test_figure8_matches_the_hand_written_circles(paper_reference):
    t = np.linspace(0.0, 2 * T1, 1001)
    st_ = paper_reference.evaluate(t)
    x, y, th = figure8_closed_form(t)
    assert np.allclose(st_.x, x, rtol=0, atol=1e-13)
    assert np.allclose(st_.y, y, rtol=0, atol=1e-13)
    assert np.allclose(st_.theta, th, rtol=0, atol=1e-13)


def test_figure8_matches_a_high_accuracy_ode_solve_of_eq1(paper_reference):
    def rhs(_t, s, v, w):
        return [v * np.cos(s[2]), v * np.sin(s[2]), w]

    state = np.array(START)
    times, poses = [], []
    for k, w in enumerate((W, -W)):
        t_eval = np.linspace(k * T1, (k + 1) * T1, 157)
        sol = solve_ivp(rhs, (k * T1, (k + 1) * T1), state, args=(V, w), method="DOP853",
                        t_eval=t_eval, rtol=1e-12, atol=1e-14)
        assert sol.success
        times.append(sol.t)
        poses.append(sol.y)
        state = sol.y[:, -1]
    t = np.concatenate(times)
    ode = np.concatenate(poses, axis=1)
    got = paper_reference.evaluate(t, side="left")
    for j, name in enumerate(("x", "y", "theta")):
        assert np.max(np.abs(getattr(got, name) - ode[j])) <= 1e-9, name


def test_stands_still_after_the_last_segment(paper_reference):
    t = np.array([2 * T1, 2 * T1 + 1e-9, 2 * T1 + 1.0, 1e3, 1e6])
    st_ = paper_reference.evaluate(t)
    assert np.all(st_.v == 0.0) and np.all(st_.omega == 0.0)
    end = paper_reference.evaluate(2 * T1, side="left")
    assert np.all(st_.x == end.x) and np.all(st_.y == end.y) and np.all(st_.theta == end.theta)
    assert np.all(st_.v_dot == 0.0) and np.all(st_.omega_dot == 0.0)


def test_side_at_a_boundary_selects_the_ending_or_starting_segment(paper_reference):
    ref = paper_reference
    left, right = ref.evaluate(T1, side="left"), ref.evaluate(T1, side="right")
    assert (left.v, left.omega) == (V, W)
    assert (right.v, right.omega) == (V, -W)
    # The pose is continuous across the boundary.
    assert (left.x, left.y, left.theta) == pytest.approx((right.x, right.y, right.theta),
                                                         abs=1e-13)
    # At the start the motion starting there; at the end the motion ending there vs. still.
    assert (ref.evaluate(0.0).v, ref.evaluate(0.0).omega) == (V, W)
    end_l, end_r = ref.evaluate(2 * T1, side="left"), ref.evaluate(2 * T1, side="right")
    assert (end_l.v, end_l.omega) == (V, -W)
    assert (end_r.v, end_r.omega) == (0.0, 0.0)
    # Away from boundaries both sides agree.
    for t in (1.0, T1 + 1.0):
        a, b = ref.evaluate(t, side="left"), ref.evaluate(t, side="right")
        assert tuple(a) == tuple(b)
    with pytest.raises(ValueError, match="side"):
        ref.evaluate(1.0, side="middle")


def test_breakpoints(paper_reference):
    ref = paper_reference
    assert np.allclose(ref.breakpoints(0.0, 2 * T1), [T1], rtol=1e-15)
    assert np.allclose(ref.breakpoints(0.0, 3 * T1), [T1, 2 * T1], rtol=1e-15)
    assert ref.breakpoints(T1, 2 * T1).size == 0  # strictly inside
    assert ref.breakpoints(0.0, 1.0).size == 0
    rep = SegmentsReference((0, 0, 0), [(1.0, 1.0, 0.0), (2.0, 1.0, 0.5)], repeat=True)
    assert np.allclose(rep.breakpoints(0.0, 7.5), [1.0, 3.0, 4.0, 6.0, 7.0], rtol=1e-15)
    assert np.allclose(rep.breakpoints(3.5, 9.0), [4.0, 6.0, 7.0], rtol=1e-15)
    assert np.allclose(rep.breakpoints(30.0, 31.5), [31.0], rtol=1e-15)


@given(t=fl(0.0, 2 * T1))
def test_pose_derivative_is_eq1(paper_reference, t):
    h = 1e-4
    # Stay away from the boundaries, where the derivative jumps.
    if min(abs(t - T1), t, 2 * T1 - t) < 3 * h:
        t = 1.0
    ref = paper_reference
    s = ref.evaluate(t)
    plus, minus = ref.evaluate(t + h), ref.evaluate(t - h)
    d = [(getattr(plus, f) - getattr(minus, f)) / (2 * h) for f in ("x", "y", "theta")]
    assert d[0] == pytest.approx(s.v * np.cos(s.theta), abs=1e-9)
    assert d[1] == pytest.approx(s.v * np.sin(s.theta), abs=1e-9)
    assert d[2] == pytest.approx(s.omega, abs=1e-9)


# -- repeat ----------------------------------------------------------------------------------

def test_repeated_quarter_circle_closes_after_four_laps():
    start = (1.0, -0.5, 0.3)
    ref = SegmentsReference(start, [Segment(2.0, 0.3, np.pi / 4)], repeat=True)
    for laps in (4, 8, 40):
        s = ref.evaluate(2.0 * laps)
        assert abs(s.x - start[0]) <= 1e-12 and abs(s.y - start[1]) <= 1e-12
        assert abs(s.theta - (start[2] + laps / 4 * 2 * np.pi)) <= 1e-12 * laps
        assert (s.v, s.omega) == (0.3, np.pi / 4)  # still driving
    # After one lap: moved (r, r) in the start frame and turned by pi/2.
    r = 0.3 / (np.pi / 4)
    one = ref.evaluate(2.0)
    expected = pose_of(mat(*start) @ mat(r, r, np.pi / 2))
    assert (one.x, one.y) == pytest.approx(expected[:2], abs=1e-14)
    assert angle_diff(one.theta, expected[2]) <= 1e-14


@pytest.mark.parametrize("laps", [1, 2, 3, 7, 1000])
def test_repeated_straight_segment_translates_k_times(laps):
    start = (0.5, 2.0, -0.8)
    ref = SegmentsReference(start, [(1.5, 0.2, 0.0)], repeat=True)
    for t in (1.5 * laps, 1.5 * laps + 0.4):
        s = ref.evaluate(t)
        d = 0.2 * t
        assert s.x == pytest.approx(start[0] + d * np.cos(start[2]), abs=1e-12 * (1 + laps))
        assert s.y == pytest.approx(start[1] + d * np.sin(start[2]), abs=1e-12 * (1 + laps))
        assert s.theta == start[2]


segments_st = st.lists(
    st.tuples(fl(0.1, 3.0), fl(-1.0, 1.0),
              st.one_of(st.just(0.0), fl(0.05, 2.0), fl(-2.0, -0.05))),
    min_size=1, max_size=4)


@given(segs=segments_st, laps=st.integers(0, 25), frac=fl(0.0, 0.999),
       start=st.tuples(fl(-5, 5), fl(-5, 5), fl(-4, 4)))
def test_repeat_equals_the_composed_rigid_transform(segs, laps, frac, start):
    ref = SegmentsReference(start, segs, repeat=True)
    lap = np.eye(3)
    for d, v, w in segs:
        lap = lap @ mat(*arc(v, w, d))
    period = sum(d for d, _, _ in segs)
    # Partial lap: whole segments, then part of the next.
    s_in = frac * period
    part = np.eye(3)
    for d, v, w in segs:
        if s_in >= d:
            part = part @ mat(*arc(v, w, d))
            s_in -= d
        else:
            part = part @ mat(*arc(v, w, s_in))
            break
    expected = mat(*start) @ np.linalg.matrix_power(lap, laps) @ part
    got = ref.evaluate(laps * period + frac * period)
    ex, ey, eth = pose_of(expected)
    scale = 1.0 + (laps + 1) * sum(abs(v) * d for d, v, _ in segs)
    assert abs(got.x - ex) <= 1e-10 * scale
    assert abs(got.y - ey) <= 1e-10 * scale
    assert angle_diff(got.theta, eth) <= 1e-10 * (1 + laps)
    # Heading is integrated (not wrapped): laps * total turn + the partial lap.
    total_turn = sum(w * d for d, _, w in segs)
    assert abs(got.theta - ref.evaluate(frac * period).theta - laps * total_turn) \
        <= 1e-10 * (1 + laps) * (1 + abs(total_turn))


def test_repeat_side_at_a_lap_boundary():
    ref = SegmentsReference((0, 0, 0), [(1.0, 1.0, 0.0), (1.0, 0.5, 1.0)], repeat=True)
    left, right = ref.evaluate(2.0, side="left"), ref.evaluate(2.0, side="right")
    assert (left.v, left.omega) == (0.5, 1.0)
    assert (right.v, right.omega) == (1.0, 0.0)
    assert (left.x, left.y, left.theta) == pytest.approx((right.x, right.y, right.theta),
                                                         abs=1e-14)


def test_invalid_references_raise():
    with pytest.raises(ValueError):
        SegmentsReference((0, 0, 0), [])
    with pytest.raises(ValueError):
        SegmentsReference((0, 0, 0), [(0.0, 1.0, 0.0)])
    with pytest.raises(ValueError):
        SegmentsReference((0, 0), [(1.0, 1.0, 0.0)])


# -- shapes ----------------------------------------------------------------------------------

@pytest.mark.parametrize("repeat", [False, True])
def test_batch_shaped_times_match_a_loop(paper_reference, repeat):
    ref = (SegmentsReference(START, paper_reference.segments, repeat=True) if repeat
           else paper_reference)
    t = np.array([[0.0, 1.0, T1, T1 + 3.0, 2 * T1], [2 * T1 + 1, 5.0, 40.0, 0.5, 70.0]])
    batch = ref.evaluate(t, side="left")
    assert isinstance(batch, LeaderState)
    for name in LeaderState._fields:
        assert getattr(batch, name).shape == (2, 5), name
    for i in range(2):
        for j in range(5):
            single = ref.evaluate(t[i, j], side="left")
            for name in LeaderState._fields:
                assert getattr(batch, name)[i, j] == getattr(single, name), (name, i, j)
