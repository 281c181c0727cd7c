"""The boom's forward gait (vllsa_gym.forward_gait): its rules, its bookkeeping, the env keyword, the runtime."""

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import vllsa_gym.envs  # noqa: F401  (registers the ids)
from vllsa_gym.baselines.modes import BASELINES
from vllsa_gym.forward_gait import (FIRST_SPEED, STATE_FIELDS, THIGH_RADIUS, Course, ForwardGait, check_gait, flight_time,
                                    knee_position, leg_window, no_slip_path, plan_speed, reach)
from vllsa_gym.params import LegParams
from vllsa_gym.phases import Phase
from vllsa_gym.vmc import BOOM_GAINS

G = 9.81
BOOM = "vllsa_gym/BoomHop-v0"
COURSE = Course(obstacle_near=1.5, obstacle_depth=0.1, obstacle_height=0.24, foot_radius=0.02)


# --------------------------------------------------------------------------- the rules


def test_no_slip_path_moves_with_the_hip_and_stops_at_the_reach():
    assert no_slip_path(0.1, 1.5, 0.0, 0.3) == 0.1
    assert no_slip_path(0.1, 1.5, 0.1, 0.3) == pytest.approx(-0.05)
    assert no_slip_path(0.1, 1.5, 1.0, 0.3) == -0.3  # held at the reach behind the hip
    assert no_slip_path(-0.25, 1.0, 0.01, 0.3) == pytest.approx(-0.26)  # a foot landed behind d_e goes on


def test_flight_time_is_the_parabola_root():
    assert flight_time(0.47, 2.0, 0.47, G) == pytest.approx(2 * 2.0 / G)
    t = flight_time(0.5, 1.0, 0.47, G)
    assert 0.5 + 1.0 * t - G * t * t / 2 == pytest.approx(0.47)
    assert flight_time(0.3, 1.0, 0.47, G) == pytest.approx(1.0 / G)  # never gets there: the apex


def test_knee_position_is_on_both_links_on_its_side():
    leg = LegParams()
    for side in (1, -1):
        x, z = knee_position(leg, -0.1, 0.25, side)
        assert math.hypot(x, z) == pytest.approx(leg.L_T)  # the thigh
        assert math.hypot(x + 0.1, z - 0.25) == pytest.approx(leg.L_S)  # the shank
    ahead, behind = knee_position(leg, -0.1, 0.25, 1), knee_position(leg, -0.1, 0.25, -1)
    assert ahead[0] > 0.2 and ahead[1] == pytest.approx(0.245, abs=0.005)  # a leading knee hangs low, ahead
    assert behind[0] < -0.3 and abs(behind[1]) < 0.01  # a trailing one is behind, at the hip's height


def _clears(x_lo, z0, vz, vx, parts, course, samples=4000):
    """Whether each part (forward offset, depth below the hip, radius) of a rigid retracted leg stays out of
    the obstacle box in the flight from x_lo."""
    t = np.linspace(0.0, 2 * vz / G, samples)
    for fwd, depth, radius in parts:
        x = x_lo + vx * t + fwd
        bottom = z0 + vz * t - G * t * t / 2 - depth
        over = (x + radius > course.obstacle_near) & (x - radius < course.obstacle_near + course.obstacle_depth)
        if not (over.any() and np.all(bottom[over] >= course.obstacle_height)):
            return False
    return True


@pytest.mark.parametrize("side", [-1, 1])
def test_leg_window_of_the_retracted_leg(side):
    leg, d_r, h_r = LegParams(), -0.1, 0.25
    front, back, clear = leg_window(COURSE, leg, d_r, h_r, side)
    foot = (d_r, h_r + COURSE.foot_radius, COURSE.foot_radius)
    knee_fwd, knee_depth = knee_position(leg, d_r, h_r, side)
    parts = [foot] + ([(knee_fwd, knee_depth + THIGH_RADIUS, THIGH_RADIUS)] if side == 1 else [])
    assert clear == pytest.approx(COURSE.obstacle_height + max(p[1] for p in parts))
    assert side == 1 or clear == pytest.approx(0.51)  # trailing: the foot's, 0.24 + h_r + radius
    # a flight whose apex is over the window's middle, high and long enough, clears with every low part
    z0, vz = 0.47, 2.3
    vx = 2.0
    x_lo = 0.5 * (front + back) - vx * vz / G
    assert _clears(x_lo, z0, vz, vx, parts, COURSE)
    assert not _clears(x_lo - 0.5, z0, vz, vx, parts, COURSE)  # half a metre early: onto the obstacle


