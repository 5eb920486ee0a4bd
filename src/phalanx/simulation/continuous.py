"""Continuous mode: the closed loop as an ODE, restarted at every breakpoint.

The virtual robots' heading is continuous while they move (the direction rule of
:func:`~phalanx.virtual.virtual_robots`), which makes their direction depend on the history.
Within each stretch between breakpoints the heading offset is therefore tracked first on a
grid of :data:`~phalanx.feedback.HEADING_STEP` seconds (vectorized, as the zoh engines carry
it step by step); the right-hand side at any time t then continues from the grid instant
just before t.  This gives the exact rule wherever the heading offset turns by less than 90
degrees in one grid step (a relative turn rate below 157 rad/s).
"""

from __future__ import annotations

import numpy as np

from ..feedback import (
    HEADING_STEP,
    MAX_STEP,
    closed_loop,
    direction_resets,
    fields_of,
    heading_track,
    leader_at,
    tolerances,
)
from ..kinematics import unicycle_rhs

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
    rtol, atol = tolerances(reference, p)

    def split(s):
        return (s[..., :size].reshape(s.shape[:-1] + shape),
                s[..., size:2 * size].reshape(s.shape[:-1] + shape),
                s[..., 2 * size:].reshape(s.shape[:-1] + shape))

    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        if i == 0:
            reset0 = True
        else:
            r = direction_resets(reference, p, np.array([a]), t_end, np.nextafter(a, -np.inf))
            reset0 = False if r is None else r[0]
        grid = np.linspace(a, b, max(1, int(np.ceil((b - a) / HEADING_STEP - 1e-9))) + 1)
        reset = np.zeros((len(grid),) + shape, dtype=bool)
        reset[0] = reset0
        track = heading_track(reference, p, grid, phi, reset, left_at=b)

        def carried(tt, grid=grid, track=track):
            j = np.clip(np.searchsorted(grid, tt, side="right") - 1, 0, len(grid) - 1)
            return track[j]

        def rhs(tt, s, b=b, carried=carried):
            lead = reference.evaluate(tt, side="left" if tt >= b else "right")
            x, y, th = split(s)
            vr = p.virtual(lead, tt, carried(tt), reset=False)
            _, v, w = closed_loop(x, y, th, vr, p)
            return np.concatenate([np.broadcast_to(c, shape).ravel()
                                   for c in unicycle_rhs(th, v, w)])

        last = b >= t_end
        sel = (t_rec >= a) & ((t_rec < b) | (last & (t_rec <= b)))
        sol = solve_ivp(rhs, (a, b), state, method="DOP853", t_eval=np.union1d(t_rec[sel], [b]),
                        rtol=rtol, atol=atol, max_step=MAX_STEP)
        if not sol.success:
            raise RuntimeError(f"ODE solver failed on [{a}, {b}] s: {sol.message}")
        keep = np.isin(sol.t, t_rec[sel])
        if keep.any():
            ts = sol.t[keep]
            tt = ts.reshape((-1,) + tail)
            vr = p.virtual(leader_at(reference, tt, t_end), tt, carried(ts), reset=False)
            x, y, th = split(sol.y[:, keep].T)
            err, v, w = closed_loop(x, y, th, vr, p)
            rows = fields_of(x, y, th, vr, err, v, w, p.k_y)
            recorder.append({f: np.broadcast_to(val, (len(ts),) + shape)
                             for f, val in rows.items()})
        state = sol.y[:, -1]
        phi = track[-1]
        bar.update(int(sel.sum()))
    return split(state), phi
