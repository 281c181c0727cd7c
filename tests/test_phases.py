"""Tests of the hopping phase machine (Sec. IV-B) on made-up joint trajectories."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from vllsa_gym import kinematics
from vllsa_gym.params import KNEE_OFFSET, LegParams
from vllsa_gym.phases import STATE_FIELDS, HopPhaseMachine, Phase, PhaseDetectorParams, PhaseEvent
from vllsa_gym.vmc import BOOM_GAINS, IN_PLACE_GAINS, VirtualModelController

DT = 0.001  # controller tick [s]
L = 0.35  # L_T = L_S [m]
KNEE_EVENT = math.radians(110 - 2)  # θ_K,max − default margin [rad], θ_K read as the flexion
FLEXION_LEG = LegParams(knee_offset=0.0)  # the made-up profiles below are written for that reading
JOINTS_ONLY = PhaseDetectorParams(touchdown="joints")  # the made-up profiles have joints, no motor currents
P = Phase


def ramp(h0, h1, speed):
    """Foot depths from h0 to h1 [m] at |speed| [m/s], one per tick (h0 excluded)."""
    n = max(1, round(abs(h1 - h0) / speed / DT))
    return list(np.linspace(h0, h1, n + 1)[1:])


def joints_for(h, d=0.0):
    """Made-up joint data for a foot at depths h and forward offset d: angles by
    inverse kinematics (d = 0: θ_K = 2·acos(h / 2L), θ_H = θ_K / 2), rates by
    central differences."""
    theta_H, theta_K = kinematics.inverse_kinematics(np.full(len(h), d), np.asarray(h, dtype=float), L, L)
    return theta_H, theta_K, np.gradient(theta_H, DT), np.gradient(theta_K, DT)


def hop_profile(h_0=0.45, h_e=0.50, retract_to=0.405, ringing=0.004, land_to=0.44, stance_h=None):
    """One hop: stand, extend past h_e, retract, extend back, ring in the air,
    touch down (1.5 m/s compression), settle; index 0 is a dummy so index = tick."""
    h = [h_0] * 21  # ticks 0..20 standing
    h += ramp(h_0, h_e + 0.01, 1.0)  # push-off
    h += ramp(h_e + 0.01, retract_to, 1.0)  # retraction
    h += ramp(retract_to, h_e, 1.0)  # extend back
    t = np.arange(1, 101) * DT
    h += list(h_e + ringing * np.sin(2 * np.pi * 10 * t))  # flight: ringing around h_e
    h += ramp(h[-1], land_to, 1.5)  # touchdown, compression
    h += [land_to] * 100  # settled
    if stance_h is not None:
        h += ramp(land_to, stance_h, 0.2) + [stance_h] * 150
    return np.array(h)


def measured(h_profile, d=0.0):
    """(h, ḣ, θ_K) as the robot would compute them from its encoders."""
    tH, tK, wH, wK = joints_for(h_profile, d)
    s = VirtualModelController().foot_state(tH, tK, wH, wK)
    return s.h, s.h_dot, tK


def run(machine, h, h_dot, theta_K, jump_tick=20, ready=None):
    phases = [machine.phase]
    for k in range(1, len(h)):
        r = True if ready is None else ready[k]
        phases.append(machine.update(float(h[k]), float(h_dot[k]), float(theta_K[k]), r))
        if k == jump_tick:
            machine.command_jump()
            phases[-1] = machine.phase
    return phases


def first(cond, after):
    """First tick > after where cond holds."""
    idx = np.flatnonzero(cond[after + 1:])
    assert idx.size, "made-up trajectory never satisfies the condition"
    return after + 1 + int(idx[0])


def expected_one_hop(h, h_dot, theta_K, h_e=0.50):
    t_ret = first(h >= h_e - 0.005, 20)
    t_eb = first(theta_K >= KNEE_EVENT, t_ret)
    t_arm = first(h_dot > 0.0, t_eb)
    td = (h <= h_e - 0.015) & (h_dot <= -0.2)  # compressed >= 15 mm below h_e, shortening >= 0.2 m/s
    t_land = first(td & np.roll(td, 1), t_arm)  # two ticks in a row (td_confirm_time = 2 ms)
    quiet = np.abs(h_dot) < 0.05
    run_len = np.zeros(len(h), int)
    for k in range(t_land + 1, len(h)):
        run_len[k] = run_len[k - 1] + 1 if quiet[k] else 0
    t_stance = first(run_len >= 50, t_land)
    return [
        PhaseEvent(0, P.INITIAL, 0, "reset"),
        PhaseEvent(20, P.EXTENSION, 0, "jump_command"),
        PhaseEvent(t_ret, P.RETRACTION, 0, "h_e_reached"),
        PhaseEvent(t_eb, P.EXTEND_BACK, 0, "knee_limit"),
        PhaseEvent(t_land, P.LANDING, 0, "touchdown"),
        PhaseEvent(t_stance, P.STANCE, 0, "settled"),
    ]


# -- the event sequence -----------------------------------------------------


def test_event_sequence_of_one_in_place_hop():
    h, h_dot, theta_K = measured(hop_profile())
    m = HopPhaseMachine("in_place", dt=DT, leg=FLEXION_LEG, detector=JOINTS_ONLY)
    phases = run(m, h, h_dot, theta_K)
    assert m.events == expected_one_hop(h, h_dot, theta_K)
    # the made-up trajectory exercises the detectors: ringing faster than td_speed
    # in flight did not fire the touchdown, the compression did, ~ 10 ms after contact
    t_contact = 20 + len(ramp(0.45, 0.51, 1.0) + ramp(0.51, 0.405, 1.0) + ramp(0.405, 0.5, 1.0)) + 100
    assert 0 < m.events[4].tick - t_contact <= 12
    assert phases[-1] == P.STANCE and not m.done  # the stance is held (stance_hold) before the machine is done
    assert [int(p) for p in dict.fromkeys(phases)] == list(range(6))  # each phase once, in order


@pytest.mark.parametrize("hold", [0.0, 0.05, 0.2])
def test_the_last_stance_is_held_for_stance_hold_before_done(hold):
    """done comes stance_hold after the last hop's STANCE began (0: on its first tick, the rule before), and the
    machine stays in STANCE meanwhile."""
    h, h_dot, theta_K = measured(hop_profile())
    m = HopPhaseMachine("in_place", dt=DT, leg=FLEXION_LEG, detector=dataclasses.replace(JOINTS_ONLY, stance_hold=hold))
    m.update(float(h[1]), float(h_dot[1]), float(theta_K[1]))
    done_at = None
    for k in range(2, len(h) + 400):
        j = min(k, len(h) - 1)
        if k == 20:
            m.command_jump()
        m.update(float(h[j]), float(h_dot[j]), float(theta_K[j]))
        if m.done and done_at is None:
            done_at = int(m.state[STATE_FIELDS.index("tick")])
        assert m.phase == P.STANCE or not m.done
    entry = next(e.tick for e in m.events if e.phase == P.STANCE)
    assert done_at == entry + round(hold / DT)


@pytest.mark.parametrize("value", [-0.1, math.nan, math.inf, "1"])
def test_bad_stance_hold(value):
    with pytest.raises(ValueError, match=rf"PhaseDetectorParams.stance_hold={value!r} is invalid; valid: a finite number >= 0"):
        PhaseDetectorParams(stance_hold=value)


def test_knee_limit_is_the_stop_as_a_flexion_in_either_reading():
    assert HopPhaseMachine("in_place").knee_limit == pytest.approx(math.radians(110 - 2) + KNEE_OFFSET)
    assert HopPhaseMachine("in_place", leg=FLEXION_LEG).knee_limit == pytest.approx(KNEE_EVENT)


def test_unreachable_retraction_ends_at_the_knee_limit():
    # h_r = 0.255 m needs θ_K ≈ 137° > 110°: the event fires at θ_K,max − margin
    h, h_dot, theta_K = measured(hop_profile())
    m = HopPhaseMachine(IN_PLACE_GAINS, dt=DT, leg=FLEXION_LEG)
    run(m, h, h_dot, theta_K)
    ev = m.events[3]
    assert (ev.phase, ev.cause) == (P.EXTEND_BACK, "knee_limit")
    assert theta_K[ev.tick] >= KNEE_EVENT > theta_K[ev.tick - 1]
    assert h[ev.tick] > IN_PLACE_GAINS.h_r + 0.1


def test_reachable_retraction_ends_at_h_r():
    gains = dataclasses.replace(IN_PLACE_GAINS, h_r=0.43)
    h, h_dot, theta_K = measured(hop_profile())
    m = HopPhaseMachine(gains, dt=DT)
    run(m, h, h_dot, theta_K)
    ev = m.events[3]
    assert (ev.phase, ev.cause) == (P.EXTEND_BACK, "h_r_reached")
    assert h[ev.tick] <= 0.435 < h[ev.tick - 1]


def test_two_hops_restart_from_r0():
    h_0 = IN_PLACE_GAINS.h_0
    one = hop_profile(stance_h=h_0)
    h, h_dot, theta_K = measured(np.concatenate([one, one[21:]]))
    m = HopPhaseMachine("in_place", dt=DT, leg=FLEXION_LEG, n_hops=2, detector=JOINTS_ONLY)  # no currents here
    run(m, h, h_dot, theta_K)
    seq = [(e.phase, e.cause) for e in m.events]
    cycle = [(P.RETRACTION, "h_e_reached"), (P.EXTEND_BACK, "knee_limit"), (P.LANDING, "touchdown"),
             (P.STANCE, "settled")]
    assert seq == [(P.INITIAL, "reset"), (P.EXTENSION, "jump_command"), *cycle,
                   (P.EXTENSION, "next_hop"), *cycle]
    assert m.done and m.hops_started == 2
    # the next hop waited until the leg was back at h_0 and quiet for settle_time
    t_next = m.events[6].tick
    assert np.all(np.abs(h[t_next - 49:t_next + 1] - h_0) <= PhaseDetectorParams().stance_tol)


def test_ringing_in_flight_is_not_a_touchdown():
    h, h_dot, theta_K = measured(hop_profile(ringing=0.012))  # ±12 mm, ḣ up to 0.75 m/s
    m = HopPhaseMachine("in_place", dt=DT, detector=JOINTS_ONLY, leg=FLEXION_LEG)
    run(m, h, h_dot, theta_K)
    land = m.events[4]
    assert land.phase == P.LANDING and land.tick > 21 + 60 + 105 + 95 + 100


def test_ready_flag_holds_the_retraction():
    h, h_dot, theta_K = measured(hop_profile())
    t_ret = first(h >= 0.495, 20)
    ready = np.arange(len(h)) >= t_ret + 30  # slider arrives 30 ms after the command
    m = HopPhaseMachine("in_place", dt=DT, detector=JOINTS_ONLY, leg=FLEXION_LEG)
    targets = []
    for k in range(1, len(h)):
        m.update(float(h[k]), float(h_dot[k]), float(theta_K[k]), bool(ready[k]))
        if k == 20:
            m.command_jump()
        targets.append((k, m.phase, m.r_d, m.want_high_stiffness))
    hold = [t for t in targets if t[1] == P.RETRACTION and t[0] < t_ret + 30]
    assert hold and all(t[2] == IN_PLACE_GAINS.r_e and t[3] is False for t in hold)
    assert targets[t_ret + 30 - 1][2] == IN_PLACE_GAINS.r_r
    # the knee limit is not checked while holding: h passed the limit depth before release
    assert m.events[3].tick >= t_ret + 30


def test_timeouts():
    m = HopPhaseMachine("in_place", dt=DT, detector=PhaseDetectorParams(extension_timeout=0.1))
    m.command_jump()
    for _ in range(100):
        m.update(0.45, 0.0, 1.75)  # the leg never extends
    assert m.events[-1] == PhaseEvent(100, P.RETRACTION, 0, "timeout")
    assert m.time_in_phase == 0.0


# -- outputs ----------------------------------------------------------------


@pytest.mark.parametrize("gains", [IN_PLACE_GAINS, BOOM_GAINS])
def test_outputs_per_phase(gains):
    m = HopPhaseMachine(gains)
    table = {
        P.INITIAL: (gains.r_0, gains.track, True, True),  # r_0 held stiffly: the initial crouch
        P.EXTENSION: (gains.r_e, gains.track, True, True),
        P.RETRACTION: (gains.r_r, gains.track, False, False),
        P.EXTEND_BACK: (gains.r_e, gains.track, False, True),
        P.LANDING: (gains.r_0 if gains.continuous_hops else gains.r_e, gains.landing, True, True),
        P.STANCE: (gains.r_0, gains.landing, True, gains.stance_high_stiffness),
    }
    for phase, (r_d, g, contact, high) in table.items():
        m.state[STATE_FIELDS.index("phase")] = int(phase)  # the phase's outputs, whatever led there
        m.state[STATE_FIELDS.index("released")] = 1.0
        assert (m.r_d, m.kp, m.kd, m.contact, m.want_high_stiffness) == (r_d, g.kp, g.kd, contact, high)
    assert BOOM_GAINS.stance_high_stiffness is False


def test_pop_events_and_reset():
    m = HopPhaseMachine("boom")
    m.command_jump()
    assert m.command_jump() is False  # already jumping
    assert [e.phase for e in m.pop_events()] == [P.INITIAL, P.EXTENSION] and m.events == []
    m.update(0.42, 0.0, 1.8)
    m.reset()
    assert m.tick == 0 and m.phase == P.INITIAL and m.events == [PhaseEvent(0, P.INITIAL, 0, "reset")]


# -- varied hops -------------------------------------------------------------


def test_varied_hops_reach_every_exit_of_retraction_and_the_next_hop():
    rng = np.random.default_rng(1)
    n = 6
    profiles = []
    for i in range(n):  # different hops and jump times per leg
        p = hop_profile(h_0=IN_PLACE_GAINS.h_0, ringing=rng.uniform(0, 0.01), land_to=rng.uniform(0.43, 0.47),
                        stance_h=IN_PLACE_GAINS.h_0, retract_to=0.40)
        p = np.concatenate([[IN_PLACE_GAINS.h_0] * int(rng.integers(0, 30)), p, p[21:]])
        profiles.append(p)
    T = max(len(p) for p in profiles)
    profiles = [np.concatenate([p, [p[-1]] * (T - len(p))]) for p in profiles]
    data = [measured(p, d=0.1 if i == 0 else 0.0) for i, p in enumerate(profiles)]
    h, h_dot, theta_K = (np.stack([d[j] for d in data]) for j in range(3))
    h_dot = h_dot + rng.normal(0, 0.01, h_dot.shape)  # encoder noise
    ready = rng.random((n, T)) < 0.3
    jump = rng.integers(5, 25, n)
    # h_r + reach_tol = 0.405 m: at d = 0 the knee limit (h ≈ 0.411 m) comes first;
    # leg 0 has its foot 0.1 m forward and a less bent knee at that depth, so it reaches h_r
    gains = dataclasses.replace(IN_PLACE_GAINS, h_r=0.40)
    singles = [HopPhaseMachine(gains, dt=DT, leg=FLEXION_LEG, n_hops=2) for _ in range(n)]
    for k in range(1, T):
        for i, m in enumerate(singles):
            m.update(float(h[i, k]), float(h_dot[i, k]), float(theta_K[i, k]), bool(ready[i, k]))
            if jump[i] == k:
                m.command_jump()
    causes = set()
    for m in singles:
        mine = [(e.tick, e.phase, e.cause) for e in m.events]
        assert len(mine) == 11 and mine[-1][1] == P.STANCE  # reset, jump, 4 phases, next hop, 4 phases
        assert [tick for tick, _, _ in mine] == sorted(tick for tick, _, _ in mine)
        causes |= {cause for _, _, cause in mine}
    assert causes >= {"h_r_reached", "knee_limit", "next_hop"}


# -- bad input --------------------------------------------------------------


def test_unknown_gain_set():
    with pytest.raises(ValueError, match=r"'forward'.*valid: \['boom', 'in_place'\]"):
        HopPhaseMachine("forward")


def test_nan_measurement_is_named():
    m = HopPhaseMachine("in_place")
    with pytest.raises(ValueError, match="h_dot=nan"):
        m.update(0.45, math.nan, 1.7)


@pytest.mark.parametrize(
    "kwargs, name",
    [({"dt": -1.0}, "dt=-1.0"), ({"n_hops": 0}, "n_hops=0"),
     ({"detector": "x"}, "detector='x'"), ({"gains": 3}, "gains=3")],
)
def test_bad_constructor_arguments(kwargs, name):
    kwargs = {"gains": "in_place", **kwargs}
    with pytest.raises(ValueError, match=name + ".*valid"):
        HopPhaseMachine(**kwargs)


def test_bad_detector():
    with pytest.raises(ValueError, match="settle_time=0.0.*valid"):
        PhaseDetectorParams(settle_time=0.0)


def test_continuous_hops_land_toward_r_0_and_jump_once_crouched():
    """Every continuous hop is the jump from r_0: LANDING tracks r_0 and EXTENSION starts at h <= h_0 +
    stance_tol, while the leg is still shortening (not at the bottom of the compression, ḣ >= 0, the rule
    before)."""
    gains = dataclasses.replace(IN_PLACE_GAINS, continuous_hops=True, h_0=0.40)
    assert HopPhaseMachine(gains).target_t[P.LANDING] == gains.r_0
    h, h_dot, theta_K = measured(hop_profile(land_to=0.42))  # compresses through 0.43 to its bottom at 0.42
    single = HopPhaseMachine(gains, dt=DT, n_hops=2, detector=JOINTS_ONLY, leg=FLEXION_LEG)
    run(single, h, h_dot, theta_K)
    seq = [(e.phase, e.cause) for e in single.events]
    landing = seq.index((P.LANDING, "touchdown"))
    assert seq[landing + 1] == (P.EXTENSION, "crouched")
    tick = single.events[landing + 1].tick
    assert h[tick] <= gains.h_0 + single.detector.stance_tol < h[tick - 1]  # the first tick it is crouched
    assert h_dot[tick] < 0.0  # still compressing


def test_the_retraction_wait_ends_at_the_flights_apex():
    """The slider wait of RETRACTION ends by the apex predicted at its entry, t = ḣ/g, if the bound is later."""
    h, h_dot, theta_K = measured(hop_profile())
    never = [False] * len(h)  # the slider never arrives
    late = HopPhaseMachine("in_place", dt=DT, detector=dataclasses.replace(JOINTS_ONLY, retraction_timeout=5.0),
                           leg=FLEXION_LEG)
    run(late, h, h_dot, theta_K, ready=never)
    entry = next(e.tick for e in late.events if e.phase == P.RETRACTION)
    apex = math.ceil(h_dot[entry] / (9.81 * DT) - 1e-9)
    assert apex > 1 and late.state[STATE_FIELDS.index("release_by")] == entry + apex
    soon = HopPhaseMachine("in_place", dt=DT, detector=dataclasses.replace(JOINTS_ONLY, retraction_timeout=0.01),
                           leg=FLEXION_LEG)
    run(soon, h, h_dot, theta_K, ready=never)
    entry = next(e.tick for e in soon.events if e.phase == P.RETRACTION)
    assert apex > 10 and soon.state[STATE_FIELDS.index("release_by")] == entry + 10  # the bound first: 10 ticks
    past = HopPhaseMachine("in_place", dt=DT, leg=FLEXION_LEG,
                           detector=dataclasses.replace(JOINTS_ONLY, retraction_timeout=5.0, until_apex=False))
    run(past, h, h_dot, theta_K, ready=never)
    entry = next(e.tick for e in past.events if e.phase == P.RETRACTION)
    assert past.state[STATE_FIELDS.index("release_by")] == entry + 5000  # until_apex=False: the bound alone


@pytest.mark.parametrize("value", [1, "yes", None])
def test_bad_until_apex(value):
    with pytest.raises(ValueError, match=rf"PhaseDetectorParams.until_apex={value!r} is invalid; valid: True or False"):
        PhaseDetectorParams(until_apex=value)
