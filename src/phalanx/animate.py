"""Animations of a run: MP4 (imageio-ffmpeg's bundled ffmpeg, extra ``[video]``) or GIF
(Pillow, which matplotlib already needs).

Each frame is drawn with matplotlib's Agg canvas: every robot as an oriented triangle (its
heading theta) with a trail of its path, its virtual robot as a ghosted triangle (faint,
dashed outline) with a faint dashed path, the virtual leader's path dotted, and a label with
the time and the speed-up.  Frame k shows the run at ``t0 + k * speed / fps`` (poses
interpolated linearly between recorded samples), so a video of ``speed`` x real time at
``fps`` frames per second has ``floor((t_end - t0) * fps / speed) + 1`` frames.

A GIF stores frame durations in hundredths of a second, so its frame rate is rounded to
that.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .rundir import atomic_file

__all__ = ["animate", "frame_times", "interpolate", "triangles", "FORMATS", "INSTALL_HINT"]

FORMATS = (".mp4", ".gif")
INSTALL_HINT = "pip install 'phalanx[video]'"
_SIZE_IN = (8.0, 6.0)  # figure size, inches


def frame_times(t0: float, t1: float, fps: float, speed: float) -> np.ndarray:
    """Run times (s) of the frames: ``t0 + k speed / fps`` for k = 0.. up to t1."""
    step = speed / fps
    n = int(math.floor((t1 - t0) / step + 1e-9)) + 1
    return t0 + np.arange(max(n, 1)) * step


def interpolate(t: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """``values`` (T, N) sampled at times t (T,), linearly interpolated at times ``at``
    (F,): shaped (F, N), clamped to the first and last sample."""
    t = np.asarray(t, dtype=float)
    values = np.asarray(values, dtype=float)
    if len(t) == 1:
        return np.repeat(values[:1], len(at), axis=0)
    at = np.clip(np.asarray(at, dtype=float), t[0], t[-1])
    i = np.clip(np.searchsorted(t, at, side="right") - 1, 0, len(t) - 2)
    a = ((at - t[i]) / (t[i + 1] - t[i]))[:, None]
    return values[i] + a * (values[i + 1] - values[i])


def triangles(x, y, theta, size: float) -> np.ndarray:
    """(N, 3, 2) vertices of triangles pointing along theta: nose at ``size`` ahead of
    (x, y), the two back corners ``size/2`` behind and ``0.4 size`` to each side."""
    body = np.array([[1.0, 0.0], [-0.5, 0.4], [-0.5, -0.4]]) * size
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    vx = x[:, None] + c * body[:, 0] - s * body[:, 1]
    vy = y[:, None] + s * body[:, 0] + c * body[:, 1]
    return np.stack([vx, vy], axis=-1)


def _colors(n: int):
    from matplotlib import colormaps

    cmap = colormaps["tab10"] if n <= 10 else colormaps["viridis"]
    return [cmap(i if n <= 10 else i / max(n - 1, 1)) for i in range(n)]


def _number(value, what, *, allow_none=False):
    if value is None and allow_none:
        return None
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected a number, got {value!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{what}: must be a finite number > 0, got {value!r}")
    return value


class _Scene:
    """The figure and its artists; :meth:`draw` renders one frame to an RGB array."""

    def __init__(self, result, times, trail, dpi, speed):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection, PolyCollection
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D

        self.result, self.trail, self.speed = result, trail, speed
        d = result.data
        self.t = np.asarray(result.t, dtype=float)
        self.act = tuple(np.asarray(d[k], dtype=float) for k in ("x", "y", "theta"))
        self.ref = tuple(np.asarray(d[k], dtype=float) for k in ("x_ref", "y_ref", "theta_ref"))
        n = len(result.names)
        # Pixel sizes that every video codec takes: multiples of 16.
        w_px = max(16, 16 * round(_SIZE_IN[0] * dpi / 16))
        h_px = max(16, 16 * round(_SIZE_IN[1] * dpi / 16))
        self.fig = Figure(figsize=(w_px / dpi, h_px / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.ax = self.fig.add_axes((0.08, 0.08, 0.88, 0.84))
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        scen = result.scenario
        ax.set_title(getattr(scen, "name", None) or "phalanx run", fontsize="medium")
        xs = np.concatenate([self.act[0].ravel(), self.ref[0].ravel()])
        ys = np.concatenate([self.act[1].ravel(), self.ref[1].ravel()])
        span = max(float(np.ptp(xs)), float(np.ptp(ys)), 1e-3)
        self.size = 0.025 * span
        pad = 0.05 * span + self.size
        ax.set_xlim(float(xs.min()) - pad, float(xs.max()) + pad)
        ax.set_ylim(float(ys.min()) - pad, float(ys.max()) + pad)
        ax.set_aspect("equal", adjustable="box")
        colors = _colors(n)
        lead = result.leader or {}
        if "x" in lead and "y" in lead:
            ax.plot(lead["x"], lead["y"], color="0.5", linestyle=":", linewidth=1.0)
        self.ghost_trails = LineCollection([], colors=colors, linewidths=0.8, alpha=0.35,
                                           linestyles="--")
        self.trails = LineCollection([], colors=colors, linewidths=1.4, alpha=0.9)
        self.ghosts = PolyCollection([], facecolors=[(*c[:3], 0.12) for c in colors],
                                     edgecolors=[(*c[:3], 0.5) for c in colors],
                                     linestyles="--", linewidths=0.8)
        self.bodies = PolyCollection([], facecolors=colors, edgecolors="k", linewidths=0.6)
        for art in (self.ghost_trails, self.trails, self.ghosts, self.bodies):
            ax.add_collection(art)
            art.set_animated(True)  # drawn per frame over the saved background
        step = float(times[1] - times[0]) if len(times) > 1 else 1.0
        self.decimals = max(2, int(math.ceil(-math.log10(step))) + 1) if step > 0 else 2
        self.label = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", ha="left",
                             family="monospace", fontsize="medium",
                             bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.8},
                             animated=True)
        handles = [Line2D([], [], color="0.2", linewidth=1.4, label="robot"),
                   Line2D([], [], color="0.2", linewidth=0.8, linestyle="--", alpha=0.5,
                          label="virtual robot")]
        if "x" in lead:
            handles.append(Line2D([], [], color="0.5", linestyle=":", label="virtual leader"))
        if n <= 10:
            handles += [Line2D([], [], color=c, marker="^", linestyle="none", label=name)
                        for name, c in zip(result.names, colors, strict=True)]
        ax.legend(handles=handles, loc="upper right", fontsize="small")
        self.canvas.draw()  # the static background: axes, grid, legend, leader path
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)
        self.dynamic = (self.ghost_trails, self.trails, self.ghosts, self.bodies, self.label)
        self.width, self.height = self.canvas.get_width_height()

    def _trails(self, pose, now, tf):
        x, y = pose[0], pose[1]
        lo = 0 if self.trail is None else np.searchsorted(self.t, tf - self.trail, "left")
        hi = np.searchsorted(self.t, tf, side="right")
        return [np.column_stack([np.append(x[lo:hi, i], now[0][i]),
                                 np.append(y[lo:hi, i], now[1][i])])
                for i in range(x.shape[1])]

    def draw(self, tf: float) -> np.ndarray:
        at = np.array([tf])
        now_a = [interpolate(self.t, a, at)[0] for a in self.act]
        now_r = [interpolate(self.t, a, at)[0] for a in self.ref]
        self.trails.set_segments(self._trails(self.act, now_a, tf))
        self.ghost_trails.set_segments(self._trails(self.ref, now_r, tf))
        self.bodies.set_verts(triangles(*now_a, self.size))
        self.ghosts.set_verts(triangles(*now_r, self.size))
        self.label.set_text(f"t = {tf:.{self.decimals}f} s   speed {self.speed:g}x")
        self.canvas.restore_region(self.background)
        for art in self.dynamic:
            self.ax.draw_artist(art)
        rgba = np.asarray(self.canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[..., :3])


def animate(result, out, *, fps: float = 30.0, speed: float = 1.0, trail: float | None = None,
            dpi: int = 100, progress: bool | None = None) -> dict:
    """Render ``result`` (fields shaped (T, N)) to ``out`` (.mp4 or .gif).

    fps: frames per second of the video; speed: run seconds per video second; trail: trail
    length in run seconds (None: the whole path so far); dpi: resolution of the 8 x 6 inch
    frame (sizes rounded to multiples of 16 pixels); progress: a tqdm bar (None: only on a
    terminal).  The file is written next to ``out`` and renamed into place at the end.
    Returns ``{"frames", "fps", "speed", "width", "height", "path"}``.
    """
    from tqdm.auto import tqdm

    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"--out: the file must end in {' or '.join(FORMATS)}, got {out.name!r}")
    fps = _number(fps, "--fps")
    speed = _number(speed, "--speed")
    trail = _number(trail, "--trail", allow_none=True)
    if isinstance(dpi, bool) or not isinstance(dpi, int | np.integer) or dpi <= 0:
        raise ValueError(f"--dpi: expected a positive integer, got {dpi!r}")
    shape = np.shape(result.data["x"])
    if len(shape) != 2 or shape[0] != len(result.t) or shape[0] == 0:
        raise ValueError(f"result: expected fields shaped (T, N), got {shape}")
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg
        except ImportError:
            raise ValueError("MP4 needs imageio-ffmpeg; install it with "
                             f"{INSTALL_HINT}, or write a .gif") from None
    t = np.asarray(result.t, dtype=float)
    times = frame_times(float(t[0]), float(t[-1]), fps, speed)
    scene = _Scene(result, times, trail, int(dpi), speed)
    bar = tqdm(total=len(times), disable=(None if progress is None else not progress),
               unit="frame", desc=f"animate {out.name}", leave=False)
    with atomic_file(out, suffix=suffix) as tmp, bar:
        if suffix == ".mp4":
            writer = imageio_ffmpeg.write_frames(
                str(tmp), (scene.width, scene.height), fps=fps, codec="libx264",
                pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=7,
                macro_block_size=16, ffmpeg_log_level="error")
            writer.send(None)
            try:
                for tf in times:
                    writer.send(scene.draw(float(tf)))
                    bar.update(1)
            finally:
                writer.close()
        else:
            from PIL import Image

            frames = []
            for tf in times:
                rgb = scene.draw(float(tf))
                frames.append(Image.fromarray(rgb).quantize(
                    colors=255, method=Image.Quantize.FASTOCTREE))
                bar.update(1)
            frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                           duration=max(10, int(round(1000.0 / fps / 10.0)) * 10),
                           loop=0)
    return {"frames": len(times), "fps": fps, "speed": speed, "width": scene.width,
            "height": scene.height, "path": str(out)}
