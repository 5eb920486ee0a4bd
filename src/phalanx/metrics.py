"""Performance metrics of a recorded run, per robot and for the formation.

All integrals use the trapezoid rule on the recorded samples (non-uniform spacing allowed,
e.g. the shorter last step up to t_end); RMS values are time-weighted,
``sqrt(int f^2 dt / (t_end - t_0))``.  Definitions, units and discretisation: docs/metrics.md.

:func:`compute_metrics` returns a JSON-serializable dict::

    {"settings": {"settle_band": m, "robot_radius": m},
     "units": {metric: unit},
     "robots": {name: {metric: value}},
     "formation": {metric: value},
     "lyapunov": lyapunov_report(result)}

:func:`format_metrics` renders it as a plain-text table.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np

from .analysis import lyapunov_report
from .results import check_recorded

__all__ = ["compute_metrics", "format_metrics", "ROBOT_METRICS", "FORMATION_METRICS",
           "UNITS", "SATURATION_RTOL", "DEFAULT_SETTLE_BAND", "DEFAULT_ROBOT_RADIUS",
           "trapezoid", "settling_time"]

DEFAULT_SETTLE_BAND = 0.01  # m, as MetricsConfig
DEFAULT_ROBOT_RADIUS = 0.04  # m, as MetricsConfig
#: A command counts as saturated when |v| >= v_max (1 - SATURATION_RTOL) (or omega alike).
SATURATION_RTOL = 1e-12
#: Pair distances are computed in blocks of at most this many (time x pair) entries.
PAIR_CHUNK = 1 << 17

#: Per-robot metrics, in table order (the formation has each of them too, aggregated).
ROBOT_METRICS = (
    "position_error_rms", "position_error_max", "position_error_final",
    "heading_error_rms", "heading_error_max",
    "iae", "ise", "itae", "settling_time",
    "control_effort", "control_effort_v", "control_effort_omega",
    "saturated_fraction",
)
#: Formation-only metrics, in table order.
FORMATION_METRICS = (
    "saturated_fraction_any",
    "min_distance", "min_distance_time", "min_distance_pair", "close_approaches",
    "close_pairs",
    "shape_error_rms", "shape_error_max", "shape_error_final",
)

UNITS = {
    "position_error_rms": "m", "position_error_max": "m", "position_error_final": "m",
    "heading_error_rms": "rad", "heading_error_max": "rad",
    "iae": "m s", "ise": "m^2 s", "itae": "m s^2", "settling_time": "s",
    "control_effort": "m^2/s+rad^2/s", "control_effort_v": "m^2/s",
    "control_effort_omega": "rad^2/s",
    "saturated_fraction": "1", "saturated_fraction_any": "1",
    "min_distance": "m", "min_distance_time": "s", "min_distance_pair": "robot names",
    "close_approaches": "count", "close_pairs": "count",
    "shape_error_rms": "m", "shape_error_max": "m", "shape_error_final": "m",
}

_NEEDED = ("x", "y", "x_ref", "y_ref", "e_x", "e_y", "e_theta", "v", "omega")


def _setting(name, value, scenario, default) -> float:
    if value is None:
        cfg = getattr(scenario, "metrics", None) if scenario is not None else None
        value = getattr(cfg, name, default) if cfg is not None else default
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ValueError(f"{name}: expected a positive number (m), got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name}: expected a positive finite number (m), got {value!r}")
    return value


def trapezoid(t, f) -> np.ndarray:
    """Trapezoid rule ``sum_k (t_{k+1} - t_k) (f_k + f_{k+1}) / 2`` over axis 0 of f."""
    h = np.diff(t).reshape((-1,) + (1,) * (np.ndim(f) - 1))
    f = np.asarray(f, dtype=float)
    return np.sum(h * 0.5 * (f[1:] + f[:-1]), axis=0)


def settling_time(t, e, band) -> np.ndarray:
    """Per column of e (T, N): the first time after which the piecewise-linear interpolant of
    the samples stays below ``band``; t_0 if every sample is below it, NaN if the last one
    is not.  With k the last sample at or above the band, it is the crossing
    ``t_k + (e_k - band) / (e_k - e_{k+1}) (t_{k+1} - t_k)``."""
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    T = t.size
    outside = e >= band
    any_out = outside.any(axis=0)
    # index of the last sample at or above the band (0 where none)
    last = T - 1 - np.argmax(outside[::-1], axis=0)
    never = outside[-1]
    k = np.minimum(last, T - 2)
    cols = np.arange(e.shape[1])
    ek, ek1 = e[k, cols], e[k + 1, cols]
    denom = np.where(ek - ek1 > 0, ek - ek1, 1.0)
    frac = np.clip((ek - band) / denom, 0.0, 1.0)
    cross = t[k] + frac * (t[k + 1] - t[k])
    out = np.where(any_out, cross, t[0])
    return np.where(never, np.nan, out)


def _pair_index(k, n):
    """Pair (i, j), i < j, of the linear indices k of np.triu_indices(n, 1)."""
    i_start = np.arange(n) * n - np.arange(n) * (np.arange(n) + 1) // 2  # first k of row i
    i = np.searchsorted(i_start, k, side="right") - 1
    return i, k - i_start[i] + i + 1


def _pair_metrics(t, x, y, xr, yr, close):
    """Inter-robot distances and shape error over all pairs, processed in chunks of pairs.

    The positions are laid out robot-major, (N, T), so that gathering a chunk of pairs
    copies contiguous rows."""
    T, n = x.shape
    n_pairs = n * (n - 1) // 2
    if n_pairs == 0:
        return None
    X, Y, XR, YR = (np.ascontiguousarray(a.T) for a in (x, y, xr, yr))
    per = max(1, PAIR_CHUNK // T)
    sq = np.zeros(T)  # sum over pairs of the squared shape error, per time
    best = (math.inf, 0, 0, 0)  # squared distance, time index, i, j
    close2 = close * close
    events = 0
    close_pairs = 0
    for s in range(0, n_pairs, per):
        i, j = _pair_index(np.arange(s, min(s + per, n_pairs)), n)
        d2 = _dist2(X, Y, i, j)  # (c, T)
        kp, kt = divmod(int(np.argmin(d2)), T)
        if d2[kp, kt] < best[0]:
            best = (float(d2[kp, kt]), kt, int(i[kp]), int(j[kp]))
        below = d2 < close2
        events += int(below[:, 0].sum()) + int(np.count_nonzero(below[:, 1:] > below[:, :-1]))
        close_pairs += int(np.count_nonzero(below.any(axis=1)))
        d = np.sqrt(d2, out=d2)
        d -= np.sqrt(_dist2(XR, YR, i, j))
        d *= d
        sq += d.sum(axis=0)
    shape = np.sqrt(sq / n_pairs)
    dist, kt, i, j = best
    return {"shape": shape, "min": (math.sqrt(dist), kt, i, j), "events": events,
            "close_pairs": close_pairs}


def _dist2(X, Y, i, j):
    """Squared distances between rows i and j of the (N, T) coordinates X, Y: (len(i), T)."""
    dx = X[i]
    dx -= X[j]
    dy = Y[i]
    dy -= Y[j]
    dx *= dx
    dy *= dy
    dx += dy
    return dx


def _f(x):
    """float, or None for NaN / None."""
    if x is None:
        return None
    x = float(x)
    return None if math.isnan(x) else x


def compute_metrics(result, *, settle_band=None, robot_radius=None) -> dict:
    """Metrics of a run, per robot and for the formation (see docs/metrics.md).

    Parameters
    ----------
    result : a :class:`~phalanx.results.Result` with at least 2 samples.
    settle_band : m, the position-error band of the settling time; None: the scenario's
        ``metrics.settle_band``, else 0.01.
    robot_radius : m, close approaches are pair distances below twice it; None: the
        scenario's ``metrics.robot_radius``, else 0.04.

    Returns
    -------
    dict with keys "settings", "units", "robots" ({name: {metric: value}} for
    :data:`ROBOT_METRICS`), "formation" (the same metrics aggregated over the robots, plus
    :data:`FORMATION_METRICS`) and "lyapunov" (:func:`~phalanx.analysis.lyapunov_report`).
    Undefined values (a settling time that never comes, distances with one robot) are None.
    """
    t, T, n = check_recorded(result, _NEEDED)
    scen = result.scenario
    band = _setting("settle_band", settle_band, scen, DEFAULT_SETTLE_BAND)
    radius = _setting("robot_radius", robot_radius, scen, DEFAULT_ROBOT_RADIUS)
    d = {f: np.asarray(result.data[f], dtype=float) for f in _NEEDED}
    duration = float(t[-1] - t[0])
    tau = t - t[0]

    e = np.hypot(d["e_x"], d["e_y"])  # (T, N)
    eth = np.abs(d["e_theta"])
    ise = trapezoid(t, e * e)
    iae = trapezoid(t, e)
    itae = trapezoid(t, tau[:, None] * e)
    ise_th = trapezoid(t, eth * eth)
    eff_v = trapezoid(t, d["v"] ** 2)
    eff_w = trapezoid(t, d["omega"] ** 2)
    settle = settling_time(t, e, band)

    if scen is not None:
        v_max, w_max = (np.asarray(a, dtype=float) for a in scen.limit_arrays())
    else:
        v_max = w_max = np.full(n, np.inf)
    sat = ((np.abs(d["v"]) >= v_max * (1 - SATURATION_RTOL))
           | (np.abs(d["omega"]) >= w_max * (1 - SATURATION_RTOL))).astype(float)
    sat_frac = trapezoid(t, sat) / duration
    sat_any = float(trapezoid(t, sat.max(axis=1)) / duration)

    per = {
        "position_error_rms": np.sqrt(ise / duration),
        "position_error_max": e.max(axis=0),
        "position_error_final": e[-1],
        "heading_error_rms": np.sqrt(ise_th / duration),
        "heading_error_max": eth.max(axis=0),
        "iae": iae, "ise": ise, "itae": itae,
        "settling_time": settle,
        "control_effort": eff_v + eff_w, "control_effort_v": eff_v,
        "control_effort_omega": eff_w,
        "saturated_fraction": sat_frac,
    }
    robots = {name: {k: _f(per[k][i]) for k in ROBOT_METRICS}
              for i, name in enumerate(result.names)}

    formation = {
        # RMS over robots and time
        "position_error_rms": float(np.sqrt(np.mean(ise) / duration)),
        "position_error_max": float(e.max()),
        "position_error_final": float(e[-1].max()),  # worst robot
        "heading_error_rms": float(np.sqrt(np.mean(ise_th) / duration)),
        "heading_error_max": float(eth.max()),
        "iae": float(iae.sum()), "ise": float(ise.sum()), "itae": float(itae.sum()),
        # all robots settled: the latest settling time, None if one never settles
        "settling_time": None if np.any(np.isnan(settle)) else float(settle.max()),
        "control_effort": float((eff_v + eff_w).sum()),
        "control_effort_v": float(eff_v.sum()), "control_effort_omega": float(eff_w.sum()),
        "saturated_fraction": float(sat_frac.mean()),  # fraction of robot-time
        "saturated_fraction_any": sat_any,
    }
    pairs = _pair_metrics(t, d["x"], d["y"], d["x_ref"], d["y_ref"], 2.0 * radius)
    if pairs is None:
        formation.update({k: None for k in FORMATION_METRICS if k != "saturated_fraction_any"})
        formation["close_approaches"] = 0
        formation["close_pairs"] = 0
    else:
        dist, kt, i, j = pairs["min"]
        shape = pairs["shape"]
        formation.update({
            "min_distance": dist,
            "min_distance_time": float(t[kt]),
            "min_distance_pair": [result.names[i], result.names[j]],
            "close_approaches": pairs["events"],
            "close_pairs": pairs["close_pairs"],
            "shape_error_rms": float(np.sqrt(trapezoid(t, shape * shape) / duration)),
            "shape_error_max": float(shape.max()),
            "shape_error_final": float(shape[-1]),
        })

    return {
        "settings": {"settle_band": band, "robot_radius": radius},
        "units": dict(UNITS),
        "robots": robots,
        "formation": formation,
        "lyapunov": lyapunov_report(result),
    }


# -- text table ----------------------------------------------------------------------------

_LABELS = {
    "position_error_rms": "pos. error RMS", "position_error_max": "pos. error max",
    "position_error_final": "pos. error final", "heading_error_rms": "heading error RMS",
    "heading_error_max": "heading error max", "iae": "IAE", "ise": "ISE", "itae": "ITAE",
    "settling_time": "settling time", "control_effort": "control effort",
    "control_effort_v": "  of which v", "control_effort_omega": "  of which omega",
    "saturated_fraction": "saturated fraction",
    "saturated_fraction_any": "saturated (any robot)",
    "min_distance": "min distance", "min_distance_time": "  at t",
    "min_distance_pair": "  between", "close_approaches": "close approaches",
    "close_pairs": "  pairs involved",
    "shape_error_rms": "shape error RMS", "shape_error_max": "shape error max",
    "shape_error_final": "shape error final",
}
_LYAP_ROWS = (
    ("max_increase", "V max increase", "m^2"),
    ("max_increase_within_segments", "  within segments", "m^2"),
    ("rate_residual_eq16", "dV/dt - eq.(16) max", "m^2/s"),
    ("rate_residual_commands", "dV/dt - rate(cmds) max", "m^2/s"),
)


def _cell(key, value) -> str:
    if value is None:
        return "never" if key == "settling_time" else "-"
    if isinstance(value, list):
        return "-".join(str(v) for v in value)
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return str(value)
    return f"{value:.4g}"


def _short(name: str, width: int = 12) -> str:
    return name if len(name) <= width else name[: width - 1] + "~"


def format_metrics(metrics: dict, *, max_robots: int = 4, worst: int = 3) -> str:
    """A plain-text table of :func:`compute_metrics`'s dict: one row per metric (with its
    unit), one column for the formation and one per robot.  With more than ``max_robots``
    robots only the ``worst`` robots by position-error RMS are shown, and a line says so.
    Fits 80-100 columns for up to 4 robots (names are cut to 12 characters)."""
    for key in ("settings", "units", "robots", "formation"):
        if key not in metrics:
            raise ValueError(f"metrics: not a compute_metrics dict (no {key!r})")
    robots = metrics["robots"]
    names = list(robots)
    note = ""
    if len(names) > max_robots:
        ranked = sorted(names, key=lambda nm: -(robots[nm]["position_error_rms"] or 0.0))
        names = ranked[:worst]
        note = (f"{len(robots)} robots: showing the formation and the {worst} worst by "
                f"position-error RMS")
    lyap = metrics.get("lyapunov") or {}
    head = ["metric", "unit", "formation"] + [_short(nm) for nm in names]
    rows = []
    units = metrics["units"]
    for key in ROBOT_METRICS:
        rows.append([_LABELS[key], units.get(key, ""),
                     _cell(key, metrics["formation"].get(key))]
                    + [_cell(key, robots[nm].get(key)) for nm in names])
    for key in FORMATION_METRICS:
        rows.append([_LABELS[key], units.get(key, ""),
                     _cell(key, metrics["formation"].get(key))] + [""] * len(names))
    if lyap:
        for key, label, unit in _LYAP_ROWS:
            rows.append([label, unit, _cell(key, lyap["overall"].get(key))]
                        + [_cell(key, lyap["robots"][nm].get(key)) for nm in names])
    # the pair of names can be wide: it may spill over the (empty) robot cells of its row
    widths = [max(len(r[c]) for r in rows + [head]) for c in range(len(head))]
    pair_col = 2
    pair_row = next((r for r in rows if r[0] == _LABELS["min_distance_pair"]), None)
    if pair_row is not None:
        widths[pair_col] = max(len(r[pair_col]) for r in rows + [head] if r is not pair_row)

    def line(cells):
        out = [cells[0].ljust(widths[0]), cells[1].ljust(widths[1])]
        out += [c.rjust(w) for c, w in zip(cells[2:], widths[2:], strict=True)]
        return "  ".join(out).rstrip()

    s = metrics["settings"]
    lines = [f"settle band {s['settle_band']:g} m, robot radius {s['robot_radius']:g} m "
             f"(close approach: distance < {2 * s['robot_radius']:g} m)"]
    if note:
        lines.append(note)
    lines.append(line(head))
    lines.append("  ".join("-" * w for w in widths))
    lines += [line(r) for r in rows]
    if lyap:
        lines.append(textwrap.fill(f"Lyapunov ({lyap.get('mode')}): {lyap.get('note')}",
                                   width=88, subsequent_indent="  "))
    return "\n".join(lines)
