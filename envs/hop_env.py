"""Gymnasium environments of the VLLSA-leg: in-place hopping and forward hopping on a boom.

The policy chooses the knee stiffness (the slider position), optionally with
residuals on the VMC targets; the paper's controller (VMC + phase machine,
:class:`vllsa_gym.hop_controller.HopController`) runs underneath at 1 kHz in
the leg loop the robot runs too (:class:`vllsa_gym.leg_loop.LegLoop`: the
decision every ``decimation`` ticks, the retraction's ready rule, the events and
hop lifts), and the plant (:class:`vllsa_gym.envs.plant.LegPlant`) is stepped
tick by tick.

## Episode

``reset`` puts the leg at rest in its initial stance r_0 of the controller
(foot on the floor, joint angles from the inverse kinematics plus uniform noise
of ±``reset_noise_scale``, the slider at high stiffness, or at low with
``reset(options={"stiffness": "low"})``), lets it settle for ``settle_time`` [s] under the controller,
then gives the jump command.  The controller hops ``n_hops`` times; the episode
ends (``terminated``) once the last hop's stance has been held for the phase machine's ``stance_hold``
(1 s, ``phase_detector={"stance_hold": ...}``), on a fall or an
obstacle collision (boom), or on a simulation error (``info["sim_error"]``);
it is ``truncated`` after ``max_time`` [s].

## Observation (float32, what the robot measures; built by :mod:`vllsa_gym.observation`, as on the robot)

| index | quantity | unit |
| --- | --- | --- |
| 0, 1 | θ_H, θ_K joint angles | rad |
| 2, 3 | θ̇_H, θ̇_K joint rates | rad/s |
| 4 | slider position x | m |
| 5 | commanded slider position | m |
| 6, 7 | hip, knee motor currents | A |
| 8-13 | phase, one-hot (INITIAL, EXTENSION, RETRACTION, EXTEND_BACK, LANDING, STANCE) | - |
| 14 | time in phase | s |

Privileged simulator state (hip height z_B, foot height, contact, the boom's
arc position) goes to ``info`` only.

## Actions

See :mod:`vllsa_gym.envs.action_modes` (``binary``, ``levels``, ``continuous``,
``stiffness+vmc``).  An action holds for ``decimation`` control ticks.

## Reward (each term is returned in ``info`` as ``reward_<name>``)

In-place: ``lift`` = ``lift_weight`` × the foot's highest point above the floor
in each hop [m], paid when the hop lands; ``energy`` = −``energy_weight`` ×
electrical energy of hip, knee and stiffness motors in the step [J].
Boom: ``progress`` = ``progress_weight`` × arc run of the hip in the step [m];
``clearance`` = ``clearance_bonus`` once the whole leg (hip housing, knee, foot)
is past the obstacle's far face without having touched it (``info["obstacle_cleared"]``;
the hip alone is not enough, the retracted foot trails it); ``collision`` = −``collision_penalty`` on touching it; ``energy``
as in-place.

## Keyword arguments

| name | default | meaning |
| --- | --- | --- |
| ``action_mode`` | ``"binary"`` | action space, see above |
| ``n_levels`` | 5 | slider positions in ``levels`` mode |
| ``vmc_residual`` | 0.05 | bound of each VMC target offset [m] (``stiffness+vmc``) |
| ``decimation`` | 20 | control ticks (1 ms) per policy step |
| ``n_hops`` | 1 in-place, 3 boom | hops in an episode |
| ``settle_time`` | 0.3 | stance before the jump command [s] |
| ``reset_noise_scale`` | 0.01 | half-width of the uniform noise on the initial θ_H, θ_K [rad] |
| ``max_time`` | 2.0 in-place, 5.0 boom, plus the stance hold (3.0, 6.0 at its default 1 s) | time limit [s] (truncation) |
| ``vllsa_connected`` | True | False: the spring is off the knee (dMD) |
| ``energy_weight`` | 1e-3 | reward per joule |
| ``lift_weight`` | 1.0 | reward per metre of foot lift (in-place) |
| ``progress_weight`` | 1.0 | reward per metre of arc (boom) |
| ``clearance_bonus`` | 1.0 | reward for passing the obstacle (boom) |
| ``collision_penalty`` | 1.0 | penalty for touching the obstacle (boom) |
| ``sim2real`` | ``Sim2RealOptions()`` | latency, noise, randomisation (all off) |
| ``params`` | ``RobotParams()`` | the robot's calibrated parameters |
| ``plant_params`` | None | the plant's constants from a fit: a JSON file's path (``vllsa sysid --out fit.json``) or a dict of names to values, e.g. ``{"knee.damping": 0.02}`` (:data:`vllsa_gym.envs.plant_params.PARAMETERS`; docs/sysid.md); applied on top of ``params``, ``joint_motor`` and ``slider`` to the plant only: the controller keeps the nominal model, as on the robot |
| ``knee_reading`` | None: ``params.leg``'s, ``"offset"`` | how the paper's knee angle is read: ``"offset"`` θ_K = flexion − 27.27° (Table I's 110° stop at Fig. 6's h_r), ``"flexion"`` θ_K = flexion (the reading before); sets ``params.leg.knee_offset`` (docs/model.md, "The knee-angle reading") |
| ``joint_motor`` | None | overrides of both joint drives' :class:`~vllsa_gym.params.JointMotorParams` fields, e.g. ``{"V_bus": 24.0}`` (the bus voltage, default 48 V) or ``{"omega_nl": 17.7}`` [SI] (docs/model.md, "Joint motors") |
| ``slider`` | None | overrides of the slider drive's :class:`~vllsa_gym.params.SliderParams` fields, e.g. ``{"breakaway_scale_beyond": 1.5}`` (the breakaway friction's growth beyond the measured 70 mm × 1.5; docs/model.md, "The slider beyond 70 mm") |
| ``phase_detector`` | None | overrides of :class:`~vllsa_gym.phases.PhaseDetectorParams` fields, e.g. ``{"touchdown": "joints"}`` (the joints-only touchdown detector; default ``"current"``), ``{"retraction_scale": 1.25}`` (the derived retraction bound × 1.25), ``{"retraction_timeout": 0.375}`` [s] (an explicit bound), ``{"until_apex": False}`` (the slider wait not cut at the flight's apex) or ``{"stance_hold": 4.0}`` [s] (the stance after the hops held 4 s, long enough to settle; the default ``max_time`` grows with it) |
| ``gait`` | ``"default"``: ``"forward"`` on the boom, None in place | the boom's forward gait, :mod:`vllsa_gym.forward_gait` (foot placement, the stance's no-slip paths, the obstacle hop's speed plan and held tuck); None: Fig. 7's set-points alone (BoomHop only) |
| ``knee_side`` | None: ``"trailing"`` on the boom | how the leg is clamped to the boom: ``"trailing"`` (the knee trails, the paper's d_e = 200 mm, d_r = 100 mm put the foot behind the hip as they stand) or ``"leading"`` (the knee leads, the set-points' d negated; the model before); BoomHop only (docs/model.md, "Forward gait (boom)") |
| ``obstacle_height`` | None: the paper's 0.24 m | the boom's obstacle height [m], in (0, 1] m (BoomHop only); the bench's obstacle sweep varies it |
| ``knee_range`` | None: ``params.leg``'s, Table I's 50°-110° | the knee's mechanical range (θ_K,min, θ_K,max) [rad] in the paper's reading; the initial crouch r_0 follows it (:func:`vllsa_gym.vmc.initial_crouch_depth`); with ``knee_reading="flexion"``, ``vllsa_gym.envs.models.KNEE_RANGE_RETRACT`` (50°-140°) reaches the paper's h_r (docs/model.md) |
| ``record_ticks`` | False | keep a per-tick trace, :meth:`LegHopEnv.rollout` |
| ``native_tick`` | None | run the ticks in the C kernel of :mod:`vllsa_gym.envs.native_tick` (bit-identical to the Python tick, ~4× faster). None: the kernel where it applies (every option but a latency over 64 ticks), else the Python tick (a warning once if the kernel cannot be built); True: the kernel or an error; False: the Python tick |
| ``render_mode`` | None | ``"rgb_array"`` (headless: MUJOCO_GL=egl or osmesa) |
| ``width``, ``height`` | 640, 480 | image size of ``rgb_array`` |

## Version history

* v0: first release.  Later in v0: the boom's forward gait became its default (``gait="forward"``;
  ``gait=None`` runs the boom as before, rollout records say which ran); then the leg was clamped to the
  boom with its knee trailing (``knee_side="trailing"``, the paper's d_e, d_r as they stand; ``"leading"``
  is the mount before), continuous hops jump from the crouch r_0, and the gait became the one of
  docs/model.md, "Forward gait (boom)"; agents trained on the boom before see the leg mirrored.
"""

