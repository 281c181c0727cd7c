"""Environment speed: control ticks per second of the envs against MuJoCo alone, measured in one run.

Usage: ``python benchmarks/env_speed.py [--env vllsa_gym/InPlaceHop-v0] [--n 256] [--seconds 3] [--repeats 1]``

Rows (ticks are 1 ms control ticks, ``substeps`` MuJoCo steps each):

* bare ``mj_step`` of the single env's model, one ``MjData``, ``nstep=substeps``
  per tick: the single env's physical limit;
* the single env (``gymnasium.make``), binary actions, resets included: its
  ticks run in the C kernel of ``vllsa_gym.envs.native_tick``; and the same
  env ticking in Python (``native_tick=False``), the reference the kernel equals;
* ``mujoco.rollout`` of the same model, N states, on every core: the vector
  env's physical limit;
* ``mujoco.rollout`` replaying the env's own physics open loop (its recorded
  states and per-tick controls), on one thread and on every core: the same two
  limits for the states the env really visits (bare ``mj_step`` and the rollout
  above start from the home keyframe with zero controls, a leg that sags onto
  its knee stop on the floor);
* the native vector env (``gymnasium.make_vec``, N envs), resets included: N
  single envs' kernels in C calls on a thread pool per step (``vllsa_gym.envs.vector_env``);
* Gymnasium's ``AsyncVectorEnv`` of the single env with 2 worker processes;
* the controller alone (VMC + phase machine), from ``benchmarks/controller_tick.py``;
* bare ``mj_step`` and ``mujoco.rollout`` again with MuJoCo's stage timer callback
  cleared, as the kernel runs its steps (``native_library.stage_timers_paused``;
  the ``mujoco`` module installs one at import): the limits without the clock
  reads. The goals are against the stock rows, as a user runs MuJoCo.

With ``--repeats R`` each row is timed R times, round-robin over the rows, and the best
kept (a shared machine's spells of load weigh on every row alike). Prints a Markdown
table of ticks/s and the ratios; the goals are single env /
bare mj_step ≥ 0.8 and vector env / rollout ≥ 1.0 at N = 256 (and vector env /
single env ≥ 2.5).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import gymnasium as gym
import mujoco
import mujoco.rollout
import numpy as np

import vllsa_gym.envs  # noqa: F401  (registers the ids)
from vllsa_gym.envs import native_library
from vllsa_gym.envs.hop_env import CONTROL_DT

sys.path.insert(0, str(Path(__file__).resolve().parent))
import controller_tick  # noqa: E402  (the controller benchmark, benchmarks/controller_tick.py)

_ASYNC_WORKERS = 2  # processes of the AsyncVectorEnv row
_CONTROLLER_TICKS = 4000  # ticks of each controller timing run
_ROLLOUT_TICKS = 200  # control ticks per rollout call (state buffers: N × ticks × substeps × nstate)
_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
_CONTROL = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED
_RECORDED_TICKS = 20_000  # ticks of the env's own physics recorded for the replay rows


def _timed(run_once, seconds: float) -> float:
    """Call ``run_once()`` (returns ticks done) until ``seconds`` have passed; ticks per second."""
    run_once()  # warm up (first reset, caches)
    ticks, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        ticks += run_once()
    return ticks / (time.perf_counter() - start)


def bare_mj_step(model: mujoco.MjModel, substeps: int, seconds: float, ticks_per_call: int = 1000) -> float:
    """Ticks/s of mj_step alone (zero controls, from the home keyframe, reset every call)."""
    data = mujoco.MjData(model)

    def run():
        mujoco.mj_resetDataKeyframe(model, data, 0)
        for _ in range(ticks_per_call):
            mujoco.mj_step(model, data, nstep=substeps)
        return ticks_per_call

    return _timed(run, seconds)


def single_env(env_id: str, seconds: float, steps_per_call: int = 50, **kwargs) -> float:
    """Ticks/s of the single env (decimation ticks per step, settle ticks per reset)."""
    env = gym.make(env_id, **kwargs).unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(0)

    def run():
        ticks = 0
        for _ in range(steps_per_call):
            start = env.tick_count
            _, _, term, trunc, _ = env.step(int(rng.integers(2)))
            ticks += env.tick_count - start
            if term or trunc:
                env.reset()
                ticks += env.settle_ticks
        return ticks

    return _timed(run, seconds)


def rollout(model: mujoco.MjModel, n: int, substeps: int, seconds: float) -> float:
    """Ticks/s (all N simulations) of mujoco.rollout on every core, open loop, zero controls."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state0, spec)
    nthread = os.cpu_count() or 1
    datas = [mujoco.MjData(model) for _ in range(nthread)]
    initial = np.tile(state0, (n, 1))
    nstep = _ROLLOUT_TICKS * substeps
    out = np.empty((n, nstep, initial.shape[1]))
    sensordata = np.empty((n, nstep, model.nsensordata))
    with mujoco.rollout.Rollout(nthread=nthread) as runner:
        def run():
            runner.rollout(model, datas, initial, nstep=nstep, state=out, sensordata=sensordata)
            return n * _ROLLOUT_TICKS

        return _timed(run, seconds)


