"""Native Gymnasium vector environments of the VLLSA-leg on :class:`mujoco.batch.Batch` (numpy engine).

``gymnasium.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=N, **kwargs)`` (and
``BoomHop-v0``) gives this env with ``native_tick=False``, or where the C tick
kernel cannot be built; otherwise it gives the kernel's vector env
(:mod:`vllsa_gym.envs.vector_kernel`, faster, and with the sim-to-real
options), which shares this module's API, info layout and autoreset.  Here N
legs step together: the physics of all N on the batch's thread pool, and the controller (VMC and phase machine, their numpy batch
paths), the actuator and spring torque, the slider drive and the motor model as
numpy arithmetic over the batch (:class:`~vllsa_gym.envs.batch_plant.BatchLegPlant`).
Each sub-environment behaves exactly as one :class:`~vllsa_gym.envs.hop_env.LegHopEnv`
with the same keyword arguments: the same observation and action spaces
(batched), the same episode, the same reward terms.  The results equal N single
envs bit for bit on this machine (``tests/test_vector_env.py``).

## Autoreset

``metadata["autoreset_mode"]`` is :attr:`gymnasium.vector.AutoresetMode.NEXT_STEP`,
Gymnasium 1.x's default: the step in which a sub-environment terminates or
truncates returns its final observation; the next step ignores its action,
resets it and returns the reset observation, reward 0 and
``terminated = truncated = False``.

Resets are settled apart from the running episodes.  A sub-environment's next
initial pose (the stance r_0 plus the single env's reset noise) depends only on
its own generator, which draws only at resets, so it can be drawn and settled
before the episode ends without changing any number: every row that lacks its
next reset is settled at once (``settle_time`` under the controller, in a second
batch), and an autoreset copies the settled row (MuJoCo state, slider, energy
meters) into the main batch and gives the jump command.  One settle run thus
serves many resets instead of costing ``settle_time`` of ticks per step.

## Observations, actions, rewards, info

As the single env (see :mod:`vllsa_gym.envs.hop_env`), with a leading batch
dimension: observations (N, 15) float32, actions (N,) for the discrete modes
(``MultiDiscrete``) and (N, k) for the Box modes, rewards (N,) float64.
``info`` is a dict of arrays of length N: ``time``, ``phase`` (names),
``events`` and ``hop_lifts`` (object arrays of lists), ``hip_height``,
``foot_height``, ``contact``, ``slider_x``, ``stiffness``, ``power_*``,
``energy_*``, ``arc`` (and ``obstacle_cleared``, ``collided`` on the boom),
``reward_<term>`` after a step (0 for rows that reset in that step), and
``sim_error`` (strings, "" where none) with its mask ``_sim_error`` when a row
failed.

## Keyword arguments

Those of the single env (``action_mode``, ``n_levels``, ``vmc_residual``,
``decimation``, ``n_hops``, ``settle_time``, ``max_time``, ``vllsa_connected``,
``energy_weight``, ``lift_weight``, ``progress_weight``, ``clearance_bonus``,
``collision_penalty``, ``params``; validated by the single env, same messages),
plus ``num_envs`` (N ≥ 1) and ``nthread`` (threads of the batch, 0: all CPUs).
Not supported (NotImplementedError): non-default ``sim2real`` (latency, noise,
randomisation: the kernel's vector env has them), ``record_ticks=True``, a ``render_mode``, ``max_episode_steps``
(use ``max_time``), and ``settle_time=0``.
"""

from __future__ import annotations

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from vllsa_gym.actuator import reported_stiffness, torque_unchecked
from vllsa_gym.envs.batch_plant import BatchLegPlant
from vllsa_gym.envs.hop_env import FALL_HIP_HEIGHT, CONTROL_DT, BoomHopEnv, InPlaceHopEnv, LegHopEnv
from vllsa_gym.envs.models import BOOM_RADIUS, OBSTACLE_ARC, OBSTACLE_DEPTH
from vllsa_gym.envs.sim2real import Sim2RealOptions
from vllsa_gym.kinematics import inverse_kinematics
from vllsa_gym.observation import N_MEASURED, OBS_BOUND, OBS_SIZE, PHASE_OFFSET, TIME_IN_PHASE_INDEX
from vllsa_gym.phases import HopPhaseMachine, Phase

