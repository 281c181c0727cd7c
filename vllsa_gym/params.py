"""Physical parameters of the VLLSA-leg, in SI units.

Every value comes from the VLLSA paper (Table I, Sections II-III, Table II) or
from the calibration in :mod:`vllsa_gym.calibration`; values the paper leaves
open are chosen here and justified in ``docs/model.md``.  Each field's docstring
gives the paper's symbol and the unit.  The classes are frozen so a parameter
set can be shared between the simulator, the controller and the robot runtime
without one of them changing it under the others.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

_DEG = math.pi / 180.0  # rad per degree: the paper's degrees enter here, once
_MM = 1e-3  # m per millimetre


@dataclass(frozen=True)
class LegParams:
    """Geometry and mass of the VLLSA-leg (Table I)."""

    M1: float = 3.82
    """M_1, mass of the whole VLLSA-leg [kg]."""
    M2: float = 0.45
    """M_2, mass of the VLLSA (spring, ball screw, guide, slider, motor) [kg]."""
    m_stiffness_motor: float = 0.128
    """m, mass of the stiffness motor [kg]."""
    L_T: float = 0.35
    """L_T, thigh segment length [m]."""
    L_S: float = 0.35
    """L_S, shank segment length [m]."""
    theta_K_min: float = 50 * _DEG
    """Lower end of the knee joint range θ [rad] (Table I: 50°)."""
    theta_K_max: float = 110 * _DEG
    """Upper end of the knee joint range θ [rad] (Table I: 110°)."""
    g: float = 9.81
    """g, gravitational acceleration [m/s²]."""

    @property
    def knee_range(self) -> tuple[float, float]:
        """(θ_K,min, θ_K,max), the knee's mechanical range [rad]."""
        return (self.theta_K_min, self.theta_K_max)


@dataclass(frozen=True)
class VLLSAParams:
    """The leaf spring, its lever arms and the gear set (eq. 1-3, Table I).

    ``e`` and ``a`` are not in Table I; the defaults are the least-squares fit of
    :func:`vllsa_gym.calibration.fit_lever_arms` to the stiffness the paper
    measured at q = 12° (``vllsa calibrate`` reproduces them).
    """

    E: float = 196e9
    """E, Young's modulus of the 65Mn leaf spring [Pa]."""
    I: float = 2.4e-11
    """I, area moment of inertia of the two stacked leaves [m⁴]."""
    L: float = 0.15
    """L, length of the leaf spring [m]."""
    w: float = 0.018
    """w, width of the leaf spring [m] (informative; I already contains it)."""
    e: float = 0.0446075
    """e, lever arm OB of the crank [m] (fitted)."""
    a: float = 0.0248587
    """a, length of the connector link BC [m] (fitted)."""
    i: float = 1.87
    """i, gear ratio between knee and spring: θ = θ0 + i·q [-]."""
    theta0: float = 50 * _DEG
    """θ0, knee angle at which the spring is undeflected [rad]."""
    q_max: float = 32 * _DEG
    """Upper end of the leaf-spring deflection range q [rad] (Table I: 32°)."""


