"""The leg's dynamics in flight, and the external foot load from what the drives sense (numpy only).

In flight nothing but gravity acts on the robot, and gravity accelerates every part alike, so in the
frame falling with the robot's centre of mass the leg's joints q = (θ_H, θ_K) obey (Routh's reduction of
the mount's coordinates at zero momentum)

    M(q)·q̈ + C(q, q̇)·q̇ = τ,        τ = (k_t·I_hip, k_t·I_knee + τ̂_spring),

with the joint-space inertia of the two-link chain on a hip that the leg's own reaction moves:

    M(q) = M_f(θ_K) − V(q)ᵀ·W·V(q),
    M_f  = [[a1 + 2·a3·cos θ_K, −(a4 + a3·cos θ_K)], [−(a4 + a3·cos θ_K), a2]],

M_f the inertia of the chain on a fixed hip (links, the hip's reflected rotor on θ_H and the knee motor's
rotor on θ_H − 6·θ_K through the four-bar, :data:`~vllsa_gym.params.JointMotorParams.rotor_inertia`), V =
∂S/∂q the Jacobian of the moving links' first mass moment S = b1·(sin θ_H, −cos θ_H) + b2·(sin ψ, −cos ψ)
about the hip (hip frame x forward, z up, ψ = θ_H − θ_K the shank's angle), and W the hip's mobility, the
inverse of the mass the mount puts behind the hip in (x, z) (the rail: 1/M_1 along z, none along x; the
boom: its arm's inertia over R² is added in both).  The hip's recoil is not small: the thigh and shank
are 1.3 kg against the 3.82 kg that the rail carries, so a fixed-hip model misreads the drives' push in the
air by a third of it.

The external generalized force is what the drives' torques do not explain; with the generalized momentum
p = M(q)·q̇ (Lagrange: ṗ = τ + τ_ext + ½·q̇ᵀ·∂M/∂q·q̇),

    τ_ext = (p_k − p_{k−1})/Δt − β(q, q̇) − τ,      β_i = ½·q̇ᵀ·(∂M/∂q_i)·q̇,

a one-tick momentum balance: the same q̈ as the difference of the encoder rates, but the velocity terms
(Coriolis, centrifugal) exact and no second derivative of the angles (a De Luca observer low-passes this
residual; at 1 kHz with the encoders' rates it is not needed, docs/model.md).  A force F at the foot,
applied on the leg and through it on the hip, gives τ_ext = Λ·F with Λ = J_xzᵀ − (W·V)ᵀ (the foot
Jacobian in (x, z) less the share the hip's recoil takes), so F̂ = Λ⁻¹·τ_ext recovers the ground's force
on the foot; its z component is the touchdown detector's load (:class:`FootLoadObserver`).

The lumped parameters (:class:`LegInertia`) are those of the MuJoCo model the simulator runs:
:func:`vllsa_gym.envs.leg_inertia.inertia_from_model` derives them from the MJCF, :data:`LEG_INERTIA` holds
the result for the robot (whose runtime does not load MuJoCo), and a test checks that the two agree.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass

import numpy as np

MOUNTS = ("inplace", "boom")
"""The mounts :func:`leg_inertia` knows: the vertical rail (in place) and the boom (the MJCF scenes)."""

STATE_FIELDS = ("p_hip_last", "p_knee_last", "primed")
"""Slots of :attr:`FootLoadObserver.state` (float64): the last tick's generalized momentum M(q)·q̇ of the
hip and knee [N·m·s] and whether there is one (0/1).  The C kernel keeps the same slots."""
_P_HIP, _P_KNEE, _PRIMED = range(len(STATE_FIELDS))


@dataclass(frozen=True)
class LegInertia:
    """The lumped inertia parameters of the leg on its mount (module docstring has the model)."""

    a1: float
    """M_f,11 at θ_K = 90°: thigh and shank about the hip, both rotors as seen by θ_H [kg·m²]."""
    a2: float
    """M_f,22: the shank about the knee and the knee rotor reflected, 6²·I_r [kg·m²]."""
    a3: float
    """The chain's coupling m_S·L_T·l_S (shank mass × thigh length × the shank's centre of mass) [kg·m²]."""
    a4: float
    """−M_f,12 at θ_K = 90°: the shank about the knee and the knee rotor's cross term 6·I_r [kg·m²]."""
    b1: float
    """First mass moment along the thigh: m_T·l_T + m_S·L_T [kg·m]."""
    b2: float
    """First mass moment along the shank: m_S·l_S [kg·m]."""
    w_xx: float
    """The hip's mobility W (inverse mass behind the hip), x-x entry [1/kg] (0 on the rail)."""
    w_xz: float
    """W, x-z entry [1/kg]."""
    w_zz: float
    """W, z-z entry [1/kg]."""

    def values(self) -> tuple:
        """The parameters in field order (the C kernel's configuration)."""
        return astuple(self)

    def mass_matrix(self, theta_H: float, theta_K: float) -> np.ndarray:
        """M(q) [kg·m², 2×2] at the joint angles θ_H, θ_K (flexion) [rad] (a check; the tick uses
        :meth:`FootLoadObserver.update`)."""
        v = _moment_jacobian(self, theta_H, theta_K)
        w = np.array([[self.w_xx, self.w_xz], [self.w_xz, self.w_zz]])
        c = math.cos(theta_K)
        fixed = np.array([[self.a1 + 2.0 * self.a3 * c, -(self.a4 + self.a3 * c)], [-(self.a4 + self.a3 * c), self.a2]])
        return fixed - v.T @ w @ v


