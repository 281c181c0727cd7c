"""Dynamics and electrical power of the stiffness slider (Sec. III-C, III-D).

The slider is driven by the stiffness motor through a ball screw.  The model is
quasi-static (the drive's own inertia is neglected).  One step definition runs
on Python floats (one leg, fast) or on numpy arrays of any common shape (a
batch of legs), with the same arithmetic.  Per tick of length dt [s], with direction s = sign(x_cmd − x):

* resistance while moving  R_s = F_c0 + μ·|F(q, x)| − s·F(q, x)  [N]: no-load
  friction, friction from the spring pressing the rollers, and the spring's
  pull F along the screw (eq. 3; it resists LS→HS and helps HS→LS).  |F| grows
  as sin²q, which is why the paper sees time and power nearly constant up to
  q = 12° and rising beyond;
* static friction F_b = c_b·K(0, x) [N]: the rollers' preload, which grows
  with the stiffness of the active spring length (the paper: HS holds the
  slider harder than LS).  The paper measured the slider up to x_m = 70 mm
  (``SliderParams.x_measured_max``); beyond it the law is extrapolated with a
  scale σ (``breakaway_scale_beyond``) on the growth past x_m:
  F_b = c_b·(K(0, x) + (σ − 1)·max(K(0, x) − K(0, x_m), 0)), continuous at x_m,
  σ = 1 the plain extrapolation (docs/model.md).  The driver's force limit f rises at ``force_ramp``
  from each start, so the slider waits F_b / force_ramp before it moves;
* once moving, the speed loop holds v = min(v_set, v_nl·(1 − R_s/F_stall)):
  constant while the load is light, on the DC-motor line once it saturates;
* electrical power  P = P_hold + f_drive·v_nl/η  while commanded (current is
  proportional to force at constant voltage), P_hold while holding (Table II).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vllsa_gym.actuator import slider_force_unchecked, stiffness_unchecked
from vllsa_gym.joint_motor import EnergyMeter
from vllsa_gym.params import SliderParams, VLLSAParams


def slider_resistance(spring: VLLSAParams, slider: SliderParams, q, x, direction):
    """R_s = F_c0 + μ·|F(q, x)| − s·F(q, x), the force [N] the drive pushes against
    while moving in ``direction`` s (±1)."""
    pull = slider_force_unchecked(spring, q, x)
    return slider.F_c0 + slider.mu * abs(pull) - direction * pull


def breakaway_force(spring: VLLSAParams, slider: SliderParams, x):
    """F_b = c_b·(K(0, x) + (σ − 1)·max(K(0, x) − K(0, x_m), 0)), the static friction [N] to break before the
    slider moves (σ = ``breakaway_scale_beyond``, x_m = ``x_measured_max``: the measured law up to x_m, its
    growth beyond scaled by σ)."""
    stiffness = stiffness_unchecked(spring, 0.0, x)
    beyond = stiffness - stiffness_unchecked(spring, 0.0, slider.x_measured_max)
    beyond = beyond * (beyond > 0.0)
    return slider.breakaway_per_stiffness * (stiffness + (slider.breakaway_scale_beyond - 1.0) * beyond)


class _FloatOps:
    """Element operations on Python floats (one leg: the simulator's per-tick path)."""

    where = staticmethod(lambda c, a, b: a if c else b)
    minimum = staticmethod(min)
    maximum = staticmethod(max)
    sign = staticmethod(lambda v: 1.0 if v > 0 else -1.0 if v < 0 else 0.0)
    both = staticmethod(lambda a, b: a and b)
    either = staticmethod(lambda a, b: a or b)
    negate = staticmethod(lambda a: not a)

    @staticmethod
    def clip(v, low, high):
        return low if v < low else high if v > high else v


class _ArrayOps:
    """The same operations element-wise on numpy arrays (a batch of legs)."""

    where = staticmethod(np.where)
    minimum = staticmethod(np.minimum)
    maximum = staticmethod(np.maximum)
    sign = staticmethod(np.sign)
    both = staticmethod(np.logical_and)
    either = staticmethod(np.logical_or)
    negate = staticmethod(np.logical_not)
    clip = staticmethod(np.clip)


@dataclass
class SliderState:
    """State of one slider (floats) or a batch (arrays): position x [m], speed v [m/s],
    force limit [N], direction of the current move (−1, 0, +1)."""

    x: float | np.ndarray
    v: float | np.ndarray
    force_limit: float | np.ndarray
    direction: float | np.ndarray


class SliderDrive:
    """Rate-limited ball-screw slider with static friction and its power draw.

    Args:
        spring: leaf-spring parameters (for the load F(q, x) and roller load).
        slider: drive parameters.
        x0: initial position(s) [m]: a number for one slider (state as floats),
            an array for a batch (its shape is the batch shape).
    """

    def __init__(self, spring: VLLSAParams, slider: SliderParams, x0):
        self.spring = spring
        self.p = slider
        self.meter = EnergyMeter()
        self.speed = None
        self.reset(x0)

    @property
    def energy(self):
        """Electrical energy drawn since the last reset [J]."""
        return self.meter.energy

    def reset(self, x0) -> None:
        """Put the slider(s) at rest at x0 [m] and clear the energy meter."""
        if np.ndim(x0) == 0:  # once per reset: the float path for one slider
            self._ops, x0 = _FloatOps, float(x0)
            zero = 0.0
        else:
            self._ops, x0 = _ArrayOps, np.array(x0, dtype=float)
            zero = np.zeros_like(x0)
        self.state = SliderState(x=x0, v=zero, force_limit=zero, direction=zero)
        self.power = self.p.P_hold + zero
        self.speed = zero
        self.meter.reset(np.shape(x0))

    def step(self, dt: float, x_cmd, q):
        """Advance dt [s] toward target x_cmd [m] at spring deflection q [rad].

        Returns:
            The new position(s) x [m]; ``self.power`` [W] and ``self.energy`` [J]
            are updated.
        """
        p, s, op = self.p, self.state, self._ops
        x_cmd = op.clip(x_cmd, p.x_min, p.x_max)
        error = x_cmd - s.x
        direction = op.where(abs(error) > p.tolerance, op.sign(error), 0.0)
        restarted = direction != s.direction
        force_limit = op.where(restarted, 0.0, s.force_limit)
        commanded = direction != 0.0
        force_limit = op.where(commanded, op.minimum(force_limit + p.force_ramp * dt, p.F_stall), 0.0)
        resistance = op.maximum(slider_resistance(self.spring, p, q, s.x, direction), 0.0)
        breakaway = op.maximum(breakaway_force(self.spring, p, s.x), resistance)
        was_moving = op.both(s.v != 0.0, op.negate(restarted))
        moving = op.both(commanded, op.either(was_moving, force_limit >= breakaway))
        # the part of this tick after breakaway (the limit crossed F_b within the tick)
        moving_fraction = op.where(was_moving, 1.0, op.clip((force_limit - breakaway) / (p.force_ramp * dt), 0.0, 1.0))
        force_limit = op.where(moving, op.maximum(force_limit, resistance), force_limit)
        line_speed = p.v_nl * op.maximum(1.0 - resistance / p.F_stall, 0.0)
        self.speed = op.where(moving, op.minimum(p.v_set, line_speed) * moving_fraction, 0.0)
        step = op.minimum(self.speed * dt, abs(error)) * direction
        drive_force = op.where(moving, resistance, force_limit)
        power = op.where(commanded, p.P_hold + drive_force * p.v_nl / p.eta, p.P_hold)
        self.meter.add(power, dt)
        self.power = power
        s.x = s.x + step
        s.v = step / dt
        s.force_limit = force_limit
        s.direction = direction
        return s.x


def switching_run(spring: VLLSAParams, slider: SliderParams, x_from, x_to, q,
                  dt: float = 1e-4, t_max: float = 2.0):
    """Simulate switches from x_from to x_to [m] at constant deflections q [rad].

    The arguments broadcast together, so one call runs a whole table of cases.

    Returns:
        (switching time [s] until each slider is within tolerance of its
        target, ``inf`` where the drive stalls; mean electrical power [W] over
        that time).
    """
    x_from, x_to, q = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x_from, x_to, q)))
    shape = x_from.shape
    x_from, x_to, q = (v.reshape(-1) for v in (x_from, x_to, q))  # always a batch here
    drive = SliderDrive(spring, slider, x_from)
    arrival = np.full(x_from.shape, np.inf)
    energy_at_arrival = np.zeros(x_from.shape)
    for k in range(1, int(round(t_max / dt)) + 1):
        distance = np.abs(x_to - drive.state.x) - slider.tolerance
        drive.step(dt, x_to, q)
        arrived = np.isinf(arrival) & (np.abs(drive.state.x - x_to) <= slider.tolerance)
        # arrival inside the tick, so that the time is a smooth function of the parameters
        within = np.clip(distance / np.maximum(drive.speed * dt, 1e-300), 0.0, 1.0)
        arrival[arrived] = (k - 1 + within[arrived]) * dt
        energy_at_arrival[arrived] = drive.energy[arrived]
        if not np.isinf(arrival).any():
            break
    mean_power = np.where(np.isfinite(arrival), energy_at_arrival / np.where(np.isfinite(arrival), arrival, 1.0),
                          drive.energy / t_max)
    return arrival.reshape(shape), mean_power.reshape(shape)
