"""The numpy engine: the zero-order-hold loop written with the maths core's functions."""

from __future__ import annotations

import numpy as np

from ..control import lyapunov, tracking_error
from ..kinematics import unicycle_step
from ..simulation.loop import closed_loop, leader_at

__all__ = ["run_zoh", "chunk_steps"]

_CHUNK = 1 << 18  # virtual-robot samples (steps x robots) evaluated at once


def chunk_steps(size: int) -> int:
    """Steps per chunk for a state of ``size`` robots (bounded memory)."""
    return max(1, _CHUNK // max(size, 1))


def fields_of(x, y, th, vr, err, v, w, k_y) -> dict:
    """The recorded fields of one or more samples (see :data:`phalanx.results.FIELDS`)."""
    return {"x": x, "y": y, "theta": th, "x_ref": vr.x, "y_ref": vr.y,
            "theta_ref": vr.theta, "v": v, "omega": w, "v_ref": vr.v_f,
            "omega_ref": vr.omega_f, "e_x": err.e_x, "e_y": err.e_y, "e_theta": err.e_theta,
            "V": lyapunov(err.e_x, err.e_y, err.e_theta, k_y)}


def run_zoh(reference, p, t, rec, pose, t_end, recorder, bar):
    """Zero-order-hold closed loop on the grid t; returns the final pose and phi.

    ``pose``: (x, y, theta) shaped like the state ``p.shape``; ``rec``: which grid instants
    to record (handed to ``recorder`` chunk by chunk).
    """
    shape = p.shape
    x, y, th = (np.broadcast_to(a, shape).astype(float) for a in pose)
    phi = np.zeros(shape)
    tail = (1,) * len(shape)
    chunk = chunk_steps(int(np.prod(shape)))
    for k0 in range(0, len(t), chunk):
        tc = t[k0:k0 + chunk]
        tt = tc.reshape((-1,) + tail)
        vrs = p.virtual(leader_at(reference, tt, t_end), tt, phi, time_axis=0)
        phi = vrs.phi[-1]
        rc = rec[k0:k0 + chunk]
        n_rec = int(rc.sum())
        state = np.empty((5, n_rec) + shape)  # x, y, theta, v, omega at the recorded steps
        r = 0
        fields = vrs._fields
        for j, k in enumerate(range(k0, k0 + len(tc))):
            vr = vrs._make(a[j] for a in vrs)
            _, v, w = closed_loop(x, y, th, vr, p)
            if rc[j]:
                state[:, r] = (x, y, th, v, w)
                r += 1
            if k + 1 < len(t):
                x, y, th = unicycle_step(x, y, th, v, w, t[k + 1] - t[k])
        if n_rec:
            # The recorded errors, references and V, for the whole chunk at once: the same
            # elementwise formulas as in the loop, so the same numbers.
            vr = vrs._make(np.broadcast_to(getattr(vrs, f), (len(tc),) + shape)[rc]
                           for f in fields)
            err = tracking_error(state[0], state[1], state[2], vr.x, vr.y, vr.theta)
            recorder.append({f: np.broadcast_to(val, (n_rec,) + shape) for f, val in
                             fields_of(*state[:3], vr, err, *state[3:], p.k_y).items()})
        bar.update(len(tc))
    return (x, y, th), phi
