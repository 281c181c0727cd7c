"""The native Gymnasium vector envs of the VLLSA-leg: N single envs' ticks in one threaded C call per step.

``gymnasium.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=N, **kwargs)`` (and
``BoomHop-v0``) gives a :class:`LegHopVectorEnv` where the C kernel of
:mod:`vllsa_gym.envs.native_tick` applies (``native_tick`` as the single env's:
None where it applies, True: it or an error); with ``native_tick=False``, or
where the kernel is missing, it gives gymnasium's
:class:`~gymnasium.vector.SyncVectorEnv` of N Python single envs (the reference
implementation, same spaces, same autoreset, every keyword argument).

Each sub-environment of :class:`LegHopVectorEnv` is a
:class:`~vllsa_gym.envs.hop_env.LegHopEnv` with its own MuJoCo model and data.
Its Python objects do its resets up to the settling (generator, randomised
parameters, pose, plant, controller); from there its state lives in row r of
the batch's arrays, and :func:`~vllsa_gym.envs.native_library.run_batch` runs
every row's ticks (a step's, or a reset's settling and jump command) in C calls
on a thread pool, on all cores.  The
kernel does the Python tick's arithmetic in the same order, so the results are
those of N Python single envs exactly (``tests/test_vector_env.py`` compares
observations, rewards and infos with ``==``), with every keyword argument of
the single env (the sim-to-real options included), and the observation,
reward and info come from the arrays without a Python loop over the ticks.

## Autoreset

``autoreset_mode`` (keyword argument, in ``metadata["autoreset_mode"]``) as
gymnasium's :class:`~gymnasium.vector.SyncVectorEnv`:
:attr:`~gymnasium.vector.AutoresetMode.NEXT_STEP` (default, Gymnasium 1.x's):
the step in which a sub-environment terminates or truncates returns its final
observation; the next step ignores its action, resets it and returns the reset
observation, reward 0 and ``terminated = truncated = False``.
``SAME_STEP``: that step resets it at once and returns the reset observation,
the final one in ``info["final_obs"]`` and its info in ``info["final_info"]``.
``DISABLED``: no reset; reset the ended rows with
``reset(options={"reset_mask": ...})`` before the next step (a step of an
ended row raises ValueError).

## Observations, actions, rewards, info

As the single env (see :mod:`vllsa_gym.envs.hop_env`), with a leading batch
dimension: observations (N, 15) float32, actions (N,) for the discrete modes
(``MultiDiscrete``) and (N, k) for the Box modes, rewards (N,) float64.
``info`` is gymnasium's vector info, key by key that of a ``SyncVectorEnv`` of
the same single envs (:meth:`~gymnasium.vector.VectorEnv._add_info`): an array
of length N per key of the single envs' infos and its mask ``_key``, True in
the rows whose env returned the key, the other rows 0, False or None.  The
keys: ``time``, ``phase`` (names), ``events`` and ``hop_lifts`` (object arrays
of lists), ``hip_height``, ``foot_height``, ``contact``, ``slider_x``,
``stiffness``, ``power_*``, ``energy_*``, ``arc`` (and ``obstacle_cleared``,
``collided`` on the boom) in the rows that reset or stepped; ``reward_<term>``
in the rows that stepped (not those that reset in the step); ``sim_error`` in
the rows whose step failed (present only then).

## Sub-environments: call, get_attr, set_attr

As ``SyncVectorEnv``'s, on the sub-environments ``rows``: ``call(name, ...)``
calls a method (or reads an attribute) of each, ``get_attr(name)`` reads one,
``set_attr(name, values)`` sets one (a value for all or a list of N).  The
kernel keeps an episode's constants in its arrays, so ``set_attr`` re-reads
them at once: :data:`SETTABLE_ATTRIBUTES` take effect as on the single env
(``max_ticks``, ``weights``, ``fall_hip_height`` from the next tick;
``reset_noise_scale``, ``params`` at the next reset); an attribute that the
vector env shares across its rows (``decimation``, the spaces, ``sim2real``,
the controller, ...) is refused with ValueError (make the vector env with the
value instead), a new attribute is set.  ``call("reset")`` and
``call("step")`` are refused: the vector env's own ``reset`` and ``step`` do that.

## Keyword arguments

Those of the single env (validated by it, same messages), plus ``num_envs``
(N ≥ 1), ``nthread`` (threads of the kernel's batch call, 0: all CPUs) and
``autoreset_mode`` (above).
Not supported by either vector env (NotImplementedError): ``record_ticks=True``,
a ``render_mode`` and ``max_episode_steps`` (use ``max_time``).
"""

