"""Contracts of the leg environments: checkers, determinism, dm_control-style properties, bad input."""

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import vllsa_gym.envs  # noqa: F401  (registers the ids)
from vllsa_gym.envs import LEG_ENV_IDS as ENV_IDS
from vllsa_gym.envs.action_modes import ACTION_MODES
from vllsa_gym.envs.models import KNEE_RANGE_RETRACT
from vllsa_gym.envs.plant import LegPlant
from vllsa_gym.envs.sim2real import Sim2RealOptions
from vllsa_gym.kinematics import inverse_kinematics
from vllsa_gym.params import KNEE_OFFSET, LegParams
from vllsa_gym.phases import Phase
from vllsa_gym.vmc import initial_crouch_depth

SHORT = dict(max_time=0.8, settle_time=0.05)  # short episodes for the contract tests


def make(env_id, **kwargs):
    return gym.make(env_id, **{**SHORT, **kwargs})


def rollout(env, seed, actions=None, steps=60):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for k in range(steps):
        a = env.action_space.sample() if actions is None else actions[k % len(actions)]
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("mode", ACTION_MODES)
def test_gymnasium_and_sb3_checkers(env_id, mode):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = make(env_id, action_mode=mode)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(make(env_id, action_mode=mode).unwrapped, warn=True)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_seeded_rollouts_are_bit_identical(env_id):
    a, b = make(env_id, action_mode="continuous"), make(env_id, action_mode="continuous")
    a.action_space.seed(3)
    b.action_space.seed(3)
    obs_a, rew_a = rollout(a, seed=11)
    obs_b, rew_b = rollout(b, seed=11)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reset_clears_mujoco_state_like_a_fresh_env(env_id):
    used, fresh = make(env_id), make(env_id)
    rollout(used, seed=1, actions=[1])
    used.reset(seed=5)
    fresh.reset(seed=5)
    du, df = used.unwrapped.plant.data, fresh.unwrapped.plant.data
    for field in ("qpos", "qvel", "qacc_warmstart", "ctrl", "qfrc_applied", "act"):
        np.testing.assert_array_equal(getattr(du, field), getattr(df, field), err_msg=field)
    assert used.unwrapped.plant.energy == fresh.unwrapped.plant.energy


def test_observations_do_not_share_memory():
    env = make(ENV_IDS[0])
    obs0, _ = env.reset(seed=0)
    obs1, *_ = env.step(1)
    assert not np.shares_memory(obs0, obs1)
    kept = obs1.copy()
    obs1[:] = 123.0
    obs2, *_ = env.step(1)
    assert not np.shares_memory(obs1, obs2)
    assert not np.allclose(obs2, 123.0) and np.isfinite(kept).all()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_no_constant_observation_and_random_initial_state(env_id):
    env = make(env_id, action_mode="continuous", max_time=1.5)
    env.action_space.seed(0)
    obs, _ = rollout(env, seed=0, steps=80)
    for i in (0, 1, 2, 3, 4, 5, 6, 7, 14):
        assert np.std(obs[:, i]) > 0, f"observation {i} is constant"
    first = [env.reset(seed=s)[0] for s in (1, 2)]
    assert not np.array_equal(first[0][:4], first[1][:4])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reward_is_the_sum_of_its_terms(env_id):
    env = make(env_id, action_mode="binary", max_time=1.5)
    env.reset(seed=0)
    for _ in range(75):
        _, reward, term, trunc, info = env.step(1)
        terms = {k: v for k, v in info.items() if k.startswith("reward_")}
        assert "reward_energy" in terms and terms["reward_energy"] <= 0
        assert reward == pytest.approx(sum(terms.values()), abs=1e-12)
        if term or trunc:
            break


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_time_limit_truncates(env_id):
    env = make(env_id, max_time=0.2)
    env.reset(seed=0)
    for _ in range(100):
        *_, term, trunc, info = env.step(1)
        if term or trunc:
            break
    assert trunc and not term
    assert info["time"] == pytest.approx(0.2)


