"""VLLSA model: eq. 1-3 and 7-8 against hand computation, limits, gear set, bad input."""

import math
import warnings

import numpy as np
import pytest

from vllsa_gym.actuator import VLLSA, stiffness_unchecked, torque_unchecked
from vllsa_gym.params import VLLSAParams

P = VLLSAParams()


def hand_terms(q_deg, x_mm):
    """eq. 1-3 written out with the paper's numbers: E = 196 GPa, I = 2.4e-11 m^4, L = 0.15 m."""
    e, a, L = P.e, P.a, 0.15
    EI = 196e9 * 2.4e-11  # 4.704 N·m²
    q, x = math.radians(q_deg), x_mm / 1000.0
    u = a / L + 1 - x / L
    D = u**3 - (a / L) ** 3
    tau = -3 * EI * e**2 / L**3 * math.cos(q) * math.sin(q) / D
    K = 3 * EI * e**2 / L**3 * math.cos(2 * q) / D
    F = -9 * EI * e**2 / (2 * L**4) * u**2 * math.sin(q) ** 2 / D**2
    v = 9 * EI * e**2 / L**4 * u**2 * math.cos(2 * q) / D**2
    return tau, K, F, v


@pytest.mark.parametrize("q_deg,x_mm", [(0, 0), (12, 35), (20, 70), (4, 120), (32, 143)])
def test_equations_match_hand_computation(q_deg, x_mm):
    act = VLLSA()
    tau, K, F, v = hand_terms(q_deg, x_mm)
    q, x = math.radians(q_deg), x_mm / 1000
    assert act.torque(q, x) == pytest.approx(tau, rel=1e-12, abs=1e-15)
    assert act.stiffness(q, x) == pytest.approx(K, rel=1e-12)
    assert act.slider_force(q, x) == pytest.approx(F, rel=1e-12, abs=1e-15)
    assert act.modulation_speed(q, x, 0.25) == pytest.approx(v * 0.25, rel=1e-12, abs=1e-15)


def test_stiffness_is_minus_torque_derivative():
    act = VLLSA()
    q, x, h = 0.2, 0.05, 1e-6
    numeric = -(act.torque(q + h, x) - act.torque(q - h, x)) / (2 * h)
    assert act.stiffness(q, x) == pytest.approx(numeric, rel=1e-7)


def test_slider_force_is_minus_energy_gradient():
    """F = −∂U/∂x with U = 3EIe² sin²q / (2 L³ D(x)), the spring's stored energy."""
    act = VLLSA()
    q, x, h = 0.3, 0.06, 1e-7

    def energy(xx):
        return -float(torque_unchecked(P, q, xx)) * math.sin(q) / (2 * math.cos(q))

    numeric = -(energy(x + h) - energy(x - h)) / (2 * h)
    assert act.slider_force(q, x) == pytest.approx(numeric, rel=1e-6)


def test_broadcasting():
    act = VLLSA()
    q = np.radians([[0.0], [10.0], [20.0]])
    x = np.array([0.03, 0.05, 0.07, 0.09])
    K = act.stiffness(q, x)
    assert K.shape == (3, 4)
    assert K[1, 2] == pytest.approx(float(act.stiffness(q[1, 0], x[2])))


def test_limits_without_warnings():
    act = VLLSA()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert act.slider_force(0.0, np.linspace(0, 0.149, 50)) == pytest.approx(np.zeros(50), abs=0)
        assert act.torque(0.0, 0.1) == 0.0
        near_end = act.stiffness(0.0, P.L * (1 - 1e-12))
        assert np.isfinite(near_end) and near_end > 1e9
    assert act.stiffness(0.0, 0.149) > act.stiffness(0.0, 0.14) > act.stiffness(0.0, 0.0)


def test_gear_round_trip_and_scaling():
    act = VLLSA()
    q = np.radians(np.linspace(0, 32, 17))
    theta = act.knee_angle(q)
    assert theta[0] == pytest.approx(math.radians(50))
    assert theta[-1] == pytest.approx(math.radians(50 + 1.87 * 32))
    assert act.deflection(theta) == pytest.approx(q, abs=1e-12)
    # τ = i·τ_knee (virtual work), K_knee = K / i²
    th, x = math.radians(80), 0.07
    qq = (th - math.radians(50)) / 1.87
    assert act.knee_torque(th, x) * 1.87 == pytest.approx(act.torque(qq, x))
    assert act.knee_stiffness(th, x) * 1.87**2 == pytest.approx(act.stiffness(qq, x))
    # work done through the gear is the same on both sides
    dth = 1e-6
    work_knee = -act.knee_torque(th, x) * dth
    work_spring = -act.torque(qq, x) * dth / 1.87
    assert work_knee == pytest.approx(work_spring)


def test_slider_position_inverts_stiffness():
    act = VLLSA()
    for K in (11.0, 24.0, 65.0, 1787.0):
        x = act.slider_position_for(K)
        assert 0 <= x < P.L
        assert float(stiffness_unchecked(P, 0.0, x)) == pytest.approx(K, rel=1e-10)
    with pytest.raises(ValueError, match="K_target=1.0"):
        act.slider_position_for(1.0)


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda a: a.stiffness(0.1, 0.15), r"x=0.15 .*\[0.0, 0.15\)"),
        (lambda a: a.stiffness(0.1, -0.001), r"x=-0.001"),
        (lambda a: a.torque(math.radians(33), 0.05), r"q=0.57.*\(33 deg\).*valid range"),
        (lambda a: a.torque(-0.01, 0.05), r"q=-0.01"),
        (lambda a: a.slider_force(float("nan"), 0.05), r"q=nan is not finite"),
        (lambda a: a.stiffness(0.1, np.array([0.02, np.inf])), r"x=.*not finite"),
        (lambda a: a.deflection(math.radians(40)), r"theta=.*valid range"),
    ],
)
def test_bad_input_names_value_and_range(call, match):
    with pytest.raises(ValueError, match=match):
        call(VLLSA())


def test_reported_stiffness_clamps_x_and_agrees_for_floats_and_arrays():
    from vllsa_gym.actuator import REPORTED_X_MARGIN, reported_stiffness, stiffness_unchecked
    from vllsa_gym.params import VLLSAParams

    p = VLLSAParams()
    xs = np.array([-0.01, 0.0, 0.035, 0.07, p.L, 2 * p.L])
    arr = reported_stiffness(p, xs)
    assert [reported_stiffness(p, float(x)) for x in xs] == arr.tolist()
    assert arr[0] == arr[1] == stiffness_unchecked(p, 0.0, 0.0)  # below the travel: x = 0
    assert arr[4] == arr[5] == stiffness_unchecked(p, 0.0, p.L * REPORTED_X_MARGIN)  # at the tip: finite
    assert np.all(np.isfinite(arr)) and np.all(np.diff(arr) >= 0)