from __future__ import annotations

import copy
import functools
import os

import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv
from gymnasium.vector.utils import batch_space

from vllsa_gym.actuator import reported_stiffness
from vllsa_gym.envs.hop_env import CONTROL_DT, BoomHopEnv, InPlaceHopEnv, LegHopEnv
from vllsa_gym.envs.native_library import run_batch
from vllsa_gym.envs.native_tick import (CFG, EVENT_WIDTH, MAX_THREADS, MODES, OUT, SIM_ERROR_TEXTS, ST, STATUS_NAMES,
                                        NativeTicker, check_native_tick, kernel_applies, noise_draws, out_size)
from vllsa_gym.envs.sim2real import Sim2RealOptions
from vllsa_gym.observation import N_MEASURED, OBS_BOUND, OBS_SIZE, PHASE_OFFSET, TIME_IN_PHASE_INDEX
from vllsa_gym.phases import Phase

_PHASES = tuple(Phase)  # by value
_PHASE_NAMES = np.array([p.name for p in Phase], dtype=object)

_MEASURED = ST["MEASURED"] + np.arange(7)  # θ_H, θ_K, θ̇_H, θ̇_K, x, hip and knee currents (measured)
_OBS_COLUMNS = np.array([*_MEASURED[:5], ST["LOOP_SLIDER_TARGET"], *_MEASURED[5:]])
# the st slots of the observation's first N_MEASURED entries, in its order (the commanded slider 6th)
_CONTROLLER_STATUS = np.array([name.startswith("CONTROLLER") for name in STATUS_NAMES])
# by kernel status code: a tick left to the Python controller, which raises
_TERMINATED, _TRUNCATED = (list(STATUS_NAMES).index(name) for name in ("TERMINATED", "TRUNCATED"))
_STEP, _RESET = MODES.index("STEP"), MODES.index("RESET")

SETTABLE_ATTRIBUTES = ("max_ticks", "weights", "fall_hip_height", "reset_noise_scale", "params")
"""The sub-environments' attributes that :meth:`LegHopVectorEnv.set_attr` sets (see the module docstring)."""


