"""The boom's forward gait (vllsa_gym.forward_gait): its rules, its bookkeeping, the env keyword, the runtime."""

import math

import gymnasium as gym
import numpy as np
import pytest

import vllsa_gym.envs  # noqa: F401  (registers the ids)
from vllsa_gym.baselines.modes import BASELINES
from vllsa_gym.forward_gait import (STATE_FIELDS, Course, ForwardGait, check_gait, flight_time, no_slip_path, placement, plan_speed,
                                    reach, takeoff_window)
from vllsa_gym.params import LegParams
from vllsa_gym.phases import Phase
from vllsa_gym.vmc import BOOM_GAINS

G = 9.81
BOOM = "vllsa_gym/BoomHop-v0"
COURSE = Course(obstacle_near=1.5, obstacle_depth=0.1, obstacle_height=0.24, foot_radius=0.02)


# --------------------------------------------------------------------------- the rules


def test_placement_is_the_neutral_point_plus_the_pendulum_correction():
    assert placement(1.2, 1.2, 0.1, 0.45, G) == pytest.approx(0.06)  # v̂ = v*: the neutral point v̂·T_st/2
    # 0.5 m/s too fast: the foot h_e/(g·T_st)·0.5 further ahead
    assert placement(1.5, 1.0, 0.1, 0.45, G) == pytest.approx(0.075 + 0.45 / (G * 0.1) * 0.5)
    assert placement(1.0, 1.5, 0.1, 0.45, G) < placement(1.0, 1.0, 0.1, 0.45, G)  # too slow: behind it


def test_the_pendulum_correction_changes_the_speed_by_the_aimed_amount():
    # a linear inverted pendulum (height h_e) over a foot Δd ahead of the neutral point for T_st loses
    # g·Δd·T_st/h_e of speed to first order: the correction term's Δd brings v̂ to v*
    h_e, t_st, v_hat, v_star = 0.45, 0.08, 1.0, 0.9
    d_td = placement(v_hat, v_star, t_st, h_e, G)
    x, v, dt = -d_td, v_hat, 1e-5  # the hip relative to the foot
    for _ in range(int(round(t_st / dt))):
        v += G / h_e * x * dt
        x += v * dt
    assert v == pytest.approx(v_star, abs=0.02)


def test_no_slip_path_moves_with_the_hip_from_the_touchdown_to_d_e():
    assert no_slip_path(0.1, -0.2, 1.5, 0.0) == 0.1
    assert no_slip_path(0.1, -0.2, 1.5, 0.1) == pytest.approx(-0.05)
    assert no_slip_path(0.1, -0.2, 1.5, 1.0) == -0.2  # held at d_e once reached
    assert no_slip_path(0.1, -0.2, -1.0, 0.5) == 0.1  # never beyond the touchdown's d
    assert no_slip_path(-0.3, -0.2, 1.0, 0.5) == -0.3  # a foot landed behind d_e stays between the two


def test_flight_time_is_the_parabola_root():
    assert flight_time(0.47, 2.0, 0.47, G) == pytest.approx(2 * 2.0 / G)
    t = flight_time(0.5, 1.0, 0.47, G)
    assert 0.5 + 1.0 * t - G * t * t / 2 == pytest.approx(0.47)
    assert flight_time(0.3, 1.0, 0.47, G) == pytest.approx(1.0 / G)  # never gets there: the apex


def _clears(x_lo, z0, vz, vx, course, d_foot, h_r, samples=4000):
    """Whether the retracted foot (h_r + radius below the hip, d_foot ahead) stays out of the obstacle box."""
    t = np.linspace(0.0, 2 * vz / G, samples)
    x = x_lo + vx * t + d_foot
    bottom = z0 + vz * t - G * t * t / 2 - h_r - course.foot_radius
    over = (x + course.foot_radius > course.obstacle_near) & (
        x - course.foot_radius < course.obstacle_near + course.obstacle_depth)
    return bool(np.all(bottom[over] >= course.obstacle_height)) and bool(over.any())