_PHASE_NAMES = np.array([p.name for p in Phase], dtype=object)
_FLIGHT_LOW, _FLIGHT_HIGH = int(Phase.EXTENSION), int(Phase.EXTEND_BACK)  # phases that track the foot's peak


class _LegEngine:
    """Controller and :class:`BatchLegPlant` of N rows, one control tick at a time (``LegHopEnv._tick`` on a batch).

    Holds what the single env keeps per tick: the measured signals, the tick
    count, the slider target and VMC offsets of the current action, the
    "policy has decided" flag of the retraction, the events and hop lifts.
    """

    def __init__(self, ref: LegHopEnv, n: int, nthread: int):
        self.n = n
        self.controller = ctl = ref.controller
        self.plant = BatchLegPlant(ref.mount, n, ref.params, ref.vllsa_connected, ref.plant.substeps, CONTROL_DT,
                                   nthread)
        self.machine = HopPhaseMachine(ctl.gains, n_legs=n, dt=CONTROL_DT, n_hops=ref.n_hops, leg=ref.params.leg)
        self._tolerance = ref.params.slider.tolerance
        spring = ref.params.spring
        self._theta0, self._i, self._q_max = spring.theta0, spring.i, spring.q_max
        self._yaw = self.plant.idx.yaw_qpos
        self.reset(np.full(n, ctl.x_high))
        self._safe = tuple(float(v[0]) for v in self.meas[:5])  # finite inputs for rows that do not run

    def reset(self, slider_x: np.ndarray, theta_H=None, theta_K=None) -> None:
        """``LegHopEnv.reset`` up to the settle, on every row (slider [m], joint angles [rad], arrays (N,))."""
        n = self.n
        self.machine.reset()
        self.plant.reset(slider_x, theta_H, theta_K)
        self.meas = self.plant.sensors()
        self.tick_count = np.zeros(n, dtype=np.int64)
        self.slider_target = np.array(slider_x, dtype=float)
        self.dh_extend, self.dh_retract, self.dd = np.zeros(n), np.zeros(n), np.zeros(n)
        self.decided = np.ones(n, dtype=bool)
        self.hop_peak = np.zeros(n)
        self.hop_lifts: list[list[float]] = [[] for _ in range(n)]
        self.events: list[list[tuple[int, str]]] = [[] for _ in range(n)]
        self.arc_start = self.arc()

    def settle(self, ticks: int, ids=None) -> None:
        """``ticks`` control ticks of the rows ``ids`` (None: all) from their reset, then forget their events."""
        run = np.ones(self.n, dtype=bool)
        if ids is not None:
            run[:] = False
            run[ids] = True
        for _ in range(ticks):
            self.tick(run, ids)
        for events in self.events:
            events.clear()

    def arc(self) -> np.ndarray:
        """Arc run of the hip along the boom, R·yaw [m] (0 in-place), (N,)."""
        if self._yaw is None:
            return np.zeros(self.n)
        return BOOM_RADIUS * self.plant.qpos[:, self._yaw]

    def tick(self, run: np.ndarray, ids) -> tuple[np.ndarray, np.ndarray]:
        """Controller and plant for one tick (as ``LegHopEnv._tick``); physics only for the ``run`` rows
        (``ids`` their indices, None when all run); the other rows' results are to be discarded.

        Returns (landed, lift): where a hop landed in this tick, and its foot lift [m].
        """
        vmc, machine = self.controller.vmc, self.machine
        theta_H, theta_K, dtheta_H, dtheta_K, slider_x = self.meas[:5]
        if ids is not None:  # rows that do not run get finite inputs (a failed row may hold NaN)
            theta_H, theta_K, dtheta_H, dtheta_K, slider_x = (
                np.where(run, v, safe) for v, safe in zip((theta_H, theta_K, dtheta_H, dtheta_K, slider_x), self._safe))
        phase = machine.phase  # before the update: it selects the action's VMC offsets (Targets.target_offset)
        started = phase != int(Phase.INITIAL)
        off_d = np.where(started, self.dd, 0.0)
        off_h = np.where(phase == int(Phase.RETRACTION), self.dh_retract, np.where(started, self.dh_extend, 0.0))
        ready = self.decided & (np.abs(slider_x - self.slider_target) <= self._tolerance)
        state = vmc.foot_state(theta_H, theta_K, dtheta_H, dtheta_K)
        machine.update(state.h, state.h_dot, theta_K, ready)
        tau_vllsa = self._vllsa_knee_torque(theta_K, slider_x)
        r_d = machine.r_d
        r_d[:, 0] += off_d
        r_d[:, 1] += off_h
        tau = vmc.torques(state, r_d, machine.kp, machine.kd, machine.contact, tau_vllsa).tau_M
        self.plant.tick(tau[:, 0], tau[:, 1], self.slider_target, ids)
        self.meas = self.plant.sensors()
        self.tick_count += run
        landed = np.zeros(self.n, dtype=bool)
        lift = np.zeros(self.n)
        for event in machine.pop_events():
            leg = event.leg
            if not run[leg]:
                continue
            self.events[leg].append((int(self.tick_count[leg]), event.phase.name))
            if event.phase == Phase.RETRACTION:
                self.decided[leg] = False
            if event.phase == Phase.LANDING:
                landed[leg], lift[leg] = True, self.hop_peak[leg]
                self.hop_lifts[leg].append(float(self.hop_peak[leg]))
                self.hop_peak[leg] = 0.0
        now = machine.phase
        foot = self.plant.foot_height
        higher = run & (now >= _FLIGHT_LOW) & (now <= _FLIGHT_HIGH) & (foot > self.hop_peak)
        self.hop_peak = np.where(higher, foot, self.hop_peak)
        return landed, lift

    def _vllsa_knee_torque(self, theta_K: np.ndarray, slider_x: np.ndarray) -> np.ndarray:
        """The controller's open-loop τ_knee = τ(q, x)/i [N·m] (as ``HopController.vllsa_knee_torque``)."""
        if not self.controller.vllsa_connected:
            return np.zeros(self.n)
        q = np.minimum(np.maximum((theta_K - self._theta0) / self._i, 0.0), self._q_max)
        return torque_unchecked(self.controller.params.spring, q, slider_x) / self._i

    def load(self, rows: np.ndarray, snap: dict, slider_x: float, settle_ticks: int) -> None:
        """Put settled rows (``snap`` from :meth:`BatchLegPlant.save_rows`) into ``rows`` and give the jump command."""
        self.plant.load_rows(rows, snap)
        self.meas = self.plant.sensors()
        mask = np.zeros(self.n, dtype=bool)
        mask[rows] = True
        others = [e for e in self.machine.pop_events() if not mask[e.leg]]
        self.machine.reset(mask)
        self.machine.pop_events()  # the "reset" entries (the single env clears the settle's events)
        self.machine.events.extend(others)
        self.machine.command_jump(mask)
        self.tick_count[rows] = settle_ticks
        self.slider_target[rows] = slider_x
        self.dh_extend[rows] = self.dh_retract[rows] = self.dd[rows] = 0.0
        self.decided[rows] = True
        self.hop_peak[rows] = 0.0
        for r in rows:
            self.hop_lifts[r] = []
            self.events[r] = []