def record_trajectories(env_id: str, ticks: int, seed: int = 0):
    """The single env's own physics: (states before each tick, the tick's controls) over ``ticks`` ticks
    of binary-action episodes, and the tick indices where an episode (re)starts.

    States are ``mjSTATE_FULLPHYSICS``; controls are the motor commands and the spring torque
    (``mjSTATE_CTRL | mjSTATE_QFRC_APPLIED``), what ``LegPlant.tick`` hands MuJoCo each tick.
    """
    env = gym.make(env_id, native_tick=False).unwrapped
    model, data, plant = env.plant.model, env.plant.data, env.plant
    n_state, n_control = mujoco.mj_stateSize(model, _STATE), mujoco.mj_stateSize(model, _CONTROL)
    states, controls, starts = np.empty((ticks, n_state)), np.empty((ticks, n_control)), [0]
    plant_tick, count = plant.tick, [0]

    def recording_tick(*args):
        k = count[0]
        if k < ticks:
            mujoco.mj_getState(model, data, states[k], _STATE)
        result = plant_tick(*args)
        if k < ticks:
            mujoco.mj_getState(model, data, controls[k], _CONTROL)
            count[0] += 1
        return result

    plant.tick = recording_tick
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    while count[0] < ticks:
        _, _, term, trunc, _ = env.step(int(rng.integers(2)))
        if term or trunc:
            env.reset()
            starts.append(count[0])
    return states, controls, np.array(starts + [ticks])


def replay(model: mujoco.MjModel, recorded, n: int, nthread: int, substeps: int, seconds: float) -> float:
    """Ticks/s of ``mujoco.rollout`` replaying recorded segments of the env's physics open loop: the states
    and controls of its own episodes, ``_ROLLOUT_TICKS`` ticks a row, N rows, ``nthread`` threads."""
    states, controls, starts = recorded
    segments = [k for a, b in zip(starts[:-1], starts[1:]) for k in range(a, b - _ROLLOUT_TICKS, _ROLLOUT_TICKS)]
    rows = [segments[i % len(segments)] for i in range(n)]
    initial = states[rows]
    control = np.repeat(np.stack([controls[k:k + _ROLLOUT_TICKS] for k in rows]), substeps, axis=1)
    datas = [mujoco.MjData(model) for _ in range(nthread)]
    out = np.empty((n, control.shape[1], states.shape[1]))
    with mujoco.rollout.Rollout(nthread=nthread) as runner:
        def run():
            runner.rollout(model, datas, initial, control, control_spec=_CONTROL, state=out)
            return n * _ROLLOUT_TICKS

        return _timed(run, seconds)


def vector_env(env_id: str, n: int, seconds: float, steps_per_call: int = 5, **kwargs) -> float:
    """Ticks/s (all N sub-environments) of a vector env, resets included.

    Counted as the single env's row counts them: every control tick simulated,
    a step's ticks (fewer where an episode ends within it) and a reset's
    settling ticks, read from each sub-environment's episode clock
    (``info["time"]``, which restarts at ``settle_time`` after a reset).
    """
    venv = gym.make_vec(env_id, num_envs=n, **kwargs)
    _, info = venv.reset(seed=0)
    clock = np.round(info["time"] / CONTROL_DT).astype(np.int64)
    rng = np.random.default_rng(0)

    def run():
        nonlocal clock
        ticks = 0
        for _ in range(steps_per_call):
            _, _, _, _, info = venv.step(rng.integers(0, 2, n))
            now = np.round(info["time"] / CONTROL_DT).astype(np.int64)
            ticks += int(np.where(now >= clock, now - clock, now).sum())  # the clock restarts at a reset
            clock = now
        return ticks

    rate = _timed(run, seconds)
    venv.close()
    return rate