def test_takeoff_window_from_the_flight_parabola():
    z0, vz, vx, h_r, d_foot = 0.465, 2.2, 1.2, 0.25, -0.1
    clear = COURSE.obstacle_height + h_r + COURSE.foot_radius
    window = takeoff_window(z0, vz, vx, clear, G, 1.5, 1.6, d_foot, COURSE.foot_radius)
    assert window is not None
    lowest, highest = window
    assert lowest < highest
    for x_lo in np.linspace(lowest + 1e-3, highest - 1e-3, 7):  # inside: the foot goes over
        assert _clears(x_lo, z0, vz, vx, COURSE, d_foot, h_r)
    for x_lo in (lowest - 0.02, highest + 0.02):  # outside: it hits the obstacle
        assert not _clears(x_lo, z0, vz, vx, COURSE, d_foot, h_r)
    # its middle is where the apex (vz/g after take-off) lies over the obstacle's centre
    assert 0.5 * (lowest + highest) == pytest.approx(1.55 - d_foot - vx * vz / G)
    assert takeoff_window(z0, 0.5, vx, clear, G, 1.5, 1.6, d_foot, 0.02) is None  # too low a hop
    assert takeoff_window(z0, 1.0, 0.1, clear, G, 1.5, 1.6, d_foot, 0.02) is None  # too slow to pass in time


def test_plan_speed_puts_the_predicted_takeoff_in_the_middle_of_the_window():
    x_td, v_hat, t_st, t_fl, vz, d_foot, centre = 0.9, 2.0, 0.1, 0.4, 2.2, -0.1, 1.55
    for hops_left in (1, 2):
        v = plan_speed(x_td, v_hat, t_st, t_fl, vz, hops_left, d_foot, centre, G)
        predicted = x_td + (v_hat + v) / 2 * t_st + (hops_left - 1) * v * (t_fl + t_st)
        assert predicted == pytest.approx(centre - d_foot - v * vz / G)
    assert plan_speed(1.6, 2.0, t_st, t_fl, vz, 1, d_foot, centre, G) == 0.0  # past it: stop


def test_reach_is_the_stretched_leg_at_h_e():
    leg = LegParams()
    flexion = leg.knee_range[0]
    length = 2 * 0.35 * math.cos(flexion / 2)
    assert reach(leg, 0.45) == pytest.approx(math.sqrt(length ** 2 - 0.45 ** 2))
    assert reach(leg, 2.0) == 0.0


# --------------------------------------------------------------------------- the gait's bookkeeping


def _gait(obstacle_hop=3):
    return ForwardGait(BOOM_GAINS, LegParams(), COURSE, obstacle_hop, 1e-3)


def test_gait_sweeps_speeds_and_position_from_the_events():
    gait = _gait()
    gait.on_jump(100)
    assert gait.offset(Phase.EXTENSION, 150) == 0.0  # the first push-off: Fig. 7's set-point
    gait.on_phase(Phase.RETRACTION, 200, -0.2, 0.445, -2.0, 2.0)  # lift-off after 0.1 s, the foot 0.2 m back
    assert gait.v_hat == pytest.approx(2.0)  # (d_0 − d_lo)/T_st
    assert gait.x_hat == pytest.approx(0.2)
    assert gait.offset(Phase.RETRACTION, 210) == 0.0  # Fig. 7's d_r while retracting
    assert gait.offset(Phase.EXTEND_BACK, 300) == pytest.approx(gait.d_place - BOOM_GAINS.d_e)
    assert abs(gait.d_place) <= gait.reach
    gait.on_phase(Phase.LANDING, 500, 0.25, 0.44, -2.0, -1.0)  # touchdown after a 0.3 s flight
    assert gait.x_hat == pytest.approx(0.2 + 2.0 * 0.3)
    v = 0.5 * (gait.v_hat + gait.v_star)
    assert BOOM_GAINS.d_e + gait.offset(Phase.LANDING, 520) == pytest.approx(0.25 - v * 0.02)  # no-slip path
    assert BOOM_GAINS.d_e + gait.offset(Phase.EXTENSION, 2000) == pytest.approx(BOOM_GAINS.d_e)
    gait.on_phase(Phase.STANCE, 2100, 0.0, 0.3, 0.0, 0.0)
    assert gait.offset(Phase.LANDING, 2200) == 0.0


