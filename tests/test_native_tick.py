"""The C tick kernel (vllsa_gym.envs.native_tick) against the Python tick it replaces: bit for bit."""

import dataclasses
import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import vllsa_gym.envs  # noqa: F401  (registers the ids)
from vllsa_gym.envs import native_tick
from vllsa_gym.envs.action_modes import ACTION_MODES
from vllsa_gym.baselines.modes import BASELINES
from vllsa_gym.envs.models import BOOM_RADIUS, KNEE_RANGE_RETRACT
from vllsa_gym.envs.sim2real import DelayLine, Sim2RealOptions

INPLACE, BOOM = "vllsa_gym/InPlaceHop-v0", "vllsa_gym/BoomHop-v0"
QUICK = dict(max_time=1.2, settle_time=0.05)  # episodes that end in time limits and restart
RETRACT = dict(knee_range=KNEE_RANGE_RETRACT, knee_reading="flexion")  # the tucking hops these scenarios were built on


def make(env_id, native, **kwargs):
    env = gym.make(env_id, native_tick=native, **kwargs).unwrapped
    assert (env._native is not None) == native
    return env


def episode_log(env, seed, steps, arc=None):
    """Everything a user sees over ``steps`` steps with autoresets: observations (bytes), rewards,
    flags, info dicts; ``arc`` [m] moves the boom forward after each reset."""
    rng = np.random.default_rng(seed)
    log = []

    def reset(**kw):
        obs, info = env.reset(**kw)
        if arc is not None:
            d = env.plant.data
            d.qpos[env.plant.idx.yaw_qpos] += arc / BOOM_RADIUS
            mujoco.mj_forward(env.plant.model, d)
        log.append((obs.tobytes(), info))

    reset(seed=seed)
    for _ in range(steps):
        if env.actions.discrete:
            action = int(rng.integers(env.action_space.n))
        else:
            action = rng.uniform(-1, 1, size=env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        log.append((obs.tobytes(), reward, terminated, truncated, info))
        if terminated or truncated:
            reset()
    return log


def internal_state(env):
    """The state the next step starts from, as the Python objects hold it (their state blocks, which the
    kernel path keeps in its arrays, and the slider drive, meters, MuJoCo data, generator)."""
    plant, machine = env.plant, env.controller.machine
    delays = [d.state[:DelayLine.state_size(d.ticks, d.width)].tolist() for d in (env.command_delay, env.feedback_delay)]
    gait = None if env.loop.gait is None else env.loop.gait.state.tolist()
    return (machine.state.tolist(), env.controller.observer.state.tolist(), env.loop.state.tolist(), gait, plant.state.tolist(), env.state.tolist(), delays,
            dataclasses.astuple(plant.slider.state), plant.slider.power, plant.slider.speed, plant.energy,
            plant.hip_meter.last_power, plant.knee_meter.last_power, plant.slider.meter.last_power,
            list(env.loop.hop_lifts), list(env.loop.events), list(machine.events),
            plant.data.qpos.tobytes(), plant.data.qvel.tobytes(), env.np_random.bit_generator.state)


def assert_same(env_id, steps=90, seed=5, arc=None, **kwargs):
    runs = []
    for native in (False, True):
        env = make(env_id, native, **kwargs)
        runs.append((episode_log(env, seed, steps, arc), internal_state(env)))
    (log_py, state_py), (log_c, state_c) = runs
    assert len(log_py) == len(log_c)
    for k, (a, b) in enumerate(zip(log_py, log_c)):
        assert a == b, f"entry {k} differs"
    assert state_py == state_c
    return log_py


@pytest.mark.slow
@pytest.mark.parametrize("env_id", [INPLACE, BOOM])
@pytest.mark.parametrize("action_mode", ACTION_MODES)
def test_kernel_equals_the_python_tick(env_id, action_mode):
    log = assert_same(env_id, action_mode=action_mode, **QUICK)
    assert any(entry[2] or entry[3] for entry in log if len(entry) == 5)  # episode ends and resets were in it


@pytest.mark.slow
@pytest.mark.parametrize("env_id", [INPLACE, BOOM])
def test_kernel_equals_the_python_tick_with_every_sim2real_option(env_id):
    sim2real = Sim2RealOptions(command_latency=2, feedback_latency=3, encoder_noise=2e-3, rate_noise=0.05,
                               current_noise=0.1, randomize=True)
    assert_same(env_id, sim2real=sim2real, action_mode="continuous", **QUICK)


def test_kernel_draws_the_noise_the_python_tick_draws():
    # one noise source on (the others still draw, with scale 0), a step that ends early (the rewind),
    # and the generator's state afterwards
    sim2real = Sim2RealOptions(rate_noise=0.05)
    generators = []
    for native in (False, True):
        env = make(INPLACE, native, sim2real=sim2real, decimation=37, max_time=0.5, settle_time=0.05)
        episode_log(env, 1, 40)
        generators.append(env.np_random.bit_generator.state)
    assert generators[0] == generators[1]


@pytest.mark.slow
def test_kernel_equals_the_python_tick_over_whole_hops():
    # started 1.5 m further back: an episode with two landings before its end (from the start, the boom's
    # episodes end on the obstacle in the second or third hop)
    log = assert_same(BOOM, steps=200, seed=1, arc=-1.5, action_mode="binary", decimation=7, gait=None)
    lifts = max((entry[-1]["hop_lifts"] for entry in log), key=len)  # of the episode with the most hops
    assert len(lifts) >= 2 and min(lifts) > 0.05  # landings, with their lifts, went through the kernel
    log = assert_same(INPLACE, steps=100, action_mode="levels", decimation=33)
    assert any(entry[2] for entry in log if len(entry) == 5)  # the last hop settled: terminated


def test_kernel_equals_the_python_tick_in_the_forward_gait():
    # the gait's placement, no-slip path and plan (its state block is compared too), over lift-offs and
    # touchdowns of several episodes, the obstacle hop included
    runs = []
    for native in (False, True):
        env = make(BOOM, native, action_mode="binary", decimation=11, gait="forward", n_hops=3)
        runs.append((episode_log(env, 3, 300), internal_state(env)))
    (log_py, state_py), (log_c, state_c) = runs
    assert log_py == log_c and state_py == state_c
    events = [event for entry in log_py for event in entry[-1]["events"]]
    assert sum(phase == "RETRACTION" for _, phase in events) >= 4  # lift-offs (plans) in the compared run
    assert sum(phase == "LANDING" for _, phase in events) >= 2  # touchdowns (no-slip paths)


@pytest.mark.parametrize("env_id", [INPLACE, BOOM])
def test_kernel_equals_the_python_tick_with_the_joints_detector_and_the_slider_beyond_70_mm(env_id):
    # the joints-only touchdown, a scaled retraction bound without the apex and the breakaway law beyond 70 mm
    # scaled
    log = assert_same(env_id, steps=100, action_mode="binary", decimation=11, max_time=1.5, settle_time=0.05,
                      phase_detector={"touchdown": "joints", "retraction_scale": 0.75, "until_apex": False},
                      slider={"breakaway_scale_beyond": 1.5})
    assert any(phase == "LANDING" for entry in log for _, phase in entry[-1]["events"])


def test_kernel_equals_the_python_tick_without_settling():
    # reset and jump command queue two events before the first tick
    log = assert_same(INPLACE, steps=30, settle_time=0.0, max_time=0.3, decimation=9)
    assert log[1][-1]["events"][:2] == [(1, "INITIAL"), (1, "EXTENSION")]


@pytest.mark.slow
@pytest.mark.parametrize("arc", [1.25, 1.75])  # collision mid-hop; past the obstacle
def test_kernel_equals_the_python_tick_at_the_obstacle(arc):
    log = assert_same(BOOM, steps=40, arc=arc, action_mode="binary", max_time=3.0)
    steps = [entry for entry in log if len(entry) == 5]
    assert any(info["collided"] or info["obstacle_cleared"] for *_, info in steps)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["cHS", "VS"])