class LegHopVectorEnv(VectorEnv):
    """N VLLSA-legs on one MuJoCo batch (see the module docstring); base of the mount classes.

    Args:
        num_envs: number of sub-environments N (≥ 1).
        nthread: threads of the MuJoCo batch (0: all CPUs).
        **kwargs: the single env's keyword arguments (:class:`LegHopEnv`).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}
    single_env_class: type[LegHopEnv] = InPlaceHopEnv

    def __init__(self, num_envs: int = 1, nthread: int = 0, **kwargs):
        check_vector_args(num_envs, nthread, kwargs, sim2real=False)
        # the single env validates the options and holds the shared parts (controller, action adapter, spaces)
        self.reference = ref = self.single_env_class(**kwargs)
        if ref.settle_ticks < 1:
            raise NotImplementedError("settle_time=0 is not supported by the vector env; "
                                      f"valid: settle_time >= {CONTROL_DT} s")
        self.num_envs = n = int(num_envs)
        self._nthread = int(nthread)
        self.render_mode = None
        self.single_observation_space = ref.observation_space
        self.single_action_space = ref.action_space
        self.observation_space = batch_space(ref.observation_space, n)
        self.action_space = batch_space(ref.action_space, n)
        self.dt = ref.dt
        self.controller = ref.controller
        self.engine = _LegEngine(ref, n, self._nthread)
        self.plant, self.machine = self.engine.plant, self.engine.machine
        self._settler: _LegEngine | None = None  # settles resets apart from the running episodes
        self._term_names = ref._term_names()
        self._w = ref.weights
        self._stance = tuple(float(a) for a in inverse_kinematics(*ref.controller.gains.r_0, ref.params.leg.L_T,
                                                                   ref.params.leg.L_S))
        self._rows = np.arange(n)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._angles = np.zeros((n, 2))  # next reset's initial (θ_H, θ_K) [rad], drawn ahead (see _draw_angles)
        self._have_angles = np.zeros(n, dtype=bool)
        self._pending: dict[str, np.ndarray] | None = None  # next reset's settled rows (default options)
        self._have_pending = np.zeros(n, dtype=bool)
        self._autoreset = np.zeros(n, dtype=bool)
        self._started = False
        self._collided, self._cleared = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self._arc_last, self._energy_mark = np.zeros(n), np.zeros(n)

    # -- gymnasium API ----------------------------------------------------
    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        """Reset all sub-environments (or those of ``options["reset_mask"]``, a bool array (N,)).

        ``seed``: None, an int (sub-environment i gets ``seed + i``, as
        gymnasium's vector envs) or a list of N seeds (None entries keep the
        generator).  ``options["stiffness"]``: ``"high"`` (default) or ``"low"``,
        as the single env.
        """
        seeds, mask, options = reset_request(self, seed, options, self._started)
        super().reset(seed=seeds[0])
        slider_x = self.reference.initial_slider(options)
        rows = self._rows if mask is None else mask
        for r in rows:
            if seeds[r] is not None:
                self._rngs[r] = seeding.np_random(seeds[r])[0]
                self._have_angles[r] = self._have_pending[r] = False
            elif self._rngs[r] is None:
                self._rngs[r] = seeding.np_random()[0]
        if mask is None:
            self._reset_all(slider_x)
        else:
            self._reset_rows(rows, slider_x)
        self._autoreset[rows] = False
        return self._obs(), self._info()

    def step(self, actions):
        """One policy step of every sub-environment (``decimation`` control ticks, fewer where an episode ends)."""
        if not self._started:
            raise ValueError("step() before reset(); valid: call reset() first")
        eng = self.engine
        resetting = self._autoreset.copy()
        stepping = ~resetting
        target, dh_e, dh_r, dd = self.reference.actions.decode_batch(actions, stepping)
        eng.decided |= stepping
        eng.slider_target = np.where(stepping, target, eng.slider_target)
        eng.dh_extend = np.where(stepping, dh_e, eng.dh_extend)
        eng.dh_retract = np.where(stepping, dh_r, eng.dh_retract)
        eng.dd = np.where(stepping, dd, eng.dd)
        n = self.num_envs
        terms = {name: np.zeros(n) for name in self._term_names}
        terminated, truncated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        run = stepping.copy()
        final = None  # obs, info and energy of the rows that ended within the step, at their last tick
        for _ in range(self.reference.decimation):
            if not run.any():
                break
            landed, lift = eng.tick(run, None if run.all() else np.flatnonzero(run))
            terms["lift"] = np.where(landed, terms["lift"] + self._w["lift"] * lift, terms["lift"])
            self._step_terms(terms, run)
            term_now = run & ((self.plant.sim_error != "") | self._ended())
            trunc_now = run & ~term_now & (eng.tick_count >= self.reference.max_ticks)
            ended = term_now | trunc_now
            if ended.any():
                final = self._capture(final, ended)
                terminated |= term_now
                truncated |= trunc_now
                run &= ~ended
        energy = self._energy_total()
        if final is not None:
            energy = np.where(final["rows"], final["energy"], energy)
        terms["energy"] = np.where(stepping, -self._w["energy"] * (energy - self._energy_mark), 0.0)
        self._energy_mark = np.where(stepping, energy, self._energy_mark)
        reward = terms[self._term_names[0]].copy()
        for name in self._term_names[1:]:
            reward = reward + terms[name]
        if resetting.any():
            self._reset_rows(np.flatnonzero(resetting), self.controller.x_high)
        obs, info = self._obs(), self._info()
        errors = self.plant.sim_error.copy()
        if final is not None:
            rows = final["rows"]
            obs[rows] = final["obs"][rows]
            for key, value in final["info"].items():
                info[key][rows] = value[rows]
            errors[rows] = final["sim_error"][rows]
        errors[resetting] = ""
        add_step_info(info, terms, errors)
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, info

    def render(self):
        """No render modes (``render_mode`` is rejected at construction)."""
        return None

    def close_extras(self, **kwargs) -> None:
        """Release the reference env (the batches free themselves)."""
        self.reference.close()

    # -- resets -----------------------------------------------------------
    def _draw_angles(self, rows: np.ndarray) -> np.ndarray:
        """Initial (θ_H, θ_K) [rad] of the next episode of ``rows``: the stance r_0 plus the single env's
        reset noise, drawn from each row's generator once per episode (kept until that reset happens)."""
        scale = self.reference.reset_noise_scale
        for r in rows:
            if not self._have_angles[r]:
                noise = self._rngs[r].uniform(-scale, scale, size=2)
                self._angles[r] = (self._stance[0] + noise[0], self._stance[1] + noise[1])
                self._have_angles[r] = True
        return self._angles[rows]

    def _reset_all(self, slider_x: float) -> None:
        """The single env's reset on every row, in the main batch."""
        ref, eng = self.reference, self.engine
        angles = self._draw_angles(self._rows)
        self._have_angles[:] = self._have_pending[:] = False
        eng.reset(np.full(self.num_envs, slider_x), angles[:, 0].copy(), angles[:, 1].copy())
        eng.settle(ref.settle_ticks)
        eng.machine.pop_events()
        eng.machine.command_jump()
        self._collided[:] = self._cleared[:] = False
        self._arc_last = eng.arc()
        self._energy_mark = self._energy_total()
        self._started = True

    def _reset_rows(self, rows: np.ndarray, slider_x: float) -> None:
        """Reset ``rows`` from settled rows: the pending ones (settled ahead, default options) or fresh ones."""
        default = slider_x == self.controller.x_high
        missing = rows[~(self._have_pending[rows] & default)]
        if missing.size:
            # settle every row that lacks its next reset at once: one settle run serves many resets
            todo = np.flatnonzero(~self._have_pending) if default else missing
            self._settle_pending(todo, slider_x)
        snap = {key: value[rows] for key, value in self._pending.items()}
        self.engine.load(rows, snap, slider_x, self.reference.settle_ticks)
        self._collided[rows] = self._cleared[rows] = False
        self.engine.arc_start[rows] = snap["arc_start"]
        self._arc_last[rows] = snap["arc_last"]
        self._energy_mark[rows] = snap["energy_mark"]
        self._have_pending[rows] = self._have_angles[rows] = False

    def _settle_pending(self, rows: np.ndarray, slider_x: float) -> None:
        """Run the single env's reset (pose, settle) of ``rows`` in the settling batch and keep the result."""
        if self._settler is None:
            self._settler = _LegEngine(self.reference, self.num_envs, self._nthread)
        eng, n = self._settler, self.num_envs
        theta = np.tile(np.array(self._stance), (n, 1))  # rows not settled: any finite pose
        theta[rows] = self._draw_angles(rows)
        eng.reset(np.full(n, slider_x), theta[:, 0].copy(), theta[:, 1].copy())
        eng.settle(self.reference.settle_ticks, rows)
        snap = eng.plant.save_rows(rows)
        hip, knee, slider = eng.plant.energy
        snap["arc_start"] = eng.arc_start[rows]
        snap["arc_last"] = eng.arc()[rows]
        snap["energy_mark"] = (hip + knee + slider)[rows]
        if self._pending is None:
            self._pending = {key: np.zeros((n,) + value.shape[1:], dtype=value.dtype) for key, value in snap.items()}
        for key, value in snap.items():
            self._pending[key][rows] = value
        self._have_pending[rows] = slider_x == self.controller.x_high

    def _capture(self, final: dict | None, ended: np.ndarray) -> dict:
        """Keep the observation, info and energy of the rows ``ended`` at this tick (their step's outputs)."""
        obs, info, energy = self._obs(), self._info(), self._energy_total()
        if final is None:
            return {"rows": ended.copy(), "obs": obs, "info": info, "energy": energy,
                    "sim_error": self.plant.sim_error.copy()}
        final["rows"] |= ended
        final["obs"][ended] = obs[ended]
        for key, value in info.items():
            final["info"][key][ended] = value[ended]
        final["energy"][ended] = energy[ended]
        final["sim_error"][ended] = self.plant.sim_error[ended]
        return final

    # -- hooks for the mounts --------------------------------------------
    def _step_terms(self, terms: dict, run: np.ndarray) -> None:
        """Add this tick's mount-specific reward terms of the ``run`` rows."""

    def _ended(self) -> np.ndarray:
        return self.machine.done

    def _mount_info(self, info: dict) -> None:
        """Add the mount's info keys."""

    # -- observation and info ---------------------------------------------
    def _energy_total(self) -> np.ndarray:
        hip, knee, slider = self.plant.energy
        return hip + knee + slider  # the single env's sum(plant.energy), same order

    def _obs(self) -> np.ndarray:
        eng = self.engine
        return batch_observation(eng.meas, eng.slider_target, self.machine.phase, self.machine.time_in_phase)

    def _info(self) -> dict:
        eng, plant = self.engine, self.plant
        info = batch_info(self.reference, eng.tick_count, self.machine.phase, eng.events, eng.hop_lifts,
                          plant.hip_height, plant.foot_height, plant.foot_in_contact, plant.slider.state.x,
                          plant.power.T, plant.energy, eng.arc() - eng.arc_start)
        self._mount_info(info)
        return info


