"""Touchdown from what the robot senses (motor current and joints), and the retraction bound of the slider model."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import vllsa_gym  # noqa: F401  (registers the envs)
from vllsa_gym.baselines.modes import BASELINES
from vllsa_gym.hop_controller import STIFFNESS_SETTINGS, HopController, extension_deflection, retraction_bound
from vllsa_gym.params import RobotParams
from vllsa_gym.phases import HopPhaseMachine, Phase, PhaseDetectorParams
from vllsa_gym.slider import switching_run
from vllsa_gym.actuator import VLLSA
from vllsa_gym.vmc import BOOM_GAINS, IN_PLACE_GAINS

ENVS = ("vllsa_gym/InPlaceHop-v0", "vllsa_gym/BoomHop-v0")
MODES = ("dMD", "cLS", "cHS", "VS")
LATENCY_TICKS = 5  # "within a few ms": the touchdown event at most 5 ticks (5 ms) after the foot first touches


def episode(env_id: str, mode: str, **kwargs):
    """One bench episode of ``mode`` (seed 0): the per-tick trace and the episode's events (tick, phase)."""
    baseline = BASELINES[mode]
    env = gym.make(env_id, record_ticks=True, **baseline.env_kwargs, **kwargs)
    policy = baseline.make_policy(env)
    obs, info = env.reset(seed=0, options=baseline.reset_options)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        done = terminated or truncated
    trace = env.unwrapped.rollout()
    env.close()
    return trace, info["events"]


def touchdowns(trace, events, knee_clear: float):
    """For each LANDING entered from EXTEND_BACK: (event tick, foot height at it [m], ticks since the foot first
    touched the floor in that EXTEND_BACK with the knee off its extension stop (flexion ≥ ``knee_clear`` [rad]),
    None if it did not).  On the stop the stop's reaction is a load too, so the detector cannot tell a contact
    there (docs/model.md); a foot that touches with the knee on the stop and bounces off counts from its
    next contact."""
    contact, foot = trace["contact"], trace["foot_height"]
    off_stop = trace["theta_K"] >= knee_clear
    out = []
    for (start, name), (tick, nxt) in zip(events, events[1:]):
        if name != "EXTEND_BACK" or nxt != "LANDING":
            continue
        # the trace's row k is the tick that ended with the loop's tick count k + 1
        touched = np.flatnonzero((contact * off_stop)[start:tick])  # rows start .. tick - 1: ticks start + 1 .. tick
        first = None if touched.size == 0 else tick - (start + 1 + int(touched[0]))
        out.append((tick, float(foot[tick - 1]), first))
    return out


@pytest.mark.parametrize("env_id", ENVS)
@pytest.mark.parametrize("mode", MODES)
def test_touchdown_fires_within_a_few_ms_of_contact_and_never_in_flight(env_id, mode):
    trace, events = episode(env_id, mode)
    found = touchdowns(trace, events, HopPhaseMachine("in_place").knee_clear)
    assert found, f"no landing from EXTEND_BACK: {events}"
    for tick, foot, since_contact in found:
        assert since_contact is not None, f"touchdown at tick {tick} with the foot {foot:.3f} m in the air"
        assert 0 <= since_contact <= LATENCY_TICKS, f"touchdown at tick {tick}, {since_contact} ms after contact"


def test_joints_only_detector_fires_in_the_air_on_the_boom():
    # the detector before: the boom's lightly damped PD rings the leg in the air and passes for a compression
    trace, events = episode(ENVS[1], "cHS", phase_detector={"touchdown": "joints"})
    in_air = [foot for _, foot, since in touchdowns(trace, events, -math.inf) if since is None]
    assert in_air and max(in_air) > 0.1


def test_current_detector_is_the_default_and_bad_values_are_one_line():
    assert PhaseDetectorParams().touchdown == "current"
    with pytest.raises(ValueError, match=r"^PhaseDetectorParams.touchdown='force' is invalid; valid: 'current' or "
                                         r"'joints'$"):
        gym.make(ENVS[0], phase_detector={"touchdown": "force"})
    for name in ("td_force_weights", "td_leg_mass", "retraction_margin", "retraction_scale", "tuck_timeout"):
        with pytest.raises(ValueError, match=rf"^PhaseDetectorParams.{name}=-1.0 is invalid; valid: a number > 0$"):
            PhaseDetectorParams(**{name: -1.0})


