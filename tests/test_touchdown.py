"""Touchdown from what the robot senses (motor current and joints), and the retraction bound of the slider model."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import vllsa_gym  # noqa: F401  (registers the envs)
from vllsa_gym.baselines.modes import BASELINES
from vllsa_gym.hop_controller import STIFFNESS_SETTINGS, HopController, extension_deflection, retraction_bound
from vllsa_gym.envs.leg_inertia import inertia_from_model
from vllsa_gym.leg_dynamics import MOUNTS, FootLoadObserver, leg_inertia
from vllsa_gym.params import RobotParams
from vllsa_gym.phases import HopPhaseMachine, Phase, PhaseDetectorParams
from vllsa_gym.slider import switching_run
from vllsa_gym.actuator import VLLSA
from vllsa_gym.envs.models import ModelIndices, load_model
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


def touchdowns(trace, events, knee_clear: float, knee_limit: float = math.inf):
    """For each LANDING entered from EXTEND_BACK: (event tick, foot height at it [m], ticks since the foot first
    touched the floor in that EXTEND_BACK with the knee off its stops (``knee_clear`` ≤ flexion < ``knee_limit``
    [rad]), None if it did not).  On a stop the stop's reaction is a load too, so the detector cannot tell a
    contact there (docs/model.md); a foot that touches with the knee on the stop and bounces off counts from
    its next contact."""
    contact, foot = trace["contact"], trace["foot_height"]
    off_stop = (trace["theta_K"] >= knee_clear) & (trace["theta_K"] < knee_limit)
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
    machine = HopPhaseMachine("in_place")
    found = touchdowns(trace, events, machine.knee_clear, machine.knee_limit)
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
    for name in ("td_force_weights", "retraction_margin", "retraction_scale", "tuck_timeout"):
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


def test_load_below_the_threshold_is_no_touchdown_and_above_it_one_after_the_confirm_time():
    m, knee = armed_machine()
    for _ in range(20):  # the flight model's error is a few newtons; just under the threshold is still flight
        assert m.update(0.49, 0.5, knee, True, 0.99 * m.td_load) == Phase.EXTEND_BACK
    assert m.update(0.49, -1.5, knee, True, m.td_load) == Phase.EXTEND_BACK  # 1 of 2 ticks
    assert m.update(0.4885, -1.5, knee, True, 3 * m.td_load) == Phase.LANDING
    assert m.events[-1].cause == "touchdown"


def test_a_load_between_two_ticks_under_the_threshold_restarts_the_confirmation():
    m, knee = armed_machine()
    assert m.update(0.49, -1.0, knee, True, 2 * m.td_load) == Phase.EXTEND_BACK
    assert m.update(0.49, -1.0, knee, True, 0.5 * m.td_load) == Phase.EXTEND_BACK
    assert m.update(0.49, -1.0, knee, True, 2 * m.td_load) == Phase.EXTEND_BACK


@pytest.mark.parametrize("stop", ["extension", "flexion"])
def test_load_on_a_knee_stop_is_no_touchdown(stop):
    m, _ = armed_machine()
    # within the margin of a stop the stop carries a load the observer does not model
    knee = m.knee_clear - 1e-3 if stop == "extension" else m.knee_limit
    for _ in range(10):
        assert m.update(0.52, -1.0, knee, True, 10 * m.td_load) == Phase.EXTEND_BACK


def test_joints_only_detector_ignores_the_load():
    m, knee = armed_machine(PhaseDetectorParams(touchdown="joints"))
    assert m.update(0.49, -1.0, knee, True, 1e4) == Phase.EXTEND_BACK  # not compressed 15 mm below h_e
    m.update(0.48, -1.0, knee, True, 0.0)
    assert m.update(0.479, -1.0, knee, True, 0.0) == Phase.LANDING


# -- the foot-load observer ---------------------------------------------------------------------------


def reduced_inertia(model, data, idx, theta_H: float, theta_K: float) -> np.ndarray:
    """MuJoCo's joint-space inertia of the leg's two joints with the mount's joints eliminated (the Schur
    complement: the mount free, at zero momentum)."""
    mujoco.mj_resetDataKeyframe(model, data, idx.home_key)
    data.qpos[idx.hip_qpos], data.qpos[idx.knee_qpos] = theta_H, theta_K
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    leg = [idx.hip_qvel, idx.knee_qvel]
    base = [k for k in range(model.nv) if k not in leg]
    return full[np.ix_(leg, leg)] - full[np.ix_(leg, base)] @ np.linalg.solve(full[np.ix_(base, base)],
                                                                             full[np.ix_(base, leg)])


@pytest.mark.parametrize("mount, rel", [("inplace", 1e-12), ("boom", 3e-3)])
def test_leg_inertia_is_the_mujoco_models_with_the_mount_free(mount, rel):
    # the rail is a pure translation of the hip: exact; the boom turns it about axes 2 m away: the lumped
    # translation of the hip is within a few per mille
    model = load_model(mount)
    idx, data, inertia = ModelIndices.from_model(model), mujoco.MjData(model), inertia_from_model(mount)
    rng = np.random.default_rng(0)
    for theta_H, theta_K in zip(rng.uniform(-0.8, 1.8, 20), rng.uniform(1.35, 2.39, 20)):
        expected = reduced_inertia(model, data, idx, theta_H, theta_K)
        assert np.abs(inertia.mass_matrix(theta_H, theta_K) - expected).max() <= rel * np.abs(expected).max()


@pytest.mark.parametrize("mount", MOUNTS)
def test_the_robots_leg_inertia_is_the_one_derived_from_the_mjcf(mount):
    derived, stored = inertia_from_model(mount).values(), leg_inertia(mount).values()
    assert stored == pytest.approx(derived, rel=1e-12, abs=1e-15)


def test_bad_mount_is_one_line():
    for lookup in (leg_inertia, inertia_from_model):
        with pytest.raises(ValueError, match=r"^mount='wall' is invalid; valid: 'inplace' or 'boom'$"):
            lookup("wall")


def free_rail(height: float = 1.2):
    """The in-place scene's MuJoCo model and data with the hip ``height`` [m] up and the leg bent (no contact)."""
    model = load_model("inplace")
    idx, data = ModelIndices.from_model(model), mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, idx.home_key)
    data.qpos[idx.rail_qpos] = height
    mujoco.mj_forward(model, data)
    return model, data, idx


