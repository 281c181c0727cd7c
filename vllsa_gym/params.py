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


FIG6_RETRACTION_DEPTH = 0.255
"""h_r, the in-place retraction target's depth of the foot centre below the hip [m] (Fig. 6 caption)."""


def knee_offset_for(h_r: float, L_T: float, L_S: float, theta_K_max: float) -> float:
    """c [rad] of the knee reading θ_K = flexion − c that puts a foot depth h_r [m] on the knee stop θ_K,max:
    c = acos((h_r² − L_T² − L_S²)/(2·L_T·L_S)) − θ_K,max (the flexion that reaches h_r, minus the stop)."""
    return math.acos((h_r * h_r - L_T * L_T - L_S * L_S) / (2.0 * L_T * L_S)) - theta_K_max


KNEE_OFFSET = knee_offset_for(FIG6_RETRACTION_DEPTH, 0.35, 0.35, 110 * _DEG)
"""c = 27.27° [rad]: the paper's knee angle θ_K is the flexion from straight minus c (docs/model.md,
"The knee-angle reading"): Table I's 110° stop is where Fig. 6's h_r = 255 mm sits."""
KNEE_READINGS = {"offset": KNEE_OFFSET, "flexion": 0.0}
"""The knee readings by name and their c [rad]: ``"offset"`` (default, θ_K = flexion − 27.27°) and ``"flexion"``
(θ_K = flexion, the reading before; Table I's range then cannot reach Fig. 6's h_r)."""


def lookup(table: dict, name, what: str):
    """``table[name]``, or a ValueError "``what``; valid: <the table's names>" for a name it does not hold."""
    try:
        return table[name]
    except (KeyError, TypeError):
        raise ValueError(f"{what}; valid: {sorted(table)}") from None


def knee_offset(reading: str) -> float:
    """c [rad] of a knee reading's name (:data:`KNEE_READINGS`).

    Raises:
        ValueError: for an unknown name; the message lists the valid ones.
    """
    return lookup(KNEE_READINGS, reading, f"knee_reading={reading!r} is not valid")


