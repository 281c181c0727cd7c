"""Gymnasium environment ``vllsa_gym/MonopodHop-v0``: the planar monopod with parallel elastic actuation.

The robot of the monopod paper (:mod:`vllsa_gym.monopod`) as a MuJoCo model
(``assets/monopod.xml``, at the scale of ``MonopodParams().physical()``: 10 kg,
l_o = 0.5 m), hopping forward on a floor.  A policy chooses the leg stiffness
k_l, per step, and a Raibert-style controller
(:class:`vllsa_gym.monopod.raibert.RaibertController`) hops the robot, or the
policy drives both motors and the stiffness itself.

## Model

q = [x, y, φ, α, l] are MuJoCo's qpos (slides ``rootx``, ``rootz``, hinges
``pitch``, ``hip``, slide ``leg``), exactly the paper's coordinates, so M(q) and
the gravity/Coriolis forces equal those of :mod:`vllsa_gym.monopod.dynamics`.
The parallel springs and dampers of eq. 1a-b, Q_α = −k_α·(α − α_rest) − b_α·α̇
and Q_l = k_l·(l_o − l) − b_l(k_l)·l̇, are applied through ``qfrc_applied`` at
every physics step (0.5 ms), with the k_l of the current step.  The motors
τ_mot (hip) and f_mot (leg) are MuJoCo force actuators, held over a 1 ms
control tick.  The round foot (radius r_f) rolls on the floor through a
soft contact (μ = 2, 4 ms critically damped): MuJoCo's stand-in for the
paper's rolling-without-slipping stance and plastic touchdown.

## Episode

``reset`` starts the robot in flight: hip at y = (1 + ``drop_height``)·l_o + r_f,
moving forward at the target speed v*, leg at rest length and at the neutral
touchdown angle of the Raibert controller for v*, with uniform noise of
±``reset_noise_scale`` on φ, α, l (in rad and l_o) and on all rates (in
normalised units).  ``reset(options={"initial_state": x})`` starts from a given
state instead (x = [q; q̇], 10 entries, in the paper's normalised units: l_o,
rad, √(g·l_o), 1/√(l_o/g)); ``options={"target_speed": v}`` overrides v*.
The episode ends (``terminated``) on a fall: hip below ``min_hip_height``·l_o,
|φ| > ``max_pitch``, or any contact of the floor with a part other than the
foot; or on a simulation error (``info["sim_error"]``).  It is ``truncated``
after ``max_time`` [s].

## Actions

| ``action_mode`` | space | meaning |
| --- | --- | --- |
| ``"stiffness"`` (default) | ``Box(1, 13, (1,))`` | k_l [m·g/l_o], the paper's grid; the Raibert controller sets τ_mot, f_mot |
| ``"stiffness"``, ``stiffness_levels=n`` | ``Discrete(n)`` | k_l = ``np.linspace(1, 13, n)[a]`` [m·g/l_o] |
| ``"full"`` | ``Box(-1, 1, (3,))`` | [τ_mot/(``torque_scale``·m·g·l_o), f_mot/(``force_scale``·m·g), (k_l − 7)/6 with k_l in m·g/l_o] |

Continuous actions outside the box are clipped; a NaN/inf action, a wrong
shape or a discrete action out of range raises ValueError.  An action holds
for ``decimation`` control ticks of 1 ms.

## Observation (float32, what the robot measures, normalised: m = l_o = g = 1)

| index | quantity | unit |
| --- | --- | --- |
| 0 | φ, torso pitch (IMU) | rad |
| 1 | φ̇ (IMU) | rad/√(l_o/g) |
| 2 | α, hip angle (encoder) | rad |
| 3 | α̇ | rad/√(l_o/g) |
| 4 | l, leg length (encoder) | l_o |
| 5 | l̇ | √(g·l_o) |
| 6 | stance flag from the leg load (:class:`~vllsa_gym.monopod.raibert.LegLoadContact`) | 0/1 |
| 7 | time since the last stance/flight switch | √(l_o/g) |
| 8 | odometry speed v̂ of the last stance (leg kinematics, see the controller) | √(g·l_o) |
| 9 | k_l in use | m·g/l_o |
| 10 | target speed v* | √(g·l_o) |

Privileged simulator state (hip position and height, true centre-of-mass
speed, true foot contact) goes to ``info`` only.

## Reward (each term in ``info`` as ``reward_<name>``)

Per step of duration Δt, with T = √(l_o/g), V = √(g·l_o):

* ``cot`` = −``w_cot`` · E_th/(m·g·l_o), E_th = ∫ uᵀKu dt over the step [J], the
  paper's thermal losses (K of :meth:`MonopodParams.speed_torque_gradient`);
  summed over an episode it is −``w_cot``·CoT·Δx/l_o.
* ``speed`` = −``w_speed`` · ((v̄ − v*)/V)² · Δt/T, v̄ the horizontal speed of
  the centre of mass averaged over the step.
* ``alive`` = ``alive_reward`` · Δt/T on every step that does not end in a fall.

Every term is proportional to Δt (E_th is), so the return does not depend on
``decimation``.  ``info["cot"]`` is the episode's cost of transport so far,
E_th,total/(m·g·Δx) (NaN before the robot has moved forward); ``info["thermal_<phase>_<motor>"]``
(phase ``stance``/``flight`` by the stance flag the controller acted on, motor ``hip``/``leg``) split
E_th,total [J] into its four parts.

## Keyword arguments

| name | default | meaning |
| --- | --- | --- |
| ``action_mode`` | ``"stiffness"`` | ``"stiffness"`` or ``"full"``, see above |
| ``stiffness_levels`` | None | None: continuous k_l; an int n ≥ 2: ``Discrete(n)`` |
| ``target_speed`` | 0.6 | v* [√(g·l_o)]; None: drawn per episode from ``target_speed_range`` |
| ``target_speed_range`` | (0.3, 1.0) | range of v* when ``target_speed=None`` [√(g·l_o)] |
| ``decimation`` | 20 | control ticks (1 ms) per step |
| ``max_time`` | 10.0 | time limit [s] (truncation) |
| ``drop_height`` | 0.1 | foot clearance at reset [l_o] |
| ``reset_noise_scale`` | 0.01 | half-width of the uniform reset noise (normalised units) |
| ``min_hip_height`` | 0.5 | fall: hip below this [l_o] |
| ``max_pitch`` | 1.0 | fall: \\|φ\\| above this [rad] |
| ``w_cot`` | 1.0 | weight of the thermal-loss term |
| ``w_speed`` | 1.0 | weight of the speed-error term |
| ``alive_reward`` | 1.0 | reward per time unit T of not falling |
| ``torque_scale`` | 2.0 | τ_mot at action +1 [m·g·l_o] (``"full"``) |
| ``force_scale`` | 2.0 | f_mot at action +1 [m·g] (``"full"``) |
| ``raibert_gains`` | ``RaibertGains()`` | gains of the controller (``"stiffness"``) |
| ``params`` | ``MonopodParams().physical()`` | the robot, in SI units |
| ``render_mode`` | None | ``"rgb_array"`` (headless: MUJOCO_GL=egl or osmesa) |
| ``width``, ``height`` | 640, 480 | image size of ``rgb_array`` |

## Version history

* v0: first release.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from vllsa_gym.envs.mujoco_attributes import MujocoAttributes
from vllsa_gym.monopod import dynamics as dyn
from vllsa_gym.monopod.params import K_L_MAX, K_L_MIN, MonopodParams
from vllsa_gym.monopod.raibert import LegLoadContact, MonopodMeasurement, RaibertController, RaibertGains

MONOPOD_XML = Path(__file__).resolve().parent / "assets" / "monopod.xml"
"""The MJCF file of the monopod."""

ACTION_MODES = ("stiffness", "full")
"""Valid ``action_mode`` values."""

CONTROL_DT = 1e-3  # control tick [s]
OBS_SIZE = 11
_OBS_BOUND = 1e3  # observations are clipped to ±this (a finite Box for the checkers)
_IX, _IY, _IPHI, _IALPHA, _IL = range(dyn.NQ)  # qpos/qvel indices = the paper's q
_FILE_L0 = 0.5  # l_o the MJCF file is drawn for [m]
_LEG_RANGE = (0.4, 1.2)  # travel of the telescopic leg [l_o]
_INPUT_BOUND = 5.0  # actuator limits [m·g·l_o, m·g] (TrajoptBounds.torque, .force)
_K_MID = 0.5 * (K_L_MIN + K_L_MAX)  # k_l at "full" action 0 [m·g/l_o]
_K_HALF = 0.5 * (K_L_MAX - K_L_MIN)  # k_l per unit "full" action [m·g/l_o]
_MAX_TARGET_SPEED = 2.0  # largest accepted v* [√(g·l_o)]
_ROBOT_BODIES = ("torso", "thigh", "shank")
_INSTABILITY_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                         mujoco.mjtWarning.mjWARN_BADQACC)  # MuJoCo resets the state after these
_STANCE_START_HEIGHT = 1e-6  # a start state with the foot this low counts as stance [l_o]


# ---- the MuJoCo model -------------------------------------------------------------------------
def build_model(params: MonopodParams) -> mujoco.MjModel:
    """Compile ``monopod.xml`` with the masses, inertias, lengths and gravity of ``params`` (SI).

    The file is drawn for ``MonopodParams().physical()``; other parameter sets
    rescale the geometry by l_o/0.5 m.
    """
    if not isinstance(params, MonopodParams):
        raise ValueError(f"params = {params!r}; valid: a vllsa_gym.monopod.MonopodParams (SI units)")
    if not MONOPOD_XML.is_file():
        raise FileNotFoundError(f"MJCF asset {str(MONOPOD_XML)!r} is missing; reinstall vllsa-gym")
    p = params
    spec = mujoco.MjSpec.from_file(str(MONOPOD_XML))
    scale = p.l0 / _FILE_L0
    for body in _ROBOT_BODIES:
        for geom in spec.body(body).geoms:
            geom.size = np.asarray(geom.size) * scale
            if np.all(np.isfinite(geom.fromto)):
                geom.fromto = np.asarray(geom.fromto) * scale
            geom.pos = np.asarray(geom.pos) * scale
    spec.geom("foot").size = [p.r_f, 0.0, 0.0]
    spec.option.gravity = [0.0, 0.0, -p.g]
    for body, mass, inertia, ipos in (("torso", p.m_t, p.Theta_t, 0.0), ("thigh", p.m_1, p.Theta_1, -p.d_1),
                                      ("shank", p.m_f, p.Theta_f, p.d_f)):
        b = spec.body(body)
        b.mass, b.inertia, b.ipos = mass, [inertia] * 3, [0.0, 0.0, ipos]
    spec.body("shank").pos = [0.0, 0.0, -p.l0]
    leg = spec.joint("leg")
    leg.ref, leg.range = p.l0, [_LEG_RANGE[0] * p.l0, _LEG_RANGE[1] * p.l0]
    spec.actuator("hip").ctrlrange = [-_INPUT_BOUND * p.torque_unit, _INPUT_BOUND * p.torque_unit]
    spec.actuator("leg").ctrlrange = [-_INPUT_BOUND * p.force_unit, _INPUT_BOUND * p.force_unit]
    spec.key("home").qpos = [0.0, p.l0 + p.r_f + 0.1 * p.l0, 0.0, 0.0, p.l0]
    return spec.compile()


class MonopodPhysics:
    """The MuJoCo monopod with its parallel springs, stepped one control tick at a time (SI units).

    Named quantities (dm_control style) for the env, the replay and the tests;
    ``q``/``dq`` are the paper's coordinates.
    """

    def __init__(self, params: MonopodParams, control_dt: float = CONTROL_DT):
        self.p = params
        self.model = build_model(params)
        self.data = mujoco.MjData(self.model)
        ratio = control_dt / self.model.opt.timestep
        self.substeps = int(round(ratio))
        if self.substeps < 1 or abs(ratio - self.substeps) > 1e-9:
            raise ValueError(f"control_dt={control_dt!r} s is not a whole number of physics steps of "
                             f"{self.model.opt.timestep} s; valid: k·{self.model.opt.timestep} s, k >= 1")
        self.control_dt = float(control_dt)
        m = self.model
        self.floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self.foot = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "foot")
        self.torso_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self.home_key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
        self._ctrl_low, self._ctrl_high = m.actuator_ctrlrange[:, 0].copy(), m.actuator_ctrlrange[:, 1].copy()
        self._K = np.diag(params.speed_torque_gradient())
        self.reset(np.r_[m.key_qpos[self.home_key], np.zeros(dyn.NQ)])

    def reset(self, x) -> None:
        """Put the robot in the state x = [q; q̇] (SI), at rest otherwise."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.home_key)
        self.data.qpos[:] = x[: dyn.NQ]
        self.data.qvel[:] = x[dyn.NQ :]
        mujoco.mj_forward(self.model, self.data)
        self.u = np.zeros(dyn.NU)
        self.thermal_energy = 0.0
        self.tick_thermal = np.zeros(dyn.NU)
        self.sim_error = ""

    def clip_input(self, u) -> np.ndarray:
        """u = [τ_mot, f_mot] clipped to the actuator limits (±5 m·g·l_o, ±5 m·g)."""
        return np.clip(np.asarray(u, dtype=float), self._ctrl_low, self._ctrl_high)

    def passive_forces(self, k_l: float) -> tuple[float, float]:
        """(Q_α [N·m], Q_l [N]) of the parallel springs and dampers now (eq. 1a-b), at stiffness k_l [N/m]."""
        p, q, dq = self.p, self.data.qpos, self.data.qvel
        q_alpha = -p.k_alpha * (q[_IALPHA] - p.alpha_rest) - p.hip_damping * dq[_IALPHA]
        q_l = k_l * (p.l0 - q[_IL]) - float(p.leg_damping(k_l)) * dq[_IL]
        return q_alpha, q_l

    def tick(self, u, k_l: float) -> None:
        """One control tick with u = [τ_mot, f_mot] [N·m, N] (clipped, held) and stiffness k_l [N/m].

        A non-finite state or MuJoCo's instability warning sets :attr:`sim_error`
        and restores the state before the tick (so that nothing downstream sees NaN).
        """
        d = self.data
        self.u = self.clip_input(u)
        d.ctrl[:] = self.u
        saved = (d.qpos.copy(), d.qvel.copy())
        for _ in range(self.substeps):
            d.qfrc_applied[_IALPHA], d.qfrc_applied[_IL] = self.passive_forces(k_l)
            mujoco.mj_step(self.model, d)
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            self.sim_error = "non-finite state"
        elif any(d.warning[w].number for w in _INSTABILITY_WARNINGS):
            self.sim_error = "unstable simulation (MuJoCo reset the state: bad qpos, qvel or qacc)"
        if self.sim_error:
            d.qpos[:], d.qvel[:] = saved
            mujoco.mj_forward(self.model, d)
        self.tick_thermal = self._K * self.u**2 * self.control_dt  # [hip, leg] of this tick [J]
        self.thermal_energy += float(self.tick_thermal.sum())

    # ---- named quantities ------------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        """[x, y, φ, α, l] [m, m, rad, rad, m] (a copy)."""
        return self.data.qpos.copy()

    @property
    def dq(self) -> np.ndarray:
        """q̇ (a copy)."""
        return self.data.qvel.copy()

    @property
    def time(self) -> float:
        return float(self.data.time)

    def hip_height(self) -> float:
        """y, the hip's height above the floor [m]."""
        return float(self.data.qpos[_IY])

    def com_x(self) -> float:
        """Horizontal position of the whole body's centre of mass [m]."""
        return float(self.data.subtree_com[self.torso_body, 0])

    def measurement(self) -> MonopodMeasurement:
        """What the robot's IMU and encoders read."""
        q, dq = self.data.qpos, self.data.qvel
        return MonopodMeasurement(float(q[_IPHI]), float(dq[_IPHI]), float(q[_IALPHA]), float(dq[_IALPHA]),
                                  float(q[_IL]), float(dq[_IL]))

    def contacts(self) -> tuple[bool, bool]:
        """(foot touches the floor, another robot part touches the floor)."""
        d = self.data
        foot = other = False
        for k in range(d.ncon):
            g1, g2 = int(d.contact.geom1[k]), int(d.contact.geom2[k])
            if self.floor not in (g1, g2):
                continue
            if self.foot in (g1, g2):
                foot = True
            else:
                other = True
        return foot, other


