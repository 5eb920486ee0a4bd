"""The robustness experiment: the paper's virtual-leader scheme against classic actual-leader
following, under a leader failure, a kicked follower, pose noise with delay, and in a chain.

The paper's introduction argues that classic leader-follower control, where the followers key
on the actual leader robot, breaks when the leader fails or a follower is perturbed, and that
its virtual-leader scheme avoids that.  :func:`run_experiment` tests both claims: every case
is run in both reference modes,

* ``virtual-leader``: every robot tracks its offset of the virtual leader (the paper);
* ``actual-leader``: every follower tracks its offset of the *measured* pose of a robot --
  the leader robot ``r0`` in cases (a)-(c), its predecessor in the chain (d),

from one common base (:func:`base_settings`): a formation on a Gerono figure-8, robots with
actuator lag and acceleration limits (``[model] type = "lagged"``), sampled control at
50 Hz with the plant stepped at 200 Hz, and velocity limits.  The scenarios are written as
TOML text (:func:`case_toml`) and read by the ordinary loader, so that every run can be
repeated with ``phalanx run`` from the ``scenarios/`` folder of the output.

Cases (:data:`CASES`): (a) ``leader-failure`` -- the leader robot r0 stops for good at
``event_at`` (a ``leader-failure`` event; its controller keeps running and broadcasting);
(a') ``leader-silent`` -- r0 becomes unresponsive at ``event_at`` (it holds its last command
for ``command_timeout`` = 0.5 s, then safety-stops, and neither sends nor receives); (b)
``kicked-follower`` -- r1's pose jumps by ``kick`` at ``event_at``; (c) ``noise-delay`` --
Gaussian pose noise on every robot and a measurement delay of ``delay`` control periods;
(d) ``chain`` -- a column of r0 and 5 followers with slight pose noise and a kick of r1;
(d0) ``chain-unperturbed`` -- the same column with neither, the baseline of (d).

Because the two modes give each robot a different reference, the metrics are computed
against one common yardstick: the robot's *slot*, the virtual robot of the virtual leader
(the formation the user asked for).  :func:`slot_result` re-references a result to the
slots and :func:`~phalanx.metrics.compute_metrics` runs on it.  The tracking error against
the robot's own reference (what its controller sees) and the followers' error relative to
the actual leader robot (:func:`leader_relative_error`) are reported as well.

Outputs (written atomically): ``robustness.csv``, ``robustness.md``, per case
``<case>.png`` and ``<case>.svg`` (paths of both modes side by side, position error over
time), and ``scenarios/<case>-<mode>.toml``.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

__all__ = ["CASES", "MODES", "CASE_TITLES", "COLUMNS", "Settings", "base_settings",
           "design_offsets", "case_toml", "case_scenario", "slots", "slot_result",
           "leader_relative_error", "case_row", "format_table", "figure_case", "run_cases",
           "run_experiment"]

#: The cases, in table order.
CASES = ("leader-failure", "leader-silent", "kicked-follower", "noise-delay", "chain",
         "chain-unperturbed")
MODES = ("virtual-leader", "actual-leader")
CASE_TITLES = {
    "leader-failure": "(a) leader failure",
    "leader-silent": "(a') leader goes silent",
    "kicked-follower": "(b) kicked follower",
    "noise-delay": "(c) pose noise + delay",
    "chain": "(d) chain of 5 followers",
    "chain-unperturbed": "(d0) chain, unperturbed",
}


@dataclass(frozen=True)
class Settings:
    """The common base of every case.  Times in s, lengths in m, angles in rad."""

    t_end: float = 80.0          # one figure-8
    dt: float = 0.02             # control period T_c (50 Hz)
    plant_dt: float = 0.005      # plant step (200 Hz)
    size: float = 3.0            # half-width of the Gerono figure-8
    period: float = 80.0         # time per figure-8
    spacing: float = 0.25        # formation spacing
    event_at: float = 20.0       # when the failure / kick happens
    tau: float = 0.05            # actuator lag time constants tau_v = tau_omega
    accel_max: float = 1.0       # m/s^2
    alpha_max: float = 10.0      # rad/s^2
    v_max: float = 0.5           # m/s
    omega_max: float = 4.0       # rad/s
    kick: tuple = (0.15, -0.15, 0.6)          # (dx, dy, dtheta) of the kicked follower
    chain_kick: tuple = (0.0, 0.10, 0.3)      # the chain's first follower
    noise: tuple = (0.005, 0.005, 0.02)       # case (c): sigma_x, sigma_y, sigma_theta
    delay: int = 3                            # case (c): control periods (60 ms)
    chain_noise: tuple = (0.001, 0.001, 0.005)  # case (d)
    seed: int = 1


def base_settings(quick: bool = False) -> Settings:
    """The experiment's settings; ``quick`` shortens the runs (for tests), keeping every
    event inside the run."""
    if not quick:
        return Settings()
    return Settings(t_end=5.0, event_at=2.0, plant_dt=0.01)


def _vec(values) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def design_offsets(case: str, settings: Settings | None = None) -> np.ndarray:
    """The formation asked for: offsets (N, 2), m, of every robot's slot in the virtual
    leader's frame -- a wedge of 5 with r0 at the apex, or, for the chains, a column of 6
    with r0 in front."""
    from .formations import formation_offsets

    s = settings or base_settings()
    if case.startswith("chain"):
        return formation_offsets("column", 6, s.spacing)
    return formation_offsets("wedge", 5, s.spacing)


def case_toml(case: str, mode: str, settings: Settings | None = None) -> str:
    """The scenario of one case in one reference mode, as TOML text.

    Every robot starts on its reference (``start`` left out): on its slot, or, in
    actual-leader mode, on the virtual robot of the robot it keys on.  In actual-leader
    mode a follower's ``offset`` is taken in the frame of the robot it keys on, so it is the
    difference of the two design offsets: its own in the wedge (r0 sits at the apex, offset
    0), and (-spacing, 0) behind its predecessor in the chain."""
    if case not in CASES:
        raise ValueError(f"case: must be one of {', '.join(CASES)}, got {case!r}")
    if mode not in MODES:
        raise ValueError(f"mode: must be one of {', '.join(MODES)}, got {mode!r}")
    s = settings or base_settings()
    chain = case.startswith("chain")
    offsets = design_offsets(case, s)
    lines = [
        f"# phalanx robustness experiment: {CASE_TITLES[case]}, {mode}.",
        "# Units: m, s, rad.  Generated by phalanx.experiment.case_toml.",
        f'name = "{case}-{mode}"',
        f'description = "Robustness experiment {CASE_TITLES[case]}, {mode}"',
        "",
        "[simulation]",
        f"t_end = {s.t_end!r}",
        f"dt = {s.dt!r}                   # control period T_c, s",
        f"plant_dt = {s.plant_dt!r}             # plant step, s",
        "",
        "[controller]",
        "k_x = 1.0",
        "k_y = 20.0",
        "k_theta = 0.5",
        "",
        "[limits]",
        f"v_max = {s.v_max!r}",
        f"omega_max = {s.omega_max!r}",
        "",
        "[model]",
        'type = "lagged"',
        f"tau_v = {s.tau!r}",
        f"tau_omega = {s.tau!r}",
        f"accel_max = {s.accel_max!r}",
        f"alpha_max = {s.alpha_max!r}",
        "",
        "[leader]",
        'path = "lemniscate"',
        'kind = "gerono"',
        f"size = {s.size!r}",
        f"period = {s.period!r}",
        "",
    ]
    if case == "noise-delay":
        lines += ["[faults]", f"pose_noise = {_vec(s.noise)}", f"delay = {s.delay}",
                  f"seed = {s.seed}", ""]
    if case == "chain":
        lines += ["[faults]", f"pose_noise = {_vec(s.chain_noise)}", f"seed = {s.seed}", ""]
    if case == "leader-failure":
        lines += ["[[events]]", 'type = "leader-failure"', 'robot = "r0"',
                  f"at = {s.event_at!r}", ""]
    kick = {"kicked-follower": s.kick, "chain": s.chain_kick}.get(case)
    if kick is not None:
        dx, dy, dth = kick
        lines += ["[[events]]", 'type = "kick"', 'robot = "r1"', f"at = {s.event_at!r}",
                  f"dx = {float(dx)!r}", f"dy = {float(dy)!r}", f"dtheta = {float(dth)!r}",
                  ""]
    for i, (lx, ly) in enumerate(offsets.tolist()):
        lines += ["[[robots]]", f'name = "r{i}"']
        if case == "leader-silent" and i == 0:
            lines += [f"faults = {{ unresponsive_at = {s.event_at!r} }}"]
        if mode == "actual-leader" and i > 0:
            j = i - 1 if chain else 0
            lx, ly = lx - offsets[j, 0], ly - offsets[j, 1]
            lines += [f"offset = {_vec((lx, ly))}", 'reference = "actual-leader"',
                      f'leader = "r{j}"']
        else:
            lines += [f"offset = {_vec((lx, ly))}"]
        lines.append("")
    return "\n".join(lines)


def case_scenario(case: str, mode: str, settings: Settings | None = None):
    """The :class:`~phalanx.scenarios.Scenario` of one case in one reference mode."""
    from .scenarios import parse_scenario

    return parse_scenario(case_toml(case, mode, settings), file=f"{case}-{mode}.toml",
                          stem=f"{case}-{mode}")


# -- yardsticks ----------------------------------------------------------------------------

def _offsets_of(result, offsets):
    if offsets is None:
        return result.scenario.offsets()
    off = np.asarray(offsets, dtype=float)
    if off.shape != (len(result.names), 2):
        raise ValueError(f"offsets: expected shape ({len(result.names)}, 2), got {off.shape}")
    return off[:, 0].copy(), off[:, 1].copy()


def slots(result, offsets=None):
    """The slots at the record times: the virtual robots (eqs. (4)-(8)) of the virtual
    leader with the design ``offsets`` (N, 2) (default: the scenario's offsets)."""
    from .simulation.loop import leader_at
    from .virtual import virtual_robots

    scen = result.scenario
    l_x, l_y = _offsets_of(result, offsets)
    t = np.asarray(result.t, dtype=float)[:, None]
    lead = leader_at(scen.reference(), t, scen.simulation.t_end)
    return virtual_robots(lead, l_x, l_y, 0.0, time_axis=0)


def slot_result(result, offsets=None):
    """``result`` with each robot's reference replaced by its slot: the virtual robot of the
    virtual leader with the design ``offsets`` (default: the scenario's), i.e. the paper's
    reference.  e_x, e_y, e_theta and V are those of eqs. (9) and (13) against the slot.  A
    virtual-leader run with constant offsets is unchanged (up to rounding)."""
    from .control import lyapunov, tracking_error

    vr = slots(result, offsets)
    d = dict(result.data)
    shape = np.shape(d["x"])
    ref = {k: np.broadcast_to(getattr(vr, k), shape) for k in ("x", "y", "theta")}
    err = tracking_error(d["x"], d["y"], d["theta"], ref["x"], ref["y"], ref["theta"])
    k_y = result.scenario.gain_arrays()[1]
    d.update(x_ref=np.array(ref["x"]), y_ref=np.array(ref["y"]),
             theta_ref=np.array(ref["theta"]),
             v_ref=np.array(np.broadcast_to(vr.v_f, shape)),
             omega_ref=np.array(np.broadcast_to(vr.omega_f, shape)),
             e_x=err.e_x, e_y=err.e_y, e_theta=err.e_theta,
             V=lyapunov(err.e_x, err.e_y, err.e_theta, k_y))
    return replace(result, data=d)


def leader_relative_error(result, offsets=None, leader: str = "r0") -> np.ndarray:
    """Distance (T, N), m, of each robot from where the design ``offsets`` (default: the
    scenario's) put it relative to the *actual* pose of the robot ``leader``:
    ``|p_i - p_L - R(theta_L) (l_i - l_L)|``."""
    j = result.index(leader)
    l_x, l_y = _offsets_of(result, offsets)
    dx, dy = l_x - l_x[j], l_y - l_y[j]
    xl, yl, thl = (np.asarray(result[f])[:, j:j + 1] for f in ("x", "y", "theta"))
    c, s = np.cos(thl), np.sin(thl)
    return np.hypot(result["x"] - (xl + c * dx - s * dy), result["y"] - (yl + s * dx + c * dy))


#: Columns of robustness.csv: (key, unit, description).
COLUMNS = (
    ("case", "", "experiment case"),
    ("mode", "", "reference mode"),
    ("position_error_rms", "m", "formation position error vs. slot, RMS over robots and time"),
    ("position_error_max", "m", "formation position error vs. slot, max"),
    ("position_error_final", "m", "formation position error vs. slot at t_end, worst robot"),
    ("shape_error_rms", "m", "shape error (pair distances vs. design), RMS"),
    ("shape_error_max", "m", "shape error, max"),
    ("shape_error_final", "m", "shape error at t_end"),
    ("min_distance", "m", "smallest distance between two robots"),
    ("close_approaches", "count", "times two robots came closer than 2 robot radii"),
    ("followers_final_slot_max", "m", "followers' error vs. slot at t_end, worst"),
    ("followers_final_slot_mean", "m", "followers' error vs. slot at t_end, mean"),
    ("followers_final_leader_max", "m",
     "followers' error relative to the actual leader robot at t_end, worst"),
    ("followers_rms_leader", "m",
     "followers' error relative to the actual leader robot, RMS over followers and time"),
    ("tracking_error_rms", "m", "error vs. each robot's own reference, RMS (what the "
     "controllers see)"),
    ("leader_robot_final", "m", "leader robot r0's error vs. its slot at t_end"),
    ("per_robot_rms", "m", "position error vs. slot, RMS per robot r0 ... (';'-separated)"),
    ("per_robot_final", "m", "position error vs. slot at t_end per robot (';'-separated)"),
)


def case_row(case: str, mode: str, result, offsets=None) -> dict:
    """The row of one run: metrics against the slots of the design ``offsets`` (default:
    the scenario's), and the extra yardsticks."""
    from .metrics import compute_metrics, trapezoid

    slotted = slot_result(result, offsets)
    m = compute_metrics(slotted)
    own = compute_metrics(result)["formation"]
    f = m["formation"]
    e = slotted.position_error
    followers = np.arange(1, len(result.names))
    rel = leader_relative_error(result, offsets)[:, followers]
    t = np.asarray(result.t)
    rms_rel = float(np.sqrt(np.mean(trapezoid(t, rel * rel)) / (t[-1] - t[0])))
    row = {"case": case, "mode": mode}
    for key in ("position_error_rms", "position_error_max", "position_error_final",
                "shape_error_rms", "shape_error_max", "shape_error_final", "min_distance",
                "close_approaches"):
        row[key] = f[key]
    row.update(
        followers_final_slot_max=float(e[-1, followers].max()),
        followers_final_slot_mean=float(e[-1, followers].mean()),
        followers_final_leader_max=float(rel[-1].max()),
        followers_rms_leader=rms_rel,
        tracking_error_rms=own["position_error_rms"],
        leader_robot_final=float(e[-1, 0]),
        per_robot_rms=[m["robots"][nm]["position_error_rms"] for nm in result.names],
        per_robot_final=[float(v) for v in e[-1]],
    )
    return row


# -- table ---------------------------------------------------------------------------------

def _csv_text(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([c for c, _, _ in COLUMNS])
    for row in rows:
        w.writerow([";".join(repr(float(x)) for x in row[c]) if isinstance(row[c], list)
                    else (repr(float(row[c])) if isinstance(row[c], float) else row[c])
                    for c, _, _ in COLUMNS])
    return buf.getvalue()


def _fmt(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, int):
        return str(value)
    v = float(value)
    if v == 0:
        return "0"
    return f"{v:.3g}" if abs(v) >= 1e-3 else f"{v:.2e}"


_MD = (("position_error_rms", "pos. error RMS (m)"), ("position_error_max", "max (m)"),
       ("position_error_final", "final (m)"), ("shape_error_rms", "shape error RMS (m)"),
       ("min_distance", "min distance (m)"), ("close_approaches", "close approaches"),
       ("followers_final_slot_max", "followers' final error vs. slot (m)"),
       ("followers_final_leader_max", "followers' final error vs. leader robot (m)"),
       ("tracking_error_rms", "tracking error RMS (m)"))


def format_table(rows: list[dict]) -> str:
    """The markdown table: one row per case and mode, the key metrics."""
    head = ["case", "mode"] + [label for _, label in _MD]
    out = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] * 2 + ["---:"] * len(_MD))
           + "|"]
    for row in rows:
        cells = [CASE_TITLES.get(row["case"], row["case"]), row["mode"]]
        cells += [_fmt(row[k]) for k, _ in _MD]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def _markdown(rows: list[dict], settings: Settings, quick: bool) -> str:
    s = settings
    lines = [
        "# Robustness experiment: virtual leader vs. actual leader",
        "",
        ("Quick run (shortened, for tests): not the experiment's numbers.  " if quick
         else "") +
        f"Wedge of 5 (chains: column of 6, spacing {s.spacing:g} m) on a Gerono figure-8 "
        f"(half-width {s.size:g} m, {s.period:g} s per figure-8), t_end = {s.t_end:g} s, "
        f"lagged unicycles (tau = {s.tau:g} s, accel_max = {s.accel_max:g} m/s^2, "
        f"alpha_max = {s.alpha_max:g} rad/s^2), v_max = {s.v_max:g} m/s, omega_max = "
        f"{s.omega_max:g} rad/s, T_c = dt = {s.dt:g} s, plant_dt = {s.plant_dt:g} s, "
        f"events at t = {s.event_at:g} s; kick (dx, dy, dtheta) = {_vec(s.kick)}, "
        f"chain kick {_vec(s.chain_kick)}; noise sigma = {_vec(s.noise)} with delay "
        f"{s.delay} periods in (c), {_vec(s.chain_noise)} in (d).  The scenario of every run "
        "is in scenarios/ (`phalanx run scenarios/<case>-<mode>.toml`).",
        "",
        "Errors are measured against each robot's slot (its virtual robot of the virtual "
        "leader), whatever the mode; 'vs. leader robot' is relative to the actual pose of "
        "r0; 'tracking error' is against each robot's own reference.",
        "",
        format_table(rows),
        "",
        "Columns of robustness.csv:",
        "",
    ]
    lines += [f"- `{c}`" + (f" ({u})" if u else "") + f": {d}" for c, u, d in COLUMNS]
    return "\n".join(lines) + "\n"


