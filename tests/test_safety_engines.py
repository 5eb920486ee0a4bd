"""The safety filter in the numba engine (step-synchronous: the same calls as the numpy engine,
so the same numbers) and in continuous mode (a sampled filter: the correction computed at each
control instant is held while the ODE solves the rest of the loop); without the filter both
run as before."""

from __future__ import annotations

import numpy as np
import pytest

import phalanx
from phalanx.scenarios import parse_scenario

pytest.importorskip("osqp", reason="the centralized filter needs the [safety] extra")

from test_safety_loop import PILLAR, SWAP  # noqa: E402

ELL, GAMMA, DT = 0.03, 5.0, 0.01  # the scenarios' lookahead (m), gamma (1/s), dt (s)
CBF = '[safety]\nmethod = "cbf"\nmode = "{mode}"\nlookahead = 0.03\n'
CASES = {"swap-centralized": SWAP.format(safety=CBF.format(mode="centralized")),
         "swap-decentralized": SWAP.format(safety=CBF.format(mode="decentralized")),
         "pillar": PILLAR}


def _sim(text, **kw):
    return phalanx.simulate(parse_scenario(text, file="s.toml"), progress=False, **kw)


def _barrier(r, case):
    """The tightest barrier h (m^2) of the run at each record, on the points ahead (docs/
    safety.md): robots |p_i - p_j|^2 - (d + 2 l)^2, or the pillar |p - c|^2 - rho^2."""
    px, py = r["x"] + ELL * np.cos(r["theta"]), r["y"] + ELL * np.sin(r["theta"])
    if case.startswith("swap"):
        return (px[:, 0] - px[:, 1]) ** 2 + (py[:, 0] - py[:, 1]) ** 2 - (0.2 + 2 * ELL) ** 2
    rho = 0.15 + 0.05 + 0.01 + ELL
    return ((px - 1.5) ** 2 + (py - 0.02) ** 2 - rho ** 2).min(axis=1)


@pytest.mark.parametrize("case", sorted(CASES))
def test_numba_equals_numpy_with_the_filter(case):
    pytest.importorskip("numba")
    a, b = _sim(CASES[case], engine="numpy"), _sim(CASES[case], engine="numba")
    assert b.engine == "numba" and a.engine == "numpy"
    assert a.safety["changed_steps"].sum() > 0  # the filter acts: the comparison means something
    # The engines give the filter the same poses and nominal commands up to libm's atan2 vs
    # numpy's arctan2 (1 ulp of the heading offset); OSQP and the exact 2-variable solver are
    # deterministic, continuous in their data on a fixed active set, so the runs agree to
    # rounding, as without the filter.
    for f in a.data:
        np.testing.assert_allclose(b[f], a[f], rtol=0, atol=1e-12, err_msg=f)
    np.testing.assert_array_equal(b.safety["changed_steps"], a.safety["changed_steps"])
    assert b.safety["steps"] == a.safety["steps"] == len(a.t)
    assert b.safety["deadlocks"] == a.safety["deadlocks"]


def _tolerance(h):
    """How far below 0 the sampled filter may let h go, from its own second derivative.

    At each control instant t_k the applied command satisfies dh/dt >= -gamma h; it is then
    held (its correction) for dt while h'' stays within H, so h(t_k + s) >= (1 - gamma s) h_k
    - H s^2 / 2.  From h >= 0 this dips by at most H dt^2 / 2 within an interval; repeated,
    h_k+1 >= (1 - gamma dt) h_k - H dt^2 / 2 settles no lower than -H dt / (2 gamma).  H is
    taken as twice the largest second difference of h on the records (the records are the
    control instants; the factor covers a peak of h'' between them)."""
    big_h = 2.0 * np.abs(np.diff(h, 2)).max() / DT ** 2
    return big_h * DT / (2 * GAMMA) + big_h * DT ** 2 / 2


@pytest.mark.parametrize("case", ["swap-centralized", "pillar"])
def test_continuous_mode_keeps_the_distance(case):
    r = _sim(CASES[case], mode="continuous")
    assert r.mode == "continuous" and r.safety["infeasible_steps"] == 0
    assert r.safety["changed_steps"].sum() > 0
    h = _barrier(r, case)
    tol = _tolerance(h)
    reach = 0.2 + 2 * ELL if case.startswith("swap") else 0.15 + 0.05 + 0.01 + ELL
    # a small bound: less than 1 cm of distance (swap: H ~ 3.5 m^2/s^2, about 7 mm; pillar:
    # H ~ 0.8 m^2/s^2, under 2 mm)
    assert 0 < reach - np.sqrt(reach ** 2 - tol) < 0.01
    assert h.min() >= -tol
    if case.startswith("swap"):
        # centre distance >= |p_i - p_j| - 2 l >= sqrt(D^2 - tol) - 2 l
        d = np.hypot(r["x"][:, 0] - r["x"][:, 1], r["y"][:, 0] - r["y"][:, 1])
        assert d.min() >= np.sqrt((0.2 + 2 * ELL) ** 2 - tol) - 2 * ELL
        free = _sim(SWAP.format(safety=""), mode="continuous")
        d0 = np.hypot(free["x"][:, 0] - free["x"][:, 1], free["y"][:, 0] - free["y"][:, 1])
        assert d0.min() < 0.2  # without the filter the bodies overlap
    else:
        d = np.hypot(r["x"] - 1.5, r["y"] - 0.02)
        rho = 0.15 + 0.05 + 0.01 + ELL
        assert d.min() >= np.sqrt(rho ** 2 - tol) - ELL


@pytest.mark.parametrize("kw", [{"engine": "numba"}, {"mode": "continuous"}])
def test_without_the_filter_nothing_changes(kw):
    if kw.get("engine") == "numba":
        pytest.importorskip("numba")
    plain = _sim(SWAP.format(safety=""), **kw)
    none = _sim(SWAP.format(safety='[safety]\nmethod = "none"\n'), **kw)
    assert plain.safety is None and none.safety is None
    for f in plain.data:
        np.testing.assert_array_equal(plain[f], none[f], err_msg=f)


# Robots 4 m apart that never change formation, no obstacles: the filter never binds, so it
# returns the nominal commands themselves and the filtered loop is the plain one.
def _apart(safety):
    return SWAP.format(safety="").split("[[formation.changes]]")[0].replace(
        "[[0.0, 0.5], [0.0, -0.5]]", "[[0.0, 2.0], [0.0, -2.0]]") + safety


@pytest.mark.parametrize("kw", [{"engine": "numba"}, {"mode": "continuous"}])
def test_a_filter_that_never_binds_leaves_the_run_as_it_was(kw):
    if kw.get("engine") == "numba":
        pytest.importorskip("numba")
    plain = _sim(_apart(""), **kw)
    safe = _sim(_apart(CBF.format(mode="centralized")), **kw)
    assert safe.safety["changed_steps"].sum() == 0
    for f in plain.data:
        # numba: the per-step kernel and numpy's exact step instead of the fused one (the
        # same formulas; numpy's and libm's sin/cos may round apart); continuous: the same
        # DOP853 steps, stepped by hand instead of by solve_ivp
        np.testing.assert_allclose(safe[f], plain[f], rtol=0, atol=1e-12, err_msg=f)

