"""The safety filter in the loop: two robots whose virtual robots swap through each other
collide without the filter and keep their distance with it (both modes), on the numpy engine
and in FormationController; method "none" leaves runs bit-identical."""

from __future__ import annotations

import numpy as np
import pytest

import phalanx
from phalanx.scenarios import parse_scenario

pytest.importorskip("osqp", reason="the centralized filter needs the [safety] extra")

SWAP = """
name = "swap"
[simulation]
t_end = 12.0
dt = 0.01
[controller]
k_x = 1.0
k_y = 20.0
k_theta = 0.5
[limits]
v_max = 0.5
omega_max = 4.0
[leader]
start = [0.0, 0.0, 0.0]
segments = [{{ duration = 12.0, v = 0.1, omega = 0.0 }}]
[formation]
shape = "custom"
offsets = [[0.0, 0.5], [0.0, -0.5]]
radius = 0.1
[[formation.changes]]
at = 2.0
duration = 6.0
shape = "custom"
offsets = [[0.0, -0.5], [0.0, 0.5]]
{safety}
"""


def _run(safety: str):
    return phalanx.simulate(parse_scenario(SWAP.format(safety=safety), file="swap.toml"))


def _distance(r):
    return np.hypot(r["x"][:, 0] - r["x"][:, 1], r["y"][:, 0] - r["y"][:, 1])


def test_without_the_filter_the_bodies_overlap():
    r = _run("")
    assert _distance(r).min() < 0.2  # bodies of radius 0.1 overlap
    assert r.safety is None


@pytest.mark.parametrize("mode", ["centralized", "decentralized"])
def test_with_the_filter_the_distance_is_kept(mode):
    r = _run(f'[safety]\nmethod = "cbf"\nmode = "{mode}"\ngamma = 5.0\nlookahead = 0.03\n')
    # The barriers act on the points ahead, D = 0.2 + 2 l: centres stay >= 0.2 m apart, up to
    # the zoh discretisation (the CBF condition holds at the samples: O(dt^2) between).
    assert _distance(r).min() >= 0.2 - 1e-3
    assert r.safety["steps"] == len(r.t) - 0 or r.safety["steps"] > 0
    assert r.safety["changed_steps"].sum() > 0 and r.safety["infeasible_steps"] == 0


def test_method_none_is_bit_identical():
    a = _run("")
    b = _run('[safety]\nmethod = "none"\n')
    for f in a.data:
        np.testing.assert_array_equal(a[f], b[f])


def test_controller_filters_like_the_simulator():
    from phalanx.controller import FormationController

    s = parse_scenario(SWAP.format(safety='[safety]\nmethod = "cbf"\nlookahead = 0.03\n'),
                       file="swap.toml")
    r = phalanx.simulate(s)
    c = FormationController(s, timeout=np.inf)
    worst = 0.0
    for k, t in enumerate(r.t):
        v, w = c.update(t, np.column_stack([r["x"][k], r["y"][k], r["theta"][k]]))
        worst = max(worst, float(np.max(np.abs(v - r["v"][k]))),
                    float(np.max(np.abs(w - r["omega"][k]))))
    assert worst < 1e-6  # the same filter on the same poses (OSQP to its tolerance)


def test_unsupported_modes_are_refused():
    s = parse_scenario(SWAP.format(safety='[safety]\nmethod = "cbf"\n'), file="swap.toml")
    with pytest.raises(ValueError, match="zoh"):
        phalanx.simulate(s, mode="continuous")
