"""Stability along a scenario's reference: the frozen-time poles of eqs. (17)-(19) for each
robot at every sample, summarised, with the Routh-Hurwitz verdict checked against the
numerical eigenvalues."""

from __future__ import annotations

import numpy as np

from .simulation.loop import leader_at
from .stability import (
    EIG_TOL,
    RouthMargins,
    _finite,
    damping_ratios_of,
    decay_rates_of,
    linearized_matrix,
    routh_margins,
)

__all__ = ["stability_summary", "format_stability"]


def _classes(margins: RouthMargins) -> np.ndarray:
    """1 stable, 0 marginal, -1 unstable, from the Routh margins."""
    strict = (margins.b2 > 0) & (margins.b1 > 0) & (margins.b0 > 0) & (margins.hurwitz > 0)
    nonneg = (margins.b2 >= 0) & (margins.b1 >= 0) & (margins.b0 >= 0) & (margins.hurwitz >= 0)
    return np.where(strict, 1, np.where(nonneg, 0, -1))


def _eig_classes(p: np.ndarray, a: np.ndarray) -> np.ndarray:
    """1 stable, 0 marginal, -1 unstable, from the poles, with the tolerance EIG_TOL."""
    tol = EIG_TOL * np.maximum(1.0, np.abs(a).max(axis=(-2, -1)))
    top = np.real(p).max(axis=-1)
    return np.where(top < -tol, 1, np.where(top <= tol, 0, -1))


def _runs(mask: np.ndarray, t: np.ndarray) -> list[list[float]]:
    """[first, last] sample times of each run of True in ``mask``."""
    if not mask.any():
        return []
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    return [[float(t[a]), float(t[b])] for a, b in zip(starts, stops, strict=True)]


def _extreme(values, t, v_f, w_f, mask=None) -> dict:
    if mask is not None and not mask.any():
        return {"min": None, "t": None, "v_f": None, "omega_f": None}
    vals = values if mask is None else np.where(mask, values, np.inf)
    i = int(np.argmin(vals))
    return {"min": float(values[i]), "t": float(t[i]), "v_f": float(v_f[i]),
            "omega_f": float(w_f[i])}


def stability_summary(scenario, t=None) -> dict:
    """Frozen-time stability of every robot's linearised loop (17)-(19) along its reference.

    At each time of ``t`` (default: the scenario's control instants 0, dt, ..., t_end) the
    virtual robots give (v_f, omega_f) (eqs. 4-8, heading held along time), and with each
    robot's gains the poles of A.  Per robot: the slowest decay rate and smallest damping
    ratio (minima over time, where and at which (v_f, omega_f) they occur; also the minimum
    outside marginal samples), whether the strict Routh conditions hold at every sample, the
    marginal intervals (``[first, last]`` sample times where the cubic is only marginally
    stable, i.e. v_f = omega_f = 0), and whether Routh and the eigenvalues agree at every
    sample.  The eigenvalue verdict: stable if every Re s < -tol, marginal if the largest
    |Re s| <= tol, unstable otherwise, with ``tol = EIG_TOL * max(1, max |A_ij|)``; the
    Routh verdict: stable if every margin > 0, marginal if every margin >= 0, else unstable.

    Returns a JSON-serializable dict: ``{"scenario", "n_samples", "t_start", "t_end",
    "eig_tol", "robots": {name: {...}}, "routh_everywhere", "agree", "marginal",
    "unstable"}``.
    """
    from .simulation import time_grid
    from .virtual import virtual_robots

    sim = scenario.simulation
    if t is None:
        t = time_grid(sim.t_end, sim.dt)
    t = _finite("t", t)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"t: expected a non-empty 1-D array of times, got shape {t.shape}")
    if np.any(np.diff(t) < 0):
        raise ValueError("t: times must be in increasing order")
    lead = leader_at(scenario.reference(), t[:, None], sim.t_end)
    l_x, l_y = scenario.offsets()
    vr = virtual_robots(lead, l_x, l_y, time_axis=0)
    v_f, w_f = vr.v_f, vr.omega_f  # (T, N)
    k_x, k_y, k_theta = scenario.gain_arrays()
    a = linearized_matrix(v_f, w_f, k_x, k_y, k_theta)
    p = np.linalg.eigvals(a)  # (T, N, 3)
    decay = decay_rates_of(p).min(axis=-1)
    damp = damping_ratios_of(p).min(axis=-1)
    routh_cls = _classes(routh_margins(v_f, w_f, k_x, k_y, k_theta))
    eig_cls = _eig_classes(p, a)

    robots = {}
    for i, name in enumerate(scenario.names):
        rc, ec = routh_cls[:, i], eig_cls[:, i]
        marg = rc == 0
        agree = rc == ec
        robots[name] = {
            "offset": [float(l_x[i]), float(l_y[i])],
            "gains": {"k_x": float(k_x[i]), "k_y": float(k_y[i]),
                      "k_theta": float(k_theta[i])},
            "routh_everywhere": bool(np.all(rc == 1)),
            "n_marginal": int(marg.sum()),
            "n_unstable": int((rc == -1).sum()),
            "slowest_decay": _extreme(decay[:, i], t, v_f[:, i], w_f[:, i]),
            "slowest_decay_outside_marginal": _extreme(decay[:, i], t, v_f[:, i],
                                                       w_f[:, i], ~marg),
            "min_damping": _extreme(damp[:, i], t, v_f[:, i], w_f[:, i]),
            "min_damping_outside_marginal": _extreme(damp[:, i], t, v_f[:, i], w_f[:, i],
                                                     ~marg),
            "marginal_intervals": _runs(marg, t),
            "agree": bool(np.all(agree)),
            "n_disagree": int((~agree).sum()),
            "disagree_times": [float(x) for x in t[~agree][:10]],
        }
    return {
        "scenario": scenario.name,
        "n_samples": int(t.size),
        "t_start": float(t[0]),
        "t_end": float(t[-1]),
        "eig_tol": EIG_TOL,
        "robots": robots,
        "routh_everywhere": all(r["routh_everywhere"] for r in robots.values()),
        "agree": all(r["agree"] for r in robots.values()),
        "marginal": any(r["n_marginal"] > 0 for r in robots.values()),
        "unstable": any(r["n_unstable"] > 0 for r in robots.values()),
    }