def _moment_jacobian(inertia: LegInertia, theta_H: float, theta_K: float) -> np.ndarray:
    """V = ∂S/∂q [kg·m], rows (x, z), columns (θ_H, θ_K)."""
    shank = theta_H - theta_K
    b1, b2 = inertia.b1, inertia.b2
    return np.array([[b1 * math.cos(theta_H) + b2 * math.cos(shank), -b2 * math.cos(shank)],
                     [b1 * math.sin(theta_H) + b2 * math.sin(shank), -b2 * math.sin(shank)]])


def check_mount(mount: str) -> None:
    """Raise a one-line ValueError unless ``mount`` is one of :data:`MOUNTS`."""
    if mount not in MOUNTS:
        raise ValueError(f"mount={mount!r} is invalid; valid: " + " or ".join(map(repr, MOUNTS)))


LEG_INERTIA = {
    "inplace": LegInertia(a1=0.11577623259730252, a2=0.027684243930635843, a3=0.020562499999999984,
                          a4=0.017484243930635843, b1=0.30663999999999997, b2=0.05875, w_xx=0.0, w_xz=0.0,
                          w_zz=0.2617801047120419),
    "boom": LegInertia(a1=0.11577623259730252, a2=0.027684243930635847, a3=0.020562499999999984,
                       a4=0.017484243930635843, b1=0.30663999999999997, b2=0.05875, w_xx=0.23752898631071873,
                       w_xz=0.000499957909019169, w_zz=0.23713074269791629),
}
"""The leg's :class:`LegInertia` per mount, as :func:`vllsa_gym.envs.leg_inertia.inertia_from_model` derives
it from the MJCF scenes (``envs/assets``; rerun it after changing a mass, an inertia or an armature there)."""


def leg_inertia(mount: str) -> LegInertia:
    """The :class:`LegInertia` of the leg on ``mount`` (:data:`LEG_INERTIA`).

    Raises:
        ValueError: for another ``mount``; the message lists the valid ones.
    """
    check_mount(mount)
    return LEG_INERTIA[mount]