class InPlaceHopVectorEnv(LegHopVectorEnv):
    """N VLLSA-legs on vertical rails (the vector twin of :class:`InPlaceHopEnv`)."""

    single_env_class = InPlaceHopEnv


class BoomHopVectorEnv(LegHopVectorEnv):
    """N VLLSA-legs on booms over the obstacle (the vector twin of :class:`BoomHopEnv`)."""

    single_env_class = BoomHopEnv

    def _step_terms(self, terms: dict, run: np.ndarray) -> None:
        arc = self.engine.arc()
        terms["progress"] = np.where(run, terms["progress"] + self._w["progress"] * (arc - self._arc_last),
                                     terms["progress"])
        self._arc_last = np.where(run, arc, self._arc_last)
        hit = run & self.plant.touches_obstacle & ~self._collided
        self._collided |= hit
        terms["collision"] = np.where(hit, terms["collision"] - self._w["collision"], terms["collision"])
        passed = run & ~self._cleared & ~self._collided & (arc - self.engine.arc_start > OBSTACLE_ARC + OBSTACLE_DEPTH)
        self._cleared |= passed
        terms["clearance"] = np.where(passed, terms["clearance"] + self._w["clearance"], terms["clearance"])

    def _ended(self) -> np.ndarray:
        return self.machine.done | self._collided | (self.plant.hip_height < FALL_HIP_HEIGHT)

    def _mount_info(self, info: dict) -> None:
        info["obstacle_cleared"] = self._cleared.copy()
        info["collided"] = self._collided.copy()