def test_a_lift_off_at_the_stances_first_tick_counts_one_tick():
    gait = _gait()
    gait.on_jump(50)
    gait.on_phase(Phase.RETRACTION, 50, -0.001, 0.445, 0.0, 0.5)
    assert gait.state[STATE_FIELDS.index("t_st")] == 1e-3
    assert gait.v_hat == pytest.approx(1.0) and math.isfinite(gait.d_place)


def test_the_plan_aims_the_obstacle_hop_at_its_window_and_stops_after_it():
    gait = _gait(obstacle_hop=2)
    gait.on_jump(0)
    gait.on_phase(Phase.RETRACTION, 100, -0.2, 0.445, -2.0, 2.2)
    window = gait.window()
    assert window is not None and window[0] < gait.centre - gait.d_r - gait.v_star * 2.2 / G < window[1]
    gait.on_phase(Phase.LANDING, 500, 0.1, 0.44, -1.0, -1.0)
    gait.on_phase(Phase.RETRACTION, 600, -0.2, 0.445, -2.0, 2.2)  # the obstacle hop's take-off
    assert gait.v_star == 0.0  # brake after it


def test_the_placement_stays_short_of_the_obstacle():
    gait = _gait(obstacle_hop=1)  # this hop's landing brakes (v* = 0): the foot far ahead
    gait.on_jump(0)
    gait.state[STATE_FIELDS.index("x_hat")] = 1.2  # the hip 1.2 m along at the jump
    gait.on_phase(Phase.RETRACTION, 100, -0.1, 0.445, -1.0, 0.3)  # 1 m/s, a low hop: lands at 1.33 m
    x_td = gait.x_hat + gait.v_hat * flight_time(0.465, 0.3, BOOM_GAINS.h_e + COURSE.foot_radius, G)
    assert x_td == pytest.approx(1.3 + 0.3 / G)
    assert placement(gait.v_hat, gait.v_star, 0.1, BOOM_GAINS.h_e, G) > gait.d_place  # held back ...
    assert gait.d_place == pytest.approx(COURSE.obstacle_near - COURSE.foot_radius - x_td)  # ... at the near face
    gait.state[STATE_FIELDS.index("x_hat")] = 0.0
    gait.on_phase(Phase.RETRACTION, 200, -0.1, 0.445, -1.0, 0.3)  # far from it: the reach bounds it alone
    assert gait.d_place == pytest.approx(min(placement(gait.v_hat, gait.v_star, gait.state[4], 0.45, G),
                                             gait.reach))


@pytest.mark.parametrize("kwargs,match", [
    (dict(obstacle_depth=0.0), "obstacle_depth"),
    (dict(obstacle_height=float("nan")), "obstacle_height"),
    (dict(foot_radius=-0.01), "foot_radius"),
    (dict(obstacle_near="far"), "obstacle_near"),
])
def test_bad_course_values_are_errors(kwargs, match):
    values = dict(obstacle_near=1.5, obstacle_depth=0.1, obstacle_height=0.24, foot_radius=0.02) | kwargs
    with pytest.raises(ValueError, match=match):
        Course(**values)


def test_bad_obstacle_hop_is_an_error():
    with pytest.raises(ValueError, match=r"obstacle_hop=0 is not valid; valid: an integer >= 1"):
        _gait(obstacle_hop=0)


# --------------------------------------------------------------------------- the env


@pytest.mark.parametrize("value", ["Forward", "raibert", 1, True])
def test_bad_gait_values_are_one_clear_error(value):
    with pytest.raises(ValueError, match=rf"gait={value!r} is not valid; valid: None or one of \['forward'\]"):
        gym.make(BOOM, gait=value)
    with pytest.raises(ValueError, match="gait="):
        check_gait(value)