from __future__ import annotations

import inspect
from dataclasses import replace

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from vllsa_gym.actions import DEFAULT_N_LEVELS, DEFAULT_VMC_RESIDUAL
from vllsa_gym.actuator import reported_stiffness
from vllsa_gym.envs.action_modes import ActionAdapter
from vllsa_gym.envs.models import (BOOM_RADIUS, OBSTACLE_ARC, OBSTACLE_DEPTH, OBSTACLE_HEIGHT, check_boom_knee_side,
                                   check_obstacle_height, check_range)
from vllsa_gym.envs.mujoco_attributes import MujocoAttributes
from vllsa_gym.envs.native_tick import ENV_STATE_FIELDS, N_PENDING, check_native_tick, kernel_or_none
from vllsa_gym.envs.plant import SENSOR_COUNT, LegPlant, Sensors
from vllsa_gym.envs.plant_params import load_plant_params
from vllsa_gym.envs.sim2real import DelayLine, ModelRandomizer, Sim2RealOptions, sample_params
from vllsa_gym.envs.trace import TickTrace
from vllsa_gym.forward_gait import GAITS, Course, ForwardGait, check_gait
from vllsa_gym.hop_controller import HopController
from vllsa_gym.kinematics import inverse_kinematics
from vllsa_gym.leg_loop import LegLoop
from vllsa_gym.observation import OBS_BOUND, OBS_SIZE, build_observation
from vllsa_gym.params import RobotParams, knee_offset, with_overrides
from vllsa_gym.phases import PhaseDetectorParams
from vllsa_gym.vmc import gain_set, initial_crouch_depth

