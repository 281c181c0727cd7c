"""Contracts of vllsa_gym/MonopodHop-v0: checkers, determinism, reward terms, truncation, a Raibert hop, bad input."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import vllsa_gym.envs  # noqa: F401  (registers the ids)
from vllsa_gym.envs import ENV_IDS
from vllsa_gym.envs.monopod_env import MonopodHopEnv, MonopodPhysics, build_model
from vllsa_gym.monopod import MonopodParams
from vllsa_gym.monopod import dynamics as dyn

ENV_ID = "vllsa_gym/MonopodHop-v0"
SHORT = dict(max_time=0.6)  # short episodes for the contract tests [s]
MODES = [dict(action_mode="stiffness"), dict(action_mode="stiffness", stiffness_levels=5), dict(action_mode="full")]
RAIBERT_K = 13.0  # leg stiffness of the Raibert episode [m·g/l_o]
RAIBERT_SPEED = 0.6  # its target speed [√(g·l_o)]
RAIBERT_TIME = 4.0  # its duration [s]
SPEED_RTOL = 0.2  # Raibert: steady speed within 20 % of v* (it settles 4-12 % below, docs/monopod.md)


def make(**kwargs):
    return gym.make(ENV_ID, **{**SHORT, **kwargs})


def rollout(env, seed, steps=30):
    obs, _ = env.reset(seed=seed)
    out, rewards = [obs], []
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


def test_registered():
    assert ENV_ID in ENV_IDS
    assert isinstance(gym.make(ENV_ID).unwrapped, MonopodHopEnv)


def test_model_matches_the_numpy_dynamics():
    """Same M(q) and gravity/Coriolis forces as vllsa_gym.monopod.dynamics (SI parameters)."""
    p = MonopodParams().physical()
    model = build_model(p)
    data = mujoco.MjData(model)
    q, dq = np.array([0.1, 0.55, 0.2, -0.3, 0.45]), np.array([0.3, -0.2, 0.5, 1.0, -0.4])
    data.qpos[:], data.qvel[:] = q, dq
    mujoco.mj_forward(model, data)
    M = np.zeros((5, 5))
    mujoco.mj_fullM(model, data, M)
    np.testing.assert_allclose(M, dyn.mass_matrix(q, p), atol=1e-12)
    joint = dyn._joint_forces(q, dq, p, p.k_l, dyn._NUMPY)
    np.testing.assert_allclose(-data.qfrc_bias, dyn.bias_forces(q, dq, p) - joint, atol=1e-12)
    foot = data.site_xpos[model.site("foot").id][[0, 2]]
    np.testing.assert_allclose(foot, dyn.body_positions(q, p)[3], atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("kwargs", MODES, ids=lambda k: "-".join(map(str, k.values())))
def test_gymnasium_and_sb3_checkers(kwargs):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    gym_check_env(make(**kwargs).unwrapped, skip_render_check=True)
    sb3_check_env(make(**kwargs).unwrapped, warn=True)


@pytest.mark.slow
@pytest.mark.parametrize("kwargs", MODES[::2], ids=lambda k: k["action_mode"])
def test_seeded_rollouts_are_bit_identical(kwargs):
    a, b = make(**kwargs), make(**kwargs)
    a.action_space.seed(3)
    b.action_space.seed(3)
    obs_a, rew_a = rollout(a, seed=11)
    obs_b, rew_b = rollout(b, seed=11)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)


def test_reset_randomises_and_observations_do_not_share_memory():
    env = make()
    first = [env.reset(seed=s)[0] for s in (1, 2)]
    assert not np.array_equal(first[0], first[1])
    obs0, _ = env.reset(seed=0)
    obs1, *_ = env.step(np.array([5.0], np.float32))
    assert not np.shares_memory(obs0, obs1)


@pytest.mark.parametrize("kwargs", MODES[::2], ids=lambda k: k["action_mode"])
def test_reward_is_the_sum_of_its_terms(kwargs):
    env = make(**kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(30):
        _, reward, term, trunc, info = env.step(env.action_space.sample())
        terms = {k: v for k, v in info.items() if k.startswith("reward_")}
        assert set(terms) == {"reward_cot", "reward_speed", "reward_alive"}
        assert terms["reward_cot"] <= 0 and terms["reward_speed"] <= 0
        assert reward == pytest.approx(sum(terms.values()), abs=1e-12)
        if term or trunc:
            break


def test_cot_term_is_the_thermal_loss():
    env = make(action_mode="full", w_cot=2.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5, -0.5, 0.0], np.float32))
    p = env.unwrapped.p
    K = np.diag(p.speed_torque_gradient())
    u = np.array([0.5 * 2.0 * p.torque_unit, -0.5 * 2.0 * p.force_unit])
    loss = float(K @ u**2) * env.unwrapped.dt
    assert info["thermal_energy"] == pytest.approx(loss, rel=1e-12)
    assert info["reward_cot"] == pytest.approx(-2.0 * loss / (p.m * p.g * p.l0), rel=1e-12)


def test_thermal_loss_split_by_phase_and_motor():
    """info["thermal_<phase>_<motor>"] add up to the total; each motor's part is its own K_ii·u_i²·dt."""
    env = make(action_mode="full")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5, -0.5, 0.0], np.float32))
    p = env.unwrapped.p
    K = np.diag(p.speed_torque_gradient())
    dt = env.unwrapped.dt
    assert info["stance"] is False and info["thermal_stance_hip"] == info["thermal_stance_leg"] == 0.0
    assert info["thermal_flight_hip"] == pytest.approx(K[0] * (2.0 * 0.5 * p.torque_unit) ** 2 * dt, rel=1e-12)
    assert info["thermal_flight_leg"] == pytest.approx(K[1] * (2.0 * 0.5 * p.force_unit) ** 2 * dt, rel=1e-12)
    env = make(target_speed=0.5, max_time=1.5)
    env.reset(seed=0)
    while True:
        _, _, term, trunc, info = env.step(np.array([7.0], np.float32))
        if term or trunc:
            break
    parts = [info[f"thermal_{phase}_{motor}"] for phase in ("stance", "flight") for motor in ("hip", "leg")]
    assert all(x > 0 for x in parts)
    assert sum(parts) == pytest.approx(info["thermal_energy"], rel=1e-9)


