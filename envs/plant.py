"""The simulated VLLSA-leg as its controller sees it: torques and a slider target in, sensors out.

:class:`LegPlant` is the robot: MuJoCo for the rigid bodies and contacts, the
calibrated VLLSA (eq. 1, through the gear set) as a torque on the knee dof, the
slider drive of :mod:`vllsa_gym.slider`, and the joint motors' saturation and
electrical power.  The gymnasium environments and the simulated CAN node both
step it one control tick at a time; neither runs controller code inside it.

Per tick of ``control_dt`` [s]: the motor torques are clipped to the drives'
torque–speed envelope at the tick's starting joint speeds (:mod:`vllsa_gym.joint_motor`), the slider
advances toward its target at the current spring deflection, then the knee
spring torque τ_knee = τ(q, x)/i with q = (θ_K − θ0)/i is applied through
``qfrc_applied`` and MuJoCo takes ``substeps`` physics steps (zero-order hold
of torques and spring torque within the tick: the spring's time constant is
two orders of magnitude above 1 ms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from vllsa_gym.actuator import torque_unchecked
from vllsa_gym.envs.models import BOOM_PIVOT_HEIGHT, BOOM_RADIUS, ModelIndices, load_model
from vllsa_gym.envs.plant_params import PlantParams
from vllsa_gym.joint_motor import EnergyMeter, JointMotor
from vllsa_gym.kinematics import foot_position
from vllsa_gym.params import RobotParams
from vllsa_gym.slider import SliderDrive



INSTABILITY_WARNINGS = (
    (mujoco.mjtWarning.mjWARN_BADQACC, "bad qacc"),
    (mujoco.mjtWarning.mjWARN_BADQVEL, "bad qvel"),
    (mujoco.mjtWarning.mjWARN_BADQPOS, "bad qpos"),
)
"""MuJoCo's warnings that it met a diverging state (and reset it)."""
SIM_ERRORS = ("", "non-finite state", *(f"unstable simulation ({what})" for _, what in INSTABILITY_WARNINGS))
""":attr:`LegPlant.sim_error`'s texts by code ("" for none)."""
STATE_FIELDS = ("tau_motor_hip", "tau_motor_knee", "tau_vllsa", "power_hip", "power_knee", "sim_error")
"""Slots of :attr:`LegPlant.state` (float64): the applied motor torques and the spring's knee torque [N·m],
the joint motors' electrical power [W], the sim error's code in :data:`SIM_ERRORS`.  (The slider drive and
the energy meters keep their own state.)  The C kernel keeps the same slots."""
_TAU_HIP, _TAU_KNEE, _TAU_VLLSA, _POWER_HIP, _POWER_KNEE, _SIM_ERROR = range(len(STATE_FIELDS))


@dataclass
class Sensors:
    """What the robot measures after a tick (SI units)."""

    theta_H: float
    """Hip angle θ_H [rad] (encoder)."""
    theta_K: float
    """Knee angle θ_K [rad] (encoder)."""
    dtheta_H: float
    """Hip rate [rad/s]."""
    dtheta_K: float
    """Knee rate [rad/s]."""
    slider_x: float
    """Slider position x [m] (stiffness-motor encoder)."""
    current_hip: float
    """Hip motor current [A]."""
    current_knee: float
    """Knee motor current [A]."""

    def values(self) -> tuple[float, ...]:
        """The fields in their order (a delay line's sample)."""
        return (self.theta_H, self.theta_K, self.dtheta_H, self.dtheta_K, self.slider_x, self.current_hip,
                self.current_knee)


SENSOR_COUNT = 7
"""Number of :class:`Sensors` fields."""