# -- the detector on made-up signals ------------------------------------------------------------------


DT = 1e-3


def armed_machine(detector=None):
    """A machine in EXTEND_BACK with the touchdown detector armed (the leg re-extending at 0.5 m/s)."""
    m = HopPhaseMachine("in_place", dt=DT, detector=detector)
    m.command_jump()
    m._enter(int(Phase.EXTEND_BACK), "test", m.state[0])
    knee = 1.6  # flexion [rad], clear of both stops
    m.update(0.49, 0.5, knee, True, 0.0)
    return m, knee


def test_weightless_leg_pulled_and_pushed_by_its_drives_is_no_touchdown():
    # free flight: whatever the drives do, F̂_h = m_h·ḧ (here a ringing at 10 Hz, ±5 m/s, up to ±300 N)
    m, knee = armed_machine()
    m_h = PhaseDetectorParams().td_leg_mass
    t = np.arange(1, 400) * DT
    h_dot = 5.0 * np.sin(2 * np.pi * 10 * t)
    h = 0.45 + np.cumsum(h_dot) * DT
    for k in range(1, len(t)):
        load = m_h * (h_dot[k] - h_dot[k - 1]) / DT
        assert m.update(float(h[k]), float(h_dot[k]), knee, True, float(load)) == Phase.EXTEND_BACK


def test_impact_against_the_drives_is_a_touchdown_after_the_confirm_time():
    m, knee = armed_machine()
    weight = m.td_load / PhaseDetectorParams().td_force_weights
    # the foot stops: the leg shortens at 1.5 m/s at once while the drives push down with 1.5 weights; the
    # deceleration (−2000 m/s² in the first tick) and then the load carry the estimate over 2 weights
    assert m.update(0.49, -1.5, knee, True, 1.5 * weight) == Phase.EXTEND_BACK  # 1 of 2 ticks
    assert m.update(0.4885, -1.5, knee, True, 2.1 * weight) == Phase.LANDING
    assert m.events[-1].cause == "touchdown"


def test_load_on_the_extension_stop_is_no_touchdown():
    m, _ = armed_machine()
    stop = m.knee_clear - 1e-3  # within the margin of the knee's extension stop: the stop carries the load
    for _ in range(10):
        assert m.update(0.52, -1.0, stop, True, 10 * m.td_load) == Phase.EXTEND_BACK


def test_joints_only_detector_ignores_the_load():
    m, knee = armed_machine(PhaseDetectorParams(touchdown="joints"))
    assert m.update(0.49, -1.0, knee, True, 1e4) == Phase.EXTEND_BACK  # not compressed 15 mm below h_e
    m.update(0.48, -1.0, knee, True, 0.0)
    assert m.update(0.479, -1.0, knee, True, 0.0) == Phase.LANDING


def test_foot_load_is_the_h_row_of_the_drives_force_at_the_foot():
    ctl = HopController("in_place")
    s = ctl.vmc.foot_state_single(0.7, 1.6, 0.3, -0.2)
    J = np.array([[s.j00, s.j01], [s.j10, s.j11]])
    i_hip, i_knee, tau_spring = 1.5, -2.0, 0.7
    tau = np.array([ctl.k_t_hip * i_hip, ctl.k_t_knee * i_knee + tau_spring])
    assert ctl.foot_load(s, i_hip, i_knee, tau_spring) == pytest.approx(np.linalg.solve(J.T, tau)[1], rel=1e-12)


# -- the retraction bound -----------------------------------------------------------------------------