def without_timers(row, *args) -> float:
    """``row(*args)`` with MuJoCo's stage timer callback cleared, as the kernel's calls run."""
    native_library.load_kernel()
    with native_library.stage_timers_paused():
        return row(*args)


def best_of(timings: dict, repeats: int) -> dict[str, float]:
    """The best of ``repeats`` rates of each row (``timings``: name -> a function giving ticks/s), the rows
    timed round-robin, so that a spell of load on a shared machine weighs on every row alike."""
    rows: dict[str, float] = {}
    for _ in range(repeats):
        for name, rate in timings.items():
            rows[name] = max(rows.get(name, 0.0), rate())
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="vllsa_gym/InPlaceHop-v0", help="env id (default InPlaceHop-v0)")
    parser.add_argument("--n", type=int, default=256, help="sub-environments of the vector env (default 256)")
    parser.add_argument("--seconds", type=float, default=3.0, help="timing per row [s] (default 3)")
    parser.add_argument("--repeats", type=int, default=1,
                        help="timings per row, taken round-robin over the rows, the best kept (default 1)")
    args = parser.parse_args(argv)
    if args.n < 1 or args.repeats < 1 or not args.seconds > 0:
        parser.exit(2, "env_speed.py: --n and --repeats must be integers >= 1 and --seconds > 0\n")
    probe = gym.make(args.env).unwrapped
    model, substeps = probe.plant.model, probe.plant.substeps
    recorded = record_trajectories(args.env, _RECORDED_TICKS)
    own_bare = "mujoco.rollout replaying the env's physics, N=1, 1 thread"
    own_limit = f"mujoco.rollout replaying the env's physics, N={args.n}, {os.cpu_count()} threads"
    timings = {
        "bare mj_step, 1 MjData": lambda: bare_mj_step(model, substeps, args.seconds),
        "single env (gymnasium.make)": lambda: single_env(args.env, args.seconds),
        "single env, Python tick (native_tick=False)": lambda: single_env(args.env, args.seconds, native_tick=False),
        f"mujoco.rollout, N={args.n}, {os.cpu_count()} threads": lambda: rollout(model, args.n, substeps, args.seconds),
        f"vector env (make_vec), N={args.n}": lambda: vector_env(args.env, args.n, args.seconds),
        f"AsyncVectorEnv, {_ASYNC_WORKERS} workers": lambda: vector_env(
            args.env, _ASYNC_WORKERS, args.seconds, steps_per_call=50, vectorization_mode="async"),
        own_bare: lambda: replay(model, recorded, 1, 1, substeps, args.seconds),
        own_limit: lambda: replay(model, recorded, args.n, os.cpu_count() or 1, substeps, args.seconds),
        "bare mj_step, 1 MjData, stage timers off": lambda: without_timers(bare_mj_step, model, substeps, args.seconds),
        f"mujoco.rollout, N={args.n}, {os.cpu_count()} threads, stage timers off": lambda: without_timers(
            rollout, model, args.n, substeps, args.seconds),
    }
    rows = best_of(timings, args.repeats)
    single, bare = rows["single env (gymnasium.make)"], rows["bare mj_step, 1 MjData"]
    limit = rows[f"mujoco.rollout, N={args.n}, {os.cpu_count()} threads"]
    vector = rows[f"vector env (make_vec), N={args.n}"]
    ctl_single = controller_tick.time_single(_CONTROLLER_TICKS)
    print(f"{args.env}, {substeps} MuJoCo steps per 1 ms tick\n")
    print("| what | control ticks / s | × bare mj_step | × rollout | × single env |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for name, rate in rows.items():
        print(f"| {name} | {rate:,.0f} | {rate / bare:.2f} | {rate / limit:.2f} | {rate / single:.2f} |")
    print(f"| controller alone, float path: {ctl_single:.1f} µs / tick | {1e6 / ctl_single:,.0f} | | | |")
    print()
    print("| goal | measured | met |")
    print("| --- | ---: | --- |")
    for goal, value, target in (("single env / bare mj_step ≥ 0.8", single / bare, 0.8),
                                ("vector env / rollout ≥ 1.0", vector / limit, 1.0),
                                ("vector env / single env ≥ 2.5", vector / single, 2.5),
                                ("single env / replay of its physics, 1 thread ≥ 0.7", single / rows[own_bare], 0.7),
                                ("vector env / replay of its physics, all threads ≥ 0.6", vector / rows[own_limit],
                                 0.6)):
        print(f"| {goal} | {value:.2f} | {'yes' if value >= target else 'no'} |")


if __name__ == "__main__":
    main()