def test_time_limit_truncates():
    env = make(max_time=0.2)
    env.reset(seed=0)
    for _ in range(100):
        *_, term, trunc, info = env.step(np.array([10.0], np.float32))
        if term or trunc:
            break
    assert trunc and not term
    assert info["time"] == pytest.approx(0.2)


def test_target_speed_is_observed_and_sampled():
    env = make(target_speed=None, target_speed_range=(0.3, 0.9))
    speeds = {float(env.reset(seed=s)[0][10]) for s in range(4)}
    assert len(speeds) == 4 and all(0.3 <= v <= 0.9 for v in speeds)
    obs, _ = env.reset(seed=0, options={"target_speed": 0.45})
    assert obs[10] == pytest.approx(0.45)


@pytest.mark.slow
def test_raibert_controller_hops_forward_near_the_target_speed():
    env = gym.make(ENV_ID, target_speed=RAIBERT_SPEED, max_time=RAIBERT_TIME)
    _, info = env.reset(seed=0)
    marks = []
    for _ in range(10_000):
        _, _, term, trunc, info = env.step(np.array([RAIBERT_K], np.float32))
        marks.append((info["time"], info["distance"]))
        if term or trunc:
            break
    assert trunc and not term, info["fall"]
    assert info["touchdowns"] >= 8  # it hops: about one touchdown per 0.45 s
    t, x = np.array(marks).T
    late = t >= RAIBERT_TIME / 2  # after the start transient
    speed = (x[late][-1] - x[late][0]) / (t[late][-1] - t[late][0]) / env.unwrapped.p.velocity_unit
    assert speed == pytest.approx(RAIBERT_SPEED, rel=SPEED_RTOL)
    assert np.isfinite(info["cot"]) and info["cot"] > 0


