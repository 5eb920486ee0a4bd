"""Scenario files: the built-in paper scenario, validation, error messages with file:line."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from phalanx import Scenario, ScenarioError, load_scenario, parse_scenario
from phalanx.scenarios import (
    Gains,
    LeaderSpec,
    Limits,
    RobotSpec,
    SimulationConfig,
    builtin_names,
)

BASE = """\
# A small valid scenario; every test below breaks one thing.
name = "base"

[simulation]
t_end = 2.0
dt = 0.01
record_dt = 0.05
mode = "zoh"

[controller]
k_x = 1.0
k_y = 1.0
k_theta = 10.0

[limits]
v_max = 0.5
omega_max = 2.0

[leader]
start = [0.0, 0.0, 1.5707963267948966]
repeat = false
segments = [
  { duration = 1.0, v = 0.1, omega = 0.4 },
  { duration = 1.5, v = 0.1, omega = -0.4 },
]

[[robots]]
name = "leader"
offset = [0.0, 0.0]
start = [0.0, 0.0, 1.5707963267948966]  # on its virtual robot

[[robots]]
name = "follower1"
offset = [0.0, 0.05]
start = [-0.1, -0.05, 1.5707963267948966]

[[robots]]
name = "follower2"
offset = [-0.02, -0.05]
start = [0.0, 0.1, 1.0471975511965976]
"""


def edit(text: str, old: str, new: str | None) -> str:
    """Replace the one line whose stripped text is ``old`` by ``new`` (None: delete it)."""
    lines = text.splitlines()
    hits = [i for i, line in enumerate(lines) if line.strip() == old]
    assert len(hits) == 1, f"{old!r} found {len(hits)} times"
    if new is None:
        del lines[hits[0]]
    else:
        lines[hits[0]] = new
    return "\n".join(lines) + "\n"


def line_at(text: str, old: str) -> int:
    """1-based line number of the one line whose stripped text is ``old``."""
    hits = [i for i, line in enumerate(text.splitlines(), 1) if line.strip() == old]
    assert len(hits) == 1, old
    return hits[0]


def line_of(text: str, needle: str, occurrence: int = 1) -> int:
    """1-based line number of the ``occurrence``-th line containing ``needle``."""
    hits = [i for i, line in enumerate(text.splitlines(), 1) if needle in line]
    assert len(hits) >= occurrence, needle
    return hits[occurrence - 1]


def load_text(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path, load_scenario(path)


def load_error(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert isinstance(info.value, ValueError)
    return path, info.value


# -- the built-in paper scenario -----------------------------------------------------------------

def test_paper_scenario_has_the_values_of_section_iv(paper_scenario):
    s = paper_scenario
    assert "paper" in builtin_names()
    assert s.name == "paper"
    assert (s.controller.k_x, s.controller.k_y, s.controller.k_theta) == (1.0, 1.0, 10.0)
    assert s.limits is None
    v_max, w_max = s.limit_arrays()
    assert np.all(np.isinf(v_max)) and np.all(np.isinf(w_max))
    assert s.simulation.t_end == pytest.approx(4 * math.pi / 0.4, rel=1e-15)
    assert s.simulation.dt == 0.01
    assert s.leader.start == pytest.approx((0.0, 0.0, math.pi / 2), abs=1e-15)
    assert s.leader.repeat is False
    assert len(s.leader.segments) == 2
    for seg, w in zip(s.leader.segments, (0.4, -0.4), strict=True):
        assert seg.duration == pytest.approx(2 * math.pi / 0.4, rel=1e-15)
        assert (seg.v, seg.omega) == (0.1, w)
    assert s.names == ("leader", "follower1", "follower2")
    assert [r.offset for r in s.robots] == [(0.0, 0.0), (0.0, 0.05), (-0.02, -0.05)]
    starts = [(0.0, 0.0, math.pi / 2), (-0.1, -0.05, math.pi / 2), (0.0, 0.1, math.pi / 3)]
    for r, start in zip(s.robots, starts, strict=True):
        assert r.start == pytest.approx(start, abs=1e-15)
    lx, ly = s.offsets()
    assert np.array_equal(lx, [0.0, 0.0, -0.02]) and np.array_equal(ly, [0.0, 0.05, -0.05])
    assert [a.tolist() for a in s.gain_arrays()] == [[1.0] * 3, [1.0] * 3, [10.0] * 3]


def test_base_scenario_is_valid(tmp_path):
    _, s = load_text(tmp_path, BASE)
    assert s.name == "base"
    assert s.simulation.record_every == 5
    assert s.limits == Limits(v_max=0.5, omega_max=2.0)
    assert s.leader.segments[1].duration == 1.5
    assert s.robots[2].start[2] == pytest.approx(math.pi / 3, abs=1e-15)
    # From a string too, with the given file name used in messages.
    assert parse_scenario(BASE, file="x.toml") == s.replace(source="x.toml")


# -- invalid values --------------------------------------------------------------------------------

# (id, line to replace, replacement (None: delete), key path, message fragment)
INVALID = [
    ("k_x-zero", "k_x = 1.0", "k_x = 0.0", "controller.k_x", "> 0"),
    ("k_y-negative", "k_y = 1.0", "k_y = -1", "controller.k_y", "> 0"),
    ("k_theta-negative", "k_theta = 10.0", "k_theta = -10.0", "controller.k_theta", "> 0"),
    ("dt-zero", "dt = 0.01", "dt = 0", "simulation.dt", "> 0"),
    ("dt-negative", "dt = 0.01", "dt = -0.01", "simulation.dt", "> 0"),
    ("t_end-zero", "t_end = 2.0", "t_end = 0.0", "simulation.t_end", "> 0"),
    ("t_end-negative", "t_end = 2.0", "t_end = -2.0", "simulation.t_end", "> 0"),
    ("record_dt-fraction", "record_dt = 0.05", "record_dt = 0.015", "simulation.record_dt",
     "multiple"),
    ("record_dt-below-dt", "record_dt = 0.05", "record_dt = 0.004", "simulation.record_dt",
     "multiple"),
    ("v_max-zero", "v_max = 0.5", "v_max = 0.0", "limits.v_max", "> 0"),
    ("omega_max-negative", "omega_max = 2.0", "omega_max = -2.0", "limits.omega_max", "> 0"),
    ("k_y-nan", "k_y = 1.0", "k_y = nan", "controller.k_y", "nan"),
    ("t_end-inf", "t_end = 2.0", "t_end = inf", "simulation.t_end", "inf"),
    ("dt-nan", "dt = 0.01", "dt = nan", "simulation.dt", "nan"),
    ("omega_max-nan", "omega_max = 2.0", "omega_max = nan", "limits.omega_max", "nan"),
    ("v_max-minus-inf", "v_max = 0.5", "v_max = -inf", "limits.v_max", "inf"),
    ("offset-nan", "offset = [0.0, 0.05]", "offset = [nan, 0.05]", "robots[1].offset[0]",
     "nan"),
    ("start-inf", "start = [0.0, 0.1, 1.0471975511965976]", "start = [0.0, inf, 1.0]",
     "robots[2].start[1]", "inf"),
    ("segment-v-nan", "{ duration = 1.0, v = 0.1, omega = 0.4 },",
     "  { duration = 1.0, v = nan, omega = 0.4 },", "leader.segments[0].v", "nan"),
    ("leader-start-inf", "start = [0.0, 0.0, 1.5707963267948966]",
     "start = [0.0, 0.0, -inf]", "leader.start[2]", "inf"),
    ("offset-short", "offset = [0.0, 0.05]", "offset = [0.05]", "robots[1].offset",
     "2 numbers"),
    ("offset-long", "offset = [-0.02, -0.05]", "offset = [-0.02, -0.05, 0.0]",
     "robots[2].offset", "2 numbers"),
    ("start-short", "start = [0.0, 0.1, 1.0471975511965976]", "start = [0.0, 0.1]",
     "robots[2].start", "3 numbers"),
    ("leader-start-short", "start = [0.0, 0.0, 1.5707963267948966]", "start = [0.0, 0.0]",
     "leader.start", "3 numbers"),
    ("duplicate-name", 'name = "follower2"', 'name = "follower1"', "robots[2].name",
     "duplicate"),
    ("duration-zero", "{ duration = 1.5, v = 0.1, omega = -0.4 },",
     "  { duration = 0.0, v = 0.1, omega = -0.4 },", "leader.segments[1].duration", "> 0"),
    ("duration-negative", "{ duration = 1.0, v = 0.1, omega = 0.4 },",
     "  { duration = -1.0, v = 0.1, omega = 0.4 },", "leader.segments[0].duration", "> 0"),
    ("mode-unknown", 'mode = "zoh"', 'mode = "rk4"', "simulation.mode", "continuous"),
    ("gain-string", "k_x = 1.0", 'k_x = "1.0"', "controller.k_x", "str"),
    ("repeat-not-bool", "repeat = false", "repeat = 1", "leader.repeat", "true or false"),
]


@pytest.mark.parametrize("old, new, key, fragment", [c[1:] for c in INVALID],
                         ids=[c[0] for c in INVALID])
def test_invalid_values_name_the_key_and_line(tmp_path, old, new, key, fragment):
    text = edit(BASE, old, new)
    path, err = load_error(tmp_path, text)
    msg = str(err)
    assert err.key == key
    assert f"{key}: " in msg
    assert fragment in msg
    line = line_at(BASE, old)  # the edited line (a replacement keeps the numbering)
    assert err.line == line
    assert f"{path}:{line}: " in msg


def test_no_robots(tmp_path):
    text = BASE[: BASE.index("[[robots]]")].replace('name = "base"\n',
                                                    'name = "base"\nrobots = []\n')
    path, err = load_error(tmp_path, text)
    assert err.key == "robots"
    assert "at least one robot" in str(err)
    assert f"{path}:{line_of(text, 'robots = []')}: robots: " in str(err)


# -- unknown and missing keys ----------------------------------------------------------------------

UNKNOWN = [
    ("k_theta = 10.0", "k_thetaa = 10.0", "controller.k_thetaa", "k_theta"),
    ("t_end = 2.0", "t_edn = 2.0", "simulation.t_edn", "t_end"),
    ("{ duration = 1.5, v = 0.1, omega = -0.4 },", "  { duration = 1.5, v = 0.1, omga = -0.4 },",
     "leader.segments[1].omga", "omega"),
    ('name = "follower1"', 'nmae = "follower1"', "robots[1].nmae", "name"),
    ("v_max = 0.5", "vmax = 0.5", "limits.vmax", "v_max"),
]


@pytest.mark.parametrize("old, new, key, suggestion", UNKNOWN, ids=[u[2] for u in UNKNOWN])
def test_unknown_keys_suggest_the_closest(tmp_path, old, new, key, suggestion):
    text = edit(BASE, old, new)
    path, err = load_error(tmp_path, text)
    msg = str(err)
    assert err.key == key
    assert f"did you mean {suggestion!r}" in msg
    assert "unknown key" in msg
    line = line_at(BASE, old)
    assert f"{path}:{line}: {key}: " in msg


def test_unknown_top_level_table(tmp_path):
    text = BASE + "\n[controler]\nk_x = 2.0\n"
    path, err = load_error(tmp_path, text)
    assert err.key == "controler"
    assert "did you mean 'controller'" in str(err)
    assert f"{path}:{line_of(text, '[controler]')}:" in str(err)


def _drop_segments(text):
    start = text.index("segments = [")
    end = text.index("]\n", text.index("omega = -0.4")) + 2
    return text[:start] + text[end:]


def _drop_robot0_offset(text):
    return edit(text, "offset = [0.0, 0.0]", None)


def _drop_t_end(text):
    return edit(text, "t_end = 2.0", None)


def _drop_simulation(text):
    start = text.index("[simulation]")
    return text[:start] + text[text.index("[controller]"):]


MISSING = [
    ("simulation.t_end", _drop_t_end, "[simulation]", 1),
    ("leader.segments", _drop_segments, "[leader]", 1),
    ("robots[0].offset", _drop_robot0_offset, "[[robots]]", 1),
    ("simulation", _drop_simulation, None, None),
]


@pytest.mark.parametrize("key, drop, header, occurrence", MISSING, ids=[m[0] for m in MISSING])
def test_missing_required_keys(tmp_path, key, drop, header, occurrence):
    text = drop(BASE)
    path, err = load_error(tmp_path, text)
    msg = str(err)
    assert err.key == key
    assert "missing required key" in msg
    if header is not None:  # located at the table that lacks it
        assert f"{path}:{line_of(text, header, occurrence)}: {key}: " in msg


def test_second_robot_located_by_occurrence(tmp_path):
    # The error in the 3rd [[robots]] table points into that table, not the first one.
    text = edit(BASE, "offset = [-0.02, -0.05]", None)
    path, err = load_error(tmp_path, text)
    assert err.key == "robots[2].offset"
    assert err.line == line_of(text, "[[robots]]", 3)


# -- invalid files ---------------------------------------------------------------------------------

@pytest.mark.parametrize("old, new", [("k_x = 1.0", "k_x = = 1.0"),
                                      ("dt = 0.01", "dt = 0.01 0.02"),
                                      ("[limits]", "[limits")])
def test_invalid_toml_syntax_gives_a_line(tmp_path, old, new):
    text = edit(BASE, old, new)
    path, err = load_error(tmp_path, text)
    line = line_at(BASE, old)
    assert "invalid TOML" in str(err)
    assert err.line == line
    assert f"{path}:{line}: " in str(err)


def test_unknown_builtin_lists_the_builtins():
    with pytest.raises(ScenarioError) as info:
        load_scenario("nonexistent")
    msg = str(info.value)
    assert "nonexistent" in msg
    for name in builtin_names():
        assert name in msg
    assert re.search(r"built-in scenarios: .*paper", msg)


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "missing.toml")


# -- direct construction from Python ---------------------------------------------------------------

def _valid_parts():
    return dict(simulation=SimulationConfig(t_end=1.0),
                leader=LeaderSpec(segments=[(1.0, 0.1, 0.0)]),
                robots=(RobotSpec("a", (0.0, 0.0)), RobotSpec("b", (0.0, 0.1))))


@pytest.mark.parametrize("build, key", [
    (lambda: Gains(k_x=-1), "k_x"),
    (lambda: Gains(k_theta=float("nan")), "k_theta"),
    (lambda: Gains(k_y=0), "k_y"),
    (lambda: Limits(v_max=0.0), "v_max"),
    (lambda: Limits(omega_max=-math.inf), "omega_max"),
    (lambda: SimulationConfig(t_end=0.0), "t_end"),
    (lambda: SimulationConfig(t_end=1.0, dt=-0.1), "dt"),
    (lambda: SimulationConfig(t_end=1.0, dt=0.01, record_dt=0.015), "record_dt"),
    (lambda: SimulationConfig(t_end=1.0, mode="rk4"), "mode"),
    (lambda: RobotSpec("a", (1.0,)), "offset"),
    (lambda: RobotSpec("a", (1.0, 2.0), (0.0, 0.0)), "start"),
    (lambda: RobotSpec("", (1.0, 2.0)), "name"),
    (lambda: LeaderSpec(segments=[]), "segments"),
    (lambda: LeaderSpec(segments=[(0.0, 1.0, 0.0)]), "segments[0].duration"),
    (lambda: Scenario(**{**_valid_parts(), "robots": ()}), "robots"),
    (lambda: Scenario(**{**_valid_parts(),
                         "robots": (RobotSpec("a", (0, 0)), RobotSpec("a", (0, 1)))}),
     "robots[1].name"),
])
def test_direct_construction_validates(build, key):
    with pytest.raises(ValueError) as info:
        build()
    assert isinstance(info.value, ScenarioError)
    assert info.value.key == key
    assert str(info.value).startswith(f"{key}: ")


def test_direct_construction_of_a_valid_scenario():
    s = Scenario(**_valid_parts())
    assert s.names == ("a", "b")
    assert s.controller == Gains(1.0, 1.0, 10.0)
    assert s.simulation.record_dt == s.simulation.dt == 0.01
    assert Limits().v_max == math.inf  # no limit by default


def test_with_simulation_revalidates(paper_scenario, tmp_path):
    with pytest.raises(ValueError, match="dt"):
        paper_scenario.with_simulation(dt=-0.01)
    with pytest.raises(ValueError, match="t_end"):
        paper_scenario.with_simulation(t_end=0.0)
    # record_dt followed dt in the paper scenario, so it follows the new dt.
    s = paper_scenario.with_simulation(dt=0.02)
    assert s.simulation.dt == s.simulation.record_dt == 0.02
    # A fixed record_dt that the new dt does not divide is rejected.
    _, base = load_text(tmp_path, BASE)
    with pytest.raises(ScenarioError, match="multiple") as info:
        base.with_simulation(dt=0.02)
    assert info.value.key == "record_dt"
    ok = base.with_simulation(dt=0.025)
    assert ok.simulation.record_every == 2
    assert base.with_simulation(t_end=None) == base  # None values are ignored
