"""What every virtual-leader reference returns and provides."""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

__all__ = ["LeaderState", "Reference"]


class LeaderState(NamedTuple):
    """The virtual leader at some times; every field has the shape of ``t``.

    x, y (m); theta (rad, continuous, not wrapped); v (m/s, signed: < 0 when the leader
    drives backward); omega (rad/s); v_dot (m/s^2) and omega_dot (rad/s^2), the rates that
    enter eq. (7).
    """

    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    v_dot: np.ndarray
    omega_dot: np.ndarray


class Reference(Protocol):
    """What the simulator needs of a virtual-leader reference."""

    def evaluate(self, t, side: str = "right") -> LeaderState: ...

    def breakpoints(self, t0: float, t1: float) -> np.ndarray: ...
