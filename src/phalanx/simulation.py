"""Closed-loop simulation of a formation: the time loop around the maths core.

Two modes:

* ``"zoh"`` (default): every control period dt the commands are computed from the sampled
  poses and the reference at that instant, held constant over the step, and each robot's
  pose is advanced by the exact arc of eq. (1) (:func:`~phalanx.kinematics.unicycle_step`).
* ``"continuous"``: the closed loop (1), (9), (11), (15), (3) as an ODE, solved with scipy's
  DOP853 (rtol 1e-11, atol 1e-13, steps of at most 0.1 s so that its dense output stays as
  accurate as its steps) and restarted at every breakpoint of the reference, so the
  solver never steps across a jump of (v, omega).

The state is a few (N,) arrays; no per-robot Python objects or loops.  The time grid is
``0, dt, 2 dt, ...`` up to t_end, with one shorter last step if t_end is not a whole multiple
of dt.  Samples are recorded every ``record_dt`` and at t_end.  At t_end the reference is
taken as its left limit (the motion that ends there).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from tqdm.auto import tqdm

from .control import lyapunov, tracking_error, tracking_law
from .kinematics import unicycle_rhs, unicycle_step
from .references import LeaderState
from .results import FIELDS, LEADER_FIELDS, Result
from .saturation import saturate
from .virtual import virtual_robots

__all__ = ["LoopParams", "simulate", "time_grid", "closed_loop", "initial_poses",
           "RTOL", "ATOL"]

RTOL, ATOL, MAX_STEP = 1e-11, 1e-13, 0.1  # continuous mode: solver tolerances, max step (s)
_CHUNK = 1 << 18  # virtual-robot samples (steps x robots) precomputed at once in zoh mode


@dataclass(frozen=True)
class LoopParams:
    """Per-robot parameters of the closed loop: the offsets model (``evaluate(t) ->
    Offsets``, see :mod:`phalanx.offsets`) and arrays shaped (N,)."""

    offsets: object
    k_x: np.ndarray
    k_y: np.ndarray
    k_theta: np.ndarray
    v_max: np.ndarray
    omega_max: np.ndarray

    @classmethod
    def from_scenario(cls, scenario) -> LoopParams:
        k_x, k_y, k_theta = scenario.gain_arrays()
        v_max, omega_max = scenario.limit_arrays()
        return cls(scenario.offset_model(), k_x, k_y, k_theta, v_max, omega_max)

    @property
    def n(self) -> int:
        return self.k_x.shape[-1]

    def virtual(self, lead: LeaderState, t, phi, time_axis=None):
        """Virtual robots of the leader state ``lead`` at times t (shaped like lead's fields
        with a trailing robot axis of 1, or scalar), eqs. (4)-(8) with the offsets' rates."""
        off = self.offsets.evaluate(t)
        l_dot, l_ddot = off.rates
        return virtual_robots(lead, off.l_x, off.l_y, phi, l_dot=l_dot, l_ddot=l_ddot,
                              time_axis=time_axis)

    @cached_property
    def saturates(self) -> bool:
        """Whether any limit is finite (else eq. (3) is the identity and is skipped)."""
        return bool(np.any(np.isfinite(self.v_max)) or np.any(np.isfinite(self.omega_max)))


def closed_loop(x, y, theta, vr, p: LoopParams):
    """One evaluation of the feedback: eq. (9), then (11) and (15), then (3).

    ``vr`` is a :class:`~phalanx.virtual.VirtualRobots`.  Returns ``(error, v, omega)`` with
    the commands after saturation.
    """
    err = tracking_error(x, y, theta, vr.x, vr.y, vr.theta)
    v, w = tracking_law(err.e_x, err.e_y, err.e_theta, vr.v_f, vr.omega_f,
                        p.k_x, p.k_y, p.k_theta)
    if p.saturates:
        v, w = saturate(v, w, p.v_max, p.omega_max)
    return err, v, w


def time_grid(t_end: float, dt: float) -> np.ndarray:
    """Control instants ``k dt`` up to t_end, plus t_end itself if it is not one of them."""
    n = int(np.floor(t_end / dt + 1e-9))
    t = np.arange(n + 1) * dt
    if t_end - t[-1] > 1e-9 * dt:
        t = np.append(t, t_end)
    else:
        t[-1] = t_end
    return t


def _record_mask(n_steps: int, every: int) -> np.ndarray:
    mask = np.zeros(n_steps, dtype=bool)
    mask[::every] = True
    mask[-1] = True
    return mask


def _leader_at(reference, t: np.ndarray, t_end: float) -> LeaderState:
    """The reference at times t: right limits, except the left limit at t_end."""
    right = reference.evaluate(t, side="right")
    at_end = t >= t_end
    if not np.any(at_end):
        return right
    left = reference.evaluate(t, side="left")
    return LeaderState(*(np.where(at_end, a, b) for a, b in zip(left, right, strict=True)))


def initial_poses(scenario, reference=None, params: LoopParams | None = None):
    """Start poses (x, y, theta), each (N,); robots without a start sit on their virtual robot
    at t = 0."""
    reference = reference or scenario.reference()
    p = params or LoopParams.from_scenario(scenario)
    vr = p.virtual(reference.evaluate(0.0), 0.0, 0.0)
    pose = np.stack([vr.x, vr.y, vr.theta]).astype(float)
    for i, r in enumerate(scenario.robots):
        if r.start is not None:
            pose[:, i] = r.start
    return pose[0].copy(), pose[1].copy(), pose[2].copy()


