"""The closed loop, shared by every mode and engine: parameters, one feedback evaluation,
the time grid and the recording instants."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..control import tracking_error, tracking_law
from ..references import LeaderState
from ..saturation import saturate
from ..virtual import virtual_robots

__all__ = ["LoopParams", "time_grid", "closed_loop", "initial_poses", "leader_at",
           "record_mask", "RTOL", "ATOL", "MAX_STEP"]

RTOL, ATOL, MAX_STEP = 1e-11, 1e-13, 0.1  # continuous mode: solver tolerances, max step (s)


@dataclass(frozen=True)
class LoopParams:
    """Per-robot parameters of the closed loop: the offsets model (``evaluate(t) ->
    Offsets``, see :mod:`phalanx.offsets`) and arrays shaped (N,), or (..., N) for a batch
    of variants (:func:`~phalanx.simulation.simulate_batch`)."""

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

    @cached_property
    def shape(self) -> tuple:
        """Broadcast shape of the robots' state: batch dimensions and N."""
        off = self.offsets.evaluate(0.0)
        return np.broadcast_shapes(*(np.shape(a) for a in (
            self.k_x, self.k_y, self.k_theta, self.v_max, self.omega_max, off.l_x, off.l_y)))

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


def record_mask(n_steps: int, every: int, record: str = "every") -> np.ndarray:
    """Which of the n_steps grid instants are recorded: every ``every``-th and the last
    ("every"), only the last ("final"), or none ("none")."""
    mask = np.zeros(n_steps, dtype=bool)
    if record == "every":
        mask[::every] = True
    if record != "none":
        mask[-1] = True
    return mask


def leader_at(reference, t: np.ndarray, t_end: float) -> LeaderState:
    """The reference at times t: right limits, except the left limit at t_end."""
    right = reference.evaluate(t, side="right")
    at_end = t >= t_end
    if not np.any(at_end):
        return right
    left = reference.evaluate(t, side="left")
    return LeaderState(*(np.where(at_end, a, b) for a, b in zip(left, right, strict=True)))


def initial_poses(scenario, reference=None, params: LoopParams | None = None):
    """Start poses (x, y, theta), each (N,).  A robot without a start sits on its virtual
    robot at t = 0; an actual-leader robot without one sits on its reference: the virtual
    robot of its leader's start pose, moving with its leader's reference velocity at t = 0
    (down the chain from the virtual leader's)."""
    reference = reference or scenario.reference()
    p = params or LoopParams.from_scenario(scenario)
    lead0 = reference.evaluate(0.0)
    vr = p.virtual(lead0, 0.0, 0.0)
    pose = np.stack(np.broadcast_arrays(vr.x, vr.y, vr.theta)).astype(float)
    for i, r in enumerate(scenario.robots):
        if r.start is not None:
            pose[:, i] = r.start
    index = {name: i for i, name in enumerate(scenario.names)}
    # Each robot's reference velocity at t = 0: its virtual robot's, then, down the chains,
    # that of its place relative to its leader.
    vel = np.stack(np.broadcast_arrays(vr.v_f, vr.omega_f)).astype(float)
    placed = {i for i, r in enumerate(scenario.robots) if r.leader is None}
    while len(placed) < scenario.n_robots:  # chains, leaders first
        for i, r in enumerate(scenario.robots):
            j = index.get(r.leader)
            if i in placed or j not in placed:
                continue
            moving = LeaderState(pose[0, j], pose[1, j], pose[2, j], vel[0, j], vel[1, j],
                                 0.0, 0.0)
            own = virtual_robots(moving, *r.offset)
            if r.start is None:
                pose[:, i] = (own.x, own.y, own.theta)
            vel[:, i] = (own.v_f, own.omega_f)
            placed.add(i)
    return pose[0].copy(), pose[1].copy(), pose[2].copy()
