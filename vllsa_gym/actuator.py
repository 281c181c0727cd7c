"""The variable-length leaf-spring actuator (VLLSA), eq. 1-3 and 7-9 of the paper.

Symbols (all SI): q leaf-spring deflection [rad], x slider position [m] measured
from the hip end of the spring, θ knee angle [rad], τ spring-side torque [N·m],
K spring-side stiffness dτ/dq [N·m/rad], F force of the spring on the slider
along x [N].

Gear set: the knee turns i times as far as the spring, θ = θ0 + i·q.  By virtual
work τ·dq = τ_knee·dθ, so τ = i·τ_knee: the gear divides the spring torque by i
on its way to the knee, and the knee sees the stiffness K / i².

Two layers: the ``VLLSA`` methods validate their inputs (finite, q in
[0, q_max], x in [0, L)) and raise a ``ValueError`` naming the bad value; the
module-level ``*_unchecked`` functions do the same arithmetic on any array
without checks, for the simulator's inner loop.
"""

from __future__ import annotations

import math

import numpy as np

from vllsa_gym.params import VLLSAParams


def _shape_terms(p: VLLSAParams, x):
    """Return (u, D) with u = a/L + 1 − x/L and D = u³ − (a/L)³ (eq. 1-3)."""
    A = p.a / p.L
    u = A + 1.0 - (x if isinstance(x, (float, np.ndarray)) else np.asarray(x, dtype=float)) / p.L
    return u, u * u * u - A * A * A


def _trig(q):
    """(cos, sin) of q: math on a Python float (the simulator's per-tick path), numpy otherwise."""
    if isinstance(q, float):
        return math.cos(q), math.sin(q)
    return np.cos(q), np.sin(q)


def _gain(p: VLLSAParams) -> float:
    """3·E·I·e² / L³ [N·m], the common factor of eq. 1-2."""
    return 3.0 * p.E * p.I * p.e**2 / p.L**3


def torque_unchecked(p: VLLSAParams, q, x):
    """τ(q, x) of eq. 1 [N·m], no input checks; floats in, a float out."""
    _, D = _shape_terms(p, x)
    c, s = _trig(q)
    return -_gain(p) * c * s / D


def stiffness_unchecked(p: VLLSAParams, q, x):
    """K(q, x) = −∂τ/∂q of eq. 2 [N·m/rad], no input checks (cos 2q = c² − s²)."""
    _, D = _shape_terms(p, x)
    c, s = _trig(q)
    return _gain(p) * (c * c - s * s) / D


REPORTED_X_MARGIN = 0.999
"""The stiffness the envs and records report is K(0, x) at x clamped to [0, this × L] (eq. 2 diverges at x = L)."""


def reported_stiffness(p: VLLSAParams, x):
    """K(0, x) [N·m/rad] at slider position(s) x [m] clamped to [0, REPORTED_X_MARGIN·L]: the ``stiffness``
    of the envs' info and of rollout records; a float for a float, an array for an array."""
    high = p.L * REPORTED_X_MARGIN
    if isinstance(x, float):
        return float(stiffness_unchecked(p, 0.0, min(max(x, 0.0), high)))
    return np.asarray(stiffness_unchecked(p, 0.0, np.minimum(np.maximum(x, 0.0), high)), dtype=float)


def slider_force_unchecked(p: VLLSAParams, q, x):
    """F(q, x) of eq. 3 [N], no input checks; negative pushes the slider to lower x."""
    u, D = _shape_terms(p, x)
    _, s = _trig(q)
    return -1.5 * _gain(p) / p.L * u * u * s * s / (D * D)


def stiffness_slope_unchecked(p: VLLSAParams, q, x):
    """∂K/∂x [N·m/(rad·m)], the first factor of eq. 8, no input checks."""
    u, D = _shape_terms(p, x)
    c, s = _trig(q)
    return 3.0 * _gain(p) / p.L * u * u * (c * c - s * s) / (D * D)


def _check_finite(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}={value!r} is not finite; {name} must be a finite number")
    return arr


