"""Continuous mode: the closed loop as an ODE, restarted at every breakpoint."""

from __future__ import annotations

import numpy as np

from ..engines.numpy import fields_of
from ..kinematics import unicycle_rhs
from .loop import ATOL, MAX_STEP, RTOL, closed_loop, leader_at

__all__ = ["run_continuous"]


def run_continuous(reference, p, t_rec, pose, t_end, recorder, bar):
    """Solve the closed loop from 0 to t_end, recording at t_rec; returns the final pose."""
    from scipy.integrate import solve_ivp  # imported here: it costs ~0.5 s of start-up

    shape = p.shape
    size = int(np.prod(shape))
    tail = (1,) * len(shape)
    state = np.concatenate([np.broadcast_to(a, shape).ravel() for a in pose])
    phi = np.zeros(shape)
    edges = np.concatenate([[0.0], reference.breakpoints(0.0, t_end), [t_end]])

    def split(s):
        return (s[..., :size].reshape(s.shape[:-1] + shape),
                s[..., size:2 * size].reshape(s.shape[:-1] + shape),
                s[..., 2 * size:].reshape(s.shape[:-1] + shape))

    for a, b in zip(edges[:-1], edges[1:], strict=True):
        def rhs(tt, s, b=b, phi=phi):
            lead = reference.evaluate(tt, side="left" if tt >= b else "right")
            x, y, th = split(s)
            _, v, w = closed_loop(x, y, th, p.virtual(lead, tt, phi), p)
            return np.concatenate([np.broadcast_to(c, shape).ravel()
                                   for c in unicycle_rhs(th, v, w)])

        last = b >= t_end
        sel = (t_rec >= a) & ((t_rec < b) | (last & (t_rec <= b)))
        sol = solve_ivp(rhs, (a, b), state, method="DOP853", t_eval=np.union1d(t_rec[sel], [b]),
                        rtol=RTOL, atol=ATOL, max_step=MAX_STEP)
        if not sol.success:
            raise RuntimeError(f"ODE solver failed on [{a}, {b}] s: {sol.message}")
        keep = np.isin(sol.t, t_rec[sel])
        if keep.any():
            ts = sol.t[keep]
            tt = ts.reshape((-1,) + tail)
            vr = p.virtual(leader_at(reference, tt, t_end), tt, phi)
            x, y, th = split(sol.y[:, keep].T)
            err, v, w = closed_loop(x, y, th, vr, p)
            rows = fields_of(x, y, th, vr, err, v, w, p.k_y)
            recorder.append({f: np.broadcast_to(val, (len(ts),) + shape)
                             for f, val in rows.items()})
        state = sol.y[:, -1]
        phi = p.virtual(reference.evaluate(b, side="left"), b, phi).phi
        bar.update(int(sel.sum()))
    return split(state), phi