@dataclass(frozen=True)
class SliderParams:
    """Ball-screw slider and its Maxon EC 22L drive (Sec. III-C, III-D, Fig. 4c-d).

    The drive is a DC motor behind the ball screw: at constant 24 V the force it
    can push with falls linearly from ``F_stall`` at rest to zero at ``v_nl``,
    and its speed loop holds ``v_set`` while it can; the driver ramps its force
    limit at ``force_ramp`` from each start, which is what makes breaking static
    friction take time (:mod:`vllsa_gym.slider` has the equations).  The dynamic values
    are the least-squares fit of :func:`vllsa_gym.calibration.fit_slider` to the
    switching times and powers of Fig. 4c-d.
    """

    x_LS: float = 35 * _MM
    """x_LS, slider position of the paper's low-stiffness setting [m]."""
    x_HS: float = 70 * _MM
    """x_HS, slider position of the paper's high-stiffness setting [m]."""
    x_min: float = 0.0
    """Lower end of the slider travel [m] (x = 0: slider at the hip end)."""
    x_max: float = 143.4 * _MM
    """Upper end of the slider travel [m]: where K(0, x) reaches Table II's 1787 N·m/rad."""
    lead: float = 2 * _MM
    """p, lead of the ball screw [m/rev] (paper: 2 mm)."""
    motor_speed_rpm: float = 2000.0
    """n, commanded stiffness-motor speed [rpm] (paper: 2000 rpm at 24 V)."""
    eta: float = 0.9
    """η, efficiency of the ball-screw drive [-] (chosen, typical ball screw)."""
    v_set: float = 0.308883
    """Slider speed the drive's speed loop holds while it can [m/s] (fitted; the
    paper's p·n/60 with p = 2 mm, n = 2000 rpm gives 0.0667)."""
    v_nl: float = 0.349135
    """No-load slider speed at full voltage, the end of the DC-motor line [m/s] (fitted)."""
    F_stall: float = 2435.59
    """Slider force at which the drive stalls [N] (fitted)."""
    force_ramp: float = 863.218
    """Rate at which the driver raises its force limit after a start [N/s] (fitted)."""
    F_c0: float = 68.7273
    """No-load Coulomb friction of screw, guide and rollers while moving [N] (fitted)."""
    mu: float = 5.26185
    """Friction from the spring's pull, per newton of |F(q, x)| [-] (fitted)."""
    breakaway_per_stiffness: float = 5.70631
    """c_b, static friction per unit of K(0, x), the roller preload [N per N·m/rad] (fitted)."""
    P_hold: float = 1.20
    """Electrical power to hold the slider still [W] (Table II)."""
    tolerance: float = 0.2 * _MM
    """Position error below which the slider counts as arrived [m] (chosen)."""


@dataclass(frozen=True)
class JointMotorParams:
    """Hip or knee drive: an 8016 brushless motor with a 1:6 planetary reducer.

    Only the peak and nominal torques are in the paper; the torque constant and
    winding resistance are chosen for a motor of that size (``docs/model.md``).
    Torques, speeds and the torque constant are at the reducer output.
    """

    tau_peak: float = 35.0
    """τ_1/τ_2 upper bound, peak output torque [N·m] (Table I)."""
    tau_nominal: float = 8.0
    """Nominal (continuous) output torque [N·m] (Remark 1)."""
    gear_ratio: float = 6.0
    """Planetary reducer ratio [-] (Fig. 1 caption)."""
    k_t_rotor: float = 0.1
    """Torque constant at the rotor [N·m/A] (chosen: KV ≈ 95 rpm/V)."""
    gear_efficiency: float = 0.9
    """Efficiency of the reducer [-] (chosen)."""
    R: float = 0.15
    """Equivalent winding resistance for the copper loss R·I² [Ω] (chosen)."""
    regeneration: bool = False
    """True: negative electrical power returns to the supply and is credited;
    False: it is burnt in the drive (counted as zero)."""

    @property
    def k_t(self) -> float:
        """Torque constant at the output, k_t·ratio·η [N·m/A]."""
        return self.k_t_rotor * self.gear_ratio * self.gear_efficiency


@dataclass(frozen=True)
class RobotParams:
    """All parameter groups of the VLLSA-leg, in one object."""

    leg: LegParams = field(default_factory=LegParams)
    spring: VLLSAParams = field(default_factory=VLLSAParams)
    slider: SliderParams = field(default_factory=SliderParams)
    hip_motor: JointMotorParams = field(default_factory=JointMotorParams)
    knee_motor: JointMotorParams = field(default_factory=JointMotorParams)


def with_overrides(params, **changes):
    """Return a copy of a frozen parameter set with ``changes`` applied.

    Raises:
        ValueError: when a name is not a field of ``params``; the message lists
            the valid names.
    """
    valid = set(params.__dataclass_fields__)
    unknown = sorted(set(changes) - valid)
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {unknown} for {type(params).__name__}; valid: {sorted(valid)}"
        )
    return replace(params, **changes)