def test_falls_terminate():
    env = make(action_mode="full", max_time=3.0)
    env.reset(seed=0)
    for _ in range(200):  # motors off, softest leg: the robot collapses
        *_, term, trunc, info = env.step(np.array([0.0, 0.0, -1.0], np.float32))
        if term or trunc:
            break
    assert term and info["fall"] and info["reward_alive"] == 0.0


def test_sim_error_ends_the_episode_without_nan():
    env = make(max_time=2.0)
    env.reset(seed=0)
    env.unwrapped.physics.data.qvel[4] = 1e200  # a leg rate that overflows in the next physics step
    for _ in range(20):
        obs, reward, term, trunc, info = env.step(np.array([5.0], np.float32))
        assert np.isfinite(obs).all() and np.isfinite(reward)
        if term:
            break
    assert term and info["sim_error"]


def test_initial_state_option_starts_in_stance():
    env = make()
    x = np.r_[0.0, 1.0 + 0.05 - 0.1, 0.0, 0.0, 0.9, np.zeros(5)]  # foot on the floor, leg compressed by 0.1
    obs, info = env.reset(seed=0, options={"initial_state": x})
    assert obs[6] == 1.0 and info["hip_height"] == pytest.approx(0.95 * env.unwrapped.p.l0)
    with pytest.raises(ValueError, match="initial_state"):
        env.reset(options={"initial_state": [0.0] * 3})
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['colour'\]"):
        env.reset(options={"colour": 1})


@pytest.mark.parametrize("kwargs,match", [
    (dict(action_mode="bang"), r"action_mode='bang' is not valid; valid: \['stiffness', 'full'\]"),
    (dict(colour="red"), r"unknown keyword argument\(s\) \['colour'\].*valid: \[.*'action_mode'"),
    (dict(stiffness_levels=1), r"stiffness_levels=1 is not valid"),
    (dict(action_mode="full", stiffness_levels=3), r"stiffness_levels=3 with action_mode='full'"),
    (dict(decimation=0), r"decimation=0 is not valid; valid: an integer >= 1"),
    (dict(target_speed=-1.0), r"target_speed=-1.0 is not valid"),
    (dict(target_speed_range=(1.0, 0.5)), r"target_speed_range=\(1.0, 0.5\) is not valid"),
    (dict(w_cot=float("nan")), r"w_cot=nan"),
    (dict(max_time=0.0), r"max_time=0.0"),
])
def test_bad_keywords(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ENV_ID, **kwargs)


def test_bad_render_mode():
    with pytest.raises(ValueError, match="render_mode='human' is not valid; valid: None or 'rgb_array'"):
        MonopodHopEnv(render_mode="human")


@pytest.mark.parametrize("kwargs,action,match", [
    (dict(), np.array([np.nan], np.float32), "not finite"),
    (dict(action_mode="full"), np.array([0.0, np.nan, 0.0], np.float32), "not finite"),
    (dict(), np.zeros(2, np.float32), r"shape \(2,\); valid: \(1,\)"),
    (dict(stiffness_levels=4), 4, r"valid: an integer in \[0, 3\]"),
])
def test_bad_actions(kwargs, action, match):
    env = make(**kwargs)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.unwrapped.step(action)


def test_physics_params_rescale_the_model():
    p = MonopodParams().physical(m=20.0, l0=1.0)
    physics = MonopodPhysics(p)
    assert physics.model.body_mass.sum() == pytest.approx(20.0)
    assert physics.model.geom_size[physics.foot, 0] == pytest.approx(p.r_f)


@pytest.mark.slow
def test_render_rgb_array_headless():
    env = make(render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()