class LegHopVectorEnv(VectorEnv):
    """N VLLSA-legs stepped by the C kernel on every core (see the module docstring).

    Args:
        num_envs: number of sub-environments N (≥ 1).
        nthread: threads of the kernel's batch call (0: all CPUs).
        autoreset_mode: a :class:`~gymnasium.vector.AutoresetMode` (or its value), as ``SyncVectorEnv``'s.
        **kwargs: the single env's keyword arguments (:class:`LegHopEnv`), all of them supported
            except ``record_ticks=True``, a ``render_mode`` and ``max_episode_steps``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}
    single_env_class: type[LegHopEnv] = InPlaceHopEnv

    def __init__(self, num_envs: int = 1, nthread: int = 0,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **kwargs):
        check_vector_args(num_envs, nthread, kwargs)
        self.autoreset_mode = autoreset_mode_of(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        if kwargs.pop("native_tick", None) is False:
            raise ValueError("native_tick=False is not valid for the kernel vector env; valid: None or True "
                             "(gymnasium.make_vec(..., native_tick=False) gives a SyncVectorEnv of Python envs)")
        self.num_envs = n = int(num_envs)
        self.reference = ref = self.single_env_class(native_tick=True, **kwargs)
        # copies of a fresh env (its generator not made yet), 4x faster than compiling each model
        self.rows = [ref] + [copy.deepcopy(ref) for _ in range(n - 1)]
        self.cfg = np.zeros((n, CFG["SIZE"]))
        self.st = np.zeros((n, ST["SIZE"]))
        for r, env in enumerate(self.rows):  # each row's ticker writes into its row of the batch's arrays
            env._native = NativeTicker(env, self.cfg[r], self.st[r])
        self._ticks = max(ref.decimation, ref.settle_ticks)
        self.out = np.zeros((n, out_size(self._ticks)))
        self._models = np.array([env.plant.model._address for env in self.rows], dtype=np.uint64)
        self._datas = np.array([env.plant.data._address for env in self.rows], dtype=np.uint64)
        self._nthread = min(int(nthread) or os.cpu_count() or 1, MAX_THREADS)
        self._n_ticks = np.zeros(n, dtype=np.int32)
        self._modes = np.zeros(n, dtype=np.int32)
        self._noise = None  # (N, ticks, N_NOISE) sensor noise of a call, when the sim2real options have any
        self.render_mode = None
        self.single_observation_space = ref.observation_space
        self.single_action_space = ref.action_space
        self.observation_space = batch_space(ref.observation_space, n)
        self.action_space = batch_space(ref.action_space, n)
        self.dt = ref.dt
        self.controller = ref.controller
        self._term_names = ref._term_names()
        self._energy_weight = np.full(n, float(ref.weights["energy"]))  # per row: set_attr("weights") may differ
        self._boom = ref.plant.idx.yaw_qpos is not None
        self._events: list[list[tuple[int, str]]] = [[] for _ in range(n)]
        self._hop_lifts: list[list[float]] = [[] for _ in range(n)]
        self._energy_mark = np.zeros(n)
        self._autoreset = np.zeros(n, dtype=bool)
        self._started = False

    # -- gymnasium API ----------------------------------------------------
    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        """Reset all sub-environments (or those of ``options["reset_mask"]``, a bool array (N,)).

        ``seed``: None, an int (sub-environment i gets ``seed + i``) or a list of N seeds (None
        entries keep the generator); ``options["stiffness"]``: ``"high"`` (default) or ``"low"``.
        """
        seeds, rows, options = reset_request(self, seed, options, self._started)
        rows = np.arange(self.num_envs) if rows is None else rows
        super().reset(seed=seeds[0])
        for r in rows:
            self._prepare(r, seeds[r], options)
        resetting = np.zeros(self.num_envs, dtype=bool)
        resetting[rows] = True
        self._run(resetting, np.zeros(self.num_envs, dtype=bool))
        self._autoreset[rows] = False
        self._started = True
        return self._obs(), vector_info(self._info(), resetting)

    def step(self, actions):
        """One policy step of every sub-environment (``decimation`` control ticks, fewer where an episode ends)."""
        if not self._started:
            raise ValueError("step() before reset(); valid: call reset() first")
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._autoreset.any():
            raise ValueError(f"sub-environment(s) {np.flatnonzero(self._autoreset).tolist()} ended and "
                             "autoreset_mode is DISABLED; valid: reset them with reset(options={'reset_mask': "
                             "mask}) before the next step")
        resetting = self._autoreset.copy() if mode == AutoresetMode.NEXT_STEP else np.zeros(self.num_envs, bool)
        stepping = ~resetting
        target, dh_e, dh_r, dd = self.reference.actions.decode_batch(actions, stepping)
        st = self.st
        for name, value in (("LOOP_SLIDER_TARGET", target), ("LOOP_DH_EXTEND", dh_e), ("LOOP_DH_RETRACT", dh_r), ("LOOP_DD", dd)):
            st[stepping, ST[name]] = value[stepping]
        st[stepping, ST["LOOP_DECIDED"]] = 1.0
        for r in np.flatnonzero(resetting):
            self._prepare(r, None, None)
        status = self._run(resetting, stepping)
        terminated = stepping & (status == _TERMINATED)
        truncated = stepping & (status == _TRUNCATED)
        out, n = self.out, self.num_envs
        terms = {name: np.where(stepping, out[:, OUT[name.upper()]], 0.0) for name in self._term_names
                 if name != "energy"}
        energy = self._energy_total()
        terms["energy"] = np.where(stepping, -self._energy_weight * (energy - self._energy_mark), 0.0)
        self._energy_mark = energy
        reward = np.zeros(n)
        for name in self._term_names:  # the single env's sum(terms.values()), in its order
            reward = reward + terms[name]
        errors = SIM_ERROR_TEXTS[st[:, ST["SIM_ERROR"]].astype(int)]
        ended = terminated | truncated
        obs, info = self._obs(), self._info()
        everyone = np.ones(n, dtype=bool)
        if mode == AutoresetMode.SAME_STEP and ended.any():  # the final step's results, then the reset
            final_obs = np.full(n, None, dtype=object)
            for r in np.flatnonzero(ended):
                final_obs[r] = obs[r].copy()
            final_info = vector_info(info, ended, terms, ended, errors)
            for r in np.flatnonzero(ended):
                self._prepare(r, None, None)
            self._run(ended, np.zeros(n, dtype=bool))
            obs, info = self._obs(), vector_info(self._info(), everyone, terms, stepping & ~ended, errors)
            info["final_obs"], info["_final_obs"] = final_obs, ended.copy()
            info["final_info"], info["_final_info"] = final_info, ended.copy()
            self._autoreset = np.zeros(n, dtype=bool)
        else:
            info = vector_info(info, everyone, terms, stepping, errors)
            self._autoreset = ended
        return obs, reward, terminated, truncated, info

    def call(self, name: str, *args, **kwargs) -> tuple:
        """Call method ``name`` of each sub-environment with ``args``, ``kwargs`` (an attribute: its value), as
        ``SyncVectorEnv.call``; ``reset`` and ``step`` are refused (the vector env's own do them)."""
        if name in ("reset", "step"):
            raise ValueError(f"call({name!r}) is not supported: the sub-environments' state lives in the kernel's "
                             f"arrays; valid: the vector env's own {name}()")
        results = []
        for env in self.rows:
            attribute = getattr(env, name)
            results.append(attribute(*args, **kwargs) if callable(attribute) else attribute)
        return tuple(results)

    def get_attr(self, name: str) -> tuple:
        """Attribute ``name`` of each sub-environment (as ``SyncVectorEnv.get_attr``, which is ``call(name)``)."""
        return self.call(name)

    def set_attr(self, name: str, values) -> None:
        """Set attribute ``name`` of the sub-environments: a list or tuple of N values, or one value for all.

        Raises:
            ValueError: not N values, or an attribute the vector env shares across its rows (not in
                :data:`SETTABLE_ATTRIBUTES`; a new attribute is set).
        """
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr({name!r}) got {len(values)} values; valid: one value or a list or tuple "
                             f"of num_envs={self.num_envs}")
        for r, value in enumerate(values):
            self.set_row_attr(r, name, value)

    def set_row_attr(self, r: int, name: str, value) -> None:
        """Set attribute ``name`` of sub-environment r (see :meth:`set_attr`), the kernel's copy of the
        episode's constants re-read at once."""
        env = self.rows[r]
        if name not in SETTABLE_ATTRIBUTES and hasattr(env, name):
            raise ValueError(f"set_attr({name!r}) is not supported by the kernel vector env: it shares {name} "
                             f"across its rows or keeps it in its arrays; valid: {list(SETTABLE_ATTRIBUTES)} or a "
                             "new attribute (make the vector env with the value, or with native_tick=False)")
        setattr(env, name, value)  # a kernel constant is copied into the row's constants at once (LegHopEnv)
        self._energy_weight[r] = env.weights["energy"]

    def render(self):
        """No render modes (``render_mode`` is rejected at construction)."""
        return None

    def close_extras(self, **kwargs) -> None:
        """Release the sub-environments."""
        for env in self.rows:
            env.close()

    # -- the ticks --------------------------------------------------------
    def _prepare(self, r: int, seed: int | None, options: dict | None) -> None:
        """Sub-environment r's reset up to the settling (Python), its state copied into row r."""
        env = self.rows[r]
        env._reset_pose(seed, options)
        env._native.pack()
        self._events[r] = []
        self._hop_lifts[r] = []

    def _run(self, resetting: np.ndarray, stepping: np.ndarray) -> np.ndarray:
        """One kernel call: a reset's settling and jump for the ``resetting`` rows, a step for the
        ``stepping`` ones; returns each row's status code (:data:`STATUS_NAMES`)."""
        ref, out = self.reference, self.out
        self._n_ticks[:] = np.where(resetting, ref.settle_ticks, np.where(stepping, ref.decimation, -1))
        self._modes[:] = np.where(resetting, _RESET, _STEP)
        out[:, OUT["LIFT"]:OUT["COLLISION"] + 1] = 0.0  # a step's reward terms start at 0
        out[:, OUT["N_EVENTS"]] = 0.0  # rows that do not run log nothing
        ran = self._n_ticks >= 0
        noise, before = self._draw_noise(ran)
        run_batch(self._models, self._datas, self.cfg, self.st, out, noise, self._n_ticks, self._modes, self._nthread)
        done = out[:, OUT["DONE"]].astype(int)
        codes = out[:, OUT["STATUS"]].astype(int)
        attention = _CONTROLLER_STATUS[codes]
        if before is not None:
            attention |= done < self._n_ticks
        for r in np.flatnonzero(ran & attention):  # in row order, as a loop over every row meets them
            if _CONTROLLER_STATUS[codes[r]]:
                raise ValueError(f"the controller of sub-environment {r} met a non-finite value "
                                 f"({STATUS_NAMES[codes[r]].lower()}); its episode cannot go on, reset it")
            # the generator back to the ticks that ran
            self.rows[r].np_random.bit_generator.state = before[r]
            noise_draws(self.rows[r], done[r])
        for r in np.flatnonzero(out[:, OUT["N_EVENTS"]] > 0):
            rows = out[r, OUT["EVENTS"]:OUT["EVENTS"] + EVENT_WIDTH * int(out[r, OUT["N_EVENTS"]])]
            for tick, phase, lift in rows.reshape(-1, EVENT_WIDTH).tolist():
                phase = _PHASES[int(phase)]
                self._events[r].append((int(tick), phase.name))
                if phase == Phase.LANDING:
                    self._hop_lifts[r].append(lift)
        if resetting.any():
            self._energy_mark[resetting] = self._energy_total()[resetting]
        return codes

    def _draw_noise(self, ran: np.ndarray):
        """Each ``ran`` row's (bool (N,)) sensor noise for its ticks of the call, from its own generator, and
        the generators' states before the draws (None, None without noise)."""
        if self.reference._native.noise_scales is None:
            return None, None
        if self._noise is None:
            self._noise = np.zeros((self.num_envs, self._ticks, len(self.reference._native.noise_scales)))
        before = {}
        for r in np.flatnonzero(ran):
            n = int(self._n_ticks[r])
            before[r] = self.rows[r].np_random.bit_generator.state
            self._noise[r, :n] = noise_draws(self.rows[r], n)
        return self._noise, before

    # -- observation and info ---------------------------------------------
    def _energy_total(self) -> np.ndarray:
        st = self.st
        return st[:, ST["HIP_ENERGY"]] + st[:, ST["KNEE_ENERGY"]] + st[:, ST["SL_ENERGY"]]  # sum(plant.energy)

    def _obs(self) -> np.ndarray:
        st = self.st
        return batch_observation(st[:, _OBS_COLUMNS], st[:, ST["PM_PHASE"]],
                                 (st[:, ST["PM_TICK"]] - st[:, ST["PM_START"]]) * CONTROL_DT)

    def _info(self) -> dict:
        st, out = self.st, self.out
        info = batch_info(self.reference, st[:, ST["LOOP_TICK"]], st[:, ST["PM_PHASE"]], self._events,
                          self._hop_lifts, out[:, OUT["HIP_HEIGHT"]], out[:, OUT["FOOT_HEIGHT"]],
                          out[:, OUT["CONTACT"]] != 0.0, st[:, ST["SL_X"]],
                          (st[:, ST["POWER_HIP"]], st[:, ST["POWER_KNEE"]], st[:, ST["SL_POWER"]]),
                          (st[:, ST["HIP_ENERGY"]], st[:, ST["KNEE_ENERGY"]], st[:, ST["SL_ENERGY"]]),
                          out[:, OUT["ARC"]] - self.cfg[:, CFG["ARC_START"]])
        if self._boom:
            info["obstacle_cleared"] = st[:, ST["CLEARED"]] != 0.0
            info["collided"] = st[:, ST["COLLIDED"]] != 0.0
        return info