def batch_observation(sensors, slider_target, phase, time_in_phase) -> np.ndarray:
    """The single env's observation for a batch, (N, OBS_SIZE) float32 in :mod:`vllsa_gym.observation`'s
    layout: ``sensors`` the 7 measured arrays (θ_H, θ_K [rad], θ̇_H, θ̇_K [rad/s], slider x [m], hip and
    knee current [A]), slider targets [m], phases (ints) and times in phase [s], each (N,); clipped to
    ±OBS_BOUND and NaN → 0 before the cast, as :func:`~vllsa_gym.observation.build_observation`."""
    n = len(slider_target)
    values = np.zeros((n, OBS_SIZE))
    for col, value in zip(range(N_MEASURED), (*sensors[:5], slider_target, *sensors[5:7])):
        values[:, col] = value
    values[np.arange(n), PHASE_OFFSET + np.asarray(phase, dtype=int)] = 1.0
    values[:, TIME_IN_PHASE_INDEX] = time_in_phase
    values = np.clip(values, -OBS_BOUND, OBS_BOUND)
    return np.where(np.isnan(values), 0.0, values).astype(np.float32)


def batch_info(ref: LegHopEnv, ticks, phase, events, hop_lifts, hip_height, foot_height, contact, slider_x,
               power, energy, arc) -> dict:
    """The single env's info for a batch, a dict of arrays (N,): from the tick counts, phases (ints), each
    row's event and hop-lift lists, hip and foot heights [m], foot contact, slider positions [m], the
    (hip, knee, slider) powers [W] and energies [J], and the arc run [m]; ``ref`` gives the spring and
    whether it is connected (``stiffness``)."""
    n = len(ticks)
    x = np.array(slider_x, dtype=float)
    events_column, lifts_column = np.empty(n, dtype=object), np.empty(n, dtype=object)
    for r in range(n):
        events_column[r], lifts_column[r] = list(events[r]), list(hop_lifts[r])
    return {
        "time": np.asarray(ticks) * CONTROL_DT,
        "phase": _PHASE_NAMES[np.asarray(phase, dtype=int)],
        "events": events_column,
        "hip_height": np.array(hip_height, dtype=float),
        "foot_height": np.array(foot_height, dtype=float),
        "contact": np.array(contact, dtype=bool),
        "slider_x": x,
        "stiffness": reported_stiffness(ref.params.spring, x) if ref.vllsa_connected else np.zeros(n),
        "power_hip": np.array(power[0], dtype=float), "power_knee": np.array(power[1], dtype=float),
        "power_slider": np.array(power[2], dtype=float),
        "energy_hip": np.array(energy[0], dtype=float), "energy_knee": np.array(energy[1], dtype=float),
        "energy_slider": np.array(energy[2], dtype=float),
        "hop_lifts": lifts_column,
        "arc": np.array(arc, dtype=float),
    }


