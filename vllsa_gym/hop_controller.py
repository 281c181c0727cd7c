"""The leg's controller, one tick at a time: sensors in, motor torques out.

The same object runs in the simulator (:mod:`vllsa_gym.envs`) and on the robot
(:mod:`vllsa_gym.deploy`).  Per tick (1 ms):

1. r = (d, h), ṙ from the joint encoders (kinematics, eq. 17);
2. the VLLSA's knee torque is estimated open-loop from the measured knee angle
   and slider position with the actuator model, eq. 1 (as the paper does);
3. the ground's force on the foot, F̂_z, from the drives' torques (the measured motor
   currents, k_t·I, and τ̂_knee) less what the leg's own inertia needs for its measured
   motion (:class:`~vllsa_gym.leg_dynamics.FootLoadObserver`, the touchdown detector's load);
4. the phase machine of Sec. IV-B advances on h, ḣ, θ_K and F̂_z;
5. VMC gives τ_J and the motor torques τ_M = τ_J − [0, τ_knee] (eq. 19-22).

The stiffness is not decided here: the phase machine's bang-bang schedule is
offered as :attr:`HopController.scheduled_high` and the caller (a policy, a
constant mode, or the VS baseline) chooses the slider target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

from vllsa_gym.actuator import VLLSA, torque_unchecked
from vllsa_gym.leg_dynamics import FootLoadObserver, leg_inertia
from vllsa_gym.params import RobotParams
from vllsa_gym.phases import HopPhaseMachine, Phase, PhaseDetectorParams
from vllsa_gym.slider import switching_run
from vllsa_gym.vmc import HopGainSet, VirtualModelController, gain_set


@dataclass(frozen=True)
class StiffnessSettings:
    """The two stiffness levels of an experiment, K(0, x) [N·m/rad] (Fig. 6/7 captions)."""

    low: float
    """Low stiffness (leg retraction) [N·m/rad]."""
    high: float
    """High stiffness (take-off and landing) [N·m/rad]."""


STIFFNESS_SETTINGS = {
    "in_place": StiffnessSettings(low=11.0, high=24.0),
    "boom": StiffnessSettings(low=11.0, high=65.0),
}
"""Stiffness levels per gain set name."""

MOUNT_OF_GAINS = {"in_place": "inplace", "boom": "boom"}
"""The mount each gain set's experiment runs on (:data:`vllsa_gym.leg_dynamics.MOUNTS`): the rail in place, the boom."""


def extension_deflection(gains: HopGainSet, params: RobotParams) -> float:
    """q_e [rad], the spring's deflection with the foot at the extension target r_e = (d_e, h_e): the knee
    flexion of |r_e| (L_T² + L_S² + 2·L_T·L_S·cos θ = |r_e|²) less θ0 + c, over i, clamped to [0, q_max]."""
    leg, spring = params.leg, params.spring
    reach2 = gains.d_e * gains.d_e + gains.h_e * gains.h_e
    flexion = math.acos((reach2 - leg.L_T**2 - leg.L_S**2) / (2.0 * leg.L_T * leg.L_S))
    return min(max((flexion - leg.flexion(spring.theta0)) / spring.i, 0.0), spring.q_max)


def stiffness_positions(gains: HopGainSet, params: RobotParams) -> tuple[float, float]:
    """(x_low, x_high) [m], the slider positions of a gain set's low and high stiffness
    (:data:`STIFFNESS_SETTINGS`, Fig. 6/7 captions) on ``params``' spring."""
    settings, actuator = STIFFNESS_SETTINGS[gains.name], VLLSA(params.spring)
    return actuator.slider_position_for(settings.low), actuator.slider_position_for(settings.high)


@lru_cache(maxsize=64)  # a switching run per parameter set, not per env
def hs_ls_switch_time(gains: HopGainSet, params: RobotParams) -> float:
    """The slider model's HS→LS switch time [s] of a gain set's stiffness settings (high → low, Fig. 6/7
    captions) at the extension's deflection q_e (:func:`extension_deflection`): what the VS leg waits for
    in the air (``inf`` if the drive stalls)."""
    x_low, x_high = stiffness_positions(gains, params)
    time, _ = switching_run(params.spring, params.slider, x_high, x_low, extension_deflection(gains, params))
    return float(time)


def retraction_bound(gains: HopGainSet, detector: PhaseDetectorParams | None = None,
                     params: RobotParams | None = None) -> float:
    """The derived bound on RETRACTION [s]: (1 + margin)·t_HS→LS(q_e)·scale, with the margin and scale of
    ``detector`` (:class:`~vllsa_gym.phases.PhaseDetectorParams`) and the switch time of
    :func:`hs_ls_switch_time` (docs/model.md, "The retraction bound")."""
    detector = detector if detector is not None else PhaseDetectorParams()
    params = params if params is not None else RobotParams()
    return (1.0 + detector.retraction_margin) * hs_ls_switch_time(gains, params) * detector.retraction_scale


@dataclass
class TickOutput:
    """What one controller tick produced."""

    tau_hip: float
    """Hip motor torque command [N·m] (saturated)."""
    tau_knee: float
    """Knee motor torque command [N·m] (saturated), τ_J,knee − τ_VLLSA."""
    tau_vllsa: float
    """The VLLSA's estimated torque at the knee [N·m] (0 when disconnected)."""
    d: float
    """Foot forward offset d [m]."""
    h: float
    """Foot depth below the hip h [m]."""