class InPlaceHopVectorEnv(LegHopVectorEnv):
    """N VLLSA-legs on vertical rails on the C kernel (the vector twin of :class:`InPlaceHopEnv`)."""

    single_env_class = InPlaceHopEnv


class BoomHopVectorEnv(LegHopVectorEnv):
    """N VLLSA-legs on booms over the obstacle on the C kernel (the vector twin of :class:`BoomHopEnv`)."""

    single_env_class = BoomHopEnv


def batch_observation(measured, phase, time_in_phase) -> np.ndarray:
    """The single env's observation for a batch, (N, OBS_SIZE) float32 in :mod:`vllsa_gym.observation`'s
    layout: ``measured`` (N, N_MEASURED) its first entries in order (θ_H, θ_K [rad], θ̇_H, θ̇_K [rad/s],
    slider x, slider target [m], hip and knee current [A]), phases (ints) and times in phase [s], each (N,);
    clipped to ±OBS_BOUND and NaN → 0 before the cast, as :func:`~vllsa_gym.observation.build_observation`."""
    n = len(phase)
    values = np.zeros((n, OBS_SIZE))
    values[:, :N_MEASURED] = measured
    values[np.arange(n), PHASE_OFFSET + np.asarray(phase, dtype=int)] = 1.0
    values[:, TIME_IN_PHASE_INDEX] = time_in_phase
    np.clip(values, -OBS_BOUND, OBS_BOUND, out=values)
    values[np.isnan(values)] = 0.0
    return values.astype(np.float32)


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