class LegPlant:
    """The VLLSA-leg on a mount, stepped one control tick at a time.

    Args:
        mount: ``"inplace"`` (vertical rail) or ``"boom"``.
        params: robot parameters (spring, slider, motors).
        vllsa_connected: False disconnects the spring from the knee (dMD).
        control_dt: control period [s]; a whole number of physics steps.
        obstacle_height: the boom's obstacle height [m] (default the paper's 0.24 m; boom only).
        knee_side: the boom's mount, ``"trailing"`` (default) or ``"leading"`` (:func:`load_model`; boom only).
        plant_params: named plant constants to apply on top of ``params`` and the compiled model (a fit of
            ``vllsa sysid``, :mod:`vllsa_gym.envs.plant_params`); None: ``params`` and the MJCF as they are.

    The knee's mechanical stop is ``params.leg``'s θ_K range (Table I: 50°-110°).
    """

    def __init__(self, mount: str = "inplace", params: RobotParams | None = None, vllsa_connected: bool = True,
                 control_dt: float = 1e-3, obstacle_height: float | None = None,
                 plant_params: PlantParams | None = None, knee_side: str | None = None):
        self.params = params if params is not None else RobotParams()
        if plant_params is not None:
            self.params = plant_params.robot(self.params)
        self.mount = mount
        self.model = load_model(mount, knee_range=self.params.leg.knee_range, obstacle_height=obstacle_height,
                                knee_side=knee_side)
        if plant_params is not None:
            plant_params.apply_model(self.model)
        self.data = mujoco.MjData(self.model)
        self.idx = ModelIndices.from_model(self.model)
        ratio = control_dt / self.model.opt.timestep
        self.substeps = int(round(ratio))
        if self.substeps < 1 or abs(ratio - self.substeps) > 1e-9:
            raise ValueError(f"control_dt={control_dt!r} s is not a whole number of physics steps of "
                             f"{self.model.opt.timestep} s; valid: k·{self.model.opt.timestep} s, k >= 1")
        self.control_dt = control_dt
        self.vllsa_connected = bool(vllsa_connected)
        self.hip_motor = JointMotor(self.params.hip_motor)
        self.knee_motor = JointMotor(self.params.knee_motor)
        self.slider = SliderDrive(self.params.spring, self.params.slider, self.params.slider.x_HS)
        self.hip_meter, self.knee_meter = EnergyMeter(), EnergyMeter()
        self.foot_radius = float(self.model.geom_size[self.idx.foot_geom, 0])
        i, size = self.idx, self.model.geom_size
        self.clearance_points = ((i.hip_site, float(size[i.hip_collision_geom, 0])),
                                 (i.knee_site, float(size[i.thigh_collision_geom, 0])),
                                 (i.foot_site, self.foot_radius))
        """(site, half-thickness [m]) of the leg's hip, knee and foot: the hip box's half-depth, the thigh
        capsule's radius, the foot sphere's radius; the leg's collision shapes lie within these of the
        hip-knee-foot chain along the direction of travel (:meth:`beyond_obstacle`)."""
        spring = self.params.spring
        self.theta0, self.ratio, self.q_max = self.params.leg.flexion(spring.theta0), spring.i, spring.q_max
        """The nominal spring's knee geometry of the deflection: θ0 as a flexion [rad] (the knee reading), i [-],
        q_max [rad]."""
        self.state = np.zeros(len(STATE_FIELDS))
        self._unstable = [int(w) for w, _ in INSTABILITY_WARNINGS]
        self._bind_views()

    _VIEWS = ("_qpos", "_qvel", "_warnings")

    def _bind_views(self) -> None:
        """Live views of MjData's arrays, taken once (each attribute access builds a new view)."""
        self._qpos, self._qvel = self.data.qpos, self.data.qvel
        self._warnings = self.data.warning.number

    def __getstate__(self) -> dict:
        # a copy or pickle keeps the data, not views of this plant's data
        return {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()

    # -- state ------------------------------------------------------------
    def reset(self, slider_x: float, theta_H: float | None = None, theta_K: float | None = None) -> Sensors:
        """Reset at rest with the slider at ``slider_x`` [m].

        Without joint angles the model's home keyframe is used; with them the
        leg takes that pose [rad] and the mount is placed so that the foot's
        lowest point touches the floor (rail height, or boom pitch).
        """
        d, i = self.data, self.idx
        mujoco.mj_resetDataKeyframe(self.model, d, i.home_key)
        if theta_H is not None and theta_K is not None:
            d.qpos[i.hip_qpos], d.qpos[i.knee_qpos] = theta_H, theta_K
            _, depth = foot_position(theta_H, theta_K, self.params.leg.L_T, self.params.leg.L_S)
            hip_height = depth + self.foot_radius
            if i.rail_qpos is not None:
                d.qpos[i.rail_qpos] = hip_height
            if i.pitch_qpos is not None:
                d.qpos[i.pitch_qpos] = math.asin((hip_height - BOOM_PIVOT_HEIGHT) / BOOM_RADIUS)
        mujoco.mj_forward(self.model, d)
        self.slider.reset(slider_x)
        self.hip_meter.reset()
        self.knee_meter.reset()
        self.state[:] = 0.0
        self.state[_TAU_VLLSA] = self.spring_knee_torque()
        return self.sensors()

    def place(self, slider_x: float, theta_H: float, theta_K: float, dtheta_H: float, dtheta_K: float,
              lift: float, rail_velocity: float = 0.0) -> Sensors:
        """Put the in-place leg at joint angles [rad] and rates [rad/s] with its foot ``lift`` [m] above the
        floor, the rail moving up at ``rail_velocity`` [m/s] and the slider at rest at ``slider_x`` [m] (a
        flight state read from a log).

        Raises:
            ValueError: on a mount without a rail (the boom's arc state is not set here).
        """
        i = self.idx
        if i.rail_qpos is None:
            raise ValueError(f"place() on mount {self.mount!r} is not valid; valid: 'inplace'")
        self.reset(slider_x, theta_H, theta_K)
        d = self.data
        d.qpos[i.rail_qpos] += lift
        d.qvel[i.rail_qvel], d.qvel[i.hip_qvel], d.qvel[i.knee_qvel] = rail_velocity, dtheta_H, dtheta_K
        mujoco.mj_forward(self.model, d)
        self.state[_TAU_VLLSA] = self.spring_knee_torque()
        return self.sensors()

    def bind_state(self, view: np.ndarray) -> None:
        """Keep the state in ``view`` (float64, :data:`STATE_FIELDS` long) from now on, e.g. a block of
        the C kernel's state array; the current state is copied into it once."""
        view[:] = self.state
        self.state = view

    @property
    def tau_motor(self) -> tuple[float, float]:
        """The hip and knee motor torques applied in the last tick [N·m] (within the drives' envelope)."""
        return float(self.state[_TAU_HIP]), float(self.state[_TAU_KNEE])

    @property
    def tau_vllsa(self) -> float:
        """The spring's torque on the knee in the last tick [N·m]."""
        return float(self.state[_TAU_VLLSA])

    @property
    def power(self) -> tuple[float, float, float]:
        """Electrical power of the hip, knee and stiffness motors in the last tick [W]."""
        return float(self.state[_POWER_HIP]), float(self.state[_POWER_KNEE]), float(self.slider.power)

    @property
    def sim_error(self) -> str:
        """Why the simulation failed ("" while it has not): the episode must end."""
        return SIM_ERRORS[int(self.state[_SIM_ERROR])]

    def deflection(self) -> float:
        """Spring deflection q = (flexion − (θ0 + c))/i, clamped to [0, q_max] [rad]."""
        q = (float(self._qpos[self.idx.knee_qpos]) - self.theta0) / self.ratio
        return 0.0 if q < 0.0 else self.q_max if q > self.q_max else q

    def spring_knee_torque(self) -> float:
        """The VLLSA's torque on the knee now, τ(q, x)/i [N·m] (0 when disconnected)."""
        if not self.vllsa_connected:
            return 0.0
        return float(torque_unchecked(self.params.spring, self.deflection(), float(self.slider.state.x))) / self.ratio

    def sensors(self) -> Sensors:
        """The measured signals after the last tick."""
        qpos, qvel, i = self._qpos, self._qvel, self.idx
        return Sensors(
            theta_H=float(qpos[i.hip_qpos]),
            theta_K=float(qpos[i.knee_qpos]),
            dtheta_H=float(qvel[i.hip_qvel]),
            dtheta_K=float(qvel[i.knee_qvel]),
            slider_x=float(self.slider.state.x),
            current_hip=float(self.hip_motor.current(self.tau_motor[0])),
            current_knee=float(self.knee_motor.current(self.tau_motor[1])),
        )

    # -- privileged quantities (simulator only: info, critics, tests) ------
    def hip_height(self) -> float:
        """Height of the hip axis above the floor [m]."""
        return float(self.data.site_xpos[self.idx.hip_site, 2])

    def foot_height(self) -> float:
        """Height of the foot's lowest point above the floor [m]."""
        return float(self.data.site_xpos[self.idx.foot_site, 2]) - self.foot_radius

    def foot_in_contact(self) -> bool:
        """Whether the foot touches the floor."""
        d, i = self.data, self.idx
        for k in range(d.ncon):
            c = d.contact[k]
            if (c.geom1 == i.foot_geom and c.geom2 == i.floor_geom) or (c.geom2 == i.foot_geom and c.geom1 == i.floor_geom):
                return True
        return False

    def touches_obstacle(self) -> bool:
        """Whether any part of the leg touches the obstacle (boom only)."""
        obstacle = self.idx.obstacle_geom
        if obstacle is None:
            return False
        d = self.data
        return any(d.contact[k].geom1 == obstacle or d.contact[k].geom2 == obstacle for k in range(d.ncon))

    def beyond_obstacle(self) -> bool:
        """Whether the whole leg is past the obstacle's far face (boom only; False without an obstacle).

        In the obstacle box's frame (centre c, x axis e_x along the arc, half-depth a) each of the hip, knee
        and foot, less its half-thickness r (:attr:`clearance_points`), must lie beyond the far face:
        (p − c)·e_x − r > a.  The hip alone is not enough: in flight the foot trails it by ~0.1 m.
        """
        g = self.idx.obstacle_geom
        if g is None:
            return False
        d = self.data
        c, e, a = d.geom_xpos[g], d.geom_xmat[g], float(self.model.geom_size[g, 0])
        for site, r in self.clearance_points:
            p = d.site_xpos[site]
            if (p[0] - c[0]) * e[0] + (p[1] - c[1]) * e[3] + (p[2] - c[2]) * e[6] - r <= a:
                return False
        return True

    @property
    def energy(self) -> tuple[float, float, float]:
        """Electrical energy drawn since reset by the hip, knee and stiffness motors [J]."""
        return float(self.hip_meter.energy), float(self.knee_meter.energy), float(self.slider.energy)

    # -- the tick ---------------------------------------------------------
    def tick(self, tau_hip: float, tau_knee: float, slider_target: float) -> Sensors:
        """Advance one control tick with motor torque commands [N·m] and a slider target [m].

        A state that leaves the finite numbers, or MuJoCo's instability
        warning, sets :attr:`sim_error` (the caller ends the episode); the
        state is then left as it was before the failing physics step.
        """
        d, i = self.data, self.idx
        qvel = self._qvel
        # the drives' torque–speed envelope at the joint speeds the tick starts from
        tau_hip = float(self.hip_motor.saturate(float(tau_hip), float(qvel[i.hip_qvel])))
        tau_knee = float(self.knee_motor.saturate(float(tau_knee), float(qvel[i.knee_qvel])))
        self.slider.step(self.control_dt, slider_target, self.deflection())
        tau_vllsa = self.spring_knee_torque()
        d.qfrc_applied[i.knee_qvel] = tau_vllsa
        d.ctrl[i.hip_actuator] = tau_hip
        d.ctrl[i.knee_actuator] = tau_knee
        mujoco.mj_step(self.model, d, nstep=self.substeps)
        st = self.state
        if not math.isfinite(sum(self._qpos.tolist()) + sum(qvel.tolist())):  # a few dofs: plain floats are fastest
            st[_SIM_ERROR] = 1
        else:
            warnings = self._warnings.tolist()
            for k, code in enumerate(self._unstable):
                if warnings[code]:  # MuJoCo has reset the state: the episode must end
                    st[_SIM_ERROR] = 2 + k
                    break
        w_hip, w_knee = float(qvel[i.hip_qvel]), float(qvel[i.knee_qvel])
        p_hip = float(self.hip_motor.electrical_power(tau_hip, w_hip))
        p_knee = float(self.knee_motor.electrical_power(tau_knee, w_knee))
        self.hip_meter.add(p_hip, self.control_dt)
        self.knee_meter.add(p_knee, self.control_dt)
        st[_TAU_HIP:_SIM_ERROR] = (tau_hip, tau_knee, tau_vllsa, p_hip, p_knee)
        return self.sensors()

    def spring_energy(self) -> float:
        """Energy stored in the leaf spring [J]: U = −τ(q, x)·tan(q)/2 (from eq. 1)."""
        q = self.deflection()
        if not self.vllsa_connected or q == 0.0:
            return 0.0
        return -float(torque_unchecked(self.params.spring, q, float(self.slider.state.x))) * math.tan(q) / 2.0
