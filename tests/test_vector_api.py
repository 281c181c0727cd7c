"""The kernel vector env against gymnasium's VectorEnv contract, with SyncVectorEnv as the reference.

Gymnasium 1.4 ships no checker for vector envs, so these are the checks its own tests apply to
``SyncVectorEnv``: spaces, ``metadata["autoreset_mode"]`` and the three autoreset modes, seeding, the
info's ``_key`` masks, ``call``/``get_attr``/``set_attr``, render and close.  The reference is gymnasium's
own :class:`~gymnasium.vector.SyncVectorEnv` over the same single envs (Python ticks); everything the
two return must be equal (``data_equivalence(..., exact=True)``: same keys, types, dtypes and values)."""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import vllsa_gym.envs  # noqa: F401  (registers the ids)
from vllsa_gym.envs.hop_env import BoomHopEnv, InPlaceHopEnv
from vllsa_gym.envs.vector_env import SETTABLE_ATTRIBUTES, LegHopVectorEnv, PythonHopVectorEnv, vector_info

N = 3
FAST = dict(settle_time=0.05, decimation=10)  # episodes of a few steps: every mode meets many ends
CLASSES = {"vllsa_gym/InPlaceHop-v0": InPlaceHopEnv, "vllsa_gym/BoomHop-v0": BoomHopEnv}


def _pair(env_id: str, mode: AutoresetMode, **kwargs):
    """The kernel vector env of ``make_vec`` and gymnasium's SyncVectorEnv of the same Python single envs."""
    venv = gym.make_vec(env_id, num_envs=N, autoreset_mode=mode, **kwargs)
    assert isinstance(venv, LegHopVectorEnv)
    make = functools.partial(CLASSES[env_id], native_tick=False, **kwargs)
    return venv, SyncVectorEnv([make] * N, autoreset_mode=mode)


def assert_same(kernel, reference, what: str) -> None:
    """Exact equality of two results; for infos, name the first key that differs."""
    if isinstance(reference, dict):
        assert kernel.keys() == reference.keys(), f"{what}: keys {sorted(kernel.keys() ^ reference.keys())}"
        for key in reference:
            assert_same(kernel[key], reference[key], f"{what}[{key!r}]")
    assert data_equivalence(kernel, reference, exact=True), f"{what}: {kernel!r} != {reference!r}"


def _run(venv, ref, steps: int, seed: int, masked_resets: bool = False) -> int:
    """Step both with the same random actions, comparing every result; return the episodes ended."""
    assert_same(venv.reset(seed=seed), ref.reset(seed=seed), "reset")
    rng = np.random.default_rng(seed)
    ended = 0
    for t in range(steps):
        actions = rng.integers(0, 2, N) if venv.single_action_space == gym.spaces.Discrete(2) else \
            rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32)
        result, expected = venv.step(actions), ref.step(actions)
        assert_same(result, expected, f"step {t}")
        done = expected[2] | expected[3]
        ended += int(done.sum())
        if masked_resets and done.any():  # DISABLED: the user resets the ended rows
            options = {"reset_mask": done, "stiffness": "low"}
            assert_same(venv.reset(options=dict(options)), ref.reset(options=dict(options)), f"masked reset {t}")
    return ended


@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_every_autoreset_mode_equals_sync_vector_env(mode):
    venv, ref = _pair("vllsa_gym/InPlaceHop-v0", mode, max_time=0.2, **FAST)
    assert venv.metadata["autoreset_mode"] == ref.metadata["autoreset_mode"] == mode
    assert _run(venv, ref, 50, seed=3, masked_resets=mode == AutoresetMode.DISABLED) >= 2 * N


def test_same_step_info_has_final_obs_and_final_info():
    venv, ref = _pair("vllsa_gym/InPlaceHop-v0", AutoresetMode.SAME_STEP, max_time=0.15, **FAST)
    venv.reset(seed=0)
    for _ in range(20):
        obs, _, term, trunc, info = venv.step(np.ones(N, dtype=int))
        if (term | trunc).any():
            break
    done = term | trunc
    np.testing.assert_array_equal(info["_final_obs"], done)
    np.testing.assert_array_equal(info["final_info"]["_reward_lift"], done)
    # the reset rows' own info has no step terms (no key at all when every row ended, as in SyncVectorEnv)
    assert not info.get("_reward_lift", np.zeros(N, dtype=bool))[done].any()
    assert (obs[done, 14] == 0).all()  # the reset observation: time in phase 0


def test_boom_residual_actions_equal_sync_vector_env():
    venv, ref = _pair("vllsa_gym/BoomHop-v0", AutoresetMode.NEXT_STEP, action_mode="stiffness+vmc", max_time=0.3,
                      **FAST)
    assert _run(venv, ref, 40, seed=5) >= N