def test_plan_speed_puts_the_obstacle_hops_apex_over_the_aim():
    x_td, v_in, t_c, t_push, t_fl, vz, aim = 0.4, 1.2, 0.12, 0.15, 0.38, 2.0, 1.65
    for hops_left in (1, 2):
        v = plan_speed(x_td, v_in, t_c, t_push, t_fl, vz, hops_left, aim, G)
        takeoff = x_td + v_in * t_c + v * t_push + (hops_left - 1) * v * (t_fl + t_c + t_push)
        assert takeoff + v * vz / G == pytest.approx(aim)
    assert plan_speed(1.7, v_in, t_c, t_push, t_fl, vz, 1, aim, G) == 0.0  # past it: stop


def test_reach_is_the_stretched_leg_at_h_e():
    leg = LegParams()
    flexion = leg.knee_range[0]
    length = 2 * 0.35 * math.cos(flexion / 2)
    assert reach(leg, 0.45) == pytest.approx(math.sqrt(length ** 2 - 0.45 ** 2))
    assert reach(leg, 2.0) == 0.0


# --------------------------------------------------------------------------- the gait's bookkeeping


def _gait(obstacle_hop=3, travel=-1):
    return ForwardGait(BOOM_GAINS, LegParams(), dataclasses.replace(COURSE, travel=travel), obstacle_hop, 1e-3)


def test_the_gait_works_along_the_travel_whatever_the_mount():
    # the boom's gains put the foot behind the hip with the knee trailing (d_e > 0 along the leg's x, which
    # points to the knee); a leading knee has them negated (the env's knee_side="leading")
    mirrored = dataclasses.replace(BOOM_GAINS, d_0=-BOOM_GAINS.d_0, d_e=-BOOM_GAINS.d_e, d_r=-BOOM_GAINS.d_r)
    trailing = _gait(travel=-1)
    leading = ForwardGait(mirrored, LegParams(), dataclasses.replace(COURSE, travel=1), 3, 1e-3)
    assert BOOM_GAINS.d_e == 0.2 and trailing.d_e == leading.d_e == -0.2  # along the travel: behind the hip
    for gait, s in ((trailing, -1), (leading, 1)):  # the same plan from mirrored encoders
        gait.on_jump(100)
        gait.on_phase(Phase.RETRACTION, 200, s * -0.2, 0.445, 0.0, 2.0)
    assert trailing.v_hat == leading.v_hat == pytest.approx(2.0)
    dd_t, dh_t = trailing.offsets(Phase.EXTEND_BACK, 300)
    dd_l, dh_l = leading.offsets(Phase.EXTEND_BACK, 300)
    assert dd_t == -dd_l and dh_t == dh_l == 0.0


def test_gait_sweeps_speeds_and_position_from_the_events():
    gait = _gait()
    s = gait.travel  # the leg's d = s · d along the travel
    gait.on_jump(100)
    d_lo = -0.1
    assert gait.offsets(Phase.EXTENSION, 150) == (pytest.approx(s * (gait.d_0 - FIRST_SPEED * 0.05 - gait.d_e)), 0.0)
    gait.on_phase(Phase.RETRACTION, 200, s * d_lo, 0.445, 0.0, 2.0)  # lift-off after a 0.1 s push
    assert gait.v_hat == pytest.approx(1.0)  # (d_0 − d_lo)/T_push
    assert gait.x_hat == pytest.approx(0.1)
    assert gait.offsets(Phase.RETRACTION, 210) == (0.0, 0.0)  # Fig. 7's r_r while retracting
    assert gait.d_place == pytest.approx(gait.d_0 + 1.0 * 0.1)  # no compression yet: the push's time
    assert gait.offsets(Phase.EXTEND_BACK, 300) == (pytest.approx(s * (gait.d_place - gait.d_e)), 0.0)
    gait.on_phase(Phase.LANDING, 500, s * 0.1, 0.44, 0.0, -1.0)  # touchdown after a 0.3 s flight
    assert gait.x_hat == pytest.approx(0.1 + 1.0 * 0.3)
    dd, _ = gait.offsets(Phase.LANDING, 520)  # the compression's no-slip path at the incoming speed
    assert gait.d_0 + s * dd == pytest.approx(0.1 - 1.0 * 0.02)
    gait.on_phase(Phase.EXTENSION, 600, s * -0.01, 0.306, 0.0, 0.0)  # crouched after 0.1 s
    assert gait.state[STATE_FIELDS.index("t_c")] == pytest.approx(0.1)
    assert gait.x_hat == pytest.approx(0.4 + 0.11)  # plus the compression's sweep
    dd, _ = gait.offsets(Phase.EXTENSION, 650)  # the push's no-slip path at v*
    assert gait.d_e + s * dd == pytest.approx(-0.01 - gait.v_star * 0.05)
    gait.on_phase(Phase.STANCE, 2100, s * 0.12, 0.3, 0.0, 0.0)  # the final stance holds the foot where it is
    assert gait.offsets(Phase.STANCE, 2100) == gait.offsets(Phase.STANCE, 3100) == (pytest.approx(s * (0.12 - gait.d_0)), 0.0)