def _at(entry: dict, fmt: str = ".4g") -> str:
    if entry["min"] is None:
        return "-"
    return f"{entry['min']:{fmt}} at t = {entry['t']:.4g}"


def _intervals(runs) -> str:
    return ", ".join(f"{a:.4g}..{b:.4g}" for a, b in runs) if runs else "-"


def format_stability(summary: dict) -> str:
    """A plain-text table of :func:`stability_summary`, one row per robot, and a verdict."""
    marg = summary["marginal"]
    head = ("robot", "Routh", "slowest decay (1/s)", "min damping", "marginal (s)",
            "eig agree")
    if marg:
        head = head[:4] + ("decay outside marginal",) + head[4:]
    rows = []
    for name, r in summary["robots"].items():
        routh = "yes" if r["routh_everywhere"] else (
            f"no ({r['n_unstable']} unstable)" if r["n_unstable"] else "marginal")
        row = (name, routh, _at(r["slowest_decay"]), _at(r["min_damping"], ".3f"),
               _intervals(r["marginal_intervals"]),
               "yes" if r["agree"] else f"NO ({r['n_disagree']})")
        if marg:
            row = row[:4] + (_at(r["slowest_decay_outside_marginal"]),) + row[4:]
        rows.append(row)
    widths = [max(len(x[j]) for x in [head, *rows]) for j in range(len(head))]
    lines = [f"scenario {summary['scenario']!r}: frozen-time linearisation, eqs. (17)-(19), "
             f"{summary['n_samples']} samples, t = {summary['t_start']:.6g}.."
             f"{summary['t_end']:.6g} s"]
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
              for row in [head, *rows]]
    if summary["unstable"]:
        bad = [n for n, r in summary["robots"].items() if r["n_unstable"]]
        lines.append(f"verdict: UNSTABLE (Routh-Hurwitz fails) for {', '.join(bad)}")
    elif summary["marginal"]:
        parts = [f"{n} {_intervals(r['marginal_intervals'])} s"
                 for n, r in summary["robots"].items() if r["marginal_intervals"]]
        lines.append("verdict: asymptotically stable except where the reference stands still "
                     "(v_f = omega_f = 0): only marginally stable there: " + "; ".join(parts))
    else:
        lines.append("verdict: asymptotically stable (Routh-Hurwitz) at every sample for "
                     "every robot")
    if summary["agree"]:
        lines.append(f"eigenvalues agree with Routh-Hurwitz at every sample "
                     f"(tolerance {summary['eig_tol']:g} x max(1, max|A_ij|))")
    else:
        lines.append("WARNING: eigenvalues and Routh-Hurwitz disagree at some samples")
    return "\n".join(lines)