# -- figures -------------------------------------------------------------------------------

#: Floor of the log-scale error axes, m.
ERROR_FLOOR = 1e-5


def _rms_per_robot(result) -> np.ndarray:
    from .metrics import trapezoid

    e = result.position_error
    return np.sqrt(trapezoid(result.t, e * e) / (result.t[-1] - result.t[0]))


def figure_case(case: str, results: dict, settings: Settings | None = None,
                extra: dict | None = None):
    """Figure of one case: the paths of both modes side by side (equal aspect) and each
    robot's distance from its slot over time (log scale); for a chain, also the RMS
    distance from the slot along the chain.  ``results``: {mode: Result}; ``extra``:
    {label: Result} drawn as more bars in the chain's panel (e.g. the unperturbed chain)."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    s = settings or base_settings()
    chain = case.startswith("chain")
    fig = Figure(figsize=(11.0, 10.5 if chain else 8.5), layout="constrained")
    rows = [["path-virtual-leader", "path-actual-leader"],
            ["err-virtual-leader", "err-actual-leader"]]
    if chain:
        rows.append(["along", "along"])
    axes = fig.subplot_mosaic(rows, height_ratios=[1.6, 1.0] + ([0.8] if chain else []))
    offsets = design_offsets(case, s)
    names = next(iter(results.values())).names
    cmap = colormaps["tab10"]
    slotted = {mode: slot_result(r, offsets) for mode, r in results.items()}
    ymax = max(float(np.max(sr.position_error)) for sr in slotted.values())
    event = {"leader-failure": (0, "r0 fails"), "leader-silent": (0, "r0 goes silent"),
             "kicked-follower": (1, "r1 kicked"),
             "chain": (1, "r1 kicked")}.get(case)
    for mode, r in results.items():
        sr = slotted[mode]
        ax = axes[f"path-{mode}"]
        ax.plot(r.leader["x"], r.leader["y"], color="0.5", linestyle=":", linewidth=1.2,
                label="virtual leader")
        for i, nm in enumerate(names):
            c = cmap(i % 10)
            ax.plot(sr["x_ref"][:, i], sr["y_ref"][:, i], color=c, linestyle="--",
                    linewidth=0.8, alpha=0.6)
            ax.plot(r["x"][:, i], r["y"][:, i], color=c, linewidth=1.3, label=nm)
            ax.plot(r["x"][-1, i], r["y"][-1, i], "s", color=c, markersize=4)
        if event is not None:
            k = min(int(np.searchsorted(r.t, s.event_at)), len(r.t) - 1)
            ax.plot(r["x"][k, event[0]], r["y"][k, event[0]], "x", color="k",
                    markersize=9, label=event[1])
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"{mode}: robots (solid), slots (dashed), end (square)",
                     fontsize="medium")
        ax.legend(fontsize="x-small", loc="best")
        ax = axes[f"err-{mode}"]
        e = np.maximum(sr.position_error, ERROR_FLOOR)
        for i, nm in enumerate(names):
            ax.plot(r.t, e[:, i], color=cmap(i % 10), linewidth=1.1, label=nm)
        if event is not None:
            ax.axvline(s.event_at, color="k", linestyle=":", linewidth=1.0)
        ax.set_yscale("log")
        ax.set_ylim(ERROR_FLOOR, max(2.0 * ymax, 10 * ERROR_FLOOR))
        ax.set_xlabel("t (s)")
        ax.set_ylabel("distance from slot (m)")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"{mode}: distance from slot", fontsize="medium")
    if chain:
        ax = axes["along"]
        bars = {mode: sr for mode, sr in slotted.items()}
        for label, r in (extra or {}).items():
            bars[label] = slot_result(r, offsets)
        idx = np.arange(len(names))
        width = 0.8 / len(bars)
        for j, (label, sr) in enumerate(bars.items()):
            ax.bar(idx + (j - (len(bars) - 1) / 2) * width, _rms_per_robot(sr), width,
                   label=label, color=f"C{j}", hatch="//" if j >= 2 else None)
        ax.set_xticks(idx, names)
        ax.set_xlabel("robot, front to back (in actual-leader mode r_k keys on r_(k-1))")
        ax.set_ylabel("RMS distance from slot (m)")
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle(f"Robustness {CASE_TITLES[case]}: virtual leader vs. actual leader")
    return fig


# -- the experiment ------------------------------------------------------------------------

def run_cases(settings: Settings | None = None, progress: bool | None = None,
              cases=CASES) -> dict:
    """Simulate every case in both modes: {case: {mode: Result}}."""
    from tqdm.auto import tqdm

    from .simulation import simulate

    s = settings or base_settings()
    out = {}
    with tqdm(total=len(cases) * len(MODES), desc="robustness", unit="run",
              disable=(None if progress is None else not progress), leave=False) as bar:
        for case in cases:
            out[case] = {}
            for mode in MODES:
                bar.set_postfix_str(f"{case}, {mode}")
                out[case][mode] = simulate(case_scenario(case, mode, s))
                bar.update(1)
    return out


def run_experiment(out, *, quick: bool = False, progress: bool | None = None,
                   dpi: int | None = None) -> tuple[Path, list[dict]]:
    """Run the experiment and write its folder ``out`` atomically: robustness.csv,
    robustness.md, ``<case>.png``/``.svg`` and ``scenarios/<case>-<mode>.toml``.
    ``quick``: short runs and low-resolution PNGs (for tests).  ``progress``: a progress
    bar over the runs (None: only on a terminal).  Returns (out, rows)."""
    dpi = dpi or (60 if quick else 130)
    from .rundir import atomic_directory

    s = base_settings(quick)
    results = run_cases(s, progress)
    rows = [case_row(case, mode, results[case][mode], design_offsets(case, s))
            for case in CASES for mode in MODES]
    out = Path(out)
    with atomic_directory(out) as tmp:
        (tmp / "robustness.csv").write_text(_csv_text(rows), encoding="utf-8")
        (tmp / "robustness.md").write_text(_markdown(rows, s, quick), encoding="utf-8")
        (tmp / "scenarios").mkdir()
        for case in CASES:
            for mode in MODES:
                (tmp / "scenarios" / f"{case}-{mode}.toml").write_text(
                    case_toml(case, mode, s), encoding="utf-8")
            extra = None
            if case == "chain":
                extra = {f"{mode}, unperturbed": r
                         for mode, r in results["chain-unperturbed"].items()}
            fig = figure_case(case, results[case], s, extra)
            for fmt in ("png", "svg"):
                fig.savefig(tmp / f"{case}.{fmt}", dpi=dpi)
    return out, rows
