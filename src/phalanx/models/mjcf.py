"""The MJCF (MuJoCo XML) of the differential-drive robots of :mod:`phalanx.models.mujoco`."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["mjcf_text", "robot_xml", "actuator_xml"]


def _fmt(*values) -> str:
    """Numbers as MJCF text, exactly (17 significant digits)."""
    return " ".join(f"{float(v):.17g}" for v in values)


def robot_xml(m, i: int, x: float, y: float, theta: float) -> str:
    """The body of robot i at (x, y, theta): chassis, two wheels, caster and skid."""
    r, s, c = m.wheel_radius, m.chassis_size, m.chassis_offset
    height = s - m.ground_clearance
    chassis_z = m.ground_clearance + 0.5 * height - r  # relative to the axle
    rc = m.caster_radius
    x_caster = -(c + 0.5 * s) + rc  # touching the ground, under the rear face
    x_skid = 0.5 * s - c - rc  # under the front face, skid_gap above the ground
    m12 = m.chassis_mass / 12.0  # uniform box's inertia, about the centre of mass
    inertia = (m12 * (s * s + height * height), m12 * (s * s + height * height),
               m12 * 2.0 * s * s)
    chassis_type = 2 if m.collide_robots else 0
    chassis_aff = 3 if m.collide_robots else 1
    yw, mw, hw = 0.5 * m.axle_length, m.wheel_mass, 0.5 * m.wheel_width
    # A wheel: a cylinder's inertia, a sphere's single contact point (a cylinder's two
    # rim contacts scrub when the robot turns), a non-colliding cylinder to look at.
    i_across = mw * (3.0 * r * r + 4.0 * hw * hw) / 12.0  # thin cylinder along y
    wheel = (f'<inertial pos="0 0 0" mass="{_fmt(mw)}" '
             f'diaginertia="{_fmt(i_across, 0.5 * mw * r * r, i_across)}"/>'
             f'<geom type="sphere" size="{_fmt(r)}" mass="0" contype="0" conaffinity="1" '
             f'friction="{_fmt(m.friction, 0.005, 0.0001)}"/>'
             f'<geom type="cylinder" size="{_fmt(r, hw)}" zaxis="0 1 0" mass="0" '
             f'contype="0" conaffinity="0" group="1"/>')
    frictionless = 'contype="0" conaffinity="1" condim="1" priority="1" mass="0"'
    return (
        f'<body name="robot{i}" pos="{_fmt(x, y, r)}" '
        f'quat="{_fmt(math.cos(0.5 * theta), 0, 0, math.sin(0.5 * theta))}">'
        f'<freejoint name="root{i}"/>'
        f'<inertial pos="{_fmt(-c, 0, m.com_height - r)}" '
        f'mass="{_fmt(m.chassis_mass)}" diaginertia="{_fmt(*inertia)}"/>'
        f'<geom name="chassis{i}" type="box" '
        f'size="{_fmt(0.5 * s, 0.5 * s, 0.5 * height)}" pos="{_fmt(-c, 0, chassis_z)}" '
        f'mass="0" contype="{chassis_type}" conaffinity="{chassis_aff}"/>'
        f'<geom name="caster{i}" type="sphere" size="{_fmt(rc)}" '
        f'pos="{_fmt(x_caster, 0, rc - r)}" {frictionless}/>'
        f'<geom name="skid{i}" type="sphere" size="{_fmt(rc)}" '
        f'pos="{_fmt(x_skid, 0, rc + m.skid_gap - r)}" {frictionless}/>'
        f'<body name="wheel_right{i}" pos="{_fmt(0, -yw, 0)}">'
        f'<joint name="right{i}" type="hinge" axis="0 1 0"/>{wheel}</body>'
        f'<body name="wheel_left{i}" pos="{_fmt(0, yw, 0)}">'
        f'<joint name="left{i}" type="hinge" axis="0 1 0"/>{wheel}</body>'
        f'</body>')

def actuator_xml(m, i: int) -> str:
    """The two wheel velocity actuators of robot i, with their speed and torque limits."""
    limit = ""
    if math.isfinite(m.torque_max):
        limit = (f' forcelimited="true" '
                 f'forcerange="{_fmt(-m.torque_max, m.torque_max)}"')
    ctrl = ""
    if math.isfinite(m.wheel_speed_max):
        ctrl = (f' ctrllimited="true" '
                f'ctrlrange="{_fmt(-m.wheel_speed_max, m.wheel_speed_max)}"')
    return "".join(f'<velocity name="{side}{i}" joint="{side}{i}" kv="{_fmt(m.kv)}"'
                   f'{ctrl}{limit}/>' for side in ("right", "left"))

def mjcf_text(m, x, y, theta) -> str:
    """The MJCF (MuJoCo XML) of robots ``m`` (a MujocoDiffDrive) at the poses (x, y, theta),
    flat arrays: per robot a chassis box, two wheels on velocity actuators and a caster."""
    x, y, theta = (np.ravel(a) for a in (x, y, theta))
    robots = "".join(robot_xml(m, i, *p) for i, p in enumerate(zip(x, y, theta,
                                                                       strict=True)))
    actuators = "".join(actuator_xml(m, i) for i in range(len(x)))
    return (
        '<mujoco model="phalanx">'
        '<compiler angle="radian" autolimits="true"/>'
        f'<option timestep="{_fmt(m.timestep)}" integrator="implicitfast"/>'
        f'<default><geom solref="{_fmt(m.contact_timeconst, 1)}"/></default>'
        '<worldbody>'
        f'<geom name="ground" type="plane" size="0 0 1" contype="1" conaffinity="0" '
        f'friction="{_fmt(m.friction, 0.005, 0.0001)}"/>'
        f'{robots}</worldbody>'
        f'<actuator>{actuators}</actuator>'
        '</mujoco>')
