"""Physics plant: differential-drive robots simulated by MuJoCo (extra ``[physics]``).

Each robot is a rigid body with a free joint (6 degrees of freedom, so it can slip, skid,
pitch and, if driven hard enough, tip over):

* a box **chassis** of side ``chassis_size`` and mass ``chassis_mass`` -- by default the
  FIRA MiroSot 7.5 cm cube (the class of the paper's robots, see
  :data:`phalanx.models.diffdrive.PRESETS`).  Its bottom is ``ground_clearance`` above the
  ground and it is shifted back by ``chassis_offset`` from the axle, so that the centre of
  mass lies between the axle and the caster;
* two **wheels**, cylinders of radius ``wheel_radius``, width ``wheel_width`` and mass
  ``wheel_mass`` on hinge joints, their centres ``axle_length`` apart (wheel radius, axle
  and top wheel speed default to the DiffDrive "mirosot" preset);  each is driven by a
  velocity servo, MuJoCo's ``<velocity kv=...>`` actuator: torque
  ``kv (omega_wheel_cmd - omega_wheel)``, clipped to +-``torque_max``, with the command
  range +-``wheel_speed_max``;
* a frictionless **caster** sphere under the rear of the chassis (the third support point)
  and a frictionless anti-tip **skid** sphere under the front, ``skid_gap`` above the
  ground: it touches only when the robot pitches forward (hard braking);
* one ground plane with Coulomb ``friction`` (wheels on it: rubber on carpet ~ 1).

All N robots (any leading batch dimensions are flattened into one list of robots) live in
one MuJoCo model, advanced with a single ``mj_step`` call of several substeps per control
step.  The robot's reference point -- the pose the controller measures -- is the chassis
body's origin, the midpoint of the axle (the unicycle's point of eq. (1)).

Collisions: bitmask 1 is "the ground", bitmask 2 "a chassis".  The ground has contype 1,
conaffinity 0; wheels, caster and skid contype 0, conaffinity 1: they touch the ground only
(never each other nor another robot).  A chassis has conaffinity 1 (it may touch the
ground, e.g. when tipping) and contype 2 with conaffinity 1 | 2 when ``collide_robots``:
chassis boxes then collide with each other, i.e. robots collide only where their 7.5 cm
bodies actually overlap (the wheels lie inside the chassis footprint).  With
``collide_robots=False`` robots pass through each other -- needed for formations whose
offsets are smaller than a robot, like the paper's (5 cm offsets for 7.5 cm robots).
A robot's own geoms never collide with each other (same body, or parent and child).

Commands: ``(v, omega)`` become wheel speeds ``(v +- omega L/2)/r``, both divided by one
factor where either exceeds ``wheel_speed_max`` (the curvature is kept, as
:meth:`DiffDrive.realised <phalanx.models.diffdrive.DiffDrive.realised>`), zero for
``stuck`` robots (the servo then brakes the wheels), and held over the step.

Time: MuJoCo steps by ``timestep``; ``step(dt)`` runs ``round((t_requested - t_mujoco) /
timestep)`` substeps, where t_requested is the sum of all dt so far -- so a dt that is not a
whole multiple of timestep is rounded, and the rounding never accumulates (the physics clock
stays within timestep/2 of the requested one).

The state dict holds ``x, y, theta, v, omega`` (arrays shaped like the x given to init) and
the simulation under the private key ``"_mujoco"`` (a :class:`MujocoSim`: the MjModel, the
MjData, index arrays).  Every step copies the MjData, so states are values: stepping an old
state again is allowed and does not disturb the newer ones.  theta is continuous (unwrapped
across steps); v is the chassis' velocity projected on its heading, omega its yaw rate.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..kinematics import wrap_angle
from .diffdrive import PRESETS, saturate_wheels, wheel_speeds

__all__ = ["MujocoDiffDrive", "MujocoSim", "import_mujoco"]

_MIROSOT = PRESETS["mirosot"]
_INSTALL = "pip install 'phalanx[physics]'"


def import_mujoco():
    """The ``mujoco`` module, or a ValueError telling how to install it."""
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ValueError("model: the MuJoCo physics plant needs the mujoco package; install "
                         f"it with {_INSTALL}") from exc
    return mujoco


@dataclass(frozen=True)
class MujocoSim:
    """The MuJoCo side of a state: model, data, and where each robot lives in them."""

    model: object = field(repr=False)
    data: object = field(repr=False)
    shape: tuple  # shape of the state's arrays (batch dims + N, or () for one robot)
    qpos: np.ndarray  # (M,) start of each robot's free-joint qpos (x y z qw qx qy qz)
    qvel: np.ndarray  # (M,) start of each robot's free-joint dofs (v world, omega local)
    act_right: np.ndarray  # (M,) actuator ids
    act_left: np.ndarray
    t_requested: float  # sum of all dt stepped so far (s)


def _quat_frame(q):
    """Columns of the rotation matrix needed here, from (M, 4) quaternions (w, x, y, z):
    (heading x, heading y, z-row of R, R_zz)."""
    w, x, y, z = q.T
    r00, r10 = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z)
    r20, r21, r22 = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)
    return r00, r10, np.stack([r20, r21, r22], axis=-1), r22


def _fmt(*values) -> str:
    return " ".join(f"{float(v):.17g}" for v in values)


@dataclass(frozen=True)
class MujocoDiffDrive:
    """Differential-drive robots in MuJoCo.  Units: m, kg, s, rad, N m.

    wheel_radius, axle_length (m), wheel_speed_max (rad/s): as the DiffDrive "mirosot"
        preset (axle_length is the distance between the wheels' mid-planes);
    wheel_width (m), wheel_mass (kg) of each wheel;
    chassis_size (m): side of the cubic chassis (its height is chassis_size minus
        ground_clearance, so the robot fits a chassis_size cube); chassis_mass (kg);
    chassis_offset (m): how far the chassis' centre sits behind the axle;
    ground_clearance (m): gap under the chassis; caster_radius (m): rear caster sphere;
    skid_gap (m): the front skid's height above the ground (it catches forward tipping);
    friction: sliding (Coulomb) friction coefficient of wheel on ground (dimensionless);
    kv (N m s/rad): the wheel servos' gain (torque per rad/s of wheel-speed error);
    torque_max (N m): each servo's torque limit (inf: none);
    timestep (s): MuJoCo's step; step(dt) runs about dt/timestep of them;
    collide_robots: whether chassis boxes collide with each other.
    """

    wheel_radius: float = _MIROSOT["wheel_radius"]
    axle_length: float = _MIROSOT["axle_length"]
    wheel_speed_max: float = _MIROSOT["wheel_speed_max"]
    wheel_width: float = 0.005
    wheel_mass: float = 0.02
    chassis_size: float = 0.075
    chassis_mass: float = 0.5
    chassis_offset: float = 0.01
    ground_clearance: float = 0.004
    caster_radius: float = 0.006
    skid_gap: float = 0.002
    friction: float = 1.0
    kv: float = 0.01
    torque_max: float = 0.05
    timestep: float = 0.001
    collide_robots: bool = True

    def __post_init__(self):
        positive = ("wheel_radius", "axle_length", "wheel_width", "wheel_mass",
                    "chassis_size", "chassis_mass", "caster_radius", "friction", "kv",
                    "timestep")
        for name in positive:
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(f"must be a finite number > 0, got {value!r}", name)
            object.__setattr__(self, name, value)
        for name in ("chassis_offset", "ground_clearance", "skid_gap"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0):
                raise ParameterError(f"must be a finite number >= 0, got {value!r}", name)
            object.__setattr__(self, name, value)
        for name in ("wheel_speed_max", "torque_max"):
            value = float(getattr(self, name))
            if not value > 0:
                raise ParameterError(f"must be a number > 0 (or inf), got {value!r}", name)
            object.__setattr__(self, name, value)
        if not isinstance(self.collide_robots, bool | np.bool_):
            raise ParameterError(f"must be true or false, got {self.collide_robots!r}",
                                 "collide_robots")
        object.__setattr__(self, "collide_robots", bool(self.collide_robots))
        half, r = 0.5 * self.chassis_size, self.wheel_radius
        if self.axle_length + self.wheel_width > self.chassis_size:
            raise ParameterError(f"the wheels ({self.axle_length} + {self.wheel_width} m) "
                                 f"must fit the chassis width {self.chassis_size} m",
                                 "axle_length")
        if r + self.chassis_offset > half:
            raise ParameterError(f"the wheels (radius {r} m) must fit the chassis length: "
                                 f"need wheel_radius + chassis_offset <= chassis_size/2 = "
                                 f"{half} m", "chassis_offset")
        if self.ground_clearance >= self.chassis_size:
            raise ParameterError("must be smaller than chassis_size", "ground_clearance")
        if 2.0 * self.caster_radius > self.chassis_size - 2.0 * (r + self.chassis_offset):
            raise ParameterError("the caster must fit between the wheels and the chassis' "
                                 "rear face", "caster_radius")
        if 2.0 * self.caster_radius - self.skid_gap > 2.0 * r + self.ground_clearance:
            raise ParameterError("the skid sphere must fit under the wheel axle",
                                 "skid_gap")

    # -- the model --------------------------------------------------------------------------

    def realised(self, v_cmd, omega_cmd):
        """Wheel-speed commands (omega_R, omega_L), rad/s, after saturation at the wheels."""
        return saturate_wheels(*wheel_speeds(v_cmd, omega_cmd, self.wheel_radius,
                                             self.axle_length), self.wheel_speed_max)

    def _robot_xml(self, i: int, x: float, y: float, theta: float) -> str:
        r, s, c = self.wheel_radius, self.chassis_size, self.chassis_offset
        height = s - self.ground_clearance
        chassis_z = self.ground_clearance + 0.5 * height - r  # relative to the axle
        rc = self.caster_radius
        x_caster = -(c + 0.5 * s) + rc  # under the rear face
        x_skid = c + r + rc if c + r + 2 * rc <= 0.5 * s else 0.5 * s - rc
        x_skid = min(0.5 * s - c - rc + c, x_skid)
        chassis_type = 2 if self.collide_robots else 0
        chassis_aff = 3 if self.collide_robots else 1
        yw = 0.5 * self.axle_length
        wheel = (f'type="cylinder" size="{_fmt(r, 0.5 * self.wheel_width)}" zaxis="0 1 0" '
                 f'mass="{_fmt(self.wheel_mass)}" contype="0" conaffinity="1" '
                 f'friction="{_fmt(self.friction, 0.005, 0.0001)}"')
        frictionless = 'contype="0" conaffinity="1" condim="1" priority="1" mass="0"'
        return (
            f'<body name="robot{i}" pos="{_fmt(x, y, r)}" '
            f'quat="{_fmt(math.cos(0.5 * theta), 0, 0, math.sin(0.5 * theta))}">'
            f'<freejoint name="root{i}"/>'
            f'<geom name="chassis{i}" type="box" '
            f'size="{_fmt(0.5 * s, 0.5 * s, 0.5 * height)}" pos="{_fmt(-c, 0, chassis_z)}" '
            f'mass="{_fmt(self.chassis_mass)}" contype="{chassis_type}" '
            f'conaffinity="{chassis_aff}"/>'
            f'<geom name="caster{i}" type="sphere" size="{_fmt(rc)}" '
            f'pos="{_fmt(x_caster, 0, rc - r)}" {frictionless}/>'
            f'<geom name="skid{i}" type="sphere" size="{_fmt(rc)}" '
            f'pos="{_fmt(x_skid, 0, rc + self.skid_gap - r)}" {frictionless}/>'
            f'<body name="wheel_right{i}" pos="{_fmt(0, -yw, 0)}">'
            f'<joint name="right{i}" type="hinge" axis="0 1 0"/><geom {wheel}/></body>'
            f'<body name="wheel_left{i}" pos="{_fmt(0, yw, 0)}">'
            f'<joint name="left{i}" type="hinge" axis="0 1 0"/><geom {wheel}/></body>'
            f'</body>')

    def _actuator_xml(self, i: int) -> str:
        limit = ""
        if math.isfinite(self.torque_max):
            limit = f' forcelimited="true" forcerange="{_fmt(-self.torque_max, self.torque_max)}"'
        ctrl = ""
        if math.isfinite(self.wheel_speed_max):
            ctrl = (f' ctrllimited="true" '
                    f'ctrlrange="{_fmt(-self.wheel_speed_max, self.wheel_speed_max)}"')
        return "".join(f'<velocity name="{side}{i}" joint="{side}{i}" kv="{_fmt(self.kv)}"'
                       f'{ctrl}{limit}/>' for side in ("right", "left"))

    def mjcf(self, x, y, theta) -> str:
        """The MJCF (MuJoCo XML) of robots at the poses (x, y, theta), flat arrays."""
        x, y, theta = (np.ravel(a) for a in (x, y, theta))
        robots = "".join(self._robot_xml(i, *p) for i, p in enumerate(zip(x, y, theta,
                                                                           strict=True)))
        actuators = "".join(self._actuator_xml(i) for i in range(len(x)))
        return (
            '<mujoco model="phalanx">'
            '<compiler angle="radian" autolimits="true"/>'
            f'<option timestep="{_fmt(self.timestep)}" integrator="implicitfast"/>'
            '<worldbody>'
            f'<geom name="ground" type="plane" size="0 0 1" contype="1" conaffinity="0" '
            f'friction="{_fmt(self.friction, 0.005, 0.0001)}"/>'
            f'{robots}</worldbody>'
            f'<actuator>{actuators}</actuator>'
            '</mujoco>')

    # -- the model interface ----------------------------------------------------------------

    def init(self, x, y, theta) -> dict:
        """Robots at rest at the poses (x, y, theta) (arrays broadcast together)."""
        mujoco = import_mujoco()
        x, y, theta = np.broadcast_arrays(*(np.asarray(a, dtype=float)
                                            for a in (x, y, theta)))
        for name, a in (("x", x), ("y", y), ("theta", theta)):
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name}: expected finite numbers")
        shape = x.shape
        if x.size == 0:
            raise ValueError("x: expected at least one robot")
        model = mujoco.MjModel.from_xml_string(self.mjcf(x, y, theta))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        free = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)
        m = x.size
        sim = MujocoSim(model=model, data=data, shape=shape,
                        qpos=model.jnt_qposadr[free].astype(np.intp),
                        qvel=model.jnt_dofadr[free].astype(np.intp),
                        act_right=np.arange(0, 2 * m, 2), act_left=np.arange(1, 2 * m, 2),
                        t_requested=0.0)
        px, py, yaw, v, w = self._measure(sim)
        th = theta.ravel() + wrap_angle(yaw - theta.ravel())
        return self._state(sim, px, py, th, v, w)

    def step(self, state, v_cmd, omega_cmd, dt, stuck=None) -> dict:
        """Advance by dt (s) with the wheel commands of (v_cmd, omega_cmd) held."""
        mujoco = import_mujoco()
        sim: MujocoSim = state["_mujoco"]
        dt = float(dt)
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f"dt: must be a finite number >= 0 (s), got {dt!r}")
        v = np.broadcast_to(np.asarray(v_cmd, dtype=float), sim.shape).ravel()
        w = np.broadcast_to(np.asarray(omega_cmd, dtype=float), sim.shape).ravel()
        for name, a in (("v_cmd", v), ("omega_cmd", w)):
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name}: expected finite numbers")
        w_right, w_left = self.realised(v, w)
        if stuck is not None:
            stopped = np.broadcast_to(np.asarray(stuck, dtype=bool), sim.shape).ravel()
            w_right, w_left = np.where(stopped, 0.0, w_right), np.where(stopped, 0.0, w_left)
        data = copy.copy(sim.data)
        data.ctrl[sim.act_right] = w_right
        data.ctrl[sim.act_left] = w_left
        t_requested = sim.t_requested + dt
        n_sub = max(0, int(round((t_requested - data.time) / self.timestep)))
        bad = [mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
               mujoco.mjtWarning.mjWARN_BADQVEL]
        before = [data.warning[k].number for k in bad]
        if n_sub:
            mujoco.mj_step(sim.model, data, nstep=n_sub)
        if [data.warning[k].number for k in bad] != before:
            raise RuntimeError("the MuJoCo simulation became unstable (bad accelerations); "
                               "try a smaller timestep or a smaller kv")
        new = MujocoSim(model=sim.model, data=data, shape=sim.shape, qpos=sim.qpos,
                        qvel=sim.qvel, act_right=sim.act_right, act_left=sim.act_left,
                        t_requested=t_requested)
        px, py, yaw, v_now, w_now = self._measure(new)
        # Unwrap: predict theta with the mean yaw rate, then take the yaw nearest to it.
        w_old = np.ravel(state["omega"])
        predicted = np.ravel(state["theta"]) + 0.5 * (w_old + w_now) * n_sub * self.timestep
        th = predicted + wrap_angle(yaw - predicted)
        return self._state(new, px, py, th, v_now, w_now)

    @staticmethod
    def _measure(sim: MujocoSim):
        """Flat (x, y, yaw in (-pi, pi], v, omega) of every chassis."""
        qpos, qvel = sim.data.qpos, sim.data.qvel
        pos = qpos[sim.qpos[:, None] + np.arange(3)]
        quat = qpos[sim.qpos[:, None] + np.arange(3, 7)]
        lin = qvel[sim.qvel[:, None] + np.arange(3)]  # world frame
        ang = qvel[sim.qvel[:, None] + np.arange(3, 6)]  # body frame
        hx, hy, zrow, _ = _quat_frame(quat)
        norm = np.hypot(hx, hy)
        v = (lin[:, 0] * hx + lin[:, 1] * hy) / norm
        omega = np.sum(zrow * ang, axis=-1)  # world z component of the angular velocity
        return pos[:, 0], pos[:, 1], np.arctan2(hy, hx), v, omega

    @staticmethod
    def _state(sim: MujocoSim, x, y, theta, v, omega) -> dict:
        shape = sim.shape
        return {"x": x.reshape(shape), "y": y.reshape(shape), "theta": theta.reshape(shape),
                "v": v.reshape(shape), "omega": omega.reshape(shape), "_mujoco": sim}

    @staticmethod
    def pose(state):
        return state["x"], state["y"], state["theta"]

    @staticmethod
    def velocity(state):
        return state["v"], state["omega"]

    @staticmethod
    def tilt(state):
        """Angle (rad) between each chassis' up axis and the vertical: ~0 while upright."""
        sim: MujocoSim = state["_mujoco"]
        quat = sim.data.qpos[sim.qpos[:, None] + np.arange(3, 7)]
        r22 = _quat_frame(quat)[3]
        return np.arccos(np.clip(r22, -1.0, 1.0)).reshape(sim.shape)