def observed_loads(model, data, idx, torques, push=0.0):
    """Run MuJoCo a control tick (1 ms) per row of ``torques`` (hip, knee) [N·m], with a force ``push`` [N] up
    on the foot that the drives hold against (their torques plus Jᵀ·(0, push) along +h); the observer's F̂_z
    after each tick."""
    ctl = HopController("in_place")
    observer = FootLoadObserver(leg_inertia("inplace"), DT)
    shank, foot = model.site_bodyid[idx.foot_site], idx.foot_site
    loads = []
    s = ctl.vmc.foot_state_single(float(data.qpos[idx.hip_qpos]), float(data.qpos[idx.knee_qpos]), 0.0, 0.0)
    for tau_hip, tau_knee in torques:
        tau_hip, tau_knee = tau_hip + s.j10 * push, tau_knee + s.j11 * push
        data.ctrl[idx.hip_actuator], data.ctrl[idx.knee_actuator] = tau_hip, tau_knee
        for _ in range(round(DT / model.opt.timestep)):
            data.xfrc_applied[:] = 0.0
            if push:  # applied at the foot point: a force at the shank's centre of mass and its moment
                arm = data.site_xpos[foot] - data.xipos[shank]
                data.xfrc_applied[shank, :3] = (0.0, 0.0, push)
                data.xfrc_applied[shank, 3:] = np.cross(arm, (0.0, 0.0, push))
            mujoco.mj_step(model, data)
            assert data.nefc == 0  # in the air and off the joints' stops throughout
        q = (float(data.qpos[idx.hip_qpos]), float(data.qpos[idx.knee_qpos]),
             float(data.qvel[idx.hip_qvel]), float(data.qvel[idx.knee_qvel]))
        s = ctl.vmc.foot_state_single(*q)
        loads.append(observer.update(s, *q, tau_hip, tau_knee))
    return np.array(loads[1:])  # the first tick has no last momentum (0)