# ---- action decoding ----------------------------------------------------------------------------
@dataclass(frozen=True)
class _Decoded:
    k_l: float  # [m·g/l_o]
    u: np.ndarray | None  # [τ_mot, f_mot] in SI, or None when the controller sets them


class _Actions:
    """Action space and decoding of one ``action_mode``."""

    def __init__(self, mode: str, levels, torque: float, force: float):
        if mode not in ACTION_MODES:
            raise ValueError(f"action_mode={mode!r} is not valid; valid: {list(ACTION_MODES)}")
        if levels is not None and not (isinstance(levels, (int, np.integer)) and not isinstance(levels, bool)
                                       and levels >= 2):
            raise ValueError(f"stiffness_levels={levels!r} is not valid; valid: None or an integer >= 2")
        if mode == "full" and levels is not None:
            raise ValueError(f"stiffness_levels={levels!r} with action_mode='full'; valid: None (the "
                             "'full' action is continuous)")
        self.mode, self.torque, self.force = mode, torque, force
        self.levels = None if levels is None else np.linspace(K_L_MIN, K_L_MAX, int(levels))
        if mode == "full":
            self.space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        elif self.levels is not None:
            self.space = spaces.Discrete(len(self.levels))
        else:
            self.space = spaces.Box(K_L_MIN, K_L_MAX, shape=(1,), dtype=np.float32)

    def decode(self, action) -> _Decoded:
        """The stiffness [m·g/l_o] and (``"full"``) the inputs [SI] of an action; ValueError if invalid."""
        if self.levels is not None:
            a = np.asarray(action)
            valid = a.size == 1 and np.issubdtype(a.dtype, np.number) and np.isfinite(a).all()
            k = int(a.reshape(())) if valid and float(a.reshape(())) == int(a.reshape(())) else -1
            if not 0 <= k < len(self.levels):
                raise ValueError(f"action={action!r} is not valid; valid: an integer in [0, {len(self.levels) - 1}]")
            return _Decoded(float(self.levels[k]), None)
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != self.space.shape:
            raise ValueError(f"action has shape {a.shape}; valid: {self.space.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action={action!r} is not finite; valid: finite values in "
                             f"[{self.space.low.tolist()}, {self.space.high.tolist()}]")
        a = np.clip(a, self.space.low, self.space.high)
        if self.mode == "stiffness":
            return _Decoded(float(a[0]), None)
        return _Decoded(_K_MID + _K_HALF * float(a[2]), np.array([a[0] * self.torque, a[1] * self.force]))


