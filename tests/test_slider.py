"""Slider drive: switching times and power against Fig. 4c-d and Table II, and its mechanics."""

import dataclasses
import math

import numpy as np
import pytest

from vllsa_gym import paper_data as paper
from vllsa_gym.actuator import stiffness_unchecked
from vllsa_gym.params import SliderParams, VLLSAParams
from vllsa_gym.slider import SliderDrive, breakaway_force, slider_resistance, switching_run

SPRING, SLIDER = VLLSAParams(), SliderParams()


@pytest.mark.slow
@pytest.mark.parametrize("direction,group", list(paper.SWITCH_TIME))
def test_switching_time_groups_within_ten_percent(direction, group):
    qs = np.array(paper.SWITCH_Q_SMALL if group == "small" else paper.SWITCH_Q_LARGE)
    start, end = (SLIDER.x_LS, SLIDER.x_HS) if direction == "LS->HS" else (SLIDER.x_HS, SLIDER.x_LS)
    times, _ = switching_run(SPRING, SLIDER, start, end, qs)
    assert np.mean(times) == pytest.approx(paper.SWITCH_TIME[(direction, group)], rel=0.10)


@pytest.mark.slow
def test_hs_to_ls_is_slower_than_ls_to_hs_at_every_q():
    q = np.radians(np.arange(0, 21, 4))
    up, _ = switching_run(SPRING, SLIDER, SLIDER.x_LS, SLIDER.x_HS, q)
    down, _ = switching_run(SPRING, SLIDER, SLIDER.x_HS, SLIDER.x_LS, q)
    assert np.all(down > up)
    assert np.all(np.diff(up) >= -1e-9)  # more deflection never speeds a switch up


def test_power_p0_and_hold():
    _, power = switching_run(SPRING, SLIDER, SLIDER.x_LS, SLIDER.x_HS, 0.0)
    assert float(power) == pytest.approx(paper.P0_NO_LOAD, rel=0.05)
    drive = SliderDrive(SPRING, SLIDER, SLIDER.x_HS)
    for _ in range(100):
        drive.step(1e-3, SLIDER.x_HS, 0.1)
    assert drive.power == pytest.approx(paper.P_HOLD)
    assert drive.energy == pytest.approx(paper.P_HOLD * 0.1, rel=1e-9)
    assert drive.state.x == SLIDER.x_HS


@pytest.mark.slow
def test_power_rises_at_large_deflection():
    q = np.radians([0.0, 20.0])
    _, up = switching_run(SPRING, SLIDER, SLIDER.x_LS, SLIDER.x_HS, q)
    _, down = switching_run(SPRING, SLIDER, SLIDER.x_HS, SLIDER.x_LS, q)
    assert up[1] > 1.3 * up[0] and down[1] > 1.3 * down[0]


def test_static_friction_delays_the_start_by_breakaway_over_ramp():
    drive = SliderDrive(SPRING, SLIDER, SLIDER.x_LS)
    dt = 1e-4
    # the limit must reach both the static friction and the running resistance
    start_force = max(float(breakaway_force(SPRING, SLIDER, SLIDER.x_LS)),
                      float(slider_resistance(SPRING, SLIDER, 0.0, SLIDER.x_LS, +1.0)))
    wait = start_force / SLIDER.force_ramp
    t = 0.0
    while float(drive.state.x) == SLIDER.x_LS:
        drive.step(dt, SLIDER.x_HS, 0.0)
        t += dt
    assert t == pytest.approx(wait, abs=2 * dt)
    # breakaway scales with the stiffness of the active length: c_b·K(0, x)
    assert float(breakaway_force(SPRING, SLIDER, 0.07)) == pytest.approx(
        SLIDER.breakaway_per_stiffness * float(stiffness_unchecked(SPRING, 0.0, 0.07)))


def test_spring_pull_resists_ls_to_hs_and_helps_hs_to_ls():
    q, x = math.radians(20), 0.05
    up = float(slider_resistance(SPRING, SLIDER, q, x, +1.0))
    down = float(slider_resistance(SPRING, SLIDER, q, x, -1.0))
    assert up > down
    assert float(slider_resistance(SPRING, SLIDER, 0.0, x, +1.0)) == pytest.approx(SLIDER.F_c0)