def test_disabled_mode_refuses_stepping_an_ended_row():
    venv = gym.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=2, autoreset_mode="Disabled", max_time=0.1, **FAST)
    venv.reset(seed=0)
    done = np.zeros(2, dtype=bool)
    while not done.any():
        _, _, term, trunc, _ = venv.step(np.ones(2, dtype=int))
        done = term | trunc
    with pytest.raises(ValueError, match="reset_mask"):
        venv.step(np.ones(2, dtype=int))
    venv.reset(options={"reset_mask": done})
    venv.step(np.ones(2, dtype=int))


def test_partial_reset_info_masks_the_rows_not_reset():
    venv, ref = _pair("vllsa_gym/InPlaceHop-v0", AutoresetMode.NEXT_STEP, **FAST)
    venv.reset(seed=1), ref.reset(seed=1)
    actions = np.array([1, 0, 1])
    assert_same(venv.step(actions), ref.step(actions), "step")
    mask = np.array([False, True, False])
    obs, info = venv.reset(options={"reset_mask": mask})
    assert_same((obs, info), ref.reset(options={"reset_mask": mask}), "masked reset")
    np.testing.assert_array_equal(info["_time"], mask)


def test_vector_info_equals_add_info_with_a_sim_error():
    # sim errors are rare in a run, so vector_info is checked on its own against gymnasium's _add_info
    ref = SyncVectorEnv([functools.partial(InPlaceHopEnv, native_tick=False)] * N)
    singles = [{"time": 0.1 * i, "phase": "STANCE", "events": [(i, "LANDING")], "contact": bool(i % 2)}
               for i in range(N)]
    stepped = np.array([True, True, False])
    expected: dict = {}
    for i, single in enumerate(singles):
        if stepped[i]:
            single = {**single, "reward_lift": 0.5 * i, **({"sim_error": "non-finite state"} if i == 1 else {})}
        expected = ref._add_info(expected, single, i)
    columns = {key: np.array([s[key] for s in singles] if key != "events" else
                             _objects([s[key] for s in singles])) for key in singles[0]}
    columns["phase"] = _objects(columns["phase"].tolist())
    errors = np.array(["", "non-finite state", ""], dtype=object)
    got = vector_info(columns, np.ones(N, dtype=bool), {"lift": 0.5 * np.arange(N)}, stepped, errors)
    assert_same(got, expected, "info")


def _objects(values: list) -> np.ndarray:
    array = np.empty(len(values), dtype=object)
    for i, value in enumerate(values):
        array[i] = value
    return array


def test_spaces_seeding_render_and_close():
    venv = gym.make_vec("vllsa_gym/BoomHop-v0", num_envs=N, action_mode="continuous", **FAST)
    single = BoomHopEnv(action_mode="continuous")
    assert venv.single_observation_space == single.observation_space
    assert venv.single_action_space == single.action_space
    assert venv.observation_space == gym.vector.utils.batch_space(single.observation_space, N)
    assert venv.action_space == gym.vector.utils.batch_space(single.action_space, N)
    obs, _ = venv.reset(seed=11)
    assert venv.observation_space.contains(obs)
    again, _ = venv.reset(seed=[11, 12, 13])
    np.testing.assert_array_equal(obs, again)
    other, _ = venv.reset(seed=12)
    assert not np.array_equal(obs, other)
    first = venv.step(venv.action_space.sample())
    kept = [np.copy(part) for part in first[:4]]
    venv.step(venv.action_space.sample())
    for part, copy in zip(first[:4], kept):  # the arrays returned are not reused by the next step
        np.testing.assert_array_equal(part, copy)
    assert venv.render() is None and venv.render_mode is None
    venv.close()
    assert venv.closed
    venv.close()  # twice is fine, as for gymnasium's vector envs


def test_bad_autoreset_mode_names_the_valid_ones():
    with pytest.raises(ValueError, match="NextStep"):
        gym.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=2, autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="NextStep"):
        gym.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=2, autoreset_mode="sometimes", native_tick=False)


# -- call, get_attr, set_attr ------------------------------------------------------------------------------
def test_call_and_get_attr_as_sync_vector_env():
    venv, ref = _pair("vllsa_gym/InPlaceHop-v0", AutoresetMode.NEXT_STEP, **FAST)
    venv.reset(seed=2), ref.reset(seed=2)
    for name in ("decimation", "engine", "tick_count", "slider_target", "dt", "frame_skip"):
        got, expected = venv.get_attr(name), ref.get_attr(name)
        assert isinstance(got, tuple) and len(got) == N
        if name == "engine":
            assert got == ("c",) * N and expected == ("python",) * N
        else:
            assert got == expected, name
    assert venv.call("initial_slider", {"stiffness": "low"}) == ref.call("initial_slider", {"stiffness": "low"})
    assert all(model is env.plant.model for model, env in zip(venv.get_attr("model"), venv.rows))
    with pytest.raises(ValueError, match="vector env's own step"):
        venv.call("step", 1)
    with pytest.raises(ValueError, match="vector env's own reset"):
        venv.call("reset")