def add_step_info(info: dict, terms: dict, errors: np.ndarray) -> None:
    """A step's additions to :func:`batch_info`: ``reward_<term>`` per term, and ``sim_error`` (texts, ""
    where none) with its mask ``_sim_error`` when a row failed."""
    for name, value in terms.items():
        info[f"reward_{name}"] = value
    if (errors != "").any():
        info["sim_error"], info["_sim_error"] = errors, errors != ""


def check_vector_args(num_envs, nthread, kwargs: dict, sim2real: bool) -> None:
    """Validate a vector env's own arguments; raise NotImplementedError for the single env's options no
    vector env implements (and for non-default ``sim2real`` unless the env supports it)."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs={num_envs!r} is not valid; valid: an integer >= 1")
    if isinstance(nthread, bool) or not isinstance(nthread, (int, np.integer)) or nthread < 0:
        raise ValueError(f"nthread={nthread!r} is not valid; valid: an integer >= 0 (0: all CPUs)")
    options = kwargs.get("sim2real")
    if not sim2real and options is not None and options != Sim2RealOptions():
        raise NotImplementedError(f"sim2real={options!r} is not supported by the numpy batch vector env; valid: "
                                  "None or Sim2RealOptions() (the kernel vector env, native_tick=None or True, "
                                  "supports every option)")
    if kwargs.get("record_ticks"):
        raise NotImplementedError("record_ticks=True is not supported by the vector env; valid: False "
                                  "(record with the single env)")
    if kwargs.get("render_mode") is not None:
        raise NotImplementedError(f"render_mode={kwargs['render_mode']!r} is not supported by the vector env; "
                                  "valid: None (render with the single env)")
    if kwargs.pop("max_episode_steps", None) is not None:
        raise NotImplementedError("max_episode_steps is not supported by the vector env; valid: None "
                                  "(the episode length is max_time [s])")


def reset_request(venv, seed, options: dict | None, started: bool):
    """A vector reset's arguments, checked: (seed per sub-environment, rows to reset (None: all), options
    without ``reset_mask``); ``options["stiffness"]`` is validated by the single env."""
    n = venv.num_envs
    if seed is None or isinstance(seed, (int, np.integer)):
        seeds = [None if seed is None else int(seed) + i for i in range(n)]
    else:
        seeds = list(seed)
        if len(seeds) != n:
            raise ValueError(f"seed has {len(seeds)} entries; valid: a list of num_envs={n} seeds")
    options = dict(options or {})
    mask = options.pop("reset_mask", None)
    if mask is not None:
        mask = np.asarray(mask)
        if mask.dtype != np.bool_ or mask.shape != (n,) or not mask.any():
            raise ValueError(f"options['reset_mask'] of dtype {mask.dtype} and shape {mask.shape} is not valid; "
                             f"valid: a bool array of shape ({n},) with at least one True")
        if not started:
            raise ValueError("options['reset_mask'] needs a full reset() first")
    venv.reference.initial_slider(options)  # validates options["stiffness"]
    return seeds, None if mask is None else np.flatnonzero(mask), options


__all__ = ["LegHopVectorEnv", "InPlaceHopVectorEnv", "BoomHopVectorEnv"]