def test_speed_limit_and_no_overshoot():
    drive = SliderDrive(SPRING, SLIDER, 0.0)
    xs = []
    for _ in range(2000):
        xs.append(float(drive.step(1e-3, 0.1, 0.0)))
    v = np.diff(xs) / 1e-3
    assert v.max() <= SLIDER.v_set + 1e-12
    assert xs[-1] == pytest.approx(0.1, abs=SLIDER.tolerance)
    assert max(xs) <= 0.1 + 1e-12


def test_target_clipped_to_travel():
    drive = SliderDrive(SPRING, SLIDER, SLIDER.x_HS)
    for _ in range(3000):
        drive.step(1e-3, 1.0, 0.0)
    assert float(drive.state.x) == pytest.approx(SLIDER.x_max, abs=SLIDER.tolerance)


def test_batch_equals_single_drives():
    targets = np.array([0.07, 0.035, 0.1, 0.02])
    q = np.radians([0.0, 8.0, 16.0, 20.0])
    x0 = np.array([0.035, 0.07, 0.05, 0.06])
    batch = SliderDrive(SPRING, SLIDER, x0)
    singles = [SliderDrive(SPRING, SLIDER, v) for v in x0]
    for k in range(400):
        cmd = targets if k < 250 else x0  # switch back mid-way: a restart
        batch.step(1e-3, cmd, q)
        for i, d in enumerate(singles):
            d.step(1e-3, cmd[i], q[i])
    np.testing.assert_array_equal(batch.state.x, [float(d.state.x) for d in singles])
    np.testing.assert_array_equal(batch.energy, [float(d.energy) for d in singles])


def test_reset_clears_state_and_energy():
    drive = SliderDrive(SPRING, SLIDER, 0.035)
    for _ in range(100):
        drive.step(1e-3, 0.07, 0.0)
    drive.reset(0.05)
    assert float(drive.state.x) == 0.05 and float(drive.energy) == 0.0 and float(drive.state.v) == 0.0


# -- beyond the measured range (x > 70 mm) ---------------------------------------------------------------


def test_breakaway_law_beyond_70_mm_scales_only_the_extrapolated_growth():
    spring, base = VLLSAParams(), SliderParams()
    x = np.linspace(0.02, 0.14, 121)
    for sigma in (0.5, 1.5):
        scaled = dataclasses.replace(base, breakaway_scale_beyond=sigma)
        inside, beyond = x <= base.x_measured_max, x > base.x_measured_max
        assert np.array_equal(breakaway_force(spring, scaled, x[inside]), breakaway_force(spring, base, x[inside]))
        at_edge = float(breakaway_force(spring, base, base.x_measured_max))
        growth = breakaway_force(spring, base, x[beyond]) - at_edge
        assert np.allclose(breakaway_force(spring, scaled, x[beyond]) - at_edge, sigma * growth, rtol=1e-12)
    assert float(breakaway_force(spring, base, 0.0984)) == pytest.approx(
        base.breakaway_per_stiffness * float(stiffness_unchecked(spring, 0.0, 0.0984)))  # σ = 1: as measured


def test_boom_switch_moves_with_the_friction_beyond_70_mm_and_fig4c_does_not():
    spring, base = VLLSAParams(), SliderParams()
    q = math.radians(7.1)  # the boom's extension, q_e
    times = [float(switching_run(spring, dataclasses.replace(base, breakaway_scale_beyond=s), 0.0984, 0.0379, q)[0])
             for s in (0.5, 1.0, 1.5)]
    assert times[0] < times[1] < times[2]
    fig4c = [float(switching_run(spring, dataclasses.replace(base, breakaway_scale_beyond=s), 0.070, 0.035, q)[0])
             for s in (0.5, 1.5)]
    assert fig4c[0] == fig4c[1]  # the calibrated range is untouched


def test_bad_slider_values_are_one_line():
    with pytest.raises(ValueError, match=r"^SliderParams.breakaway_scale_beyond=-0.5 is invalid; valid: a finite "
                                         r"number >= 0$"):
        SliderParams(breakaway_scale_beyond=-0.5)
