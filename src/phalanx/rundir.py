"""Run folders, written atomically: a run either leaves a complete folder or none.

A run folder is the unit that later commands (report, compare, ...) work on.  It holds

* ``trajectory.csv`` -- every robot at every recorded time (see :data:`phalanx.FIELDS`);
* ``leader.csv`` -- the virtual leader at the same times;
* ``final.csv`` -- every robot's pose at t_end (also when nothing else was recorded);
* ``run.json`` -- mode, engine, the effective time settings (after command-line overrides),
  the robot names and the summary;
* ``scenario.toml`` -- the scenario's TOML text as read (when it came from a file);
* ``metrics.json`` -- the metrics of :mod:`phalanx.metrics`;
* the figures, and ``report.html`` when asked for.

:func:`load_run` reads a folder back into a :class:`~phalanx.results.Result`, with its
scenario rebuilt from ``scenario.toml`` and the settings of ``run.json``.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import uuid
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

__all__ = ["atomic_directory", "atomic_file", "write_run", "load_run"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_file(path, suffix: str = ".tmp"):
    """Yield a temporary file's path next to ``path``; on success rename it to ``path``.

    The block writes the temporary file (``suffix`` lets writers that go by the extension
    recognise it); it then gets a plain file's mode (0666 less the umask) and replaces
    ``path`` in one rename.  On any error it is removed, so ``path`` is never half-written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        tmp.chmod(0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextmanager
def atomic_directory(final):
    """Yield a fresh temporary folder next to ``final``; on success rename it to ``final``.

    An existing ``final`` is replaced only when the block succeeds.  On any error the
    temporary folder is removed (and a parent folder created for it, if left empty), so no
    half-written output is ever visible.
    """
    final = Path(final)
    parent = final.parent
    if final.exists() and not final.is_dir():
        raise ValueError(f"--out: {final} exists and is not a folder")
    created = [p for p in [parent, *parent.parents] if not p.exists()]
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.tmp-", dir=parent))
    tmp.chmod(0o777 & ~_umask())  # mkdtemp makes it 0700; a run folder is an ordinary folder
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        for p in created:  # innermost first
            try:
                p.rmdir()
            except OSError:
                break
        raise
    if final.exists():
        old = parent / f".{final.name}.old-{uuid.uuid4().hex[:8]}"
        final.rename(old)
        tmp.rename(final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        tmp.rename(final)


def write_run(result, out, *, plots: bool = True, summary: list | None = None,
              robot_figures: int | None = 12, metrics: dict | None = None,
              report: bool = False, extra=None) -> Path:
    """Write a complete run folder for ``result`` at ``out`` (atomically); returns ``out``.

    ``robot_figures``: per-robot figures for the first that many robots (None: all).
    ``metrics``: the run's metrics (:func:`phalanx.metrics.compute_metrics`), written to
    metrics.json.  ``report``: also write report.html.  ``extra``: a callable given the
    temporary folder, to write more files before the folder is renamed into place."""
    out = Path(out)
    if result.data and result["x"].ndim != 2:
        raise ValueError("a batch result (fields shaped (T, B, N)) has no run folder; "
                         "save its arrays with numpy instead")
    recorded = len(result.t) > 0
    with atomic_directory(out) as tmp:
        if recorded:
            result.to_csv(tmp / "trajectory.csv")
            result.leader_to_csv(tmp / "leader.csv")
        if result.final:
            _write_final(result, tmp / "final.csv")
        scen = result.scenario
        info = {"mode": result.mode, "engine": result.engine, "robots": list(result.names),
                "records": len(result.t)}
        if scen is not None:
            s = scen.simulation
            info.update(name=scen.name, description=scen.description, source=scen.source,
                        t_end=s.t_end, dt=s.dt, record_dt=s.record_dt)
        if summary is not None:
            info["summary"] = summary
        if scen is not None and scen.text is not None:
            (tmp / "scenario.toml").write_text(scen.text, encoding="utf-8")
        (tmp / "run.json").write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")
        if metrics is not None:
            (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n",
                                              encoding="utf-8")
        if plots and len(result.t) > 1:
            from .plots import save_figures

            save_figures(result, tmp, formats=("png", "svg"), robots=robot_figures)
        if extra is not None:
            extra(tmp)
        if report:
            from .report import write_report

            write_report(tmp, result=result, label=out.resolve())
    return out


def _write_final(result, path) -> None:
    """final.csv: each robot's pose at t_end (written whatever was recorded)."""
    lines = ["robot,x,y,theta"]
    for i, name in enumerate(result.names):
        lines.append(f"{name}," + ",".join(repr(float(result.final[k][i]))
                                          for k in ("x", "y", "theta")))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def load_run(folder):
    """Read a run folder written by :func:`write_run` back into a Result.

    ``result.scenario`` is rebuilt from ``scenario.toml`` with the time settings and mode of
    ``run.json`` (None when the folder has no scenario.toml); ``result.leader`` comes from
    ``leader.csv``.  Raises ValueError naming the folder when it is not a run folder.
    """
    import numpy as np

    from .results import LEADER_FIELDS, read_trajectory_csv

    folder = Path(folder)
    if not (folder / "trajectory.csv").is_file():
        raise ValueError(f"{folder}: not a run folder (no trajectory.csv)")
    result = read_trajectory_csv(folder / "trajectory.csv")
    info = {}
    if (folder / "run.json").is_file():
        info = json.loads((folder / "run.json").read_text(encoding="utf-8"))
    leader = {}
    if (folder / "leader.csv").is_file():
        table = np.loadtxt(folder / "leader.csv", delimiter=",", skiprows=1, ndmin=2)
        leader = {f: table[:, j + 1] for j, f in enumerate(LEADER_FIELDS)}
    scenario = None
    if (folder / "scenario.toml").is_file():
        from .scenarios import parse_scenario

        text = (folder / "scenario.toml").read_text(encoding="utf-8")
        scenario = parse_scenario(text, file=info.get("source") or str(folder / "scenario.toml"),
                                  stem=info.get("name", folder.name))
        scenario = scenario.with_simulation(
            **{k: info[k] for k in ("t_end", "dt", "record_dt", "mode") if k in info})
    return replace(result, leader=leader, scenario=scenario, mode=info.get("mode", "zoh"))