CONTROL_DT = 1e-3  # control tick [s], the CAN rate of the paper's leg
FALL_HIP_HEIGHT = 0.2  # boom: hip below this height [m] counts as a fall
_ARC_LAST, _COLLIDED, _CLEARED, _SENSORS = 0, 1, 2, 3  # slots of LegHopEnv.state (native_tick.ENV_STATE_FIELDS)
_MEASURED = _SENSORS + SENSOR_COUNT
DEFAULT_GAIT = "default"
"""``gait=`` of the mount's default: the forward gait on the boom, none in place."""
assert [name for name, _ in ENV_STATE_FIELDS] == ["arc_last", "collided", "cleared", "sensors", "measured"]


def _overrides(name: str, value) -> dict:
    """A keyword that takes field overrides must be a dict of names to values."""
    if not isinstance(value, dict):
        raise ValueError(f"{name}={value!r} is not valid; valid: a dict of field names to values")
    return value


KERNEL_CONSTANTS = ("max_ticks", "weights", "fall_hip_height")
"""The env's attributes that the C kernel reads as the episode's constants (copied at reset, and again when one
is set)."""


class LegHopEnv(MujocoAttributes, gym.Env):
    """Base class of the in-place and boom environments (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    mount = "inplace"
    gains_name = "in_place"
    default_n_hops = 1
    hops_time = 2.0
    """The default ``max_time`` before the stance hold: the settle, the hops and their landing [s]."""
    default_gait = None

    def __init__(self, action_mode: str = "binary", n_levels: int = DEFAULT_N_LEVELS,
                 vmc_residual: float = DEFAULT_VMC_RESIDUAL,
                 decimation: int = 20, n_hops: int | None = None, settle_time: float = 0.3,
                 reset_noise_scale: float = 0.01,
                 max_time: float | None = None, vllsa_connected: bool = True, energy_weight: float = 1e-3,
                 lift_weight: float = 1.0, progress_weight: float = 1.0, clearance_bonus: float = 1.0,
                 collision_penalty: float = 1.0, sim2real: Sim2RealOptions | None = None,
                 params: RobotParams | None = None, plant_params: str | dict | None = None, knee_range: tuple[float, float] | None = None,
                 knee_reading: str | None = None, joint_motor: dict | None = None, slider: dict | None = None,
                 phase_detector: dict | None = None, obstacle_height: float | None = None,
                 knee_side: str | None = None, gait: str | None = DEFAULT_GAIT, record_ticks: bool = False, native_tick: bool | None = None,
                 render_mode: str | None = None,
                 width: int = 640, height: int = 480, **unknown):
        if unknown:
            valid = sorted(p for p in inspect.signature(LegHopEnv.__init__).parameters if p not in ("self", "unknown"))
            raise ValueError(f"unknown keyword argument(s) {sorted(unknown)} for {type(self).__name__}; valid: {valid}")
        n_hops = self.default_n_hops if n_hops is None else n_hops
        detector = with_overrides(PhaseDetectorParams(), **_overrides("phase_detector", phase_detector or {}))
        max_time = self.hops_time + detector.stance_hold if max_time is None else max_time  # a longer hold, a longer episode
        _check_int("decimation", decimation, 1)
        _check_int("n_hops", n_hops, 1)
        for name, value in (("settle_time", settle_time), ("reset_noise_scale", reset_noise_scale),
                            ("max_time", max_time), ("energy_weight", energy_weight), ("lift_weight", lift_weight), ("progress_weight", progress_weight),
                            ("clearance_bonus", clearance_bonus), ("collision_penalty", collision_penalty)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name}={value!r} is not valid; valid: a finite number >= 0")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode={render_mode!r} is not valid; valid: None or 'rgb_array'")
        self.params = params if params is not None else RobotParams()
        if knee_reading is not None:
            self.params = replace(self.params, leg=replace(self.params.leg, knee_offset=knee_offset(knee_reading)))
        if joint_motor is not None:  # the same drive constants for hip and knee
            hip, knee = (with_overrides(m, **_overrides("joint_motor", joint_motor))
                         for m in (self.params.hip_motor, self.params.knee_motor))
            self.params = replace(self.params, hip_motor=hip, knee_motor=knee)
        if slider is not None:
            self.params = replace(self.params, slider=with_overrides(self.params.slider, **_overrides("slider", slider)))
        if knee_range is not None:
            lo, hi = check_range("knee_range", knee_range, 0.0, np.pi)
            self.params = replace(self.params, leg=replace(self.params.leg, theta_K_min=lo, theta_K_max=hi))
        self.sim2real = sim2real if sim2real is not None else Sim2RealOptions()
        self.decimation = int(decimation)
        self.reset_noise_scale = float(reset_noise_scale)
        self.n_hops = int(n_hops)
        self.settle_ticks = int(round(settle_time / CONTROL_DT))
        self.max_ticks = int(round(max_time / CONTROL_DT))
        self.vllsa_connected = bool(vllsa_connected)
        self.weights = dict(energy=energy_weight, lift=lift_weight, progress=progress_weight,
                            clearance=clearance_bonus, collision=collision_penalty)
        self.record_ticks = bool(record_ticks)
        self.render_mode = render_mode
        self._size = (int(height), int(width))
        self._renderer = None

        if obstacle_height is not None:
            check_obstacle_height(self.mount, obstacle_height)
        self.knee_side = check_boom_knee_side(self.mount, knee_side) if knee_side is not None else (
            "trailing" if self.mount == "boom" else None)
        """The boom's mount (:data:`vllsa_gym.forward_gait.KNEE_SIDES`); None in place."""
        self.gait = self.default_gait if gait == DEFAULT_GAIT else check_gait(gait)
        if self.gait is not None and self.mount != "boom":
            raise ValueError(f"gait={gait!r} is not valid for {type(self).__name__}; valid: None (the gaits "
                             f"{list(GAITS)} are the boom's)")
        self.plant_params = load_plant_params(plant_params)
        self.plant = LegPlant(self.mount, self.params, self.vllsa_connected, CONTROL_DT, obstacle_height,
                              self.plant_params, self.knee_side)
        self.plant_base = self.plant.params
        """The plant's parameters: ``params`` with ``plant_params`` applied (randomised around, per episode)."""
        gains = replace(gain_set(self.gains_name), h_0=initial_crouch_depth(self.params.leg))
        if self.knee_side == "leading":  # the leg's x along the travel: the foot behind the hip is d < 0
            gains = replace(gains, d_0=-gains.d_0, d_e=-gains.d_e, d_r=-gains.d_r)
        self.controller = HopController(gains, self.params, n_hops=self.n_hops,
                                        vllsa_connected=self.vllsa_connected, dt=CONTROL_DT, detector=detector)
        if self.gait is None:
            forward = None
        else:
            course = Course(OBSTACLE_ARC, OBSTACLE_DEPTH, OBSTACLE_HEIGHT if obstacle_height is None
                            else float(obstacle_height), self.plant.foot_radius,
                            travel=1 if self.knee_side == "leading" else -1)
            forward = ForwardGait(gains, self.params.leg, course, self.n_hops, CONTROL_DT)
        self.loop = LegLoop(self.controller, self.params.slider.tolerance, self.decimation, self.settle_ticks,
                            forward)
        self.actions = ActionAdapter(action_mode, self.controller.x_low, self.controller.x_high, n_levels, vmc_residual)
        self.action_mode = action_mode
        self.action_space = self.actions.space
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(OBS_SIZE,), dtype=np.float32)
        leg_bodies = _subtree(self.plant.model, self.plant.idx.hip_body)
        self._randomizer = ModelRandomizer(self.plant.model, leg_bodies, self.plant.idx.foot_geom)
        self.command_delay = DelayLine(self.sim2real.command_latency, 2)
        self.feedback_delay = DelayLine(self.sim2real.feedback_latency, SENSOR_COUNT)
        self.state = np.zeros(sum(size for _, size in ENV_STATE_FIELDS))
        self.trace = TickTrace() if record_ticks else None
        check_native_tick(native_tick)
        self._native = kernel_or_none(self, native_tick)

    @property
    def engine(self) -> str:
        """Which engine ticks this env: ``"c"`` (the compiled kernel) or ``"python"`` (the reference)."""
        return "python" if self._native is None else "c"

    # -- gymnasium API ----------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._reset_pose(seed, options)
        self._run_ticks(self.settle_ticks, None)
        self._reset_jump()
        return self._obs(), self._info()

    def _reset_pose(self, seed: int | None, options: dict | None) -> None:
        """The reset up to the settling: generator, parameters, pose, plant, controller, bookkeeping."""
        gym.Env.reset(self, seed=seed)
        rng = self.np_random
        params = self.plant_base
        if self.sim2real.randomize:
            params = sample_params(rng, self.plant_base, self.sim2real.ranges)
            self._randomizer.apply(rng, self.sim2real.ranges)
        else:
            self._randomizer.apply(None, self.sim2real.ranges)
        self._apply_params(params)
        self.loop.reset(self.initial_slider(options))
        self.command_delay.reset()
        self.feedback_delay.reset()
        theta_H, theta_K = inverse_kinematics(*self.controller.gains.r_0, self.params.leg.L_T, self.params.leg.L_S)
        noise = rng.uniform(-self.reset_noise_scale, self.reset_noise_scale, size=2)
        self.state[:_SENSORS] = 0.0
        self.sensors = self.plant.reset(self.slider_target, float(theta_H + noise[0]), float(theta_K + noise[1]))
        self.measured = self._measure(self.sensors)
        self.arc_start = self._arc()
        if self.trace is not None:
            self.trace.clear()
        if self._native is not None:
            self._native.configure()

    def __setattr__(self, name: str, value) -> None:
        """Set an attribute; one of :data:`KERNEL_CONSTANTS` set mid-episode is copied into the C kernel's
        constants at once, so it takes effect from the next tick on either engine."""
        super().__setattr__(name, value)
        if name in KERNEL_CONSTANTS and self.__dict__.get("_native") is not None and "arc_start" in self.__dict__:
            self._native.configure()

    def _reset_jump(self) -> None:
        """The reset after the settling: the jump command, the episode's event log and energy from here."""
        self.loop.command_jump()
        self.loop.events.clear()
        self._energy_mark = sum(self.plant.energy)

    def initial_slider(self, options: dict | None) -> float:
        """Slider position at reset [m]: ``options={"stiffness": "high"}`` (default) or ``"low"``."""
        choice = (options or {}).get("stiffness", "high")
        if choice not in ("high", "low"):
            raise ValueError(f"reset option stiffness={choice!r} is not valid; valid: 'high' or 'low'")
        return self.controller.x_high if choice == "high" else self.controller.x_low

    def bind_state(self, view: np.ndarray) -> None:
        """Keep the state (:data:`~vllsa_gym.envs.native_tick.ENV_STATE_FIELDS`) in ``view`` from now on, e.g.
        a block of the C kernel's state array; the current state is copied into it once."""
        view[:] = self.state
        self.state = view

    @property
    def sensors(self) -> Sensors:
        """What the plant's sensors read after the last tick."""
        return Sensors(*self.state[_SENSORS:_MEASURED].tolist())

    @sensors.setter
    def sensors(self, value: Sensors) -> None:
        self.state[_SENSORS:_MEASURED] = value.values()

    @property
    def measured(self) -> Sensors:
        """What the controller and the policy measure of them (sensor noise, feedback latency)."""
        return Sensors(*self.state[_MEASURED:].tolist())

    @measured.setter
    def measured(self, value: Sensors) -> None:
        self.state[_MEASURED:] = value.values()

    @property
    def tick_count(self) -> int:
        """Control ticks since the reset began (the settling included)."""
        return self.loop.tick

    @property
    def slider_target(self) -> float:
        """The commanded slider position [m] (the policy's last decision)."""
        return self.loop.slider_target

    def step(self, action):
        self.loop.decide(self.actions.decode(action))
        terms = dict.fromkeys(self._term_names(), 0.0)
        terminated, truncated = self._run_ticks(self.loop.ticks_to_decision(), terms)
        energy = sum(self.plant.energy)
        terms["energy"] = -self.weights["energy"] * (energy - self._energy_mark)
        self._energy_mark = energy
        info = self._info()
        for name, value in terms.items():
            info[f"reward_{name}"] = float(value)
        reward = float(sum(terms.values()))
        if self.plant.sim_error:
            info["sim_error"] = self.plant.sim_error
        return self._obs(), reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.plant.model, *self._size)
        self._renderer.update_scene(self.plant.data, camera=-1)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- hooks for the mounts --------------------------------------------
    def _term_names(self) -> tuple[str, ...]:
        return ("lift", "energy")

    def _step_terms(self, terms: dict) -> None:
        """Add this tick's mount-specific reward terms."""

    def _ended(self) -> bool:
        return bool(self.controller.machine.done)

    def _arc(self) -> float:
        return 0.0

    # -- control ticks ----------------------------------------------------
    def _run_ticks(self, n: int, terms: dict | None) -> tuple[bool, bool]:
        """Up to ``n`` ticks of a step, adding to its reward ``terms`` and stopping at its end
        (returns (terminated, truncated)); ``terms=None``: all n ticks, as reset's settling.

        The C kernel (:mod:`vllsa_gym.envs.native_tick`) runs them where it applies; it leaves to
        :meth:`_tick` a tick with more phase events queued from outside the ticks than it holds
        (reset and the jump command queue one each) and a tick whose controller raises.
        """
        while n > 0:
            if self._native is not None and len(self.controller.machine.events) <= N_PENDING:
                done, status = self._native.run(n, terms)
                n -= done
                if status in ("TERMINATED", "TRUNCATED"):
                    return status == "TERMINATED", status == "TRUNCATED"
                if n == 0:
                    break
            landed = self._tick()
            n -= 1
            if terms is None:
                continue
            if landed is not None:
                terms["lift"] = terms["lift"] + self.weights["lift"] * landed
            self._step_terms(terms)
            if self.plant.sim_error or self._ended():
                return True, False
            if self.tick_count >= self.max_ticks:
                return False, True
        return False, False

    def _tick(self) -> float | None:
        """One tick of the leg loop (:class:`~vllsa_gym.leg_loop.LegLoop`: controller, ready rule, events,
        hop bookkeeping) on the plant; returns the hop's foot lift [m] when a hop lands."""
        m = self.measured
        out = self.loop.control(m.theta_H, m.theta_K, m.dtheta_H, m.dtheta_K, m.slider_x, m.current_hip,
                                m.current_knee)
        tau_hip, tau_knee = self.command_delay.push((out.tau_hip, out.tau_knee))
        sensors = self.plant.tick(tau_hip, tau_knee, self.slider_target)
        self.sensors = sensors
        self.measured = self._measure(sensors)
        landed = self.loop.finish_tick(self.plant.foot_height())
        if self.trace is not None:
            self.trace.append(self, out)
        return landed

    def _measure(self, s):
        """Sensor noise and feedback latency, as the controller and policy see them."""
        o = self.sim2real
        if o.encoder_noise or o.rate_noise or o.current_noise:
            rng = self.np_random
            s = replace(s, theta_H=s.theta_H + rng.normal(0, o.encoder_noise),
                        theta_K=s.theta_K + rng.normal(0, o.encoder_noise),
                        dtheta_H=s.dtheta_H + rng.normal(0, o.rate_noise),
                        dtheta_K=s.dtheta_K + rng.normal(0, o.rate_noise),
                        current_hip=s.current_hip + rng.normal(0, o.current_noise),
                        current_knee=s.current_knee + rng.normal(0, o.current_noise))
        if self.feedback_delay.ticks == 0:
            return s
        return Sensors(*self.feedback_delay.push(s.values()))

    def _apply_params(self, params: RobotParams) -> None:
        """Give the plant (not the controller: it keeps the nominal model, as on the robot) ``params``."""
        plant = self.plant
        plant.params = params
        plant.slider.spring, plant.slider.p = params.spring, params.slider
        plant.hip_motor.params, plant.knee_motor.params = params.hip_motor, params.knee_motor

    # -- observation and info ---------------------------------------------
    def _obs(self) -> np.ndarray:
        m = self.measured
        return build_observation(m.theta_H, m.theta_K, m.dtheta_H, m.dtheta_K, m.slider_x, self.slider_target,
                                 m.current_hip, m.current_knee, self.controller.phase,
                                 self.controller.machine.time_in_phase)

    def _info(self) -> dict:
        plant = self.plant
        hip_e, knee_e, slider_e = plant.energy
        p_hip, p_knee, p_slider = plant.power
        x = float(plant.slider.state.x)
        return {
            "time": self.tick_count * CONTROL_DT,
            "phase": self.controller.phase.name,
            "events": list(self.loop.events),
            "hip_height": plant.hip_height(),
            "foot_height": plant.foot_height(),
            "contact": plant.foot_in_contact(),
            "slider_x": x,
            "stiffness": self._stiffness(x),
            "power_hip": p_hip, "power_knee": p_knee, "power_slider": p_slider,
            "energy_hip": hip_e, "energy_knee": knee_e, "energy_slider": slider_e,
            "hop_lifts": list(self.loop.hop_lifts),
            "arc": self._arc() - self.arc_start,
        }

    def _stiffness(self, x: float) -> float:
        """K(0, x), the spring-side stiffness of the slider position [N·m/rad] (0 when disconnected)."""
        if not self.vllsa_connected:
            return 0.0
        return reported_stiffness(self.params.spring, x)

    def rollout(self) -> dict[str, np.ndarray]:
        """The per-tick trace of the current episode (``record_ticks=True``)."""
        if self.trace is None:
            raise ValueError("rollout() needs the env made with record_ticks=True")
        return self.trace.arrays()