class FootLoadObserver:
    """The ground's force on the foot along +z (up) from the drives' torques and the joints, one tick at a time.

    Args:
        inertia: the leg's :class:`LegInertia` on its mount.
        dt: the tick [s].

    :meth:`update` returns F̂_z = (Λ⁻¹·τ_ext)_z [N] (module docstring): 0 in flight up to the model's
    error, the ground's push once the foot is on it (the leg pushes the ground down with as much).  The
    first tick after :meth:`reset` has no last momentum and returns 0.  Joint friction (the MJCF's
    0.01 N·m·s/rad) and the stops' reactions are not in the model: the detector ignores the load with the
    knee on a stop.  The C kernel (``envs/native/leg_ticks.c``) mirrors :meth:`update`.
    """

    def __init__(self, inertia: LegInertia, dt: float):
        self.inertia = inertia
        self.dt = float(dt)
        self.state = np.zeros(len(STATE_FIELDS))

    def bind_state(self, view: np.ndarray) -> None:
        """Keep the state in ``view`` (float64, :data:`STATE_FIELDS` long) from now on, e.g. a block of the C
        kernel's state array; the current state is copied into it once."""
        view[:] = self.state
        self.state = view

    def reset(self) -> None:
        """Forget the last momentum (the next tick returns 0)."""
        self.state[:] = 0.0

    def update(self, state, theta_H: float, theta_K: float, dtheta_H: float, dtheta_K: float,
               tau_hip: float, tau_knee: float) -> float:
        """F̂_z [N] over the tick that just ended, from the joint angles [rad] and rates [rad/s] at its end
        (``state``: their :class:`~vllsa_gym.vmc.FootState`) and the torques that acted over it, τ_hip and
        τ_knee (motors from their currents, plus the spring's estimate) [N·m]."""
        a1, a2, a3, a4, b1, b2, w_xx, w_xz, w_zz = self.inertia.values()
        shank = theta_H - theta_K
        c_s, s_s = math.cos(shank), math.sin(shank)
        w_s = dtheta_H - dtheta_K
        # V = ∂S/∂q (rows x, z) and U = W·V
        vx_h, vx_k = b1 * math.cos(theta_H) + b2 * c_s, -(b2 * c_s)
        vz_h, vz_k = b1 * math.sin(theta_H) + b2 * s_s, -(b2 * s_s)
        ux_h, ux_k = w_xx * vx_h + w_xz * vz_h, w_xx * vx_k + w_xz * vz_k
        uz_h, uz_k = w_xz * vx_h + w_zz * vz_h, w_xz * vx_k + w_zz * vz_k
        c_k = math.cos(theta_K)
        m11 = a1 + 2.0 * a3 * c_k - (vx_h * ux_h + vz_h * uz_h)
        m12 = -(a4 + a3 * c_k) - (vx_h * ux_k + vz_h * uz_k)
        m22 = a2 - (vx_k * ux_k + vz_k * uz_k)
        p_hip = m11 * dtheta_H + m12 * dtheta_K
        p_knee = m12 * dtheta_H + m22 * dtheta_K
        # β = ½·q̇ᵀ·∂M/∂q·q̇: Ṡ = V·q̇; ∂Ṡ/∂θ_H = (−Ṡ_z, Ṡ_x), ∂Ṡ/∂θ_K = b2·ψ̇·(sin ψ, −cos ψ)
        sx = vx_h * dtheta_H + vx_k * dtheta_K
        sz = vz_h * dtheta_H + vz_k * dtheta_K
        wx, wz = w_xx * sx + w_xz * sz, w_xz * sx + w_zz * sz
        beta_hip = wx * sz - wz * sx
        beta_knee = -(a3 * math.sin(theta_K) * dtheta_H * w_s) - b2 * w_s * (wx * s_s - wz * c_s)
        st = self.state
        p_hip_last, p_knee_last, primed = st.tolist()
        st[_P_HIP], st[_P_KNEE], st[_PRIMED] = p_hip, p_knee, 1.0
        if not primed:
            return 0.0
        r_hip = (p_hip - p_hip_last) / self.dt - beta_hip - tau_hip
        r_knee = (p_knee - p_knee_last) / self.dt - beta_knee - tau_knee
        # Λ = J_xzᵀ − Uᵀ, J_xz = [[j00, j01], [−j10, −j11]] (z = −h); F̂ = Λ⁻¹·τ_ext, its z row
        l00, l01 = state.j00 - ux_h, -state.j10 - uz_h
        l10, l11 = state.j01 - ux_k, -state.j11 - uz_k
        return (l00 * r_knee - l10 * r_hip) / (l00 * l11 - l01 * l10)
