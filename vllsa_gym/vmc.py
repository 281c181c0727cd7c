"""Virtual Model Control of the VLLSA-leg (eq. 17-22), numpy only.

The controller treats the foot as the end of a virtual spring-damper in the
hip frame and maps the virtual force to joint torques through the foot
Jacobian.  Symbols (SI, conventions of :mod:`vllsa_gym.kinematics`):

* r = [d, h] [m]: foot offset forward of the hip and foot depth *below* the hip
  (h > 0, so +h points down, −z); ṙ = J·q̇ [m/s] with q̇ = [θ̇_H, θ̇_K] [rad/s]
  and J = ∂(d, h)/∂(θ_H, θ_K) [m/rad] (eq. 17);
* F_v = K_p (r_d − r) + K_d (ṙ_d − ṙ) [N] (eq. 18), K_p, K_d diagonal;
* τ_J = Jᵀ F_v − Jᵀ F̂_c [N·m] (eq. 19 with J_v = J_c), F̂_c the estimated
  contact force;
* τ_M = τ_J − [0, τ_knee] [N·m] (eq. 22), τ_knee the VLLSA's torque at the knee
  (:meth:`vllsa_gym.actuator.VLLSA.knee_torque`, a generalised torque along
  +θ_K, negative when the deflected spring extends the knee), then clipped to
  ±τ_peak of each motor.

Sign of the contact force, from first principles.  Every force in this module
is written in the (d, h) frame and acts *on the leg at the foot*; by virtual
work (δW = Fᵀ δr = Fᵀ J δq) such a force is the generalised joint force Jᵀ F.
In stance the ground pushes the foot up, +z, which is −h: the contact force on
the leg is F_c = [0, −M_1 g] (the paper's [0, 0, M_1 g]ᵀ in its z-up frame).
Eq. 19 cancels it, τ_J ∋ −Jᵀ F̂_c = Jᵀ [0, +M_1 g]: the joints push the foot
*down* on the ground with the weight M_1 g.  Check at d = 0 (θ_H = θ_K / 2):
J[1, 1] = ∂h/∂θ_K = L_S sin(θ_H − θ_K) = −L_S sin(θ_K/2) < 0, so the knee term
is −M_1 g L_S sin(θ_K/2) < 0, a torque that *extends* the knee, which is what
holds a crouched leg up; the hip term is −M_1 g·d = 0.  In code the two
feed-forward and feedback parts are summed before one Jᵀ product:
τ_J = Jᵀ (F_v + [0, w·c]) with w = M_1 g [N] and c ∈ {0, 1} the contact flag.

Contact flag.  Eq. 21 states that in flight the contact force is zero and the
joints get Jᵀ F_v only, so F̂_c is applied only while the leg is expected on
the ground (``contact=True``); :mod:`vllsa_gym.phases` sets the flag per phase.

Omitted H.  Eq. 19 also adds the joint rows of H(q, q̇) (Coriolis and the
gravity of the leg's own links).  This leg-only VMC leaves them out, as is
standard: the links are light next to the hip-mounted motors, the paper's
own F̂_c = M_1 g already carries the whole leg's weight in stance, and eq. 20-21
assume exact cancellation anyway.  The PD terms absorb the residual.

Gains and units.  Fig. 6 and Fig. 7 give K_p, K_d as bare numbers next to
targets in mm; they are read as SI, K_p in N/m and K_d in N·s/m acting on r in
metres.  (In N/mm the in-place K_p,h = 2000 would ask 100 kN for a 5 cm error,
against a 35 N·m motor: nonsense.)  With K_p,h = 2000 N/m a 5 cm error gives
100 N, about 2.7 M_1 g, which is the right order for a push-off.

Two code paths do the same arithmetic: the batch path (numpy, every input
broadcasts over a leading batch dimension, (N,) angles → (N, 2) torques) for a
vector env, and the ``*_single`` path (Python floats, ``math``) for one leg on
the robot, where numpy's per-call overhead would dominate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

from vllsa_gym.params import JointMotorParams, LegParams, lookup


# ---------------------------------------------------------------------------
# gains and targets
# ---------------------------------------------------------------------------


def _check_finite_fields(obj, nonnegative: bool) -> None:
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        if not math.isfinite(value) or (nonnegative and value < 0):
            valid = "a finite number >= 0" if nonnegative else "a finite number"
            raise ValueError(f"{type(obj).__name__}.{f.name}={value!r} is invalid; valid: {valid}")


@dataclass(frozen=True)
class VMCGains:
    """Diagonal K_p, K_d of the virtual spring-damper (eq. 18), SI units.

    The paper's Fig. 6/7 numbers are read as K_p in N/m and K_d in N·s/m on
    r = [d, h] in metres (see the module docstring).
    """

    kp_d: float
    """K_p[0, 0], virtual stiffness along d (forward) [N/m]."""
    kp_h: float
    """K_p[1, 1], virtual stiffness along h (depth below the hip) [N/m]."""
    kd_d: float
    """K_d[0, 0], virtual damping along d [N·s/m]."""
    kd_h: float
    """K_d[1, 1], virtual damping along h [N·s/m]."""

    def __post_init__(self):
        _check_finite_fields(self, nonnegative=True)

    @property
    def kp(self) -> tuple[float, float]:
        """diag(K_p) as (K_p,d, K_p,h) [N/m]."""
        return (self.kp_d, self.kp_h)

    @property
    def kd(self) -> tuple[float, float]:
        """diag(K_d) as (K_d,d, K_d,h) [N·s/m]."""
        return (self.kd_d, self.kd_h)


@dataclass(frozen=True)
class HopGainSet:
    """Gains and set-points of one hopping experiment (Sec. IV-B, Fig. 6/7 captions).

    ``track`` serves extension and retraction, ``landing`` the compliant
    landing and the stance.  r_0 is not given by the paper ("the same initial
    state"); the defaults are chosen as a crouch below h_e so that extension
    has a push-off stroke.  Captions' typos: Fig. 6 writes h_c for h_r and
    "d_r = d_r^c" for d_e = d_r; Fig. 7 writes h_e twice, the second is h_r.
    """

    name: str
    """Key of the set in :data:`GAIN_SETS`."""
    track: VMCGains
    """K_p, K_d for extension and retraction."""
    landing: VMCGains
    """K_p, K_d for the compliant landing (and the stance after it)."""
    d_0: float
    """d_0, forward foot offset of the initial stance r_0 [m] (chosen)."""
    h_0: float
    """h_0, foot depth of the initial stance r_0 [m] (chosen)."""
    d_e: float
    """d_e^d, forward offset of the extension target r_e [m]."""
    h_e: float
    """h_e^d, depth of the extension target r_e [m]."""
    d_r: float
    """d_r^d, forward offset of the retraction target r_r [m]."""
    h_r: float
    """h_r^d, depth of the retraction target r_r [m] (h_r < h_e)."""
    stance_high_stiffness: bool = True
    """Stiffness command of the VS schedule in the final stance: high (in-place,
    Fig. 6i: high stiffness lowers static power) or low (boom, Fig. 7d: the
    high setting exceeds the knee motor's nominal torque in stance)."""
    continuous_hops: bool = False
    """Between hops, jump again without settling: the landing compresses the leg
    toward r_0 and the next jump starts once it is crouched (h ≤ h_0 +
    stance_tol), so every jump is the one from r_0 of the paper's event-triggered
    controller ("starting from the initial state r_0 ... When the jump command is
    given, the robot is controlled to reach r_e"); the boom's first hops build up
    speed (Sec. IV-B: "accelerate for the first two steps")."""

    def __post_init__(self):
        _check_finite_fields(self, nonnegative=False)
        for name in ("h_0", "h_e", "h_r"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name}={getattr(self, name)!r} m is invalid; valid: a depth > 0 m")
        if not self.h_r < self.h_e:
            raise ValueError(f"h_r={self.h_r!r} m must be below h_e={self.h_e!r} m (valid: h_r < h_e)")

    @property
    def r_0(self) -> tuple[float, float]:
        """r_0 = (d_0, h_0) [m]."""
        return (self.d_0, self.h_0)

    @property
    def r_e(self) -> tuple[float, float]:
        """r_e^d = (d_e, h_e) [m]."""
        return (self.d_e, self.h_e)

    @property
    def r_r(self) -> tuple[float, float]:
        """r_r^d = (d_r, h_r) [m]."""
        return (self.d_r, self.h_r)


CROUCH_MARGIN = LegParams().theta_K_max - 2.0 * math.acos(0.420 / (LegParams().L_T + LegParams().L_S))
"""How far short of the knee stop θ_K,max the initial crouch r_0 sits [rad] (3.74°: θ_K = 106.26°, q = 30°,
the crouch chosen as h_0 = 0.420 m when θ_K was read as the flexion; docs/model.md)."""


def initial_crouch_depth(leg: LegParams) -> float:
    """h_0 [m] of the initial stance r_0 = (0, h_0): the foot under the hip, the knee :data:`CROUCH_MARGIN`
    short of the stop (as a flexion, ``leg.knee_range[1]``), h_0 = √(L_T² + L_S² + 2·L_T·L_S·cos θ) for the
    flexion θ, rounded to 0.1 mm.  Table I's leg: :data:`TABLE_I_CROUCH_DEPTH`."""
    theta_K = leg.knee_range[1] - CROUCH_MARGIN
    return round(math.sqrt(leg.L_T**2 + leg.L_S**2 + 2.0 * leg.L_T * leg.L_S * math.cos(theta_K)), 4)


TABLE_I_CROUCH_DEPTH = initial_crouch_depth(LegParams())
"""h_0 of Table I's leg in the default knee reading [m]: 0.2761 m (paper θ_K = 106.26°, q = 30°; the flexion
reading's 0.420 m is the same crouch read without the offset)."""


IN_PLACE_GAINS = HopGainSet(
    name="in_place",
    track=VMCGains(kp_d=100.0, kp_h=2000.0, kd_d=10.0, kd_h=20.0),
    landing=VMCGains(kp_d=100.0, kp_h=200.0, kd_d=10.0, kd_h=10.0),
    d_0=0.0,
    h_0=TABLE_I_CROUCH_DEPTH,  # chosen: the deep crouch (docs/model.md); an env with another knee
    d_e=0.0,                   # range sets initial_crouch_depth(leg)
    h_e=0.500,
    d_r=0.0,
    h_r=0.255,
    stance_high_stiffness=True,
)
"""In-place hopping on the linear guide (Fig. 6 caption)."""

BOOM_GAINS = HopGainSet(
    name="boom",
    track=VMCGains(kp_d=800.0, kp_h=800.0, kd_d=5.0, kd_h=5.0),
    landing=VMCGains(kp_d=300.0, kp_h=300.0, kd_d=10.0, kd_h=10.0),
    d_0=0.0,
    h_0=TABLE_I_CROUCH_DEPTH,  # chosen: the deep crouch (docs/model.md)
    # the paper's 200 / 100 mm as they stand: d along the leg's x, which points to the knee's side; the
    # foot behind the hip at push-off, so the leg travels away from its knee (the knee trails, the boom's
    # mount; knee_side="leading" negates them, docs/model.md)
    d_e=0.200,
    h_e=0.450,
    d_r=0.100,
    h_r=0.250,
    stance_high_stiffness=False,
    continuous_hops=True,
)
"""Forward hopping on the boom (Fig. 7 caption)."""

GAIN_SETS: dict[str, HopGainSet] = {g.name: g for g in (IN_PLACE_GAINS, BOOM_GAINS)}
"""All gain sets by name."""


def gain_set(name: str) -> HopGainSet:
    """Return the gain set called ``name``.

    Raises:
        ValueError: for an unknown name; the message lists the valid ones.
    """
    return lookup(GAIN_SETS, name, f"unknown gain set {name!r}")


# ---------------------------------------------------------------------------
# controller
# ---------------------------------------------------------------------------


class FootState(NamedTuple):
    """r, ṙ and J of one leg (floats) or a batch (arrays of the batch shape).

    d, h [m]; d_dot, h_dot [m/s]; j00..j11 the entries of J = ∂(d, h)/∂(θ_H, θ_K)
    [m/rad], row = (d, h), column = (θ_H, θ_K).
    """

    d: object
    h: object
    d_dot: object
    h_dot: object
    j00: object
    j01: object
    j10: object
    j11: object


class VMCOutput(NamedTuple):
    """Batch VMC result, each of shape (..., 2): F_v [N] in (d, h), τ_J and the
    saturated τ_M [N·m] in (hip, knee)."""

    F_v: np.ndarray
    tau_J: np.ndarray
    tau_M: np.ndarray


_STATE_INPUTS = ("theta_H", "theta_K", "dtheta_H", "dtheta_K")


class VirtualModelController:
    """VMC of eq. 17-22 for the VLLSA-leg, with motor saturation.

    Args:
        leg: geometry and mass (L_T, L_S, M_1, g); default :class:`LegParams`.
        hip_motor, knee_motor: τ_peak of each drive; default :class:`JointMotorParams`.
        contact_weight: |F̂_c| [N] applied in stance; default M_1·g.  The boom's
            counterweight changes the supported load; pass it here.

    Example:
        >>> vmc = VirtualModelController()
        >>> g = IN_PLACE_GAINS.track
        >>> s = vmc.foot_state_single(0.8, 1.6, 0.0, 0.0)
        >>> tau_hip, tau_knee = vmc.torques_single(s, IN_PLACE_GAINS.r_e, g.kp, g.kd, True, 0.0)
    """

    def __init__(
        self,
        leg: LegParams | None = None,
        hip_motor: JointMotorParams | None = None,
        knee_motor: JointMotorParams | None = None,
        contact_weight: float | None = None,
    ):
        leg = leg if leg is not None else LegParams()
        hip_motor = hip_motor if hip_motor is not None else JointMotorParams()
        knee_motor = knee_motor if knee_motor is not None else JointMotorParams()
        self.L_T = float(leg.L_T)
        self.L_S = float(leg.L_S)
        self.weight = float(leg.M1 * leg.g if contact_weight is None else contact_weight)
        if not (math.isfinite(self.weight) and self.weight >= 0):
            raise ValueError(f"contact_weight={contact_weight!r} N is invalid; valid: a finite force >= 0 N")
        self.tau_peak_hip = float(hip_motor.tau_peak)
        self.tau_peak_knee = float(knee_motor.tau_peak)
        self._peak = np.array([self.tau_peak_hip, self.tau_peak_knee])

    # -- batch path ---------------------------------------------------------
    def foot_state(self, theta_H, theta_K, dtheta_H, dtheta_K) -> FootState:
        """r, ṙ = J q̇ and J for joint angles [rad] and rates [rad/s] of any common shape."""
        tH = np.asarray(theta_H, dtype=float)
        tK = np.asarray(theta_K, dtype=float)
        wH = np.asarray(dtheta_H, dtype=float)
        wK = np.asarray(dtheta_K, dtype=float)
        if not np.isfinite(tH + tK + wH + wK).all():
            raise self._non_finite_inputs(dict(zip(_STATE_INPUTS, (theta_H, theta_K, dtheta_H, dtheta_K))))
        shank = tH - tK
        c_t, s_t = self.L_T * np.cos(tH), self.L_T * np.sin(tH)
        c_s, s_s = self.L_S * np.cos(shank), self.L_S * np.sin(shank)
        j00 = c_t + c_s
        j10 = -s_t - s_s
        d = s_t + s_s
        h = c_t + c_s
        return FootState(d, h, j00 * wH - c_s * wK, j10 * wH + s_s * wK, j00, -c_s, j10, s_s)

    def torques(self, state: FootState, r_d, kp, kd, contact=True, tau_knee=0.0, r_dot_d=None) -> VMCOutput:
        """F_v (eq. 18), τ_J (eq. 19) and saturated τ_M (eq. 22) for a batch.

        Args:
            state: from :meth:`foot_state`.
            r_d: target (d, h) [m], shape (..., 2) or (2,).
            kp, kd: diag(K_p) [N/m] and diag(K_d) [N·s/m], shape (..., 2) or (2,).
            contact: apply F̂_c (bool or bool array of the batch shape).
            tau_knee: VLLSA torque at the knee [N·m] (scalar or batch shape).
            r_dot_d: target ṙ [m/s], shape (..., 2); None for a set-point (0).

        Raises:
            ValueError: if any input is not finite; the message names it.
        """
        r_d = np.asarray(r_d, dtype=float)
        kp = np.asarray(kp, dtype=float)
        kd = np.asarray(kd, dtype=float)
        e_d = r_d[..., 0] - state.d
        e_h = r_d[..., 1] - state.h
        v_d, v_h = state.d_dot, state.h_dot
        if r_dot_d is not None:
            r_dot_d = np.asarray(r_dot_d, dtype=float)
            v_d, v_h = v_d - r_dot_d[..., 0], v_h - r_dot_d[..., 1]
        F_d = kp[..., 0] * e_d - kd[..., 0] * v_d
        F_h = kp[..., 1] * e_h - kd[..., 1] * v_h
        F_total_h = F_h + self.weight * np.asarray(contact, dtype=float)  # F_v − F̂_c, F̂_c = [0, −w]
        tau_J = np.stack(
            (state.j00 * F_d + state.j10 * F_total_h, state.j01 * F_d + state.j11 * F_total_h), axis=-1
        )
        tau_M = tau_J.copy()
        tau_M[..., 1] -= tau_knee
        if not np.isfinite(tau_M).all():
            raise self._non_finite_error(state, r_d=r_d, kp=kp, kd=kd, tau_knee=tau_knee, r_dot_d=r_dot_d)
        np.clip(tau_M, -self._peak, self._peak, out=tau_M)
        return VMCOutput(np.stack((F_d, F_h), axis=-1), tau_J, tau_M)

    def compute(self, theta_H, theta_K, dtheta_H, dtheta_K, r_d, kp, kd, contact=True, tau_knee=0.0):
        """:meth:`foot_state` then :meth:`torques`; returns (FootState, VMCOutput)."""
        state = self.foot_state(theta_H, theta_K, dtheta_H, dtheta_K)
        return state, self.torques(state, r_d, kp, kd, contact, tau_knee)

    # -- single-leg path ----------------------------------------------------
    def foot_state_single(self, theta_H: float, theta_K: float, dtheta_H: float, dtheta_K: float) -> FootState:
        """Like :meth:`foot_state` for one leg, on Python floats (fast)."""
        if not math.isfinite(theta_H + theta_K + dtheta_H + dtheta_K):
            raise self._non_finite_inputs(dict(zip(_STATE_INPUTS, (theta_H, theta_K, dtheta_H, dtheta_K))))
        shank = theta_H - theta_K
        c_t, s_t = self.L_T * math.cos(theta_H), self.L_T * math.sin(theta_H)
        c_s, s_s = self.L_S * math.cos(shank), self.L_S * math.sin(shank)
        j00 = c_t + c_s
        j10 = -s_t - s_s
        return FootState(s_t + s_s, c_t + c_s, j00 * dtheta_H - c_s * dtheta_K, j10 * dtheta_H + s_s * dtheta_K,
                         j00, -c_s, j10, s_s)

    def torques_single(self, state: FootState, r_d, kp, kd, contact: bool = True, tau_knee: float = 0.0):
        """Saturated (τ_M,hip, τ_M,knee) [N·m] for one leg; r_d, kp, kd are (d, h) pairs.

        Same arithmetic as :meth:`torques`, on floats; raises ValueError on a
        non-finite input.
        """
        d, h, d_dot, h_dot, j00, j01, j10, j11 = state
        F_d = kp[0] * (r_d[0] - d) - kd[0] * d_dot
        F_h = kp[1] * (r_d[1] - h) - kd[1] * h_dot
        if contact:
            F_h += self.weight  # −F̂_c with F̂_c = [0, −M_1 g]
        tau_hip = j00 * F_d + j10 * F_h
        tau_kn = j01 * F_d + j11 * F_h - tau_knee
        if not math.isfinite(tau_hip + tau_kn):
            raise self._non_finite_error(state, r_d=r_d, kp=kp, kd=kd, tau_knee=tau_knee, r_dot_d=None)
        peak_h, peak_k = self.tau_peak_hip, self.tau_peak_knee
        tau_hip = peak_h if tau_hip > peak_h else (-peak_h if tau_hip < -peak_h else tau_hip)
        tau_kn = peak_k if tau_kn > peak_k else (-peak_k if tau_kn < -peak_k else tau_kn)
        return tau_hip, tau_kn

    # -- errors -------------------------------------------------------------
    @staticmethod
    def _non_finite_inputs(named: dict) -> ValueError:
        for name, value in named.items():
            if value is not None and not np.all(np.isfinite(np.asarray(value, dtype=float))):
                return ValueError(f"VMC input {name}={value!r} is not finite; valid: finite numbers")
        return ValueError("VMC produced a non-finite torque from finite inputs (overflow); valid: finite torques")

    def _non_finite_error(self, state: FootState, **inputs) -> ValueError:
        named = {f"state.{k}": v for k, v in state._asdict().items()}
        named.update(inputs)
        return self._non_finite_inputs(named)