@pytest.mark.parametrize("gains", [IN_PLACE_GAINS, BOOM_GAINS])
def test_retraction_bound_is_the_modelled_hs_ls_switch_at_h_e_plus_the_margin(gains):
    params = RobotParams()
    actuator = VLLSA(params.spring)
    settings = STIFFNESS_SETTINGS[gains.name]
    # q_e from the paper's reading at the extension target, independently of the helper
    flexion = 2 * math.acos(math.hypot(gains.d_e, gains.h_e) / (2 * params.leg.L_T))
    q_e = (flexion - (params.spring.theta0 + params.leg.knee_offset)) / params.spring.i
    assert extension_deflection(gains, params) == pytest.approx(q_e, rel=1e-9)
    t_switch, _ = switching_run(params.spring, params.slider, actuator.slider_position_for(settings.high),
                                actuator.slider_position_for(settings.low), q_e)
    detector = PhaseDetectorParams()
    assert retraction_bound(gains) == pytest.approx(float(t_switch) * (1 + detector.retraction_margin), rel=1e-6)
    assert retraction_bound(gains, PhaseDetectorParams(retraction_scale=1.25)) == pytest.approx(
        1.25 * retraction_bound(gains), rel=1e-12)
    assert HopController(gains).machine.retraction_timeout == retraction_bound(gains)
    assert HopController(gains, detector=PhaseDetectorParams(retraction_timeout=0.3)).machine.retraction_timeout == 0.3


def test_retraction_bound_follows_the_slider_model():
    slow = RobotParams(slider=RobotParams().slider.__class__(force_ramp=0.5 * RobotParams().slider.force_ramp))
    assert retraction_bound(IN_PLACE_GAINS, params=slow) > 1.3 * retraction_bound(IN_PLACE_GAINS)


def test_the_bound_releases_a_waiting_retraction_and_the_tuck_follows():
    m = HopPhaseMachine("in_place", dt=DT, detector=PhaseDetectorParams(retraction_timeout=0.05))
    m.command_jump()
    m.update(IN_PLACE_GAINS.h_e, 0.0, 1.6, False)  # h_e reached: RETRACTION, the slider never ready
    assert m.phase == Phase.RETRACTION
    for _ in range(49):
        m.update(IN_PLACE_GAINS.h_e, 0.0, 1.6, False)
        assert m.r_d == IN_PLACE_GAINS.r_e  # holding the extension
    m.update(IN_PLACE_GAINS.h_e, 0.0, 1.6, False)
    assert m.phase == Phase.RETRACTION and m.r_d == IN_PLACE_GAINS.r_r  # the bound passed: it tucks
    m.update(IN_PLACE_GAINS.h_e, 0.0, m.knee_limit, False)
    assert (m.events[-1].phase, m.events[-1].cause) == (Phase.EXTEND_BACK, "knee_limit")


def test_in_place_vs_waits_for_its_slider_not_for_the_bound():
    trace, events = episode(ENVS[0], "VS")
    start = next(t for t, name in events if name == "RETRACTION")
    bound = gym.make(ENVS[0]).unwrapped.controller.machine.retraction_timeout
    # the slider arrives inside the bound: the tuck starts then, well before the bound's tick
    target = trace["slider_target"][start:]
    arrived = start + int(np.flatnonzero(np.abs(trace["slider_x"][start:] - target) <= 2e-4)[0])
    assert arrived - start < round(bound / DT)


@pytest.mark.parametrize("env_id", ENVS)
def test_leg_mass_is_the_fit_of_the_drives_force_to_the_flight_acceleration(env_id):
    # in the air F̂_ext = 0: F̂_h = m_h·ḧ over the free-flight EXTEND_BACK ticks (cHS), as the docs derive m_h;
    # free: no contact and the knee off its extension stop
    trace, _ = episode(env_id, "cHS")
    ctl = HopController("in_place")
    free = (trace["phase"] == Phase.EXTEND_BACK) & (trace["contact"] == 0) & (trace["theta_K"] >= ctl.machine.knee_clear)
    loads, accelerations, h_dot_last = [], [], None
    for k in range(len(trace["t"])):
        s = ctl.vmc.foot_state_single(*(float(trace[n][k]) for n in ("theta_H", "theta_K", "dtheta_H", "dtheta_K")))
        if h_dot_last is not None and free[k] and free[k - 1]:
            currents = trace["tau_hip"][k] / ctl.k_t_hip, trace["tau_knee"][k] / ctl.k_t_knee
            loads.append(ctl.foot_load(s, *currents, float(trace["tau_vllsa"][k])))
            accelerations.append((s.h_dot - h_dot_last) / DT)
        h_dot_last = s.h_dot
    a, f = np.array(accelerations), np.array(loads)
    assert (a @ f) / (a @ a) == pytest.approx(PhaseDetectorParams().td_leg_mass, rel=0.15)  # 0.22 / 0.19 kg
