"""Truncated Taylor series ("jets") for exact derivatives of closed-form paths.

A :class:`Jet` holds the Taylor coefficients c_0..c_K of f(t + h) = sum c_k h^k, each an
array (K = :data:`ORDER` = 3 by default; 10 near a stop of a path, see :mod:`.stops`).
Arithmetic and sin/cos follow the standard Taylor-mode recurrences, so a path written once as
a formula in t yields its exact derivatives up to the K-th (``f^(k) = k! c_k``), to rounding
error, with no finite differences.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Jet", "ORDER"]

ORDER = 3  # highest derivative carried by default


class Jet:
    """Taylor coefficients (c_0, ..., c_K) of a function of time at some times; K, the
    highest derivative carried, is ``len(c) - 1``, the same for every operand."""

    __slots__ = ("c",)

    def __init__(self, coeffs):
        self.c = [np.asarray(k, dtype=float) for k in coeffs]

    @classmethod
    def variable(cls, t, order: int = ORDER) -> Jet:
        """The jet of the identity function at times t, carrying ``order`` derivatives."""
        t = np.asarray(t, dtype=float)
        zero = np.zeros_like(t)
        return cls([t, zero + 1.0] + [zero] * (order - 1))

    @classmethod
    def constant(cls, value, like: Jet) -> Jet:
        zero = np.zeros_like(like.c[0])
        return cls([zero + value] + [zero] * (len(like.c) - 1))

    def derivatives(self) -> tuple[np.ndarray, ...]:
        """(f, f', f'', f''', ...): f^(k) = k! c_k."""
        out, fact = [], 1.0
        for k, ck in enumerate(self.c):
            fact *= max(k, 1)
            out.append(ck if k < 2 else fact * ck)
        return tuple(out)

    # -- arithmetic -------------------------------------------------------------------------
    def _lift(self, other) -> Jet:
        return other if isinstance(other, Jet) else Jet.constant(other, self)

    def __add__(self, other):
        if not isinstance(other, Jet):
            return Jet([self.c[0] + other] + self.c[1:])
        return Jet([a + b for a, b in zip(self.c, other.c, strict=True)])

    __radd__ = __add__

    def __neg__(self):
        return Jet([-a for a in self.c])

    def __sub__(self, other):
        return self + (-self._lift(other))

    def __rsub__(self, other):
        return (-self) + other

    def __mul__(self, other):
        if not isinstance(other, Jet):
            return Jet([a * other for a in self.c])
        a, b = self.c, other.c
        return Jet([sum(a[i] * b[k - i] for i in range(k + 1)) for k in range(len(a))])

    __rmul__ = __mul__

    def __truediv__(self, other):
        if not isinstance(other, Jet):
            return Jet([a / other for a in self.c])
        a, b = self.c, other.c
        q = []
        for k in range(len(a)):
            q.append((a[k] - sum(b[i] * q[k - i] for i in range(1, k + 1))) / b[0])
        return Jet(q)

    def __rtruediv__(self, other):
        return self._lift(other) / self


def sin_cos(u: Jet) -> tuple[Jet, Jet]:
    """(sin u, cos u) of a jet, by s_k = (1/k) sum j u_j c_{k-j}, c_k = -(1/k) sum j u_j s_{k-j}."""
    s = [np.sin(u.c[0])]
    c = [np.cos(u.c[0])]
    for k in range(1, len(u.c)):
        s.append(sum(j * u.c[j] * c[k - j] for j in range(1, k + 1)) / k)
        c.append(-sum(j * u.c[j] * s[k - j] for j in range(1, k + 1)) / k)
    return Jet(s), Jet(c)


def sin(u: Jet) -> Jet:
    return sin_cos(u)[0]


def cos(u: Jet) -> Jet:
    return sin_cos(u)[1]