def test_kernel_equals_the_python_tick_over_the_obstacle(mode):
    # a whole boom episode of a baseline that clears the obstacle: the obstacle hop's plan, its tuck held over
    # the obstacle (the gait's Δh), VS's retraction at once in it, the whole-leg rule's "cleared"
    b = BASELINES[mode]
    runs = []
    for native in (False, True):
        env = make(BOOM, native, **b.env_kwargs)
        policy = b.make_policy(env)
        obs, info = env.reset(seed=0, options=b.reset_options)
        steps = [(obs.tobytes(), info)]
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy.act(obs))
            steps.append((obs.tobytes(), reward, terminated, truncated, info))
            done = terminated or truncated
        runs.append((steps, internal_state(env)))
    assert runs[0] == runs[1]
    assert runs[0][0][-1][-1]["obstacle_cleared"] and len(runs[0][0][-1][-1]["hop_lifts"]) >= 2


def test_kernel_equals_the_python_tick_on_a_fall():
    runs = []
    for native in (False, True):
        env = make(BOOM, native, **QUICK)
        env.fall_hip_height = 0.5  # above the stance: the first tick after the jump is a fall
        env.reset(seed=2)
        runs.append(env.step(1))
    assert runs[0][2] and repr(runs[0]) == repr(runs[1])