def test_in_place_hop_phase_order_and_info():
    env = gym.make("vllsa_gym/InPlaceHop-v0")
    _, info = env.reset(seed=0)
    assert info["contact"] and info["phase"] == "EXTENSION"
    for _ in range(200):
        _, _, term, trunc, info = env.step(1)
        if term or trunc:
            break
    assert term and not trunc
    ticks = [t for t, _ in info["events"]]
    assert ticks == sorted(ticks)
    phases = [p for _, p in info["events"]]
    assert phases == ["EXTENSION", "RETRACTION", "EXTEND_BACK", "LANDING", "STANCE"]
    assert len(info["hop_lifts"]) == 1 and info["hop_lifts"][0] > 0.05  # the foot leaves the floor
    assert info["energy_knee"] > 0 and info["energy_slider"] > 0
    assert info["stiffness"] == pytest.approx(24.0, rel=1e-6)  # the in-place high setting



def test_a_longer_stance_hold_lengthens_the_default_time_limit():
    """The default max_time is the hops' time plus the stance hold, so a longer hold is held, not cut: with a
    2 s hold in place the episode was truncated at the old fixed 3 s, 1.58 s into its stance."""
    env = gym.make("vllsa_gym/InPlaceHop-v0", phase_detector={"stance_hold": 2.0})
    env.reset(seed=0)
    term = trunc = False
    while not (term or trunc):
        _, _, term, trunc, info = env.step(1)
    stance_entry = dict((p, t) for t, p in info["events"])["STANCE"]
    assert term and not trunc
    assert info["time"] - stance_entry * 1e-3 == pytest.approx(2.0, abs=0.021)  # held 2 s (one policy step)
    assert gym.make("vllsa_gym/InPlaceHop-v0").unwrapped.max_ticks == 3000  # the default hold keeps 3 s
    assert gym.make("vllsa_gym/BoomHop-v0").unwrapped.max_ticks == 6000

def test_knee_range_widens_the_stop_and_deepens_the_crouch():
    wide = gym.make("vllsa_gym/InPlaceHop-v0", knee_range=KNEE_RANGE_RETRACT, record_ticks=True).unwrapped
    table = gym.make("vllsa_gym/InPlaceHop-v0", record_ticks=True).unwrapped
    for env, (lo, hi) in ((wide, np.add(KNEE_RANGE_RETRACT, KNEE_OFFSET)), (table, LegParams().knee_range)):
        np.testing.assert_allclose(env.plant.model.jnt_range[env.plant.model.joint("knee").id], (lo, hi))
        _, info = env.reset(seed=0)
        h0 = env.controller.gains.h_0
        assert h0 == initial_crouch_depth(env.params.leg)
        done = False
        while not done:
            _, _, term, trunc, info = env.step(1)
            done = term or trunc
        trace = env.rollout()
        start = np.flatnonzero(trace["phase"] != int(Phase.INITIAL))[0]
        theta = trace["theta_K"][start]
        assert 2 * math.cos(theta / 2) * LegParams().L_T == pytest.approx(h0, abs=0.01)  # crouched at r_0
        assert trace["theta_K"].max() <= hi + math.radians(3)  # the stop holds (a soft limit: ~2° at landing)
    assert wide.controller.gains.h_0 < table.controller.gains.h_0 - 0.1  # 50°-140°: a deeper crouch
    assert wide.rollout()["theta_K"].max() > math.radians(115) + KNEE_OFFSET  # retracts past Table I's 110°


def test_knee_reading_sets_the_offset_the_stop_and_the_crouch():
    offset = gym.make("vllsa_gym/InPlaceHop-v0").unwrapped
    flexion = gym.make("vllsa_gym/InPlaceHop-v0", knee_reading="flexion").unwrapped
    assert offset.params.leg.knee_offset == KNEE_OFFSET == pytest.approx(math.radians(27.2727), abs=1e-5)
    assert flexion.params.leg.knee_offset == 0.0
    knee = offset.plant.model.joint("knee").id
    np.testing.assert_allclose(offset.plant.model.jnt_range[knee], np.radians([50, 110]) + KNEE_OFFSET)
    np.testing.assert_allclose(flexion.plant.model.jnt_range[knee], np.radians([50, 110]))
    # the spring is undeflected at the paper's θ0 = 50° in either reading
    assert offset.plant.theta0 == pytest.approx(math.radians(50) + KNEE_OFFSET) == offset.controller.theta0
    assert flexion.plant.theta0 == pytest.approx(math.radians(50)) == flexion.controller.theta0
    # Table I's crouch (θ_K = 106.26°) is 0.420 m deep as a flexion, 0.276 m with the offset
    assert flexion.controller.gains.h_0 == 0.42 and offset.controller.gains.h_0 == pytest.approx(0.2761)


