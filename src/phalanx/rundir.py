"""Run folders, written atomically: a run either leaves a complete folder or none.

A run folder holds ``trajectory.csv`` (every robot, every recorded time), ``leader.csv``
(the virtual leader), ``run.json`` (the effective settings and the summary) and the figures.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import uuid
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_directory", "write_run"]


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


def write_run(result, out, *, plots: bool = True, summary: list | None = None) -> Path:
    """Write a complete run folder for ``result`` at ``out`` (atomically); returns ``out``."""
    out = Path(out)
    with atomic_directory(out) as tmp:
        result.to_csv(tmp / "trajectory.csv")
        result.leader_to_csv(tmp / "leader.csv")
        scen = result.scenario
        info = {"mode": result.mode, "robots": list(result.names)}
        if scen is not None:
            s = scen.simulation
            info.update(name=scen.name, description=scen.description, source=scen.source,
                        t_end=s.t_end, dt=s.dt, record_dt=s.record_dt)
        if summary is not None:
            info["summary"] = summary
        (tmp / "run.json").write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")
        if plots:
            from .plots import save_figures

            save_figures(result, tmp)
    return out