def _check_range(name: str, value, low: float, high: float, high_open: bool, unit: str, scale: float):
    arr = _check_finite(name, value)
    too_high = arr >= high if high_open else arr > high + 1e-12
    bad = (arr < low - 1e-12) | too_high
    if np.any(bad):
        worst = arr[bad].flat[0] if arr.ndim else float(arr)
        close = ")" if high_open else "]"
        raise ValueError(
            f"{name}={worst!r} ({worst * scale:.4g} {unit}) is outside the valid range "
            f"[{low!r}, {high!r}{close} ([{low * scale:.4g}, {high * scale:.4g}{close} {unit})"
        )
    return arr


class VLLSA:
    """The VLLSA of Sec. II-C: torque, stiffness and slider force of the leaf spring.

    Example:
        >>> from vllsa_gym.actuator import VLLSA
        >>> act = VLLSA()
        >>> round(float(act.stiffness(math.radians(12), 0.035)), 2)
        9.43
    """

    def __init__(self, params: VLLSAParams | None = None):
        self.params = params if params is not None else VLLSAParams()

    # -- validation -------------------------------------------------------
    def check_q(self, q) -> np.ndarray:
        """Return q as an array, or raise ValueError if it leaves [0, q_max]."""
        return _check_range("q", q, 0.0, self.params.q_max, False, "deg", 180 / math.pi)

    def check_x(self, x) -> np.ndarray:
        """Return x as an array, or raise ValueError if it leaves [0, L)."""
        return _check_range("x", x, 0.0, self.params.L, True, "mm", 1e3)

    def check_theta(self, theta) -> np.ndarray:
        """Return θ as an array, or raise ValueError outside [θ0, θ0 + i·q_max]."""
        p = self.params
        return _check_range("theta", theta, p.theta0, p.theta0 + p.i * p.q_max, False, "deg", 180 / math.pi)

    # -- spring side (eq. 1-3) -------------------------------------------
    def torque(self, q, x):
        """τ(q, x) of eq. 1 [N·m] at deflection q [rad] and slider position x [m]."""
        return torque_unchecked(self.params, self.check_q(q), self.check_x(x))

    def stiffness(self, q, x):
        """K(q, x) of eq. 2 [N·m/rad]."""
        return stiffness_unchecked(self.params, self.check_q(q), self.check_x(x))

    def slider_force(self, q, x):
        """F(q, x) of eq. 3 [N]; negative values push the slider toward x = 0."""
        return slider_force_unchecked(self.params, self.check_q(q), self.check_x(x))

    def modulation_speed(self, q, x, x_dot):
        """v = dK/dt at constant q, eq. 7-8 [N·m/(rad·s)], for slider speed ẋ [m/s]."""
        x_dot = _check_finite("x_dot", x_dot)
        return stiffness_slope_unchecked(self.params, self.check_q(q), self.check_x(x)) * x_dot

    # -- gear set ---------------------------------------------------------
    def knee_angle(self, q):
        """θ = θ0 + i·q [rad]."""
        p = self.params
        return p.theta0 + p.i * self.check_q(q)

    def deflection(self, theta):
        """q = (θ − θ0) / i [rad], the inverse of :meth:`knee_angle`."""
        p = self.params
        return (self.check_theta(theta) - p.theta0) / p.i

    def knee_torque(self, theta, x):
        """τ_knee = τ(q(θ), x) / i [N·m], the spring's torque at the knee."""
        return self.torque(self.deflection(theta), x) / self.params.i

    def knee_stiffness(self, theta, x):
        """−dτ_knee/dθ = K(q(θ), x) / i² [N·m/rad], the stiffness the knee feels."""
        return self.stiffness(self.deflection(theta), x) / self.params.i**2

    def slider_position_for(self, K_target: float, q: float = 0.0) -> float:
        """Slider position x [m] where K(q, x) = K_target [N·m/rad] (inverse of eq. 2).

        Raises:
            ValueError: if K_target is not reachable in [0, L) at this q.
        """
        p = self.params
        q = float(self.check_q(q))
        K_min = float(stiffness_unchecked(p, q, 0.0))
        if not (np.isfinite(K_target) and K_target >= K_min and math.cos(2 * q) > 0):
            raise ValueError(
                f"K_target={K_target!r} N·m/rad is not reachable at q={math.degrees(q):.3g}°; "
                f"valid: K >= {K_min:.4g} N·m/rad"
            )
        A = p.a / p.L
        D = _gain(p) * math.cos(2 * q) / K_target
        u = (D + A**3) ** (1.0 / 3.0)
        return float((A + 1.0 - u) * p.L)