def test_offset_reading_puts_the_captions_set_points_in_the_spring_range():
    """The derivation in docs/model.md: h_r = 255 mm on the 110° stop, h_e = 500 mm at q ≈ 6°."""
    leg = LegParams()
    _, theta_r = inverse_kinematics(0.0, 0.255, leg.L_T, leg.L_S)
    _, theta_e = inverse_kinematics(0.0, 0.500, leg.L_T, leg.L_S)
    assert float(theta_r) - leg.knee_offset == pytest.approx(leg.theta_K_max, abs=1e-9)
    q_e = (float(theta_e) - leg.knee_offset - math.radians(50)) / 1.87
    assert math.degrees(q_e) == pytest.approx(6.18, abs=0.01)
    # read as the flexion, h_r lies 27° beyond Table I's stop and h_e at q = 20.8°, outside the band q <= 12°
    assert float(theta_r) > leg.theta_K_max + math.radians(27)
    assert math.degrees((float(theta_e) - math.radians(50)) / 1.87) == pytest.approx(20.77, abs=0.01)


@pytest.mark.parametrize("bad", ["paper", "", 0, 1.5])
def test_bad_knee_reading_is_one_clear_error(bad):
    with pytest.raises(ValueError, match=r"knee_reading=.* is not valid; valid: \['flexion', 'offset'\]"):
        gym.make("vllsa_gym/InPlaceHop-v0", knee_reading=bad)


def test_vllsa_disconnected_means_no_spring_torque():
    env = gym.make("vllsa_gym/InPlaceHop-v0", vllsa_connected=False, **SHORT)
    env.reset(seed=0)
    env.step(1)
    assert env.unwrapped.plant.tau_vllsa == 0.0
    assert env.unwrapped.plant.data.qfrc_applied.tolist() == [0.0] * env.unwrapped.plant.model.nv


def test_spring_torque_follows_the_actuator_model():
    plant = LegPlant("inplace")
    plant.reset(0.07, theta_H=0.8, theta_K=math.radians(90))  # a flexion of 90°
    e, a, L = plant.params.spring.e, plant.params.spring.a, 0.15
    q = (math.radians(90 - 50) - KNEE_OFFSET) / 1.87  # θ = flexion − c = θ0 + i·q
    tau = -3 * 196e9 * 2.4e-11 * e**2 / L**3 * math.cos(q) * math.sin(q) / ((a / L + 1 - 0.07 / L) ** 3 - (a / L) ** 3)
    assert plant.spring_knee_torque() == pytest.approx(tau / 1.87, rel=1e-9)
    plant.tick(0.0, 0.0, 0.07)
    assert plant.data.qfrc_applied[plant.idx.knee_qvel] == pytest.approx(plant.tau_vllsa)


def test_energy_bookkeeping_spring_against_work():
    """Motors off, no damping, leg in the air: MuJoCo's kinetic + potential energy plus the
    spring's stored energy stays constant while the spring swings the knee."""
    plant = LegPlant("inplace")
    m = plant.model
    m.dof_damping[:] = 0.0
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    plant.reset(0.07, theta_H=0.9, theta_K=math.radians(95) + KNEE_OFFSET)
    plant.data.qpos[plant.idx.rail_qpos] = 1.3  # high above the floor
    mujoco.mj_forward(m, plant.data)

    def total():
        return float(plant.data.energy.sum()) + plant.spring_energy()

    start, stored = total(), plant.spring_energy()
    for _ in range(60):
        plant.tick(0.0, 0.0, 0.07)
    released = stored - plant.spring_energy()
    assert released > 0.3 * stored  # the spring did work on the links
    # the spring torque is held over each 1 ms tick and the integrator is implicit: a few % of
    # the exchanged energy, not more
    assert abs(total() - start) < 0.03 * released


def test_sim_error_ends_the_episode_without_nan():
    env = gym.make("vllsa_gym/InPlaceHop-v0", **SHORT)
    env.reset(seed=0)
    env.unwrapped.plant.model.opt.timestep = 0.5  # a physics step the integrator cannot take
    for _ in range(20):
        obs, reward, term, trunc, info = env.step(1)
        assert np.isfinite(obs).all() and np.isfinite(reward)
        if term:
            break
    assert term and info["sim_error"]