class HopController:
    """VMC + phase machine + open-loop VLLSA model for one leg (float path, a few µs a tick).

    Args:
        gains: a :class:`HopGainSet` or its name (``"in_place"``, ``"boom"``).
        params: the robot's parameters.
        n_hops: hops before the machine stays in its final stance.
        vllsa_connected: False for the paper's dMD mode (spring off the knee).
        dt: control period [s].
        detector: the phase machine's thresholds and timeouts; default :class:`PhaseDetectorParams`.

    The foot-load observer's leg inertia is that of the gain set's mount (:data:`MOUNT_OF_GAINS`).
    """

    def __init__(self, gains: HopGainSet | str = "in_place", params: RobotParams | None = None, n_hops: int = 1,
                 vllsa_connected: bool = True, dt: float = 1e-3, detector: PhaseDetectorParams | None = None):
        self.gains = gain_set(gains) if isinstance(gains, str) else gains
        self.params = params if params is not None else RobotParams()
        self.vllsa_connected = bool(vllsa_connected)
        self.vmc = VirtualModelController(self.params.leg, self.params.hip_motor, self.params.knee_motor)
        detector = detector if detector is not None else PhaseDetectorParams()
        bound = retraction_bound(self.gains, detector, self.params) if detector.retraction_timeout is None else None
        self.machine = HopPhaseMachine(self.gains, dt=dt, n_hops=n_hops, detector=detector, leg=self.params.leg,
                                       retraction_bound=bound)
        self.k_t_hip, self.k_t_knee = self.params.hip_motor.k_t, self.params.knee_motor.k_t
        """The drives' torque constants [N·m/A] that turn measured currents into torques (the foot load)."""
        self.observer = FootLoadObserver(leg_inertia(MOUNT_OF_GAINS[self.gains.name]), dt)
        """The ground's force on the foot from the currents and the joints (the touchdown detector's load)."""
        self.actuator = VLLSA(self.params.spring)
        self.x_low, self.x_high = stiffness_positions(self.gains, self.params)
        spring = self.params.spring
        self.theta0, self.ratio, self.q_max = self.params.leg.flexion(spring.theta0), spring.i, spring.q_max
        """The nominal spring's knee geometry the torque estimate uses: θ0 as a flexion [rad] (θ0 + c, the knee
        reading of :class:`~vllsa_gym.params.LegParams`), i [-], q_max [rad]."""

    def reset(self) -> None:
        """Back to the initial stance, events cleared, the foot-load observer without a last tick."""
        self.machine.reset()
        self.observer.reset()

    def command_jump(self) -> None:
        """The operator's jump command (INITIAL → EXTENSION)."""
        self.machine.command_jump()

    @property
    def phase(self) -> Phase:
        """Current phase."""
        return Phase(int(self.machine.phase))

    @property
    def scheduled_high(self) -> bool:
        """The paper's VS schedule: True for high stiffness in the current phase."""
        return bool(self.machine.want_high_stiffness)

    def vllsa_knee_torque(self, theta_K: float, slider_x: float) -> float:
        """τ_knee = τ(q, x)/i with q = (θ_K − θ0)/i clamped to the spring's range [N·m]."""
        if not self.vllsa_connected:
            return 0.0
        q = min(max((theta_K - self.theta0) / self.ratio, 0.0), self.q_max)
        return float(torque_unchecked(self.params.spring, q, slider_x)) / self.ratio

    def tick(self, theta_H: float, theta_K: float, dtheta_H: float, dtheta_K: float, slider_x: float,
             stiffness_ready: bool = True, target_offset: tuple[float, float] = (0.0, 0.0),
             current_hip: float = 0.0, current_knee: float = 0.0) -> TickOutput:
        """One control tick from the encoders [rad, rad/s], the slider position [m] and the motor currents [A].

        Args:
            stiffness_ready: the slider has reached its commanded position; the
                machine holds the extension until then before retracting (the
                paper's VS robot waits for the switch to low stiffness).
            target_offset: (Δd, Δh) added to the phase's VMC target [m] (a policy's residuals).
            current_hip, current_knee: the drives' measured phase currents [A] (CAN feedback), for the
                touchdown detector's load (:attr:`observer`).
        """
        state = self.vmc.foot_state_single(theta_H, theta_K, dtheta_H, dtheta_K)
        m = self.machine
        tau_vllsa = self.vllsa_knee_torque(theta_K, slider_x)
        load = self.observer.update(state, theta_H, theta_K, dtheta_H, dtheta_K, self.k_t_hip * current_hip,
                                    self.k_t_knee * current_knee + tau_vllsa)
        m.update(state.h, state.h_dot, theta_K, stiffness_ready, load)
        r_d = m.r_d
        off_d, off_h = target_offset
        if off_d or off_h:
            r_d = (r_d[0] + off_d, r_d[1] + off_h)
        tau_hip, tau_knee = self.vmc.torques_single(state, r_d, m.kp, m.kd, bool(m.contact), tau_vllsa)
        return TickOutput(tau_hip, tau_knee, tau_vllsa, state.d, state.h)

