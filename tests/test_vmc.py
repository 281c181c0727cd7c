"""Tests of the Virtual Model Controller (eq. 17-22)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vllsa_gym import kinematics
from vllsa_gym.params import JointMotorParams, LegParams
from vllsa_gym.vmc import (
    BOOM_GAINS,
    GAIN_SETS,
    IN_PLACE_GAINS,
    VirtualModelController,
    VMCGains,
    gain_set,
)

L = 0.35  # L_T = L_S [m] (Table I)
WEIGHT = 3.82 * 9.81  # M_1 g [N] (Table I)
SQRT_HALF = math.sqrt(0.5)


@pytest.fixture
def vmc():
    return VirtualModelController()


# -- gain sets --------------------------------------------------------------


def test_gain_sets_hold_the_paper_values():
    a, b = IN_PLACE_GAINS, BOOM_GAINS
    assert (a.track.kp, a.track.kd, a.landing.kp, a.landing.kd) == ((100, 2000), (10, 20), (100, 200), (10, 10))
    assert (a.r_e, a.r_r) == ((0.0, 0.500), (0.0, 0.255))
    assert (b.track.kp, b.track.kd, b.landing.kp, b.landing.kd) == ((800, 800), (5, 5), (300, 300), (10, 10))
    assert (b.r_e, b.r_r) == ((0.200, 0.450), (0.100, 0.250))  # paper 200 / 100 mm as they stand (knee trailing)
    assert a.h_0 < a.h_e and b.h_0 < b.h_e
    assert gain_set("boom") is BOOM_GAINS and set(GAIN_SETS) == {"in_place", "boom"}


def test_gain_sets_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        IN_PLACE_GAINS.h_e = 0.6


def test_unknown_gain_set_names_value_and_valid_ones():
    with pytest.raises(ValueError, match=r"'inplace'.*\['boom', 'in_place'\]"):
        gain_set("inplace")


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
def test_bad_gain_is_rejected(bad):
    with pytest.raises(ValueError, match="kd_h"):
        VMCGains(100.0, 200.0, 10.0, bad)


def test_retraction_must_be_above_extension():
    with pytest.raises(ValueError, match="h_r"):
        dataclasses.replace(IN_PLACE_GAINS, h_r=0.6)


# -- kinematics -------------------------------------------------------------


def test_foot_state_matches_kinematics(vmc):
    rng = np.random.default_rng(0)
    tH, tK = rng.uniform(-0.5, 0.5, 50), rng.uniform(0.8, 1.9, 50)
    wH, wK = rng.normal(size=50), rng.normal(size=50)
    s = vmc.foot_state(tH, tK, wH, wK)
    d, h = kinematics.foot_position(tH, tK, L, L)
    J = kinematics.foot_jacobian(tH, tK, L, L)
    np.testing.assert_allclose(s.d, d, atol=1e-15)
    np.testing.assert_allclose(s.h, h, atol=1e-15)
    np.testing.assert_allclose(np.stack([s.j00, s.j01, s.j10, s.j11], -1), J.reshape(-1, 4), atol=1e-15)
    np.testing.assert_allclose(s.d_dot, J[:, 0, 0] * wH + J[:, 0, 1] * wK, atol=1e-14)
    np.testing.assert_allclose(s.h_dot, J[:, 1, 0] * wH + J[:, 1, 1] * wK, atol=1e-14)
    one = vmc.foot_state_single(float(tH[3]), float(tK[3]), float(wH[3]), float(wK[3]))
    np.testing.assert_allclose(one, [x[3] for x in s], atol=1e-15)


# -- hand-computed torques --------------------------------------------------


def test_static_stance_at_target_holds_the_weight(vmc):
    # θ_K = 90°, θ_H = 45°: d = 0, h = 0.7·cos 45°; shank angle −45°
    # J = [[2·0.35·cos45, −0.35·cos45], [0, −0.35·cos45]]
    s = vmc.foot_state_single(math.pi / 4, math.pi / 2, 0.0, 0.0)
    r = (0.0, 2 * L * SQRT_HALF)
    g = IN_PLACE_GAINS.landing
    tau = vmc.torques_single(s, r, g.kp, g.kd, True, 0.0)
    # τ_J = Jᵀ [0, M_1 g]: hip 0, knee −0.35·cos45·M_1 g (extends the knee)
    assert tau == pytest.approx((0.0, -L * SQRT_HALF * WEIGHT), abs=1e-12)
    assert tau[1] < 0


def test_gravity_compensation_pushes_the_foot_down_by_the_weight(vmc):
    # at an asymmetric pose, F = J⁻ᵀ τ_J must be [0, +M_1 g] in (d, h): +h is down,
    # so the leg presses the ground with its weight and the ground's −h reaction cancels.
    tH, tK = 0.3, 1.5
    s = vmc.foot_state_single(tH, tK, 0.0, 0.0)
    tau_hip, tau_knee = vmc.torques_single(s, (s.d, s.h), (500.0, 500.0), (5.0, 5.0), True, 0.0)
    # hand 2x2: Jᵀ = [[a, c], [b, e]] with J = [[a, b], [c, e]]; solve Jᵀ F = τ
    a = L * math.cos(tH) + L * math.cos(tH - tK)
    b = -L * math.cos(tH - tK)
    c = -L * math.sin(tH) - L * math.sin(tH - tK)
    e = L * math.sin(tH - tK)
    det = a * e - c * b
    F_d = (e * tau_hip - c * tau_knee) / det
    F_h = (-b * tau_hip + a * tau_knee) / det
    assert (F_d, F_h) == pytest.approx((0.0, WEIGHT), abs=1e-9)


def test_flight_at_target_needs_no_torque(vmc):
    s = vmc.foot_state_single(math.pi / 4, math.pi / 2, 0.0, 0.0)
    g = IN_PLACE_GAINS.track
    assert vmc.torques_single(s, (s.d, s.h), g.kp, g.kd, False, 0.0) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_torques_with_errors_by_hand(vmc):
    # same pose; target 1 cm forward and at h = 0.52 m; Kp = diag(100, 2000)
    s = vmc.foot_state_single(math.pi / 4, math.pi / 2, 0.0, 0.0)
    e_h = 0.52 - 0.7 * SQRT_HALF  # 0.0250253 m
    F_d = 100 * 0.01  # 1 N
    F_h = 2000 * e_h + WEIGHT
    c = L * SQRT_HALF  # 0.2474873...
    expected = (2 * c * F_d + 0.0 * F_h, -c * F_d - c * F_h)
    got = vmc.torques_single(s, (0.01, 0.52), (100.0, 2000.0), (10.0, 20.0), True, 0.0)
    assert got == pytest.approx(expected, rel=1e-12)
    assert got == pytest.approx((0.4949747, -0.2474874 * (1.0 + 50.0505 + 37.4742)), rel=1e-6)


def test_torques_with_rates_and_spring_by_hand(vmc):
    # θ_H = 0.5, θ_K = 1.2, q̇ = (0.3, −0.8) rad/s, spring τ_knee = −3 N·m
    tH, tK, wH, wK, tau_spring = 0.5, 1.2, 0.3, -0.8, -3.0
    sh = tH - tK
    j00, j01 = L * math.cos(tH) + L * math.cos(sh), -L * math.cos(sh)
    j10, j11 = -L * math.sin(tH) - L * math.sin(sh), L * math.sin(sh)
    d, h = L * math.sin(tH) + L * math.sin(sh), L * math.cos(tH) + L * math.cos(sh)
    d_dot, h_dot = j00 * wH + j01 * wK, j10 * wH + j11 * wK
    r_d = (-0.04, 0.56)  # near the pose (d, h) = (−0.058, 0.575): no saturation
    F_d = 800 * (r_d[0] - d) + 5 * (0 - d_dot)
    F_h = 800 * (r_d[1] - h) + 5 * (0 - h_dot) + WEIGHT
    tau_J = (j00 * F_d + j10 * F_h, j01 * F_d + j11 * F_h)
    expected = (tau_J[0], tau_J[1] - tau_spring)
    g = BOOM_GAINS.track
    s = vmc.foot_state_single(tH, tK, wH, wK)
    assert max(map(abs, expected)) < 35.0
    assert vmc.torques_single(s, r_d, g.kp, g.kd, True, tau_spring) == pytest.approx(expected, rel=1e-12)
    out = vmc.torques(vmc.foot_state(tH, tK, wH, wK), r_d, g.kp, g.kd, True, tau_spring)
    np.testing.assert_allclose(out.tau_J, tau_J, rtol=1e-12)
    np.testing.assert_allclose(out.tau_M, expected, rtol=1e-12)
    np.testing.assert_allclose(out.F_v, (F_d, F_h - WEIGHT), rtol=1e-12)


def test_motor_torque_is_joint_torque_minus_spring(vmc):
    s = vmc.foot_state(np.full(4, 0.2), np.full(4, 1.3), np.zeros(4), np.zeros(4))
    tau_knee = np.array([-5.0, -1.0, 0.0, 2.0])
    g = IN_PLACE_GAINS.landing
    out = vmc.torques(s, IN_PLACE_GAINS.r_e, g.kp, g.kd, True, tau_knee)
    np.testing.assert_allclose(out.tau_M[:, 0], out.tau_J[:, 0])
    np.testing.assert_allclose(out.tau_M[:, 1], out.tau_J[:, 1] - tau_knee)


# -- saturation -------------------------------------------------------------


def test_saturation_to_each_motors_peak():
    vmc = VirtualModelController(knee_motor=JointMotorParams(tau_peak=20.0))
    s = vmc.foot_state_single(0.3, 1.5, 0.0, 0.0)
    far = (-0.3, 0.8)
    big = (1e5, 1e5)
    hip, knee = vmc.torques_single(s, far, big, (0.0, 0.0), True, 0.0)
    assert abs(hip) == 35.0 and abs(knee) == 20.0
    out = vmc.torques(vmc.foot_state(0.3, 1.5, 0.0, 0.0), far, big, (0.0, 0.0))
    np.testing.assert_allclose(out.tau_M, (hip, knee))
    assert np.all(np.abs(out.tau_J) > (35.0, 20.0))  # τ_J itself is not clipped
    # a negative spring torque that exceeds the motor is clipped too
    s0 = vmc.foot_state_single(math.pi / 4, math.pi / 2, 0.0, 0.0)
    assert vmc.torques_single(s0, (s0.d, s0.h), (0.0, 0.0), (0.0, 0.0), False, 100.0) == (0.0, -20.0)


# -- batch ------------------------------------------------------------------


def test_batch_shapes(vmc):
    g = IN_PLACE_GAINS.track
    n = 7
    s = vmc.foot_state(np.full(n, 0.1), np.full(n, 1.4), np.zeros(n), np.zeros(n))
    out = vmc.torques(s, np.zeros((n, 2)) + IN_PLACE_GAINS.r_e, np.tile(g.kp, (n, 1)), g.kd, np.ones(n, bool), 0.0)
    assert out.tau_M.shape == out.tau_J.shape == out.F_v.shape == (n, 2)
    assert vmc.torques(vmc.foot_state(0.1, 1.4, 0, 0), IN_PLACE_GAINS.r_e, g.kp, g.kd).tau_M.shape == (2,)


@settings(max_examples=30, deadline=None)
@given(st.integers(min_value=0, max_value=2**31 - 1), st.integers(min_value=1, max_value=40))
def test_batch_equals_loop_of_singles(seed, n):
    vmc = VirtualModelController(leg=LegParams(M1=4.1))
    rng = np.random.default_rng(seed)
    tH, tK = rng.uniform(-0.6, 0.6, n), rng.uniform(0.87, 1.92, n)
    wH, wK = rng.normal(0, 5, n), rng.normal(0, 10, n)
    r_d = np.column_stack([rng.uniform(-0.2, 0.2, n), rng.uniform(0.4, 0.6, n)])
    kp, kd = rng.uniform(0, 2500, (n, 2)), rng.uniform(0, 30, (n, 2))
    contact = rng.random(n) < 0.5
    tau_knee = rng.normal(0, 5, n)
    batch = vmc.torques(vmc.foot_state(tH, tK, wH, wK), r_d, kp, kd, contact, tau_knee).tau_M
    for i in range(n):
        s = vmc.foot_state_single(float(tH[i]), float(tK[i]), float(wH[i]), float(wK[i]))
        one = vmc.torques_single(s, tuple(r_d[i]), tuple(kp[i]), tuple(kd[i]), bool(contact[i]), float(tau_knee[i]))
        np.testing.assert_allclose(batch[i], one, rtol=1e-12, atol=1e-12)


def test_contact_weight_override():
    vmc = VirtualModelController(contact_weight=10.0)
    s = vmc.foot_state_single(math.pi / 4, math.pi / 2, 0.0, 0.0)
    assert vmc.torques_single(s, (s.d, s.h), (1, 1), (1, 1))[1] == pytest.approx(-L * SQRT_HALF * 10.0)
    with pytest.raises(ValueError, match="contact_weight"):
        VirtualModelController(contact_weight=-1.0)


# -- bad input --------------------------------------------------------------


def test_nan_angle_is_named(vmc):
    with pytest.raises(ValueError, match="theta_K=nan"):
        vmc.foot_state_single(0.1, math.nan, 0.0, 0.0)
    with pytest.raises(ValueError, match=r"dtheta_H=array\(\[ *0\., *nan\]\)"):
        vmc.foot_state(np.zeros(2), np.ones(2), np.array([0.0, np.nan]), np.zeros(2))


def test_nan_target_or_spring_torque_is_named(vmc):
    s = vmc.foot_state_single(0.1, 1.2, 0.0, 0.0)
    with pytest.raises(ValueError, match="tau_knee=nan"):
        vmc.torques_single(s, (0.0, 0.5), (1, 1), (1, 1), True, math.nan)
    with pytest.raises(ValueError, match="r_d="):
        vmc.torques(vmc.foot_state(0.1, 1.2, 0.0, 0.0), (0.0, np.inf), (1, 1), (1, 1))