def test_reset_option_for_the_initial_stiffness():
    env = gym.make("vllsa_gym/InPlaceHop-v0", **SHORT)
    _, info = env.reset(seed=0, options={"stiffness": "low"})
    assert info["stiffness"] == pytest.approx(11.0, rel=1e-6)
    with pytest.raises(ValueError, match="stiffness='medium'.*'high' or 'low'"):
        env.reset(options={"stiffness": "medium"})


@pytest.mark.parametrize("kwargs,match", [
    (dict(action_mode="bang"), r"action_mode='bang' is not valid; valid: \['binary', 'levels'"),
    (dict(colour="red"), r"unknown keyword argument\(s\) \['colour'\].*valid: \[.*'action_mode'"),
    (dict(decimation=0), r"decimation=0 is not valid; valid: an integer >= 1"),
    (dict(n_levels=1, action_mode="levels"), r"n_levels=1"),
    (dict(energy_weight=float("nan")), r"energy_weight=nan"),
    (dict(sim2real=None, max_time=-1.0), r"max_time=-1.0"),
    (dict(knee_range=(2.0, 1.0)), r"knee_range \(2.0, 1.0\) rad is invalid; valid: 0.0000 <= low < high"),
    (dict(knee_range="wide"), r"knee_range must be a pair"),
])
def test_bad_keywords(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("vllsa_gym/InPlaceHop-v0", **kwargs)


def test_bad_render_mode():
    from vllsa_gym.envs.hop_env import InPlaceHopEnv

    with pytest.raises(ValueError, match="render_mode='human' is not valid; valid: None or 'rgb_array'"):
        InPlaceHopEnv(render_mode="human")


@pytest.mark.parametrize("mode,action,match", [
    ("continuous", np.array([np.nan], dtype=np.float32), "not finite"),
    ("binary", 2, r"valid: an integer in \[0, 1\]"),
    ("stiffness+vmc", np.zeros(2, dtype=np.float32), r"shape \(2,\); valid: \(4,\)"),
])
def test_bad_actions(mode, action, match):
    env = gym.make("vllsa_gym/InPlaceHop-v0", action_mode=mode, **SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.unwrapped.step(action)


def test_sim2real_options_change_the_rollout_and_stay_deterministic():
    opts = Sim2RealOptions(command_latency=2, feedback_latency=1, encoder_noise=1e-3, rate_noise=0.01,
                           current_noise=0.05, randomize=True)
    a = make(ENV_IDS[0], sim2real=opts)
    b = make(ENV_IDS[0], sim2real=opts)
    plain = make(ENV_IDS[0])
    obs_a, _ = rollout(a, seed=4, actions=[1])
    obs_b, _ = rollout(b, seed=4, actions=[1])
    obs_p, _ = rollout(plain, seed=4, actions=[1])
    np.testing.assert_array_equal(obs_a, obs_b)
    assert not np.array_equal(obs_a[: len(obs_p)], obs_p[: len(obs_a)])
    with pytest.raises(ValueError, match="command_latency=-1"):
        Sim2RealOptions(command_latency=-1)


@pytest.mark.slow
def test_render_rgb_array_headless():
    env = gym.make("vllsa_gym/InPlaceHop-v0", render_mode="rgb_array", width=160, height=120, **SHORT)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_long_passive_run_stays_finite(env_id):
    env = gym.make(env_id, max_time=4.0, settle_time=0.0, action_mode="binary")
    env.reset(seed=0)
    for _ in range(300):
        obs, _, term, trunc, info = env.step(0)
        assert np.isfinite(obs).all() and "sim_error" not in info
        if term or trunc:
            break
    assert Phase[info["phase"]] in Phase


def test_joint_motor_and_phase_detector_keywords_reach_the_plant_and_the_machine():
    env = gym.make("vllsa_gym/InPlaceHop-v0", joint_motor={"V_bus": 24.0, "omega_nl": 20.0},
                   phase_detector={"retraction_timeout": 0.375}).unwrapped
    for motor in (env.plant.params.hip_motor, env.plant.params.knee_motor, env.plant.knee_motor.params):
        assert (motor.V_bus, motor.omega_nl) == (24.0, 20.0)
    assert env.controller.machine.detector.retraction_timeout == 0.375
    # the envelope bites: at 24 V the knee cannot push 35 N·m at 9 rad/s
    assert env.plant.knee_motor.saturate(50.0, 9.0) < 35.0 == gym.make(
        "vllsa_gym/InPlaceHop-v0").unwrapped.plant.knee_motor.saturate(50.0, 9.0)


@pytest.mark.parametrize("kwargs, message", [
    (dict(joint_motor={"V_bus": 0.0}), r"JointMotorParams.V_bus=0.0 is invalid; valid: a finite number > 0"),
    (dict(joint_motor={"volts": 24}), r"unknown parameter\(s\) \['volts'\] for JointMotorParams; valid: \["),
    (dict(joint_motor=24), r"joint_motor=24 is not valid; valid: a dict of field names to values"),
    (dict(phase_detector={"retraction_timeout": -1.0}),
     r"PhaseDetectorParams.retraction_timeout=-1.0 is invalid; valid: a number > 0"),
    (dict(phase_detector="slow"), r"phase_detector='slow' is not valid; valid: a dict"),
    (dict(phase_detector={"touchdown": "contact"}),
     r"PhaseDetectorParams.touchdown='contact' is invalid; valid: 'current' or 'joints'"),
    (dict(phase_detector={"retraction_scale": "x"}),
     r"PhaseDetectorParams.retraction_scale='x' is invalid; valid: a number > 0"),
    (dict(slider={"breakaway_scale_beyond": -1.0}),
     r"SliderParams.breakaway_scale_beyond=-1.0 is invalid; valid: a finite number >= 0"),
    (dict(slider={"friction": 1.0}), r"unknown parameter\(s\) \['friction'\] for SliderParams; valid: \["),
    (dict(slider=0.5), r"slider=0.5 is not valid; valid: a dict of field names to values"),
])
def test_bad_motor_and_detector_keywords_are_one_clear_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make("vllsa_gym/InPlaceHop-v0", **kwargs)


def test_obstacle_height_builds_the_boom_obstacle_standing_on_the_floor():
    env = gym.make("vllsa_gym/BoomHop-v0", obstacle_height=0.1).unwrapped
    model = env.plant.model
    box = model.geom("obstacle")
    assert box.size[2] == pytest.approx(0.05) and box.pos[2] == pytest.approx(0.05)
    default = gym.make("vllsa_gym/BoomHop-v0").unwrapped.plant.model.geom("obstacle")
    assert default.size[2] == pytest.approx(0.12)  # the paper's 0.24 m


@pytest.mark.parametrize("env_id, height, message", [
    ("vllsa_gym/BoomHop-v0", 0.0, r"obstacle_height=0.0 m is not valid; valid: a number in \(0, 1.0\] m"),
    ("vllsa_gym/BoomHop-v0", "tall", r"obstacle_height='tall' m is not valid; valid: a number in \(0, 1.0\] m"),
    ("vllsa_gym/BoomHop-v0", 2.0, r"obstacle_height=2.0 m is not valid"),
    ("vllsa_gym/InPlaceHop-v0", 0.1, r"obstacle_height=0.1 is not valid for the 'inplace' scene; valid: only on the boom"),
])
def test_bad_obstacle_height_is_one_clear_error(env_id, height, message):
    with pytest.raises(ValueError, match=message):
        gym.make(env_id, obstacle_height=height)


@pytest.mark.parametrize("name, value", [("max_ticks", 150),
                                         ("weights", dict(energy=0.0, lift=3.0, progress=1.0, clearance=1.0,
                                                          collision=1.0))])
def test_a_constant_set_mid_episode_acts_at_once_on_the_c_engine_as_on_python(name, value):
    """The C kernel copies max_ticks and the weights at reset; set mid-episode they must act from the next
    tick, as the Python tick reads them (before, the kernel kept the reset's values to the episode's end)."""
    runs = []
    for native in (True, False):
        env = gym.make("vllsa_gym/InPlaceHop-v0", native_tick=native, settle_time=0.05, decimation=10,
                       max_time=1.2).unwrapped
        assert env.engine == ("c" if native else "python")
        env.reset(seed=3)
        for _ in range(5):
            env.step(1)
        setattr(env, name, value)
        log = []
        for _ in range(120):
            obs, reward, terminated, truncated, info = env.step(1)
            log.append((obs.tobytes(), reward, terminated, truncated))
            if terminated or truncated:
                break
        runs.append(log)
    assert runs[0] == runs[1]
    if name == "max_ticks":
        assert runs[0][-1][3] and len(runs[0]) < 20  # truncated at 150 ticks, long before max_time
    else:
        assert max(r for _, r, _, _ in runs[0]) > 0.2  # the lift weighted 3x, no energy cost


def _obstacle_x(plant, site):
    """A site's coordinate along the arc in the obstacle's frame [m] (boom.xml: turned by 0.75 rad about the post)."""
    x, y, _ = plant.data.site_xpos[site]
    return math.cos(0.75) * x + math.sin(0.75) * y


def test_the_obstacle_is_cleared_only_when_the_whole_leg_is_past_its_far_face():
    # A policy once earned the clearance with its hip just past the far face (arc 1.601 m) while its trailing
    # foot then hit the obstacle: the foot, the knee and the hip box must all be beyond it.  On the boom the knee
    # trails the hip (knee_side="trailing"): with the leg swung back it is the last part past the face.
    plant = gym.make("vllsa_gym/BoomHop-v0").unwrapped.plant
    m, d, i = plant.model, plant.data, plant.idx
    far_face = 0.10  # the box's near face at x = 0 of its frame, 0.10 m deep
    mujoco.mj_resetDataKeyframe(m, d, i.home_key)
    d.qpos[i.hip_qpos] += 0.3  # swing the leg back (the leg's x points against the travel): the foot trails
    first, hip_only_checked, foot_checked = None, False, False
    for arc in np.arange(1.55, 2.2, 0.002):
        d.qpos[i.yaw_qpos] = arc / 2.0
        mujoco.mj_kinematics(m, d)
        hip, knee, foot = (_obstacle_x(plant, s) for s in (i.hip_site, i.knee_site, i.foot_site))
        assert knee < foot < hip  # the posture trails, the knee last
        if hip > far_face and not hip_only_checked:
            assert not plant.beyond_obstacle()  # the hip alone is past: not cleared
            hip_only_checked = True
        if foot - plant.foot_radius > far_face and not foot_checked:
            assert not plant.beyond_obstacle()  # hip and foot past, the knee not: not cleared
            foot_checked = True
        if plant.beyond_obstacle() and first is None:
            first = (hip, knee, foot)
    assert first is not None and hip_only_checked and foot_checked
    hip, knee, foot = first
    assert far_face < knee - 0.03 < far_face + 0.01  # the knee (less the thigh capsule's radius) is the last
    assert hip - 0.06 > far_face + 0.05 and foot - plant.foot_radius > far_face


def test_no_obstacle_is_never_cleared():
    plant = gym.make("vllsa_gym/InPlaceHop-v0").unwrapped.plant
    assert not plant.beyond_obstacle()


@pytest.mark.parametrize("native_tick", [False, True])
@pytest.mark.parametrize("arc, cleared", [(1.70, False), (1.90, False), (1.97, True)])
def test_the_env_reports_the_obstacle_cleared_once_the_leg_is_past_it(native_tick, arc, cleared):
    # The leg crouched beyond the far face (1.6 m of arc), the boom raised 0.25 m so that no part touches the
    # obstacle: at 1.70 m the hip and the foot are past it but the trailing knee, 0.31 m behind the hip, is
    # before it; at 1.90 m it is over it; at 1.97 m all of the leg is beyond. The hip's arc alone (the rule
    # before) called each cleared. One tick: the leg does not move on.
    env = gym.make("vllsa_gym/BoomHop-v0", action_mode="binary", native_tick=native_tick, decimation=1).unwrapped
    env.reset(seed=0)
    d = env.plant.data
    d.qpos[env.plant.idx.yaw_qpos] = arc / 2.0  # the hip at that arc, crouched for the jump
    d.qpos[env.plant.idx.pitch_qpos] = math.asin(0.25 / 2.0)  # 0.25 m up: the thigh above the obstacle
    mujoco.mj_forward(env.plant.model, d)
    *_, info = env.step(1)
    assert not info["collided"]
    assert info["obstacle_cleared"] is cleared
