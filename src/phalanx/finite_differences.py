"""Central finite differences, for user-supplied functions of time."""

from __future__ import annotations

import numpy as np

__all__ = ["central_differences"]


def central_differences(fn, t, h: float):
    """(f, f', f'', f''') of ``fn`` at t by fourth-order central differences with step h.

    Rounding dominates for smooth f: relative errors about 2e-16/h, 1e-15/h^2 and 5e-15/h^3
    for the three derivatives (f on a time scale of 1 s).
    """
    f = {k: np.asarray(fn(t + k * h), dtype=float) for k in (-3, -2, -1, 0, 1, 2, 3)}
    d1 = (f[-2] - 8 * f[-1] + 8 * f[1] - f[2]) / (12 * h)
    d2 = (-f[-2] + 16 * f[-1] - 30 * f[0] + 16 * f[1] - f[2]) / (12 * h * h)
    d3 = (f[-3] - 8 * f[-2] + 13 * f[-1] - 13 * f[1] + 8 * f[2] - f[3]) / (8 * h ** 3)
    return f[0], d1, d2, d3