@dataclass(frozen=True)
class LegParams:
    """Geometry and mass of the VLLSA-leg (Table I).

    The paper's knee angle θ_K (Table I's range, the spring's θ0 and q) is read as
    the knee flexion from a straight leg minus ``knee_offset`` c; the kinematics,
    the MJCF model and the encoders use the flexion (:mod:`vllsa_gym.kinematics`).
    """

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
    """Lower end of the knee joint range θ [rad], the paper's reading (Table I: 50°)."""
    theta_K_max: float = 110 * _DEG
    """Upper end of the knee joint range θ [rad], the paper's reading (Table I: 110°)."""
    g: float = 9.81
    """g, gravitational acceleration [m/s²]."""
    knee_offset: float = KNEE_OFFSET
    """c, the paper's θ_K = flexion − c [rad] (:data:`KNEE_OFFSET`; 0 reads θ_K as the flexion)."""

    @property
    def knee_range(self) -> tuple[float, float]:
        """The knee's mechanical range as flexion from straight, (θ_K,min + c, θ_K,max + c) [rad]: the range the
        MJCF joint, the encoders and the phase machine's knee stop use."""
        return (self.theta_K_min + self.knee_offset, self.theta_K_max + self.knee_offset)

    def flexion(self, theta_K: float) -> float:
        """The knee flexion [rad] of a paper-reading knee angle θ_K [rad] (θ_K + c)."""
        return theta_K + self.knee_offset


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
    x_measured_max: float = 70 * _MM
    """End of the slider range the paper measured (Fig. 4c-d: LS = 35 mm to HS = 70 mm) [m]; the breakaway
    law beyond it is an extrapolation (:func:`vllsa_gym.slider.breakaway_force`)."""
    breakaway_scale_beyond: float = 1.0
    """σ, scale of the breakaway friction's growth beyond ``x_measured_max`` [-] (1: the measured law
    extrapolated; the sensitivity table varies it ±50 %)."""

    def __post_init__(self):
        for name in ("x_measured_max", "breakaway_scale_beyond"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value < 0:
                raise ValueError(f"SliderParams.{name}={value!r} is invalid; valid: a finite number >= 0")
    tolerance: float = 0.2 * _MM
    """Position error below which the slider counts as arrived [m] (chosen)."""


_RPM = 2.0 * math.pi / 60.0  # rad/s per rpm


@dataclass(frozen=True)
class JointMotorParams:
    """Hip or knee drive: an 8016 brushless motor with a 6:1 planetary reducer and its driver.

    The paper names the motor size (8016, 1:6 reducer, Fig. 1) and its torques
    (Table I: 35 N·m peak, 8 N·m nominal), not its electrical constants.  These
    come from the datasheet of the LK-TECH MG8016 with its 6:1 gearbox and DRC20
    CAN driver (LK-TECH MG-series specification table, as published by the
    distributor SMC-Powers for part 25480162 "MG8016 Duo ... CAN Driver";
    ``docs/model.md`` cites it).  Torques, speeds and constants are at the
    reducer output, as the datasheet states them.

    The drive as a DC-motor equivalent (``vllsa_gym.joint_motor`` has the
    equations): the current it can push is limited by the driver (I_max), by
    the stall/peak torque, and, when motoring, by the voltage equation
    V_bus = R·I + k_e·|ω|: the torque falls along the line to zero at the
    no-load speed ω_nl·V_bus/V_nominal.  Braking (τ·ω < 0) keeps the full torque.
    """

    tau_peak: float = 35.0
    """τ_1/τ_2 upper bound, peak output torque [N·m] (Table I; datasheet: stall torque 35 N·m)."""
    tau_nominal: float = 8.0
    """Nominal (continuous) output torque of the paper's leg [N·m] (Remark 1; the datasheet lists 13 N·m)."""
    gear_ratio: float = 6.0
    """Planetary reducer ratio [-] (Fig. 1 caption; datasheet: gear ratio 6:1)."""
    k_t: float = 35.0 / 12.5
    """Torque constant at the output [N·m/A]: the datasheet's stall point, 35 N·m at 12.5 A (2.8 N·m/A)."""
    R: float = 0.55
    """Phase resistance for the copper loss R·I² and the voltage equation [Ω] (datasheet: 0.55 Ω)."""
    V_nominal: float = 48.0
    """Voltage at which the datasheet's speeds are stated [V] (datasheet: nominal voltage 48 V)."""
    omega_nl: float = 225.0 * _RPM
    """No-load output speed at ``V_nominal`` [rad/s] (datasheet: max speed 225 rpm = 23.6 rad/s; the
    speed constant 30 rpm/V / 6 gives 240 rpm, the rest is the loss of the unloaded gearbox)."""
    V_bus: float = 48.0
    """Supply voltage the leg's drives run at [V] (chosen: the paper does not state it; the datasheet's
    nominal 48 V, inside the DRC20 driver's 12-50 V input range)."""
    I_max: float = 30.0
    """Most current the driver gives [A] (datasheet, DRC20 driver: 15 A nominal, 30 A burst)."""
    rotor_inertia: float = 3400e-7
    """Rotor inertia of the motor [kg·m²] (datasheet: 3400 g·cm²); reflected through the reducer it is
    ``rotor_inertia·gear_ratio²`` at the output (``envs/assets/vllsa_leg.xml``)."""
    regeneration: bool = False
    """True: negative electrical power returns to the supply and is credited;
    False: it is burnt in the drive (counted as zero)."""

    def __post_init__(self):
        for name in ("tau_peak", "k_t", "R", "V_nominal", "omega_nl", "V_bus", "I_max"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value <= 0:
                raise ValueError(f"JointMotorParams.{name}={value!r} is invalid; valid: a finite number > 0")

    @property
    def k_e(self) -> float:
        """Back-EMF constant at the output, V_nominal / ω_nl [V·s/rad]."""
        return self.V_nominal / self.omega_nl

    @property
    def tau_static(self) -> float:
        """The torque limit at rest or braking, min(τ_peak, k_t·I_max) [N·m]."""
        return min(self.tau_peak, self.k_t * self.I_max)

    @property
    def omega_no_load(self) -> float:
        """No-load output speed at the bus voltage, V_bus / k_e [rad/s]."""
        return self.V_bus / self.k_e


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