@pytest.mark.parametrize("name, values", [
    ("max_ticks", [150, 200, 400]),  # from the next tick: truncation comes earlier
    ("weights", [dict(energy=0.0, lift=3.0, progress=1.0, clearance=1.0, collision=1.0)] * N),
])
def test_set_attr_mid_episode_takes_effect_as_on_the_single_envs(name, values):
    # 1.2 s: the hop lands (the lift is rewarded at the landing) before the time limit
    venv, ref = _pair("vllsa_gym/InPlaceHop-v0", AutoresetMode.NEXT_STEP, max_time=1.2, **FAST)
    assert_same(venv.reset(seed=4), ref.reset(seed=4), "reset")
    for _ in range(5):
        actions = np.ones(N, dtype=int)
        assert_same(venv.step(actions), ref.step(actions), "step")
    venv.set_attr(name, values)
    ref.set_attr(name, values)
    assert venv.get_attr(name) == tuple(values)
    rewards = []
    for t in range(90):
        actions = np.ones(N, dtype=int)
        result, expected = venv.step(actions), ref.step(actions)
        assert_same(result, expected, f"step {t} after set_attr({name!r})")
        rewards.append(expected[1])
    if name == "max_ticks":
        assert venv.get_attr("tick_count")[0] < 400  # row 0 was truncated at 150 ticks and reset
    else:
        assert np.concatenate(rewards).max() > 0.2  # the lift weighted 3x, no energy cost


def test_set_attr_at_reset_takes_effect():
    venv, ref = _pair("vllsa_gym/InPlaceHop-v0", AutoresetMode.NEXT_STEP, **FAST)
    for env in (venv, ref):
        env.reset(seed=0)
        env.set_attr("reset_noise_scale", 0.05)
    assert_same(venv.reset(seed=9), ref.reset(seed=9), "reset")


def test_set_attr_refuses_what_the_kernel_shares_and_takes_new_attributes():
    venv = gym.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=2, **FAST)
    for name in ("decimation", "action_space", "sim2real", "controller"):
        assert name not in SETTABLE_ATTRIBUTES
        with pytest.raises(ValueError, match=f"set_attr\\('{name}'\\).*valid"):
            venv.set_attr(name, None)
    with pytest.raises(ValueError, match="num_envs=2"):
        venv.set_attr("max_ticks", [100, 200, 300])
    venv.set_attr("tag", ["a", "b"])
    assert venv.get_attr("tag") == ("a", "b")


def test_python_engine_is_a_sync_vector_env_with_the_same_api():
    venv = gym.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=2, native_tick=False, autoreset_mode="SameStep", **FAST)
    assert isinstance(venv, PythonHopVectorEnv) and venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    venv.reset(seed=0)
    venv.set_attr("max_ticks", 60)
    assert venv.get_attr("max_ticks") == (60, 60)


def test_sb3_native_vec_env_set_attr_reaches_the_kernel_and_infos_have_the_singles_keys():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    from vllsa_gym.agents.native_vec_env import NativeVecEnv
    from vllsa_gym.agents.train import make_env

    kwargs = dict(max_time=0.4, **FAST)
    native = NativeVecEnv("vllsa_gym/InPlaceHop-v0", N, kwargs)
    dummy = make_vec_env(functools.partial(make_env, "vllsa_gym/InPlaceHop-v0", dict(kwargs, native_tick=False)),
                         n_envs=N, vec_env_cls=DummyVecEnv)  # Python ticks: they read max_ticks every tick
    native.seed(1), dummy.seed(1)
    np.testing.assert_array_equal(native.reset(), dummy.reset())
    native.set_attr("max_ticks", 120, indices=[1])
    dummy.envs[1].unwrapped.max_ticks = 120  # DummyVecEnv.set_attr sets it on the outer wrapper only
    truncated = 0
    for t in range(20):
        actions = np.ones(N, dtype=int)
        (obs_n, rew_n, done_n, info_n), (obs_d, rew_d, done_d, info_d) = native.step(actions), dummy.step(actions)
        np.testing.assert_array_equal(obs_n, obs_d)
        np.testing.assert_array_equal(rew_n, rew_d)
        np.testing.assert_array_equal(done_n, done_d)
        for a, b in zip(info_n, info_d):
            assert a.keys() == b.keys() - {"episode"}, (t, a.keys() ^ b.keys())  # make_vec_env's Monitor adds it
            assert all(np.array_equal(a[key], b[key]) for key in a if key not in ("events", "hop_lifts"))
            # the single env's Python types (float, bool, str, list), not numpy scalars of the vector arrays
            assert {key: type(a[key]) for key in a} == {key: type(b[key]) for key in a}, t
        truncated += info_d[1]["TimeLimit.truncated"]
        assert not done_d[0]  # the others run on to max_time
    assert truncated >= 2  # row 1 cut at 120 ticks, each episode