def test_observer_reads_no_load_on_a_leg_whipped_in_the_air():
    # the drives swing the leg through most of its range (±6 / ±4 N·m at 5 / 7 Hz) in free fall on the rail,
    # the hip recoiling: up to 130 N of the drives' force at the foot, none of it external
    model, data, idx = free_rail()
    t = np.arange(200) * DT
    torques = np.c_[6.0 * np.sin(2 * np.pi * 5 * t), 4.0 * np.sin(2 * np.pi * 7 * t + 1.0)]
    loads = observed_loads(model, data, idx, torques)
    assert np.abs(loads).max() < 1.0  # N, against the 75 N threshold (joint friction is not in the model)


@pytest.mark.parametrize("push", [40.0, 120.0])  # the drives hold up to 130 N here (35 N·m)
def test_observer_reads_a_force_pushed_up_on_the_foot(push):
    model, data, idx = free_rail()
    torques = np.repeat([[3.0, -2.0]], 30, axis=0)
    loads = observed_loads(model, data, idx, torques, push)
    assert loads == pytest.approx(np.full(len(loads), push), abs=2.0)


def test_first_tick_after_a_reset_reads_no_load():
    ctl = HopController("in_place")
    s = ctl.vmc.foot_state_single(0.8, 1.7, 5.0, -3.0)
    assert ctl.observer.update(s, 0.8, 1.7, 5.0, -3.0, 30.0, -30.0) == 0.0
    assert ctl.observer.update(s, 0.8, 1.7, 5.0, -3.0, 30.0, -30.0) != 0.0
    ctl.reset()
    assert ctl.observer.update(s, 0.8, 1.7, 5.0, -3.0, 30.0, -30.0) == 0.0


def episode_loads(env_id: str, mode: str):
    """F̂_z [N] per trace row of a bench episode of ``mode``, replayed through the observer from the trace's
    joints and torques, with the rows of free flight (no floor contact in the row and the one before, the
    foot 2 mm up, the knee off its stops) and the rows where the foot first touches in each EXTEND_BACK."""
    trace, _ = episode(env_id, mode)
    ctl = HopController("boom" if "Boom" in env_id else "in_place")
    n = len(trace["t"])
    loads = np.zeros(n)
    for k in range(n):
        q = tuple(float(trace[name][k]) for name in ("theta_H", "theta_K", "dtheta_H", "dtheta_K"))
        loads[k] = ctl.observer.update(ctl.vmc.foot_state_single(*q), *q, float(trace["tau_hip"][k]),
                                       float(trace["tau_knee"][k] + trace["tau_vllsa"][k]))
    m = ctl.machine
    contact = trace["contact"].astype(bool)
    off_stops = (trace["theta_K"] >= m.knee_clear) & (trace["theta_K"] < m.knee_limit)
    free = ~contact & off_stops & (trace["foot_height"] > 0.002)
    free[1:] &= free[:-1]
    free[0] = free[-1] = False  # the last row: a boom episode ends in the tick the leg hits the obstacle
    in_back = trace["phase"] == Phase.EXTEND_BACK
    touching = contact & off_stops
    firsts = [start + int(np.flatnonzero(touching[start:])[0])
              for start in np.flatnonzero(in_back[1:] & ~in_back[:-1]) + 1 if touching[start:].any()]
    return loads, free, firsts


@pytest.mark.parametrize("env_id", ENVS)
def test_flight_and_contact_loads_are_far_apart_on_each_side_of_the_threshold(env_id):
    # the margins docs/model.md reports: |F̂_z| in flight against the threshold against the first 2 ms of contact
    threshold = HopPhaseMachine("in_place").td_load
    flight, contact = [], []
    for mode in MODES:
        loads, free, firsts = episode_loads(env_id, mode)
        flight.append(np.abs(loads[free]).max())
        contact += [loads[k:k + 2].min() for k in firsts]
    assert max(flight) < 0.1 * threshold  # < 7.5 N
    assert contact and min(contact) > 1.5 * threshold  # > 112 N (the boom's softest: cHS's first, 116 N)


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
    m.update(IN_PLACE_GAINS.h_e, 3.0, 1.6, False)  # h_e reached rising at 3 m/s: RETRACTION, the slider never ready
    assert m.phase == Phase.RETRACTION  # (the flight's apex, 0.31 s away, comes after the 0.05 s bound)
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
