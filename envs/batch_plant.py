"""N simulated VLLSA-legs on one :class:`mujoco.batch.Batch`: the batch twin of :class:`~vllsa_gym.envs.plant.LegPlant`.

Same per-tick arithmetic as :meth:`LegPlant.tick`, on arrays of shape (N,):
the motor torques are saturated (:class:`~vllsa_gym.joint_motor.JointMotor`),
the slider drive (:class:`~vllsa_gym.slider.SliderDrive`, vectorised) advances
toward its target at the current spring deflection, the knee spring torque
τ_knee = τ(q, x)/i goes into ``qfrc_applied`` and every simulation takes
``substeps`` MuJoCo steps on the batch's thread pool.  The results equal N
``LegPlant`` objects bit for bit (same ufuncs, same order of operations; MuJoCo's
batch is bit-identical to one ``MjData`` per simulation).

The batch does not expose ``MjData.contact``; the foot-floor and obstacle
contacts that :meth:`LegPlant.foot_in_contact` and
:meth:`LegPlant.touches_obstacle` read from it come from two ``contact``
sensors (``data="found"``) added to a copy of the model.  Sensors do not act
on the dynamics.

Rows can be stepped selectively (``ids``), and the whole state of rows can be
saved (:meth:`BatchLegPlant.save_rows`) and put back into the same rows of
another plant (:meth:`BatchLegPlant.load_rows`), which the vector env uses to
settle its resets apart from the running episodes.
"""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np

from vllsa_gym.actuator import torque_unchecked
from vllsa_gym.envs.models import BOOM_PIVOT_HEIGHT, BOOM_RADIUS, ModelIndices, load_spec, quiet_empty_prefix
from vllsa_gym.envs.plant import INSTABILITY_WARNINGS
from vllsa_gym.joint_motor import EnergyMeter, JointMotor
from vllsa_gym.kinematics import foot_position
from vllsa_gym.params import RobotParams
from vllsa_gym.slider import SliderDrive

FOOT_FLOOR_SENSOR = "vector_foot_floor"
"""Name of the added contact sensor: number of foot-floor contacts (0 or 1, ``num=1``)."""
OBSTACLE_SENSOR = "vector_obstacle"
"""Name of the added contact sensor: number of contacts of the obstacle with anything (boom only)."""
_CONTACT_FOUND = 1  # contact sensor dataspec bit: "found" (number of matching contacts)
_CONTACT_REDUCE_NONE = 0  # contact sensor reduce: none
_CONTACT_NUM = 1  # contact sensor: report at most this many matches (we only need "any")
_UNSTABLE = [int(w) for w, _ in INSTABILITY_WARNINGS]  # warning codes of a diverging state
_WARN_NUMBER = 1  # column of Batch.warning holding the warning count (the other is lastinfo)
_SLIDER_FIELDS = ("x", "v", "force_limit", "direction")  # SliderState arrays
_OUTPUTS = ("hip_height", "foot_height", "foot_in_contact", "touches_obstacle")  # copied-out batch outputs


def batch_model(mount: str, knee_range: tuple[float, float] | None = None) -> mujoco.MjModel:
    """The model of ``mount`` ("inplace" or "boom") with the two contact sensors added at the end.

    Everything else (bodies, joints, indices, options, the knee range [rad]) is that of
    :func:`vllsa_gym.envs.models.load_model`, so :class:`ModelIndices` agree.
    """
    spec = load_spec(mount, knee_range=knee_range)
    geom = mujoco.mjtObj.mjOBJ_GEOM
    intprm = [_CONTACT_FOUND, _CONTACT_REDUCE_NONE, _CONTACT_NUM]
    spec.add_sensor(name=FOOT_FLOOR_SENSOR, type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=geom, objname="foot",
                    reftype=geom, refname="floor", intprm=intprm)
    if mount == "boom":
        spec.add_sensor(name=OBSTACLE_SENSOR, type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=geom, objname="obstacle",
                        intprm=intprm)
    with quiet_empty_prefix():
        return spec.compile()


