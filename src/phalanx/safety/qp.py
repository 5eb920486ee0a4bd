"""The quadratic programs of the safety filter.

Each robot's command u = (v, omega) is changed as little as possible in the metric of its
point ahead: ``|pdot - pdot_nom|^2 = (u - u0)^T W (u - u0)`` with ``W = diag(1, l^2)``
(since M^T M = W), subject to linear rows ``a . u <= b``: the barriers and the limits.

* :func:`solve_small` solves one 2-variable QP per robot exactly, vectorized over robots: the
  optimum of a strictly convex QP in the plane has at most two active rows, so it is the
  feasible one of fewest cost among the unconstrained point, the projections on each row's
  line and the intersections of each two lines.  Rows that hold over the whole box of the
  robot's limits can never be active and are dropped first, which keeps the enumeration small.
* :func:`solve_sparse` solves the centralized QP over all robots with OSQP (extra
  ``[safety]``) on sparse matrices, with warm starts, polished to high accuracy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["solve_small", "solve_sparse", "redundant", "TOL"]

#: Feasibility tolerance of a row, relative to max(1, |b|, |a| |u|).
TOL = 1e-9


def redundant(a, b, lo, hi):
    """Rows ``a . u <= b`` (a (..., 2)) that hold for every u in the box [lo, hi] (..., 2)."""
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    worst = np.sum(a * mid, -1) + np.sum(np.abs(a) * half, -1)
    return worst <= b


def solve_small(u0, w, a, b, valid):
    """Exact solutions of the per-robot QPs ``min (u - u0)^T diag(w) (u - u0)`` s.t.
    ``a[r, k] . u <= b[r, k]`` for the rows where ``valid[r, k]``.

    u0 (R, 2), w (R, 2) positive weights, a (R, K, 2), b (R, K), valid (R, K) bools.
    Returns ``(u (R, 2), feasible (R,))``; where infeasible, u is the candidate of least
    largest violation (the documented fallback)."""
    r_count, k_count = b.shape
    sq = np.sqrt(w)
    g = a / sq[:, None, :]  # rows in z = sqrt(w) (u - u0)
    c = b - np.sum(a * u0[:, None, :], -1)
    g = np.where(valid[..., None], g, 0.0)
    c = np.where(valid, c, 1.0)
    cands = [np.zeros((r_count, 1, 2))]
    n2 = np.sum(g * g, -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        proj = g * (c / np.where(n2 > 0, n2, 1.0))[..., None]
    cands.append(np.where((valid & (n2 > 0))[..., None], proj, np.nan))
    if k_count >= 2:
        ii, jj = np.triu_indices(k_count, 1)
        g1, g2, c1, c2 = g[:, ii], g[:, jj], c[:, ii], c[:, jj]
        det = g1[..., 0] * g2[..., 1] - g1[..., 1] * g2[..., 0]
        ok = valid[:, ii] & valid[:, jj] & (np.abs(det) > 1e-14 * np.sqrt(
            np.sum(g1 * g1, -1) * np.sum(g2 * g2, -1)))
        with np.errstate(divide="ignore", invalid="ignore"):
            zx = (c1 * g2[..., 1] - c2 * g1[..., 1]) / det
            zy = (g1[..., 0] * c2 - g2[..., 0] * c1) / det
        cands.append(np.where(ok[..., None], np.stack([zx, zy], -1), np.nan))
    z = np.concatenate(cands, axis=1)  # (R, C, 2)
    viol = np.einsum("rck,rjk->rcj", z, g) - c[:, None, :]  # (R, C, K)
    scale = 1.0 + np.abs(c)[:, None, :] + np.sqrt(n2)[:, None, :] * np.linalg.norm(
        z, axis=-1)[..., None]
    worst = np.max(np.where(valid[:, None, :], viol / scale, -np.inf), axis=-1)
    worst = np.where(np.isnan(worst), np.inf, worst)
    feas = worst <= TOL
    cost = np.sum(z * z, -1)
    cost = np.where(feas, cost, np.inf)
    best = np.argmin(cost, axis=1)
    feasible = np.isfinite(cost[np.arange(r_count), best])
    fallback = np.argmin(worst, axis=1)
    pick = np.where(feasible, best, fallback)
    zs = z[np.arange(r_count), pick]
    zs = np.where(np.isfinite(zs), zs, 0.0)
    return u0 + zs / sq, feasible


def solve_sparse(u0, w, rows, lo, hi, warm=None, eps=1e-9):
    """The centralized QP: ``min sum (u - u0)^T diag(w) (u - u0)`` over all robots' u
    (u0, w, lo, hi shaped (N, 2)) s.t. the pair and single rows of ``rows`` (a
    :class:`~phalanx.safety.barriers.Rows`, plus any extra single rows it carries) and the
    box [lo, hi].  Solved with OSQP on sparse matrices, warm-started from ``warm`` ((N, 2))
    and polished.  Returns ``(u (N, 2), status)``, status "solved" or OSQP's word."""
    try:
        import osqp
    except ImportError as exc:
        from ..errors import ParameterError, install_hint

        raise ParameterError("the centralized safety filter needs OSQP: "
                             f"{install_hint('safety')}", "safety.mode") from exc
    import scipy.sparse as sp

    n = len(u0)
    nv = 2 * n
    p_mat = sp.diags(2.0 * w.ravel(), format="csc")
    q = -2.0 * (w * u0).ravel()
    i, j, k = rows.i, rows.j, rows.k
    n_pair, n_single = len(i), len(k)
    r_pair = np.repeat(np.arange(n_pair), 4)
    c_pair = np.stack([2 * i, 2 * i + 1, 2 * j, 2 * j + 1], -1).ravel()
    v_pair = np.concatenate([rows.a_i, rows.a_j], -1).ravel()
    r_single = n_pair + np.repeat(np.arange(n_single), 2)
    c_single = np.stack([2 * k, 2 * k + 1], -1).ravel()
    v_single = rows.a.ravel()
    r_box = n_pair + n_single + np.arange(nv)
    a_mat = sp.csc_matrix((np.concatenate([v_pair, v_single, np.ones(nv)]),
                           (np.concatenate([r_pair, r_single, r_box]),
                            np.concatenate([c_pair, c_single, np.arange(nv)]))),
                          shape=(n_pair + n_single + nv, nv))
    upper = np.concatenate([rows.b_pair, rows.b, hi.ravel()])
    lower = np.concatenate([np.full(n_pair + n_single, -np.inf), lo.ravel()])
    prob = osqp.OSQP()
    prob.setup(p_mat, q, a_mat, lower, upper, verbose=False, eps_abs=eps, eps_rel=eps,
               polishing=True, max_iter=20000, warm_starting=True)
    if warm is not None:
        prob.warm_start(x=np.asarray(warm, dtype=float).ravel())
    res = prob.solve(raise_error=False)
    status = str(res.info.status).lower()
    x = res.x if res.x is not None else None
    if x is None or not np.all(np.isfinite(x)):
        return u0.copy(), status
    return x.reshape(n, 2), "solved" if "solved" in status and "inaccurate" not in status \
        else status
