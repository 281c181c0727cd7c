"""Tests of the vector envs: make_vec, spaces, vector == singles, autoreset.

Every test runs on both: the C kernel's vector env (vllsa_gym.envs.vector_env, the default) and the
SyncVectorEnv of Python single envs (``native_tick=False``).  The singles they are compared with tick in
Python (the reference), and every number must be equal, not close."""

from __future__ import annotations

import dataclasses
import functools
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import vllsa_gym.envs  # noqa: F401  (registers the ids)
from vllsa_gym.envs import LEG_ENV_IDS as ENV_IDS
from vllsa_gym.envs.models import KNEE_RANGE_RETRACT
from vllsa_gym.envs.sim2real import Sim2RealOptions
from vllsa_gym.envs.vector_env import BoomHopVectorEnv, InPlaceHopVectorEnv, PythonHopVectorEnv

N = 4
SEED = 7
# short episodes: in-place 1 hop, boom cut by max_time; fine decimation exercises ends within a step
FAST = dict(settle_time=0.05, decimation=10)
ENGINES = {"kernel": {}, "python": dict(native_tick=False)}  # make_vec kwargs of each engine
CLASSES = {"kernel": (InPlaceHopVectorEnv, BoomHopVectorEnv), "python": (PythonHopVectorEnv,) * 2}


@pytest.fixture(params=sorted(ENGINES))
def engine(request):
    """The make_vec kwargs of one engine."""
    return request.param, ENGINES[request.param]


def _actions(rng, space, n):
    if isinstance(space, gym.spaces.Discrete):
        return rng.integers(0, space.n, n)
    return rng.uniform(-1, 1, (n,) + space.shape).astype(np.float32)


def _compare_info(single: dict, vector: dict, i: int) -> None:
    # row i's keys are those its mask _key marks (gymnasium's vector info), exactly the single env's
    assert {key for key in vector if not key.startswith("_") and vector[f"_{key}"][i]} == set(single)
    for key, value in single.items():
        got = vector[key][i]
        if key in ("events", "hop_lifts"):
            assert list(got) == list(value), key
        else:
            assert got == value, key


def _run_against_singles(env_id: str, steps: int, engine: dict, **kwargs) -> int:
    """Step N singles (seeds SEED+i, next-step autoreset by hand) and the vector env; return episodes ended."""
    venv = gym.make_vec(env_id, num_envs=N, **engine, **kwargs)
    singles = [gym.make(env_id, native_tick=False, **kwargs).unwrapped for _ in range(N)]
    v_obs, v_info = venv.reset(seed=SEED)
    for i, env in enumerate(singles):
        obs, info = env.reset(seed=SEED + i)
        np.testing.assert_array_equal(v_obs[i], obs)
        _compare_info(info, v_info, i)
    rng = np.random.default_rng(0)
    autoreset = np.zeros(N, dtype=bool)
    ended = 0
    for _ in range(steps):
        actions = _actions(rng, venv.single_action_space, N)
        v_obs, v_rew, v_term, v_trunc, v_info = venv.step(actions)
        for i, env in enumerate(singles):
            if autoreset[i]:
                obs, info = env.reset()
                rew, term, trunc = 0.0, False, False
            else:
                obs, rew, term, trunc, info = env.step(actions[i])
            np.testing.assert_array_equal(v_obs[i], obs)
            assert (v_term[i], v_trunc[i]) == (term, trunc)
            assert v_rew[i] == rew
            _compare_info(info, v_info, i)
            autoreset[i] = term or trunc
            ended += term or trunc
    venv.close()
    return ended


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_make_vec_gives_the_native_vector_env_with_batched_spaces(env_id, engine):
    name, kw = engine
    venv = gym.make_vec(env_id, num_envs=3, action_mode="stiffness+vmc", **kw)
    single = gym.make(env_id, action_mode="stiffness+vmc")
    assert isinstance(venv, CLASSES[name][ENV_IDS.index(env_id)])
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert venv.single_observation_space == single.observation_space
    assert venv.single_action_space == single.action_space
    assert venv.observation_space.shape == (3,) + single.observation_space.shape
    assert venv.action_space.shape == (3, 4)
    obs, info = venv.reset(seed=0)
    assert obs.shape == (3, 15) and obs.dtype == np.float32 and venv.observation_space.contains(obs)
    obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
    assert rew.shape == term.shape == trunc.shape == (3,)
    assert all(info[f"reward_{name}"].shape == (3,) for name in single.unwrapped._term_names())
    terms = single.unwrapped._term_names()
    np.testing.assert_array_equal(functools.reduce(np.add, (info[f"reward_{n}"] for n in terms)), rew)
    assert gym.make_vec(env_id, num_envs=2, **kw).action_space == gym.spaces.MultiDiscrete([2, 2])


@pytest.mark.slow
def test_inplace_vector_equals_singles_over_episodes_with_autoreset(engine):
    assert _run_against_singles("vllsa_gym/InPlaceHop-v0", 130, engine[1], max_time=0.8, **FAST) >= N  # all ended


@pytest.mark.slow
def test_boom_vector_equals_singles_with_residual_actions(engine):
    assert _run_against_singles("vllsa_gym/BoomHop-v0", 70, engine[1], action_mode="stiffness+vmc", max_time=0.5,
                                **FAST) >= N