def test_a_lift_off_at_the_pushs_first_tick_counts_one_tick():
    gait = _gait()
    gait.on_jump(50)
    gait.on_phase(Phase.RETRACTION, 50, gait.travel * -0.001, 0.445, 0.0, 0.5)
    assert gait.v_hat == pytest.approx(1.0) and math.isfinite(gait.d_place)  # 1 mm over one 1 ms tick
    assert gait.state[STATE_FIELDS.index("t_c")] == 1e-3  # no compression yet: the push's tick stands in


def test_the_obstacle_hop_retracts_at_once_holds_the_tuck_and_stops_after_it():
    gait = _gait(obstacle_hop=2)
    s = gait.travel
    gait.on_jump(0)
    gait.on_phase(Phase.RETRACTION, 100, s * -0.2, 0.445, 0.0, 2.2)
    assert not gait.retracts_at_once() and gait.v_star > 0.0  # hop 1 waits for the slider; v* aims hop 2
    gait.on_phase(Phase.LANDING, 500, s * 0.1, 0.44, 0.0, -1.0)
    gait.on_phase(Phase.EXTENSION, 600, s * 0.0, 0.306, 0.0, 0.0)
    gait.on_phase(Phase.RETRACTION, 700, s * -0.2, 0.445, 0.0, 2.2)  # the obstacle hop's take-off
    assert gait.retracts_at_once() and gait.v_star == 0.0  # no wait in it; brake after it
    assert gait.holding(701)
    assert gait.offsets(Phase.EXTEND_BACK, 701) == (pytest.approx(s * (gait.d_r - gait.d_e)),
                                                    pytest.approx(BOOM_GAINS.h_r - BOOM_GAINS.h_e))
    falls = next(t for t in range(701, 2000) if not gait.holding(t))  # the hip below the clear height, or past
    assert gait.offsets(Phase.EXTEND_BACK, falls)[1] == 0.0  # then it extends to land


def test_the_placement_puts_the_crouch_under_the_hip_and_stays_short_of_the_obstacle():
    gait = _gait(obstacle_hop=1)  # this hop brakes (v* = 0)
    s = gait.travel
    gait.on_jump(0)
    gait.state[STATE_FIELDS.index("x_hat")] = 1.4  # the hip 1.4 m along at the jump
    gait.on_phase(Phase.RETRACTION, 100, s * -0.05, 0.445, 0.0, 0.3)  # 0.5 m/s, a low hop: lands at 1.47 m
    x_td = gait.x_hat + gait.v_hat * flight_time(0.465, 0.3, BOOM_GAINS.h_e + COURSE.foot_radius, G)
    assert gait.d_place == pytest.approx(COURSE.obstacle_near - COURSE.foot_radius - x_td)  # held at the face
    assert gait.d_place < gait.d_0 + gait.v_hat * 0.1
    gait.state[STATE_FIELDS.index("x_hat")] = 0.0
    gait.on_phase(Phase.RETRACTION, 200, s * -0.05, 0.445, 0.0, 0.3)  # far from it: v̂·T_c ahead of d_0
    t_c = gait.state[STATE_FIELDS.index("t_c")]
    assert gait.d_place == pytest.approx(min(gait.d_0 + gait.v_hat * t_c, gait.reach))