def test_the_gait_is_the_booms_only():
    with pytest.raises(ValueError, match=r"gait='forward' is not valid for InPlaceHopEnv; valid: None"):
        gym.make("vllsa_gym/InPlaceHop-v0", gait="forward")
    assert gym.make("vllsa_gym/InPlaceHop-v0").unwrapped.loop.gait is None
    assert gym.make(BOOM).unwrapped.loop.gait is not None  # the boom's default
    assert gym.make(BOOM, gait=None).unwrapped.loop.gait is None


def _run(mode: str, **kwargs):
    b = BASELINES[mode]
    env = gym.make(BOOM, record_ticks=True, **b.env_kwargs, **kwargs)
    policy = b.make_policy(env)
    obs, info = env.reset(seed=0, options=b.reset_options)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        done = terminated or truncated
    return env.unwrapped, info


@pytest.mark.parametrize("mode", ["dMD", "cLS", "cHS", "VS"])
def test_each_mode_progresses_forward_along_the_arc(mode):
    env, info = _run(mode)
    trace = env.rollout()
    lift_offs = [tick for tick, phase in info["events"] if phase == "RETRACTION"]
    assert len(lift_offs) >= 2
    t = trace["t"]
    arc_at = [trace["arc"][np.searchsorted(t, tick * 1e-3 - 1e-9)] for tick in lift_offs[:2]]
    assert 0.1 < arc_at[0] < arc_at[1]  # the hip runs forward over the first stance and the first hop
    assert info["arc"] > 0.1
    gait = env.loop.gait
    assert gait.lift_offs == len(lift_offs)


def test_the_first_stance_sweep_estimates_the_hips_run():
    # the position from the encoders' stance sweep against the simulator's arc at the first lift-off
    env = gym.make(BOOM, native_tick=False).unwrapped
    env.reset(seed=0)
    while env.loop.gait.lift_offs == 0:
        env.step(1)
    assert env.loop.gait.x_hat == pytest.approx(env._info()["arc"], abs=0.05)


def test_the_runtime_runs_the_same_gait():
    import can

    from vllsa_gym.deploy.policies import LoadedPolicy, VsPolicy
    from vllsa_gym.deploy.runtime import DeployRuntime, RuntimeConfig
    from vllsa_gym.deploy.timing import SteppedClock

    with pytest.raises(ValueError, match="gait = 'forward'; valid: None or a vllsa_gym.forward_gait.Course"):
        RuntimeConfig(gait="forward")
    env_gait = gym.make(BOOM).unwrapped.loop.gait
    bus = can.Bus(interface="virtual", channel="forward-gait-runtime")
    try:
        runtime = DeployRuntime(bus, LoadedPolicy("vs", VsPolicy(), "binary", decimation=20, gains="boom"),
                                SteppedClock(lambda: None), RuntimeConfig(n_hops=3, gait=env_gait.course))
        plain = DeployRuntime(bus, LoadedPolicy("vs", VsPolicy(), "binary", decimation=20, gains="boom"),
                              SteppedClock(lambda: None), RuntimeConfig(n_hops=3))
    finally:
        bus.shutdown()
    gait = runtime.loop.gait
    assert plain.loop.gait is None
    same = ("dt", "g", "h_e", "d_e", "d_r", "d_0", "foot_radius", "reach", "clear_height", "near", "far", "centre",
            "obstacle_hop")
    assert {k: getattr(gait, k) for k in same} == {k: getattr(env_gait, k) for k in same}


@pytest.mark.parametrize("kwargs,gait", [({}, "forward"), ({"gait": None}, None)])
def test_a_rollout_record_says_which_gait_ran(kwargs, gait):
    from vllsa_gym.envs.rollout_record import record_from_env

    env = gym.make(BOOM, record_ticks=True, max_time=0.4, **kwargs)
    env.reset(seed=0)
    env.step(1)
    record = record_from_env(env, env_id=BOOM, policy="cHS", seed=0, env_kwargs=kwargs)
    assert record.metadata["gait"] == gait  # the boom's default is recorded too, not only a given keyword