def simulate(scenario, *, mode: str | None = None, progress: bool | None = False) -> Result:
    """Simulate a :class:`~phalanx.scenarios.Scenario`.

    Parameters
    ----------
    scenario : the scenario (see :func:`phalanx.load_scenario`); change its time settings
        with ``scenario.with_simulation(dt=..., t_end=...)``.
    mode : "zoh" or "continuous"; default: the scenario's ``simulation.mode``.
    progress : show a progress bar (tqdm) on stderr; None shows it only on a terminal.

    Returns
    -------
    Result with every recorded field shaped (T, N).
    """
    sim = scenario.simulation
    mode = mode or sim.mode
    if mode not in ("zoh", "continuous"):
        raise ValueError(f"mode: must be 'zoh' or 'continuous', got {mode!r}")
    reference = scenario.reference()
    params = LoopParams.from_scenario(scenario)
    t = time_grid(sim.t_end, sim.dt)
    rec = _record_mask(len(t), sim.record_every)
    pose = initial_poses(scenario, reference, params)
    bar = tqdm(total=len(t), disable=(None if progress is None else not progress),
               unit="step", desc=f"{scenario.name} ({mode})", leave=False)
    with bar:
        if mode == "zoh":
            data = _run_zoh(reference, params, t, rec, pose, sim.t_end, bar)
        else:
            data = _run_continuous(reference, params, t[rec], pose, sim.t_end, bar)
    t_rec = t[rec]
    lead = _leader_at(reference, t_rec, sim.t_end)
    leader = {f: np.asarray(getattr(lead, f), dtype=float) for f in LEADER_FIELDS}
    return Result(t=t_rec, names=scenario.names, data=data, leader=leader,
                  scenario=scenario, mode=mode)


def _new_record(n_rec: int, n: int) -> dict:
    return {f: np.empty((n_rec, n)) for f in FIELDS}


def _store(out: dict, r, x, y, th, vr, err, v, w, k_y):
    out["x"][r], out["y"][r], out["theta"][r] = x, y, th
    out["x_ref"][r], out["y_ref"][r], out["theta_ref"][r] = vr.x, vr.y, vr.theta
    out["v"][r], out["omega"][r] = v, w
    out["v_ref"][r], out["omega_ref"][r] = vr.v_f, vr.omega_f
    out["e_x"][r], out["e_y"][r], out["e_theta"][r] = err
    out["V"][r] = lyapunov(err.e_x, err.e_y, err.e_theta, k_y)


def _run_zoh(reference, p: LoopParams, t, rec, pose, t_end, bar) -> dict:
    n = p.n
    out = _new_record(int(rec.sum()), n)
    x, y, th = pose
    phi = np.zeros(n)
    chunk = max(1, _CHUNK // max(n, 1))
    r = 0
    for k0 in range(0, len(t), chunk):
        tc = t[k0:k0 + chunk]
        lead = _leader_at(reference, tc[:, None], t_end)
        vrs = p.virtual(lead, tc[:, None], phi, time_axis=0)
        phi = vrs.phi[-1]
        for j, k in enumerate(range(k0, k0 + len(tc))):
            vr = type(vrs)(*(a[j] for a in vrs))
            err, v, w = closed_loop(x, y, th, vr, p)
            if rec[k]:
                _store(out, r, x, y, th, vr, err, v, w, p.k_y)
                r += 1
            if k + 1 < len(t):
                x, y, th = unicycle_step(x, y, th, v, w, t[k + 1] - t[k])
        bar.update(len(tc))
    return out


def _run_continuous(reference, p: LoopParams, t_rec, pose, t_end, bar) -> dict:
    from scipy.integrate import solve_ivp  # imported here: it costs ~0.5 s of start-up

    n = p.n
    out = _new_record(len(t_rec), n)
    state = np.concatenate(pose)
    phi = np.zeros(n)
    edges = np.concatenate([[0.0], reference.breakpoints(0.0, t_end), [t_end]])
    r = 0
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        def rhs(tt, s, b=b, phi=phi):
            lead = reference.evaluate(tt, side="left" if tt >= b else "right")
            vr = p.virtual(lead, tt, phi)
            _, v, w = closed_loop(s[:n], s[n:2 * n], s[2 * n:], vr, p)
            return np.concatenate(unicycle_rhs(s[2 * n:], v, w))

        last = b >= t_end
        sel = (t_rec >= a) & ((t_rec < b) | (last & (t_rec <= b)))
        t_eval = np.union1d(t_rec[sel], [b])
        sol = solve_ivp(rhs, (a, b), state, method="DOP853", t_eval=t_eval,
                        rtol=RTOL, atol=ATOL, max_step=MAX_STEP)
        if not sol.success:
            raise RuntimeError(f"ODE solver failed on [{a}, {b}] s: {sol.message}")
        keep = np.isin(sol.t, t_rec[sel])
        ts, ss = sol.t[keep], sol.y[:, keep].T  # (m,), (m, 3N)
        lead = _leader_at(reference, ts[:, None], t_end)
        vr = p.virtual(lead, ts[:, None], phi)
        x, y, th = ss[:, :n], ss[:, n:2 * n], ss[:, 2 * n:]
        err, v, w = closed_loop(x, y, th, vr, p)
        m = len(ts)
        _store(out, slice(r, r + m), x, y, th, vr, err, v, w, p.k_y)
        r += m
        state = sol.y[:, -1]
        phi = p.virtual(reference.evaluate(b, side="left"), b, phi).phi
        bar.update(int(sel.sum()))
    return out