class BatchLegPlant:
    """N VLLSA-legs on one mount, stepped one control tick at a time (arrays of shape (N,), SI units).

    Args:
        mount: ``"inplace"`` or ``"boom"``.
        n: number of simulations N (≥ 1).
        params: robot parameters (spring, slider, motors, the knee's range), shared by all rows.
        vllsa_connected: False disconnects the spring from the knee (dMD).
        substeps: MuJoCo steps per control tick (that of the single plant).
        control_dt: control period [s].
        nthread: threads of the batch (0: all CPUs).
    """

    def __init__(self, mount: str, n: int, params: RobotParams, vllsa_connected: bool, substeps: int,
                 control_dt: float, nthread: int = 0):
        self.model = batch_model(mount, params.leg.knee_range)
        self.idx = ModelIndices.from_model(self.model)
        self.n = int(n)
        self.params = params
        self.vllsa_connected = bool(vllsa_connected)
        self.substeps = int(substeps)
        self.control_dt = float(control_dt)
        self.batch = mujoco.batch.Batch(self.model, self.n, nthread)
        b = self.batch
        self.qpos, self.qvel = b.bind("qpos"), b.bind("qvel")
        self.ctrl, self.qfrc_applied = b.bind("ctrl"), b.bind("qfrc_applied")
        self._site_xpos, self._sensordata = b.bind("site_xpos"), b.bind("sensordata")
        self._foot_floor_adr = int(self.model.sensor(FOOT_FLOOR_SENSOR).adr[0])
        self._obstacle_adr = int(self.model.sensor(OBSTACLE_SENSOR).adr[0]) if mount == "boom" else None
        self.hip_motor = JointMotor(params.hip_motor)
        self.knee_motor = JointMotor(params.knee_motor)
        self.slider = SliderDrive(params.spring, params.slider, np.full(self.n, params.slider.x_HS))
        self.hip_meter, self.knee_meter = EnergyMeter((self.n,)), EnergyMeter((self.n,))
        self.foot_radius = float(self.model.geom_size[self.idx.foot_geom, 0])
        spring = params.spring
        self._theta0, self._i, self._q_max = spring.theta0, spring.i, spring.q_max
        self.tau_motor = np.zeros((self.n, 2))
        self.tau_vllsa = np.zeros(self.n)
        self.power = np.zeros((self.n, 3))
        self.sim_error = np.full(self.n, "", dtype=object)
        # privileged quantities after the last call on each row (copied out of the batch's outputs)
        self.hip_height = np.zeros(self.n)
        """Height of the hip axis above the floor [m]."""
        self.foot_height = np.zeros(self.n)
        """Height of the foot's lowest point above the floor [m]."""
        self.foot_in_contact = np.zeros(self.n, dtype=bool)
        """Whether the foot touches the floor."""
        self.touches_obstacle = np.zeros(self.n, dtype=bool)
        """Whether any part of the leg touches the obstacle (always False in-place)."""

    # -- state ------------------------------------------------------------
    def reset(self, slider_x, theta_H=None, theta_K=None) -> None:
        """Every row at rest with the slider at ``slider_x`` [m] (as :meth:`LegPlant.reset`, per row).

        Without joint angles the home keyframe; with them (arrays (N,) [rad]) the
        leg takes that pose and the mount is placed so that the foot's lowest
        point touches the floor (rail height, or boom pitch).
        """
        i = self.idx
        self.batch.reset(keyframe=i.home_key, stage=mujoco.mjtStage.mjSTAGE_NONE)
        if theta_H is not None and theta_K is not None:
            self.qpos[:, i.hip_qpos], self.qpos[:, i.knee_qpos] = theta_H, theta_K
            _, depth = foot_position(np.asarray(theta_H, dtype=float), np.asarray(theta_K, dtype=float),
                                     self.params.leg.L_T, self.params.leg.L_S)
            hip_height = depth + self.foot_radius
            if i.rail_qpos is not None:
                self.qpos[:, i.rail_qpos] = hip_height
            if i.pitch_qpos is not None:
                self.qpos[:, i.pitch_qpos] = np.arcsin((hip_height - BOOM_PIVOT_HEIGHT) / BOOM_RADIUS)
        self.batch.forward()
        self.slider.reset(np.broadcast_to(np.asarray(slider_x, dtype=float), (self.n,)))
        self.hip_meter.reset()
        self.knee_meter.reset()
        self.tau_motor[:] = 0.0
        self.tau_vllsa = self.spring_knee_torque()
        self.power = np.zeros((self.n, 3))
        self.power[:, 2] = self.slider.power
        self.sim_error[:] = ""
        self._refresh(None)

    def deflection(self) -> np.ndarray:
        """Spring deflection q = (θ_K − θ0)/i, clamped to [0, q_max] [rad], (N,)."""
        q = (self.qpos[:, self.idx.knee_qpos] - self._theta0) / self._i
        return np.minimum(np.maximum(q, 0.0), self._q_max)

    def spring_knee_torque(self) -> np.ndarray:
        """The VLLSA's torque on the knee now, τ(q, x)/i [N·m], (N,) (0 when disconnected)."""
        if not self.vllsa_connected:
            return np.zeros(self.n)
        return torque_unchecked(self.params.spring, self.deflection(), self.slider.state.x) / self._i

    def sensors(self) -> tuple[np.ndarray, ...]:
        """(θ_H, θ_K [rad], θ̇_H, θ̇_K [rad/s], slider x [m], hip and knee currents [A]), each (N,)."""
        i = self.idx
        return (self.qpos[:, i.hip_qpos].copy(), self.qpos[:, i.knee_qpos].copy(),
                self.qvel[:, i.hip_qvel].copy(), self.qvel[:, i.knee_qvel].copy(), self.slider.state.x.copy(),
                self.hip_motor.current(self.tau_motor[:, 0]), self.knee_motor.current(self.tau_motor[:, 1]))

    @property
    def energy(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Electrical energy since reset of the hip, knee and stiffness motors [J], each (N,)."""
        return self.hip_meter.energy, self.knee_meter.energy, self.slider.energy

    def _refresh(self, ids) -> None:
        """Copy the privileged quantities of rows ``ids`` (None: all) out of the batch's outputs."""
        i, rows = self.idx, (slice(None) if ids is None else ids)
        self.hip_height[rows] = self._site_xpos[rows, i.hip_site, 2]
        self.foot_height[rows] = self._site_xpos[rows, i.foot_site, 2] - self.foot_radius
        self.foot_in_contact[rows] = self._sensordata[rows, self._foot_floor_adr] > 0
        if self._obstacle_adr is not None:
            self.touches_obstacle[rows] = self._sensordata[rows, self._obstacle_adr] > 0

    # -- the tick ---------------------------------------------------------
    def tick(self, tau_hip: np.ndarray, tau_knee: np.ndarray, slider_target: np.ndarray, ids=None) -> None:
        """Advance one control tick with torque commands [N·m] and slider targets [m], each (N,).

        Only the rows ``ids`` (an int array; None: all) take the physics step;
        the actuator arithmetic runs on every row (its results in the other
        rows are to be discarded by the caller).  Sets :attr:`sim_error` of a
        stepped row on a non-finite state or MuJoCo's bad-qacc warning, as
        :meth:`LegPlant.tick`.
        """
        i = self.idx
        tau_hip = self.hip_motor.saturate(tau_hip)
        tau_knee = self.knee_motor.saturate(tau_knee)
        self.slider.step(self.control_dt, slider_target, self.deflection())
        self.tau_vllsa = self.spring_knee_torque()
        self.qfrc_applied[:, i.knee_qvel] = self.tau_vllsa
        self.ctrl[:, i.hip_actuator] = tau_hip
        self.ctrl[:, i.knee_actuator] = tau_knee
        self.batch.step(ids, nstep=self.substeps)
        self.tau_motor[:, 0] = tau_hip
        self.tau_motor[:, 1] = tau_knee
        rows = slice(None) if ids is None else ids
        finite = np.isfinite(self.qpos[rows]).all(axis=1) & np.isfinite(self.qvel[rows]).all(axis=1)
        if not finite.all() or self.batch.warning[rows][:, _UNSTABLE, _WARN_NUMBER].any():
            self._flag_errors(ids, finite)
        p_hip = self.hip_motor.electrical_power(tau_hip, self.qvel[:, i.hip_qvel])
        p_knee = self.knee_motor.electrical_power(tau_knee, self.qvel[:, i.knee_qvel])
        self.hip_meter.add(p_hip, self.control_dt)
        self.knee_meter.add(p_knee, self.control_dt)
        self.power[:, 0], self.power[:, 1], self.power[:, 2] = p_hip, p_knee, self.slider.power
        self._refresh(ids)

    def _flag_errors(self, ids, finite: np.ndarray) -> None:
        rows = np.arange(self.n) if ids is None else np.asarray(ids)
        counts = self.batch.warning[rows][:, _UNSTABLE, _WARN_NUMBER]
        for k, row in enumerate(rows):
            if self.sim_error[row]:
                continue
            if not finite[k]:
                self.sim_error[row] = "non-finite state"
            elif counts[k].any():
                first = int(np.flatnonzero(counts[k])[0])
                self.sim_error[row] = f"unstable simulation ({INSTABILITY_WARNINGS[first][1]})"

    # -- saving and copying rows --------------------------------------------
    def save_rows(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """Copies of everything that makes the future of ``rows`` (int array): MuJoCo state, slider,
        meters, outputs; each value has shape (len(rows), ...)."""
        s = self.slider
        snap = {"state": self.batch.state[rows].copy(),
                "slider_power": np.broadcast_to(s.power, (self.n,))[rows].copy(), "slider_speed": s.speed[rows].copy(),
                "tau_motor": self.tau_motor[rows].copy(), "tau_vllsa": np.broadcast_to(self.tau_vllsa, (self.n,))[rows].copy(),
                "power": self.power[rows].copy(), "sim_error": self.sim_error[rows].copy()}
        for name in _SLIDER_FIELDS:
            snap[f"slider_{name}"] = getattr(s.state, name)[rows].copy()
        for name, meter in self._meters():
            last = meter.last_power
            if last is None:
                raise NotImplementedError("saving rows whose energy meters never ran (settle_time=0) is not "
                                          "supported; valid: settle_time >= one control tick")
            snap[f"{name}_energy"] = meter.energy[rows].copy()
            snap[f"{name}_last"] = np.broadcast_to(last, (self.n,))[rows].copy()
        for name in _OUTPUTS:
            snap[name] = getattr(self, name)[rows].copy()
        return snap

    def load_rows(self, rows: np.ndarray, snap: dict[str, np.ndarray]) -> None:
        """Put saved rows (:meth:`save_rows`, values aligned with ``rows``) into ``rows`` (int array)."""
        s = self.slider
        self.batch.reset(rows, keyframe=self.idx.home_key, stage=mujoco.mjtStage.mjSTAGE_NONE)  # clears warnings
        self.batch.state[rows] = snap["state"]
        for name in _SLIDER_FIELDS:
            getattr(s.state, name)[rows] = snap[f"slider_{name}"]
        s.power = np.array(np.broadcast_to(s.power, (self.n,)), dtype=float)  # apart from the meter's memory
        s.power[rows] = snap["slider_power"]
        s.speed[rows] = snap["slider_speed"]
        for name, meter in self._meters():
            meter.energy[rows] = snap[f"{name}_energy"]
            last = meter.last_power
            last = np.array(np.broadcast_to(snap[f"{name}_last"][0] if last is None else last, (self.n,)), dtype=float)
            last[rows] = snap[f"{name}_last"]
            meter.last_power = last
        self.tau_motor[rows] = snap["tau_motor"]
        self.tau_vllsa = np.array(np.broadcast_to(self.tau_vllsa, (self.n,)), dtype=float)
        self.tau_vllsa[rows] = snap["tau_vllsa"]
        self.power[rows] = snap["power"]
        self.sim_error[rows] = snap["sim_error"]
        for name in _OUTPUTS:
            getattr(self, name)[rows] = snap[name]

    def _meters(self):
        return (("hip", self.hip_meter), ("knee", self.knee_meter), ("slider", self.slider.meter))