def test_kernel_equals_the_python_tick_on_a_diverging_simulation():
    results = []
    for native in (False, True):
        env = make(INPLACE, native, **QUICK)
        env.reset(seed=0)
        env.plant.model.opt.timestep = 0.5  # a physics step the integrator cannot take
        for _ in range(20):
            obs, reward, terminated, truncated, info = env.step(1)
            if terminated:
                break
        results.append((obs.tobytes(), reward, terminated, info))
    assert results[0][2] and results[0][3]["sim_error"]
    assert results[0] == results[1]


@pytest.mark.slow
@pytest.mark.parametrize("env_id", [INPLACE, BOOM])
def test_the_kernel_records_the_trace_and_poses_the_python_tick_records(env_id):
    from vllsa_gym.envs.rollout_record import enable_pose_trace, record_from_env

    records = []
    for native in (False, True):
        env = make(env_id, native, record_ticks=True, **RETRACT, max_time=1.5, decimation=13)
        enable_pose_trace(env)
        episode_log(env, 3, 200)  # several episodes: the trace is the last one's, from its reset
        records.append(record_from_env(env, env_id=env_id, policy="random", seed=3))
    py, c = records
    assert py.columns.keys() == c.columns.keys() and len(py.columns["t"]) > 300
    for name in py.columns:
        np.testing.assert_array_equal(py.columns[name], c.columns[name], err_msg=name)
    assert py.poses.names == c.poses.names
    for name in ("pos", "quat", "foot"):
        np.testing.assert_array_equal(getattr(py.poses, name), getattr(c.poses, name), err_msg=name)


def test_a_controller_error_is_raised_as_by_the_python_tick():
    messages = []
    for native in (False, True):
        env = make(INPLACE, native, **QUICK)
        env.reset(seed=0)
        env.step(1)
        env.measured = dataclasses.replace(env.measured, theta_H=math.nan)
        with pytest.raises(ValueError, match="not finite") as err:
            env.step(1)
        messages.append(str(err.value))
    assert messages[0] == messages[1] and "theta_H=nan" in messages[0]


@pytest.mark.parametrize("kwargs,match", [
    (dict(sim2real=Sim2RealOptions(command_latency=native_tick.MAX_LATENCY + 1)), "latency over"),
])
def test_native_tick_true_where_it_does_not_apply_is_an_error(kwargs, match):
    with pytest.raises(ValueError, match=f"native_tick=True is not valid with .*{match}"):
        gym.make(INPLACE, native_tick=True, **kwargs)
    assert gym.make(INPLACE, **kwargs).unwrapped._native is None  # the default falls back quietly


@pytest.mark.parametrize("native", [True, False])
def test_a_copied_or_unpickled_env_ticks_its_own_data(native):
    import copy
    import pickle
    env = make(INPLACE, native, **QUICK)
    env.reset(seed=4)
    env.step(1)
    copies = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    steps = [env.step(0)] + [c.step(0) for c in copies]
    assert repr(steps[0]) == repr(steps[1]) == repr(steps[2])  # each advanced once from the same state
    resets = [e.reset(seed=9) for e in (env, *copies)]  # and each resets its own MuJoCo data
    assert repr(resets[0]) == repr(resets[1]) == repr(resets[2])
    assert env.tick_count == copies[0].tick_count == copies[1].tick_count
    if native:
        assert all(c._native.env is c for c in copies)


def test_a_bad_native_tick_value_is_an_error():
    with pytest.raises(ValueError, match="native_tick='yes' is not valid; valid: None"):
        gym.make(INPLACE, native_tick="yes")


def test_layout_header_defines_every_slot_the_source_uses():
    import re
    header = native_tick.layout_header()
    defined = set(re.findall(r"#define (\w+) ", header))
    used = set(re.findall(r"\b((?:CFG|ST|OUT|SENS|M|PHASE|STATUS|SIM_ERROR)_[A-Z0-9_]+)\b",
                          native_tick.SOURCE.read_text()))
    assert used and used <= defined, sorted(used - defined)