def vector_info(info: dict, rows: np.ndarray, terms: dict | None = None, stepped: np.ndarray | None = None,
                errors: np.ndarray | None = None) -> dict:
    """Gymnasium's vector info (as ``SyncVectorEnv``'s ``_add_info`` builds it from the single envs' infos):
    the :func:`batch_info` arrays ``info`` in the ``rows`` (bool (N,)) whose env returned them, a step's
    reward ``terms`` as ``reward_<term>`` and the ``errors`` (texts, "" for none) as ``sim_error`` in the
    ``stepped`` rows; each key with its mask ``_key``, the other rows 0, False or None, keys no row has left out.
    The arrays given are used, not copied, where every row has the key (:func:`add_masked`)."""
    vector: dict = {}
    add_masked(vector, info, rows)
    if terms is not None:
        add_masked(vector, {f"reward_{name}": value for name, value in terms.items()}, stepped)
        add_masked(vector, {"sim_error": np.asarray(errors, dtype=object)}, stepped & (errors != ""))
    return vector


def add_masked(vector: dict, columns: dict, rows: np.ndarray) -> None:
    """Add each (N,) array of ``columns`` to ``vector`` in the ``rows`` only, with its mask ``_key``.

    The arrays are the caller's to give away: where every row has them they go in as they are, not copied."""
    if not rows.any():
        return
    every = rows.all()
    for key, column in columns.items():
        if every:
            value = column
        else:
            value = np.full(len(rows), None, dtype=object) if column.dtype == object else np.zeros_like(column)
            value[rows] = column[rows]
        vector[key], vector[f"_{key}"] = value, rows.copy()


