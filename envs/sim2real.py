"""Sim-to-real options of the leg environments: latency, sensor noise, domain randomisation.

All are off by default.  A policy meant for the real leg trains with them on.
Every random draw comes from the environment's ``np_random``, so a seeded reset
reproduces the episode exactly.

Randomised per episode (uniform, as relative factors around the calibrated
value unless stated): the spring's E·I and lever arms e, a (eq. 1-3), the
slider's speeds (v_set, v_nl), the joint motors' torque constant and winding
resistance, the link masses, and the foot-floor friction.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from vllsa_gym.envs.plant_params import scale_bodies
from vllsa_gym.params import RobotParams


@dataclass(frozen=True)
class RandomizationRanges:
    """Half-widths of the relative uniform ranges (0.1 = ±10 %)."""

    spring_EI: float = 0.10
    """E·I of the leaf spring (stack tolerance, material)."""
    lever_arms: float = 0.03
    """e and a (manufacturing)."""
    slider_speed: float = 0.15
    """v_set and v_nl of the slider drive (Fig. 4c scatter, supply voltage)."""
    motor_constants: float = 0.10
    """Torque constant and winding resistance of the hip and knee motors."""
    link_masses: float = 0.10
    """Mass (and inertia) of every body of the leg."""
    friction: float = 0.30
    """Sliding friction between foot and floor."""


@dataclass(frozen=True)
class Sim2RealOptions:
    """Options for training a policy that meets the real leg (all off by default)."""

    command_latency: int = 0
    """Ticks between the controller's torque command and its effect (CAN down-link)."""
    feedback_latency: int = 0
    """Ticks between a measurement and the controller seeing it (CAN up-link)."""
    encoder_noise: float = 0.0
    """Standard deviation of the joint-angle noise [rad]."""
    rate_noise: float = 0.0
    """Standard deviation of the joint-rate noise [rad/s]."""
    current_noise: float = 0.0
    """Standard deviation of the motor-current noise [A]."""
    randomize: bool = False
    """Draw new physical parameters at every reset."""
    ranges: RandomizationRanges = field(default_factory=RandomizationRanges)
    """Widths of the randomisation."""

    def __post_init__(self):
        for name in ("command_latency", "feedback_latency"):
            value = getattr(self, name)
            if not (isinstance(value, (int, np.integer)) and value >= 0):
                raise ValueError(f"{name}={value!r} is not valid; valid: an integer number of ticks >= 0")
        for name in ("encoder_noise", "rate_noise", "current_noise"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name}={value!r} is not valid; valid: a finite standard deviation >= 0")


def _factor(rng: np.random.Generator, half_width: float) -> float:
    return float(rng.uniform(1.0 - half_width, 1.0 + half_width))


def sample_params(rng: np.random.Generator, base: RobotParams, ranges: RandomizationRanges) -> RobotParams:
    """A randomised copy of ``base`` (spring, slider and motor constants)."""
    spring = replace(base.spring, I=base.spring.I * _factor(rng, ranges.spring_EI),
                     e=base.spring.e * _factor(rng, ranges.lever_arms), a=base.spring.a * _factor(rng, ranges.lever_arms))
    speed = _factor(rng, ranges.slider_speed)
    slider = replace(base.slider, v_set=base.slider.v_set * speed, v_nl=base.slider.v_nl * speed)
    motors = [replace(m, k_t=m.k_t * _factor(rng, ranges.motor_constants),
                      R=m.R * _factor(rng, ranges.motor_constants)) for m in (base.hip_motor, base.knee_motor)]
    return replace(base, spring=spring, slider=slider, hip_motor=motors[0], knee_motor=motors[1])


class ModelRandomizer:
    """Scales the leg's masses and the foot friction of a compiled model around its nominal values."""

    def __init__(self, model, leg_bodies: np.ndarray, foot_geom: int):
        self.model = model
        self.bodies = leg_bodies
        self.foot_geom = foot_geom
        self.mass = model.body_mass.copy()
        self.inertia = model.body_inertia.copy()
        self.friction = model.geom_friction[foot_geom].copy()

    def apply(self, rng: np.random.Generator | None, ranges: RandomizationRanges) -> None:
        """Draw new values (``rng``), or restore the nominal ones (``rng=None``)."""
        m = self.model
        m.body_mass[:] = self.mass
        m.body_inertia[:] = self.inertia
        m.geom_friction[self.foot_geom] = self.friction
        if rng is None:
            return
        scale_bodies(m, self.bodies, rng.uniform(1.0 - ranges.link_masses, 1.0 + ranges.link_masses,
                                                 size=len(self.bodies)))
        m.geom_friction[self.foot_geom, 0] *= _factor(rng, ranges.friction)


class DelayLine:
    """A fixed delay of ``ticks`` samples of ``width`` floats (0 ticks: pass-through); holds the first
    value until filled.

    The ring buffer lives in :attr:`state` (float64): the slot of the oldest sample, the number held, then
    ``ticks + 1`` rows of ``width`` (:meth:`state_size`); the C kernel keeps the same layout.
    """

    def __init__(self, ticks: int, width: int):
        self.ticks = ticks
        self.width = width
        self.state = np.zeros(self.state_size(ticks, width))

    @staticmethod
    def state_size(ticks: int, width: int) -> int:
        """Length of the state of a delay of ``ticks`` samples of ``width`` floats."""
        return 2 + width * (ticks + 1)

    def bind_state(self, view: np.ndarray) -> None:
        """Keep the state in ``view`` (at least :meth:`state_size` long) from now on, e.g. a block of the
        C kernel's state array; the current state is copied into it once."""
        view[:self.state.size] = self.state
        self.state = view

    def reset(self) -> None:
        """Forget everything in flight."""
        self.state[:2] = 0.0

    def push(self, value):
        """Put ``value`` (``width`` floats) in, get the value from ``ticks`` pushes ago (the oldest held so far
        before that) as a tuple; 0 ticks gives ``value`` back."""
        if self.ticks == 0:
            return value
        st, width, cap = self.state, self.width, self.ticks + 1
        start, count = int(st[0]), int(st[1])
        if count < cap:
            row = (start + count) % cap
            st[1] = count + 1
        else:  # the oldest leaves, the new one takes its row
            row = start
            start = (start + 1) % cap
            st[0] = start
        st[2 + width * row:2 + width * (row + 1)] = value
        return tuple(st[2 + width * start:2 + width * (start + 1)].tolist())
