"""The README's Python example runs as written, and its commands are the documented ones."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs(capsys):
    text = README.read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README has no Python example"
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})  # noqa: S102 - our own README
    out = capsys.readouterr().out
    assert "(251, 3)" in out and "(2, 2)" in out


def test_readme_has_the_two_setup_commands():
    text = README.read_text(encoding="utf-8")
    assert "pip install . && phalanx run paper" in text
    assert "pip install '.[test]' && pytest" in text
    assert (README.parent / "docs" / "figures" / "fig2_paths.png").exists()


def test_readme_scenario_format_block_is_a_valid_scenario():
    import phalanx

    text = README.read_text(encoding="utf-8")
    (block,) = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    s = phalanx.parse_scenario(block, file="README.md")
    paper = phalanx.load_scenario("paper")
    assert s.robots == paper.robots and s.leader == paper.leader
    assert s.controller == paper.controller and s.simulation == paper.simulation
    assert s.limits.v_max == 0.5 and s.limits.omega_max == 5.0
