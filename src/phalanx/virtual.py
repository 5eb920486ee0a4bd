"""Virtual robots: the formation's desired poses and velocities, eqs. (4)-(8) of the seed paper.

Each robot i has an offset l = (l_x, l_y) (m) in the virtual leader's body frame.  Its virtual
robot sits at ``p_f = p_l + R(theta_l) l`` (eq. 4).  Everything here is written in the
leader's frame, where the virtual robot's velocity is

    q = (v_l - omega_l l_y + ldot_x,  omega_l l_x + ldot_y),    pdot_f = R(theta_l) q

(eq. 5 as corrected in ERRATA.md, plus the R(theta) ldot term of a time-varying offset).
Its speed is |q| (eq. 6), and since d/dt (R q) = R (qdot + omega_l J q), the curvature form of
eq. (7) reduces exactly to

    omega_f = (xdot yddot - ydot xddot)/(xdot^2 + ydot^2) = omega_l + (q x qdot)/|q|^2,

with ``qdot = (vdot_l - omegadot_l l_y - omega_l ldot_y + lddot_x,
omegadot_l l_x + omega_l ldot_x + lddot_y)``.  For constant (v_l, omega_l) and constant
offsets qdot = 0 and omega_f = omega_l exactly, as the paper notes below eq. (8).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .references import LeaderState

__all__ = ["SPEED_EPS", "VirtualRobots", "virtual_robots", "hold_last"]

#: Speed (m/s) at or below which a virtual robot counts as standing still and its heading as
#: undefined (eqs. 7-8 divide by the speed).
SPEED_EPS = 1e-12


class VirtualRobots(NamedTuple):
    """Virtual robots, broadcast shape of the leader state and the offsets.

    x, y (m) and theta (rad, continuous, not wrapped): the pose, eqs. (4) and (8).
    v_f (m/s, signed: < 0 when driving backward), eq. (6); omega_f (rad/s), eq. (7).
    phi (rad): heading offset theta - theta_l, in [-pi/2, pi/2], held where undefined.
    moving (bool): the speed is above :data:`SPEED_EPS`, so the heading is defined.
    """

    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v_f: np.ndarray
    omega_f: np.ndarray
    phi: np.ndarray
    moving: np.ndarray


def hold_last(values, defined, initial, axis: int = 0):
    """Forward-fill ``values`` along ``axis`` over the entries where ``defined`` is False.

    Entries before the first defined one take ``initial`` (broadcast against one slice).
    """
    values = np.asarray(values, dtype=float)
    defined = np.broadcast_to(defined, values.shape)
    values = np.moveaxis(values, axis, 0)
    defined = np.moveaxis(defined, axis, 0)
    n = values.shape[0]
    shape = (n,) + (1,) * (values.ndim - 1)
    idx = np.where(defined, np.arange(n).reshape(shape), -1)
    idx = np.maximum.accumulate(idx, axis=0)
    filled = np.take_along_axis(values, np.maximum(idx, 0), axis=0)
    filled = np.where(idx >= 0, filled, np.broadcast_to(initial, values.shape[1:]))
    return np.moveaxis(filled, 0, axis)


def virtual_robots(
    leader: LeaderState,
    l_x,
    l_y,
    phi_last=0.0,
    *,
    l_dot=None,
    l_ddot=None,
    time_axis: int | None = None,
) -> VirtualRobots:
    """Virtual robots of a virtual leader, eqs. (4)-(8) as corrected in ERRATA.md.

    Parameters
    ----------
    leader : LeaderState, fields broadcastable against the offsets (e.g. shaped (T, 1)
        against offsets shaped (N,)).
    l_x, l_y : offsets in the leader's frame, m, shaped (..., N).
    phi_last : heading offset theta_f - theta_l (rad) held from before, used where the
        virtual robot stands still; 0 if it never moved.
    l_dot, l_ddot : optional ``(lx, ly)`` first and second time derivatives of time-varying
        offsets (m/s, m/s^2); zero when omitted.
    time_axis : if given, the axis of the inputs that is time, in increasing order: a
        standing-still entry then holds the heading offset of the latest earlier moving
        entry along that axis (and ``phi_last`` before the first).  Without it the hold is
        elementwise.

    Direction (k of eq. 8): each virtual robot faces the way the virtual leader faces.  It
    drives forward (v_f > 0) when its velocity points ahead of the leader's heading
    (q_x >= 0) and backward (v_f < 0, k = 1) when it points behind, so that its heading stays
    continuous when the leader reverses.  Where the speed is zero, v_f = 0 and omega_f =
    omega_l; the heading is the limit of the moving heading where the virtual robot is
    accelerating through rest (the direction of qdot), and otherwise theta_l + phi_last, the
    offset held from the last moment it was defined.  Never NaN.
    """
    l_x = np.asarray(l_x, dtype=float)
    l_y = np.asarray(l_y, dtype=float)
    v, w = leader.v, leader.omega
    lxd, lyd = (0.0, 0.0) if l_dot is None else l_dot
    lxdd, lydd = (0.0, 0.0) if l_ddot is None else l_ddot
    # Eq. (4): position.
    c, s = np.cos(leader.theta), np.sin(leader.theta)
    x = leader.x + c * l_x - s * l_y
    y = leader.y + s * l_x + c * l_y
    # Eq. (5) in the leader's frame, and its time derivative.
    qx = v - w * l_y + lxd
    qy = w * l_x + lyd
    qx_dot = leader.v_dot - leader.omega_dot * l_y - w * lyd + lxdd
    qy_dot = leader.omega_dot * l_x + w * lxd + lydd
    speed2 = qx * qx + qy * qy
    speed = np.sqrt(speed2)
    moving = speed > SPEED_EPS
    # Eqs. (6) and (8): signed speed and heading offset in [-pi/2, pi/2].  Where the robot is
    # momentarily at rest but accelerating (qdot != 0, e.g. starting from rest), its heading is
    # the limit of the moving one: the direction of qdot (phi(-q) = phi(q), so the limit is
    # the same whether it starts or stops).  Otherwise the last heading offset is held.
    sign = np.where(qx >= 0.0, 1.0, -1.0)
    phi = np.arctan2(sign * qy, sign * qx)
    limit = ~moving & (np.hypot(qx_dot, qy_dot) > SPEED_EPS)
    sign_d = np.where(qx_dot >= 0.0, 1.0, -1.0)
    phi = np.where(limit, np.arctan2(sign_d * qy_dot, sign_d * qx_dot), phi)
    defined = moving | limit
    if time_axis is None:
        phi = np.where(defined, phi, phi_last)
    else:
        held = np.expand_dims(phi_last, time_axis) if np.ndim(phi_last) else phi_last
        full = np.broadcast_shapes(phi.shape, np.shape(held))
        phi = hold_last(np.broadcast_to(phi, full), np.broadcast_to(defined, full), phi_last,
                        axis=time_axis)
    # Eq. (7), exact general form.
    safe = np.where(moving, speed2, 1.0)
    omega_f = np.where(moving, w + (qx * qy_dot - qy * qx_dot) / safe, w)
    v_f = np.where(moving, sign * speed, 0.0)
    theta = leader.theta + phi
    return VirtualRobots(x, y, theta, v_f, omega_f, phi, moving)