def autoreset_mode_of(value) -> AutoresetMode:
    """``value`` as an :class:`~gymnasium.vector.AutoresetMode` (the enum or its value), else ValueError."""
    try:
        return value if isinstance(value, AutoresetMode) else AutoresetMode(value)
    except ValueError:
        raise ValueError(f"autoreset_mode={value!r} is not valid; valid: an AutoresetMode or one of "
                         f"{[mode.value for mode in AutoresetMode]}") from None


def check_vector_args(num_envs, nthread, kwargs: dict) -> None:
    """Validate a vector env's own arguments; raise NotImplementedError for the single env's options no
    vector env implements."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs={num_envs!r} is not valid; valid: an integer >= 1")
    if isinstance(nthread, bool) or not isinstance(nthread, (int, np.integer)) or nthread < 0:
        raise ValueError(f"nthread={nthread!r} is not valid; valid: an integer >= 0 (0: all CPUs)")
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


class PythonHopVectorEnv(SyncVectorEnv):
    """Gymnasium's :class:`~gymnasium.vector.SyncVectorEnv` of N Python single envs (``native_tick=False``),
    which also names a batch of actions of the wrong length."""

    def step(self, actions):
        if np.shape(actions)[:1] != (self.num_envs,):
            raise ValueError(f"actions has shape {np.shape(actions)}; valid: a batch of num_envs={self.num_envs} "
                             f"actions, shape {self.action_space.shape}")
        return super().step(actions)


def _vector_env(vector_class: type[LegHopVectorEnv], num_envs: int, nthread: int, native_tick: bool | None,
                autoreset_mode, kwargs: dict) -> VectorEnv:
    check_native_tick(native_tick)
    check_vector_args(num_envs, nthread, kwargs)
    mode = autoreset_mode_of(autoreset_mode)
    if kernel_applies(kwargs.get("sim2real") or Sim2RealOptions(), native_tick):
        return vector_class(num_envs, nthread, mode, **kwargs)
    make = functools.partial(vector_class.single_env_class, native_tick=False, **kwargs)
    make().close()  # the single env validates the keyword arguments once, with its messages
    return PythonHopVectorEnv([make] * int(num_envs), autoreset_mode=mode)


def inplace_vector_env(num_envs: int = 1, nthread: int = 0, native_tick: bool | None = None,
                       autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **kwargs) -> VectorEnv:
    """``gymnasium.make_vec("vllsa_gym/InPlaceHop-v0", ...)``: the kernel vector env where the kernel applies
    (``native_tick`` as the single env's), else a ``SyncVectorEnv`` of Python single envs."""
    return _vector_env(InPlaceHopVectorEnv, num_envs, nthread, native_tick, autoreset_mode, kwargs)


def boom_vector_env(num_envs: int = 1, nthread: int = 0, native_tick: bool | None = None,
                    autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **kwargs) -> VectorEnv:
    """``gymnasium.make_vec("vllsa_gym/BoomHop-v0", ...)``, as :func:`inplace_vector_env`."""
    return _vector_env(BoomHopVectorEnv, num_envs, nthread, native_tick, autoreset_mode, kwargs)


__all__ = ["LegHopVectorEnv", "InPlaceHopVectorEnv", "BoomHopVectorEnv", "PythonHopVectorEnv", "boom_vector_env", "inplace_vector_env"]