# ---- the environment ------------------------------------------------------------------------------
class MonopodHopEnv(MujocoAttributes, gym.Env):
    __doc__ = __doc__

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    simulation_attribute = "physics"  # model, data, frame_skip, dt (MujocoAttributes)

    def __init__(self, action_mode: str = "stiffness", stiffness_levels: int | None = None,
                 target_speed: float | None = 0.6, target_speed_range: tuple = (0.3, 1.0), decimation: int = 20,
                 max_time: float = 10.0, drop_height: float = 0.1, reset_noise_scale: float = 0.01,
                 min_hip_height: float = 0.5, max_pitch: float = 1.0, w_cot: float = 1.0, w_speed: float = 1.0,
                 alive_reward: float = 1.0, torque_scale: float = 2.0, force_scale: float = 2.0,
                 raibert_gains: RaibertGains | None = None, params: MonopodParams | None = None,
                 render_mode: str | None = None, width: int = 640, height: int = 480, **unknown):
        if unknown:
            valid = sorted(n for n in inspect.signature(MonopodHopEnv.__init__).parameters
                           if n not in ("self", "unknown"))
            raise ValueError(f"unknown keyword argument(s) {sorted(unknown)} for MonopodHopEnv; valid: {valid}")
        if not (isinstance(decimation, (int, np.integer)) and not isinstance(decimation, bool) and decimation >= 1):
            raise ValueError(f"decimation={decimation!r} is not valid; valid: an integer >= 1")
        for name, value in (("max_time", max_time), ("drop_height", drop_height),
                            ("reset_noise_scale", reset_noise_scale), ("min_hip_height", min_hip_height),
                            ("max_pitch", max_pitch), ("w_cot", w_cot), ("w_speed", w_speed),
                            ("alive_reward", alive_reward), ("torque_scale", torque_scale),
                            ("force_scale", force_scale)):
            if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}={value!r} is not valid; valid: a finite number >= 0")
        if max_time <= 0:
            raise ValueError(f"max_time={max_time!r} is not valid; valid: a time limit > 0 s")
        if target_speed is not None:
            _check_speed("target_speed", target_speed)
        low, high = _check_speed_range(target_speed_range)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode={render_mode!r} is not valid; valid: None or 'rgb_array'")
        self.p = params if params is not None else MonopodParams().physical()
        self.physics = MonopodPhysics(self.p, CONTROL_DT)
        self.gains = raibert_gains if raibert_gains is not None else RaibertGains()
        self.controller = RaibertController(self.p, self.gains, CONTROL_DT)
        self.contact = LegLoadContact(self.p, self.gains.load_on, self.gains.load_off, self.gains.min_phase_time,
                                      CONTROL_DT)
        self.actions = _Actions(action_mode, stiffness_levels, torque_scale * self.p.torque_unit,
                                force_scale * self.p.force_unit)
        self.action_mode = action_mode
        self.action_space = self.actions.space
        self.observation_space = spaces.Box(-_OBS_BOUND, _OBS_BOUND, shape=(OBS_SIZE,), dtype=np.float32)
        self.target_speed_option = None if target_speed is None else float(target_speed)
        self.target_speed_range = (low, high)
        self.decimation = int(decimation)
        self.max_ticks = int(round(max_time / CONTROL_DT))
        self.drop_height, self.reset_noise_scale = float(drop_height), float(reset_noise_scale)
        self.min_hip_height, self.max_pitch = float(min_hip_height), float(max_pitch)
        self.weights = dict(cot=float(w_cot), speed=float(w_speed), alive=float(alive_reward))
        self.render_mode = render_mode
        self._size = (int(height), int(width))
        self._renderer = None
        self.target_speed = self.target_speed_option if target_speed is not None else low
        self.k_l = self.p.k_l_normalised
        self.tick_count = 0

    # ---- gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"initial_state", "target_speed"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; valid: ['initial_state', 'target_speed']")
        rng = self.np_random
        if "target_speed" in options:
            self.target_speed = _check_speed("target_speed", options["target_speed"])
        elif self.target_speed_option is None:
            self.target_speed = float(rng.uniform(*self.target_speed_range))
        else:
            self.target_speed = self.target_speed_option
        self.k_l = self.p.k_l_normalised
        k_si = self.k_l * self.p.stiffness_unit
        self.controller.reset(self.target_speed * self.p.velocity_unit, k_si)
        if "initial_state" in options:
            x = _check_state(options["initial_state"]) * self.p.state_scale()
        else:
            x = self._initial_state(rng, k_si)
        self.physics.reset(x)
        in_stance = dyn.foot_height(x[: dyn.NQ], self.p) <= _STANCE_START_HEIGHT * self.p.l0
        self.contact.reset(in_stance)
        self.controller.reset(self.target_speed * self.p.velocity_unit, k_si, in_stance)
        self.tick_count = 0
        self.touchdowns = 0
        self.phase_thermal = np.zeros((2, dyn.NU))  # [stance, flight] × [hip, leg] thermal losses [J]
        self._fell = ""
        self._com_start = self.physics.com_x()
        return self._get_obs(), self._get_info()

    def step(self, action):
        decoded = self.actions.decode(action)
        self.k_l = decoded.k_l
        k_si = self.k_l * self.p.stiffness_unit
        v_target = self.target_speed * self.p.velocity_unit
        physics = self.physics
        energy_start, com_start, ticks = physics.thermal_energy, physics.com_x(), 0
        terminated = truncated = False
        for _ in range(self.decimation):
            m = physics.measurement()
            if decoded.u is None:
                u = self.controller.act(m, self.contact.in_stance, k_si, v_target)
            else:
                self.controller.observe(m, self.contact.in_stance, k_si)
                u = decoded.u
            physics.tick(u, k_si)
            self.tick_count += 1
            ticks += 1
            was_stance = self.contact.in_stance  # the flag the controller acted on
            self.phase_thermal[0 if was_stance else 1] += physics.tick_thermal
            m = physics.measurement()
            if self.contact.update(m.l, m.dl, k_si, float(physics.u[1])) and not was_stance:
                self.touchdowns += 1
            self._fell = self._fall_reason()
            if self._fell:
                terminated = True
                break
            if self.tick_count >= self.max_ticks:
                truncated = True
                break
        elapsed = ticks * CONTROL_DT
        terms = self._get_rew(physics.thermal_energy - energy_start, (physics.com_x() - com_start) / elapsed,
                              elapsed, terminated)
        info = self._get_info()
        info.update({f"reward_{name}": value for name, value in terms.items()})
        info["step_speed"] = (physics.com_x() - com_start) / elapsed
        if physics.sim_error:
            info["sim_error"] = physics.sim_error
        return self._get_obs(), float(sum(terms.values())), terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.physics.model, *self._size)
        self._renderer.update_scene(self.physics.data, camera="track")
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ---- pieces ---------------------------------------------------------------------------------
    def _initial_state(self, rng, k_si: float) -> np.ndarray:
        """Flight, forward at v*, leg at the neutral touchdown angle, plus uniform noise (SI)."""
        p = self.p
        noise = rng.uniform(-self.reset_noise_scale, self.reset_noise_scale, size=2 * dyn.NQ) * p.state_scale()
        v = self.target_speed * p.velocity_unit
        gamma = self.controller.neutral_leg_angle(v, k_si)
        q = np.array([0.0, (1.0 + self.drop_height) * p.l0 + p.r_f, 0.0, gamma, p.l0])
        q[[_IPHI, _IALPHA, _IL]] += noise[[_IPHI, _IALPHA, _IL]]
        q[_IALPHA] -= q[_IPHI]
        dq = noise[dyn.NQ :].copy()
        dq[_IX] += v
        return np.r_[q, dq]

    def _fall_reason(self) -> str:
        """Why the episode ends now ("" while the robot is up)."""
        physics = self.physics
        if physics.sim_error:
            return "sim_error"
        if physics.hip_height() < self.min_hip_height * self.p.l0:
            return "hip too low"
        if abs(float(physics.data.qpos[_IPHI])) > self.max_pitch:
            return "torso pitched beyond max_pitch"
        if physics.contacts()[1]:
            return "non-foot contact"
        return ""

    def _get_rew(self, thermal: float, speed: float, elapsed: float, terminated: bool) -> dict:
        """The reward terms of one step (see the class docstring)."""
        p, w = self.p, self.weights
        steps = elapsed / p.time_unit
        error = (speed - self.target_speed * p.velocity_unit) / p.velocity_unit
        return {
            "cot": -w["cot"] * thermal / (p.m * p.g * p.l0),
            "speed": -w["speed"] * error**2 * steps,
            "alive": 0.0 if terminated else w["alive"] * steps,
        }

    def _get_obs(self) -> np.ndarray:
        p, physics, ctl = self.p, self.physics, self.controller
        T, V = p.time_unit, p.velocity_unit
        m = physics.measurement()
        obs = np.array([m.phi, m.dphi * T, m.alpha, m.dalpha * T, m.l / p.l0, m.dl / V,
                        float(self.contact.in_stance), ctl.time_in_phase / T, ctl.speed_estimate / V, self.k_l,
                        self.target_speed], dtype=np.float64)
        obs = np.clip(np.nan_to_num(obs, nan=0.0), -_OBS_BOUND, _OBS_BOUND)
        return obs.astype(np.float32)

    def _get_info(self) -> dict:
        physics, p = self.physics, self.p
        distance = physics.com_x() - self._com_start
        foot, other = physics.contacts()
        return {
            "time": self.tick_count * CONTROL_DT,
            "x": float(physics.data.qpos[_IX]),
            "hip_height": physics.hip_height(),
            "pitch": float(physics.data.qpos[_IPHI]),
            "speed": float(physics.data.qvel[_IX]),
            "distance": distance,
            "target_speed": self.target_speed,
            "k_l": self.k_l,
            "tau_mot": float(physics.u[0]),
            "f_mot": float(physics.u[1]),
            "stance": bool(self.contact.in_stance),
            "contact": foot,
            "touchdowns": self.touchdowns,
            "thermal_energy": physics.thermal_energy,
            **{f"thermal_{phase}_{motor}": float(self.phase_thermal[i, j])
               for i, phase in enumerate(("stance", "flight")) for j, motor in enumerate(("hip", "leg"))},
            "cot": physics.thermal_energy / (p.m * p.g * distance) if distance > 0 else float("nan"),
            "fall": self._fell,
        }


def _check_speed(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} is not valid; valid: a speed in [0, {_MAX_TARGET_SPEED}] √(g·l_o)") from None
    if not (math.isfinite(v) and 0.0 <= v <= _MAX_TARGET_SPEED):
        raise ValueError(f"{name}={value!r} is not valid; valid: a speed in [0, {_MAX_TARGET_SPEED}] √(g·l_o)")
    return v


def _check_speed_range(value) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"target_speed_range={value!r} is not valid; valid: a pair (low, high) in √(g·l_o)") from None
    if not (0.0 <= low <= high <= _MAX_TARGET_SPEED):
        raise ValueError(f"target_speed_range={value!r} is not valid; valid: 0 <= low <= high <= {_MAX_TARGET_SPEED}")
    return low, high


def _check_state(x) -> np.ndarray:
    arr = np.asarray(x, dtype=float).reshape(-1)
    if arr.shape != (2 * dyn.NQ,) or not np.isfinite(arr).all():
        raise ValueError(f"initial_state={x!r} is not valid; valid: 10 finite values [x, y, phi, alpha, l] "
                         "and their rates, in normalised units")
    return arr


__all__ = ["ACTION_MODES", "MONOPOD_XML", "MonopodHopEnv", "MonopodPhysics", "build_model"]