@pytest.mark.parametrize("kwargs,match", [
    (dict(obstacle_depth=0.0), "obstacle_depth"),
    (dict(obstacle_height=float("nan")), "obstacle_height"),
    (dict(foot_radius=-0.01), "foot_radius"),
    (dict(obstacle_near="far"), "obstacle_near"),
    (dict(travel=0), r"Course.travel=0 is not valid; valid: -1 \(the knee trails\) or 1"),
    (dict(travel=True), "Course.travel=True"),
])
def test_bad_course_values_are_errors(kwargs, match):
    values = dict(obstacle_near=1.5, obstacle_depth=0.1, obstacle_height=0.24, foot_radius=0.02) | kwargs
    with pytest.raises(ValueError, match=match):
        Course(**values)


@pytest.mark.parametrize("value", [0.0, -0.5, float("nan"), True, "fast"])
def test_bad_first_speed_is_an_error(value):
    with pytest.raises(ValueError, match=r"first_speed=.* m/s is not valid; valid: a finite number > 0 m/s"):
        ForwardGait(BOOM_GAINS, LegParams(), COURSE, 3, 1e-3, first_speed=value)


@pytest.mark.parametrize("kwargs,env_id,match", [
    (dict(knee_side="backwards"), BOOM, r"knee_side='backwards' is not valid; valid: one of \['trailing', 'leading'\]"),
    (dict(knee_side="leading"), "vllsa_gym/InPlaceHop-v0", r"knee_side='leading' is not valid for the 'inplace' scene"),
])
def test_bad_knee_side_in_the_env_is_one_clear_error(kwargs, env_id, match):
    with pytest.raises(ValueError, match=match):
        gym.make(env_id, **kwargs)


def test_the_knee_side_sets_the_mount_the_gains_and_the_travel():
    trailing = gym.make(BOOM).unwrapped
    leading = gym.make(BOOM, knee_side="leading").unwrapped
    assert trailing.knee_side == "trailing" and trailing.controller.gains.d_e == BOOM_GAINS.d_e == 0.2
    assert leading.controller.gains.d_e == -0.2 and leading.controller.gains.d_r == -BOOM_GAINS.d_r
    assert trailing.loop.gait.travel == -1.0 and leading.loop.gait.travel == 1.0
    assert trailing.loop.gait.d_e == leading.loop.gait.d_e == -0.2  # along the travel, the same gait
    assert gym.make("vllsa_gym/InPlaceHop-v0").unwrapped.knee_side is None


def test_a_travel_that_puts_the_push_off_foot_ahead_is_an_error():
    # the robot runtime takes the Course from its operator: the boom's gains with travel=+1 (the knee leading
    # without negating d) would plan every hop backwards
    with pytest.raises(ValueError, match=r"Course.travel=1 with the gains' d_e=0.2 m puts the push-off foot ahead"):
        _gait(travel=1)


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
    assert 0.0 < arc_at[0] < arc_at[1]  # the hip runs forward over the first push and the first hop
    assert arc_at[1] - arc_at[0] > 0.3 and info["arc"] > 0.5
    gait = env.loop.gait
    assert gait.lift_offs == len(lift_offs)


def test_the_final_stance_is_held_where_the_landing_left_the_foot():
    """The held stance after the hops starts without a step in the set-point: the knee stays far from its peak
    torque and the foot on the ground (with the set-point at r_0's d = 0 the knee saturated at 35 N·m within
    10 ms and the foot left the ground)."""
    env, info = _run("cHS")
    trace = env.rollout()
    stance = trace["phase"] == int(Phase.STANCE)
    assert info["obstacle_cleared"] and stance.sum() * 1e-3 >= env.controller.machine.detector.stance_hold
    assert np.abs(trace["tau_knee"][stance]).max() < 0.5 * env.params.knee_motor.tau_peak
    assert trace["foot_height"][stance].max() < 0.005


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
    same = ("dt", "g", "travel", "h_e", "h_r", "d_e", "d_r", "d_0", "landing_d", "foot_radius", "reach", "front", "back",
            "aim", "clear_height", "near", "far", "obstacle_hop", "first_speed")
    assert {k: getattr(gait, k) for k in same} == {k: getattr(env_gait, k) for k in same}


@pytest.mark.parametrize("kwargs,gait", [({}, "forward"), ({"gait": None}, None)])
def test_a_rollout_record_says_which_gait_ran(kwargs, gait):
    from vllsa_gym.envs.rollout_record import record_from_env

    env = gym.make(BOOM, record_ticks=True, max_time=0.4, **kwargs)
    env.reset(seed=0)
    env.step(1)
    record = record_from_env(env, env_id=BOOM, policy="cHS", seed=0, env_kwargs=kwargs)
    assert record.metadata["gait"] == gait  # the boom's default is recorded too, not only a given keyword