@pytest.mark.slow
def test_vector_equals_singles_with_a_widened_knee_range(engine):
    assert _run_against_singles("vllsa_gym/InPlaceHop-v0", 60, engine[1], max_time=0.6, knee_range=KNEE_RANGE_RETRACT,
                                **FAST)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_kernel_vector_equals_singles_with_every_sim2real_option(env_id):
    sim2real = Sim2RealOptions(command_latency=2, feedback_latency=1, encoder_noise=1e-3, rate_noise=0.02,
                               current_noise=0.05, randomize=True)
    # decimation 7 against max_time 0.5: episodes end inside a step, so the noise generators are rewound
    assert _run_against_singles(env_id, 90, {}, action_mode="continuous", sim2real=sim2real, max_time=0.5,
                                settle_time=0.05, decimation=7) >= N


@pytest.mark.slow
def test_vector_without_settling_still_jumps(engine):
    assert _run_against_singles("vllsa_gym/InPlaceHop-v0", 40, engine[1], max_time=0.3, settle_time=0.0,
                                decimation=10) >= N


def test_python_vector_env_has_the_options_the_kernel_lacks():
    # a latency over the kernel's 64 ticks: make_vec falls back to the Python single envs
    venv = gym.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=2, sim2real=Sim2RealOptions(command_latency=70), **FAST)
    assert isinstance(venv, PythonHopVectorEnv)
    venv.reset(seed=0)
    venv.step(np.ones(2, dtype=int))


def test_autoreset_is_next_step(engine):
    venv = gym.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=2, max_time=0.1, settle_time=0.05, decimation=20,
                        **engine[1])
    venv.reset(seed=1)
    done = np.zeros(2, dtype=bool)
    for _ in range(10):
        obs, rew, term, trunc, info = venv.step(np.array([1, 0]))
        if done.any():  # the step after the end: reset observation, reward 0, not done
            assert (rew[done] == 0).all() and not term[done].any() and not trunc[done].any()
            assert (info["phase"][done] == "EXTENSION").all() and (obs[done, 14] == 0).all()
            break
        done = term | trunc
    assert done.all()  # max_time 0.1 s from reset, including the 0.05 s settle: truncated
    assert np.allclose(info["time"][done], 0.05)


def test_partial_reset_and_seed_list(engine):
    venv = gym.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=3, **engine[1], **FAST)
    obs, _ = venv.reset(seed=[3, 4, 5])
    again, _ = venv.reset(seed=3)
    np.testing.assert_array_equal(obs, again)
    venv.step(np.ones(3, dtype=int))
    mask = np.array([True, False, False])
    obs2, _ = venv.reset(options={"reset_mask": mask, "stiffness": "low"})
    x_low = gym.make("vllsa_gym/InPlaceHop-v0").unwrapped.controller.x_low
    assert obs2[0, 5] == np.float32(x_low)
    with pytest.raises((ValueError, TypeError), match="reset_mask"):  # SyncVectorEnv: gymnasium's TypeError
        venv.reset(options={"reset_mask": np.array([1, 0, 0])})


def test_gymnasium_vector_wrappers_accept_it(engine):
    venv = gym.wrappers.vector.RecordEpisodeStatistics(gym.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=2,
                                                                    **engine[1], **FAST))
    venv = gym.wrappers.vector.NormalizeObservation(venv)
    venv.reset(seed=0)
    for _ in range(3):
        venv.step(venv.action_space.sample())


@pytest.mark.parametrize("kwargs, error", [
    (dict(decimation=0), ValueError),
    (dict(action_mode="fast"), ValueError),
    (dict(num_envs=0), ValueError),
    (dict(nthread=-1), ValueError),
    (dict(energy_weight=-1.0), ValueError),
    (dict(bogus=1), ValueError),
    (dict(record_ticks=True), NotImplementedError),
    (dict(native_tick="yes"), ValueError),
    (dict(native_tick=True, record_ticks=True), NotImplementedError),
    (dict(native_tick=True, sim2real=Sim2RealOptions(command_latency=65)), ValueError),
    (dict(native_tick=False, record_ticks=True), NotImplementedError),
    (dict(native_tick=False, energy_weight=-1.0), ValueError),
])
def test_bad_kwargs(kwargs, error):
    kwargs = dict(kwargs)
    num_envs = kwargs.pop("num_envs", 2)
    with pytest.raises(error):
        gym.make_vec("vllsa_gym/BoomHop-v0", num_envs=num_envs, **kwargs)


def test_bad_actions_name_the_valid_ones(engine):
    venv = gym.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=2, **engine[1], **FAST)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="valid"):
        venv.step(np.array([0, 2]))
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.array([0, 1, 1]))


def test_a_row_whose_controller_meets_a_non_finite_value_is_named():
    venv = gym.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=3, **FAST)
    venv.reset(seed=0)
    venv.step(np.ones(3, dtype=int))
    row = venv.unwrapped.rows[1]
    row.measured = dataclasses.replace(row.measured, theta_H=math.nan)  # its state lives in the kernel's arrays
    with pytest.raises(ValueError, match="controller of sub-environment 1 met a non-finite value"):
        venv.step(np.ones(3, dtype=int))
