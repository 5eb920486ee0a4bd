"""Figures of a run, in the layout of the seed paper's figures 2-8.

* paths (fig. 2): the virtual leader, the virtual robots and the actual robots, in the plane;
* pose (figs. 3, 5, 7): x, y and theta of a robot against its virtual robot, over time;
* velocities (figs. 4, 6, 8): v and omega of a robot against v_f and omega_f, over time.

For a scenario with N robots, :func:`save_figures` writes ``fig2_paths`` and, for robot i (in
scenario order), ``fig{3+2i}_pose_<name>`` and ``fig{4+2i}_velocities_<name>``: for the paper's
three robots these are exactly its figures 2-8.  Figures are built with matplotlib's
object-oriented API (no pyplot, no global state), so they work headless on any backend.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["figure_paths", "figure_pose", "figure_velocities", "save_figures", "figure_names"]

_REF_STYLE = {"linestyle": "--", "linewidth": 1.2}
_ACT_STYLE = {"linestyle": "-", "linewidth": 1.6}


def _figure(nrows: int, height: float):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, height), layout="constrained")
    axes = fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig, axes


def _colors(n: int):
    from matplotlib import colormaps

    cmap = colormaps["tab10"] if n <= 10 else colormaps["viridis"]
    return [cmap(i if n <= 10 else i / max(n - 1, 1)) for i in range(n)]


def figure_paths(result, title: str | None = None):
    """Fig. 2: paths of the virtual leader and virtual robots (dashed) and of the robots."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.5, 6.0), layout="constrained")
    ax = fig.subplots()
    ax.grid(True, alpha=0.3)
    if result.leader:
        ax.plot(result.leader["x"], result.leader["y"], color="0.4", linestyle=":",
                linewidth=1.5, label="virtual leader")
    n = len(result.names)
    many = n > 12
    for i, (name, c) in enumerate(zip(result.names, _colors(n), strict=True)):
        ax.plot(result["x_ref"][:, i], result["y_ref"][:, i], color=c, **_REF_STYLE,
                label=None if many else f"{name} virtual")
        ax.plot(result["x"][:, i], result["y"][:, i], color=c, **_ACT_STYLE,
                label=None if many else name)
        ax.plot(result["x"][0, i], result["y"][0, i], "o", color=c, markersize=4)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title or "Paths: virtual robots (dashed) and robots (solid); o = start")
    if not many:
        ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.02, 1.0),
                  ncols=2 if n > 6 else 1)
    return fig


def figure_pose(result, robot: str, title: str | None = None):
    """Figs. 3, 5, 7: x, y and theta of ``robot`` against its virtual robot."""
    i = result.index(robot)
    fig, axes = _figure(3, 6.5)
    for ax, (act, ref, label) in zip(axes, (("x", "x_ref", "x (m)"), ("y", "y_ref", "y (m)"),
                                            ("theta", "theta_ref", "theta (rad)")),
                                     strict=True):
        ax.plot(result.t, result[ref][:, i], color="k", **_REF_STYLE, label="virtual robot")
        ax.plot(result.t, result[act][:, i], color="C0", **_ACT_STYLE, label=robot)
        ax.set_ylabel(label)
    axes[0].legend(fontsize="small")
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title or f"Formation control of {robot}: pose against its virtual robot")
    return fig


def figure_velocities(result, robot: str, title: str | None = None):
    """Figs. 4, 6, 8: v and omega of ``robot`` against the virtual robot's v_f and omega_f."""
    i = result.index(robot)
    fig, axes = _figure(2, 5.0)
    for ax, (act, ref, label) in zip(axes, (("v", "v_ref", "v (m/s)"),
                                            ("omega", "omega_ref", "omega (rad/s)")),
                                     strict=True):
        ax.plot(result.t, result[ref][:, i], color="k", **_REF_STYLE,
                label=("v_f" if act == "v" else "omega_f") + " (virtual robot)")
        ax.plot(result.t, result[act][:, i], color="C1", **_ACT_STYLE,
                label=f"{act} ({robot}, commanded)")
        ax.set_ylabel(label)
        ax.legend(fontsize="small")
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title or f"Linear and angular velocities of {robot}")
    return fig


def figure_names(names, robots: int | None = None) -> list[tuple[str, str, str | None]]:
    """(file stem, kind, robot) of every figure that :func:`save_figures` writes: the paths,
    then pose and velocities of the first ``robots`` robots (None: all)."""
    out = [("fig2_paths", "paths", None)]
    for i, name in enumerate(names[:robots]):
        out.append((f"fig{3 + 2 * i}_pose_{name}", "pose", name))
        out.append((f"fig{4 + 2 * i}_velocities_{name}", "velocities", name))
    return out


def save_figures(result, folder, formats=("png",), dpi: int = 130,
                 robots: int | None = None) -> list[Path]:
    """Write the figures of ``result`` into ``folder`` (per-robot figures for the first
    ``robots`` robots, None: all); returns the written paths."""
    folder = Path(folder)
    makers = {"paths": figure_paths, "pose": figure_pose, "velocities": figure_velocities}
    written = []
    for stem, kind, robot in figure_names(result.names, robots):
        safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in stem)
        fig = makers[kind](result, *([] if robot is None else [robot]))
        for ext in formats:
            path = folder / f"{safe}.{ext}"
            fig.savefig(path, dpi=dpi)
            written.append(path)
    return written