class InPlaceHopEnv(LegHopEnv):
    __doc__ = "VLLSA-leg with its hip on a vertical rail (paper Sec. V-A).\n" + (__doc__ or "")
    mount = "inplace"
    gains_name = "in_place"
    default_n_hops = 1
    hops_time = 2.0


class BoomHopEnv(LegHopEnv):
    __doc__ = "VLLSA-leg on a 2 m boom, over a 0.24 m obstacle at 1.5 m of arc (paper Sec. V-B).\n" + (__doc__ or "")
    mount = "boom"
    gains_name = "boom"
    default_n_hops = 3
    hops_time = 5.0
    default_gait = "forward"
    fall_hip_height = FALL_HIP_HEIGHT

    def _term_names(self) -> tuple[str, ...]:
        return ("lift", "progress", "clearance", "collision", "energy")

    def _arc(self) -> float:
        return BOOM_RADIUS * float(self.plant.data.qpos[self.plant.idx.yaw_qpos])

    def _step_terms(self, terms: dict) -> None:
        arc = self._arc()
        st = self.state
        terms["progress"] += self.weights["progress"] * (arc - st[_ARC_LAST])
        st[_ARC_LAST] = arc
        if self.plant.touches_obstacle() and not st[_COLLIDED]:
            st[_COLLIDED] = 1.0
            terms["collision"] -= self.weights["collision"]
        if not st[_CLEARED] and not st[_COLLIDED] and self.plant.beyond_obstacle():
            st[_CLEARED] = 1.0
            terms["clearance"] += self.weights["clearance"]

    def _reset_jump(self) -> None:
        super()._reset_jump()
        self.state[_ARC_LAST] = self._arc()

    def _ended(self) -> bool:
        return super()._ended() or bool(self.state[_COLLIDED]) or self.plant.hip_height() < self.fall_hip_height

    def _info(self) -> dict:
        info = super()._info()
        info["obstacle_cleared"] = bool(self.state[_CLEARED])
        info["collided"] = bool(self.state[_COLLIDED])
        return info


def _subtree(model: mujoco.MjModel, root: int) -> np.ndarray:
    """Ids of ``root`` and all its descendant bodies."""
    ids = [root]
    for b in range(root + 1, model.nbody):
        if model.body_parentid[b] in ids:
            ids.append(b)
    return np.array(ids)


def _check_int(name: str, value, minimum: int) -> None:
    if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= minimum):
        raise ValueError(f"{name}={value!r} is not valid; valid: an integer >= {minimum}")


__all__ = ["LegHopEnv", "InPlaceHopEnv", "BoomHopEnv"]
