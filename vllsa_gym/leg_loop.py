"""One hop experiment's control loop around the controller, tick by tick (numpy only).

The environments (:class:`vllsa_gym.envs.hop_env.LegHopEnv`) and the robot
runtime (:class:`vllsa_gym.deploy.runtime.DeployRuntime`) both run their ticks
through one :class:`LegLoop`; the C kernel (``envs/native/leg_ticks.c``)
mirrors it.  Around :class:`~vllsa_gym.hop_controller.HopController` it holds:

* the schedule: ``settle_ticks`` of stance after :meth:`LegLoop.reset`, then the
  jump command (:attr:`LegLoop.jump_due`), then a policy decision every
  ``decimation`` ticks from the jump on (:attr:`LegLoop.decision_due`,
  :meth:`LegLoop.ticks_to_decision`);
* the policy's current decision (:class:`~vllsa_gym.actions.Targets`): the
  slider target [m] and the VMC target offsets of each phase;
* the retraction's ready rule.  The leg retracts once the policy has decided
  the retraction stiffness and the slider has got there:
  ``ready = decided and |x − x_target| ≤ tolerance``, where ``decided`` is
  withdrawn when RETRACTION is entered and given back by the next decision.
  (The paper's VS robot, Sec. V: "in the air, the robot waits for the change to
  low stiffness to ease the leg retraction".  A target decided before h_e was
  reached is the extension's stiffness, not the retraction's; see docs/model.md.)
* the gait (optional, :class:`~vllsa_gym.forward_gait.ForwardGait`, the boom's): its (Δd, Δh) on the
  set-point of the phase the tick starts in (added to the decision's, as the decision's offsets are), and the
  phase events it plans on, with the foot state the controller measured at that tick;
* the bookkeeping: the tick count since the reset, the phase events as
  (tick, phase name), and per hop the foot's highest point in EXTENSION,
  RETRACTION and EXTEND_BACK (where the caller knows the foot height: the
  simulator does, the robot does not), paid out as the hop's lift when it lands.

Per tick the caller does::

    if loop.jump_due: loop.command_jump()
    if loop.decision_due: loop.decide(targets_of(policy(observation)))
    out = loop.control(theta_H, theta_K, dtheta_H, dtheta_K, slider_x, current_hip, current_knee)  # [N·m]
    ... send out.tau_hip, out.tau_knee and loop.slider_target to the leg ...
    lift = loop.finish_tick(foot_height)   # after the plant moved; [m] when a hop landed
"""

from __future__ import annotations

import numpy as np

from vllsa_gym.actions import Targets, phase_offset
from vllsa_gym.forward_gait import ForwardGait
from vllsa_gym.hop_controller import HopController, TickOutput
from vllsa_gym.phases import Phase

FLIGHT_PHASES = (Phase.EXTENSION, Phase.RETRACTION, Phase.EXTEND_BACK)
"""Phases in which the foot's highest point counts toward the hop's lift."""
STATE_FIELDS = ("tick", "decided", "slider_target", "dh_extend", "dh_retract", "dd", "hop_peak")
"""Slots of :attr:`LegLoop.state` (float64): ticks since the reset, the decision flag (0/1), the decision's
slider target [m] and VMC offsets Δh_e, Δh_r, Δd [m], the running hop's highest foot point [m].  The C
kernel keeps the same slots."""
_TICK, _DECIDED, _TARGET, _DH_EXTEND, _DH_RETRACT, _DD, _HOP_PEAK = range(len(STATE_FIELDS))


class LegLoop:
    """The per-tick glue of one hop experiment (see the module docstring).

    Args:
        controller: the controller it drives (VMC + phase machine).
        tolerance: the slider counts as at its target within this distance [m] (the ready rule).
        decimation: control ticks per policy decision (≥ 1).
        settle_ticks: stance ticks after the reset before the jump command (≥ 0).
        gait: the forward gait that places the foot (None: the phase machine's set-points only).
    """

    def __init__(self, controller: HopController, tolerance: float, decimation: int = 1, settle_ticks: int = 0,
                 gait: ForwardGait | None = None):
        if isinstance(decimation, bool) or not isinstance(decimation, int) or decimation < 1:
            raise ValueError(f"decimation={decimation!r} is not valid; valid: an integer >= 1")
        if isinstance(settle_ticks, bool) or not isinstance(settle_ticks, int) or settle_ticks < 0:
            raise ValueError(f"settle_ticks={settle_ticks!r} is not valid; valid: an integer >= 0")
        self.controller = controller
        self.tolerance = float(tolerance)
        self.decimation = decimation
        self.settle_ticks = settle_ticks
        self.gait = gait
        self.state = np.zeros(len(STATE_FIELDS))
        self.reset(controller.x_high)

    def bind_state(self, view: np.ndarray) -> None:
        """Keep the state in ``view`` (float64, :data:`STATE_FIELDS` long) from now on, e.g. a block of
        the C kernel's state array; the current state is copied into it once."""
        view[:] = self.state
        self.state = view

    def reset(self, slider_target: float) -> None:
        """A new experiment: the controller back in its initial stance, the slider target [m] as the
        standing decision (decided), tick 0, no jump yet, events and lifts cleared."""
        self.controller.reset()
        if self.gait is not None:
            self.gait.reset()
        self.state[:] = 0.0
        self.state[_DECIDED] = 1.0
        self.state[_TARGET] = slider_target
        self.jump_tick: int | None = None
        self.hop_lifts: list[float] = []
        self.events: list[tuple[int, str]] = []

    @property
    def tick(self) -> int:
        """Control ticks since the reset."""
        return int(self.state[_TICK])

    @property
    def decided(self) -> bool:
        """Whether the policy has decided since RETRACTION was last entered (the ready rule)."""
        return bool(self.state[_DECIDED])

    @property
    def targets(self) -> Targets:
        """The current decision."""
        _, _, x, dh_extend, dh_retract, dd, _ = self.state.tolist()
        return Targets(x, dh_extend, dh_retract, dd)

    @property
    def slider_target(self) -> float:
        """The slider position of the current decision [m]."""
        return float(self.state[_TARGET])

    @property
    def hop_peak(self) -> float:
        """The running hop's highest foot point so far [m] (0 before its EXTENSION)."""
        return float(self.state[_HOP_PEAK])

    # -- the schedule -------------------------------------------------------
    @property
    def jump_due(self) -> bool:
        """True at the first tick after the settling (the jump command is given at this tick)."""
        return self.jump_tick is None and self.tick >= self.settle_ticks

    def command_jump(self) -> None:
        """The jump command (INITIAL → EXTENSION); the decision schedule starts at this tick."""
        self.controller.command_jump()
        self.jump_tick = self.tick
        if self.gait is not None:
            self.gait.on_jump(self.jump_tick)

    @property
    def decision_due(self) -> bool:
        """True at the ticks the policy decides: the jump's tick and every ``decimation`` ticks after it."""
        return self.jump_tick is not None and (self.tick - self.jump_tick) % self.decimation == 0

    def ticks_to_decision(self) -> int:
        """Control ticks from now to the next decision tick (``decimation`` at a decision tick)."""
        return self.decimation - (self.tick - (self.jump_tick or 0)) % self.decimation

    def decide(self, targets: Targets) -> None:
        """The policy's decision: slider target and VMC offsets from now on; releases a waiting retraction
        once the slider is there."""
        self.state[_DECIDED:_HOP_PEAK] = (1.0, targets.slider_target, targets.dh_extend, targets.dh_retract,
                                          targets.dd)

    # -- one tick -----------------------------------------------------------
    def ready(self, slider_x: float) -> bool:
        """The retraction's ready rule at the measured slider position [m] (see the module docstring)."""
        decided, target = self.state[_DECIDED:_DH_EXTEND].tolist()
        return decided != 0.0 and abs(slider_x - target) <= self.tolerance

    def control(self, theta_H: float, theta_K: float, dtheta_H: float, dtheta_K: float,
                slider_x: float, current_hip: float = 0.0, current_knee: float = 0.0) -> TickOutput:
        """The controller's tick on the measured joints [rad, rad/s], slider [m] and motor currents [A] (the
        touchdown detector's load), with the decision's target offset of the current phase (plus the gait's)
        and the ready rule; returns the torques.  A phase change of this tick goes to the gait with the foot
        state the controller measured."""
        ctl = self.controller
        tick, _, _, dh_extend, dh_retract, dd, _ = self.state.tolist()
        machine, gait = ctl.machine, self.gait
        phase = machine.phase
        off_d, off_h = phase_offset(phase, dd, dh_extend, dh_retract)
        if gait is None:
            return ctl.tick(theta_H, theta_K, dtheta_H, dtheta_K, slider_x, self.ready(slider_x), (off_d, off_h),
                            current_hip, current_knee)
        gait_d, gait_h = gait.offsets(phase, tick)
        off_d, off_h = off_d + gait_d, off_h + gait_h
        ready = self.ready(slider_x) or gait.retracts_at_once()
        out = ctl.tick(theta_H, theta_K, dtheta_H, dtheta_K, slider_x, ready, (off_d, off_h),
                       current_hip, current_knee)
        entered = machine.phase
        if entered != phase:
            s = ctl.vmc.foot_state_single(theta_H, theta_K, dtheta_H, dtheta_K)
            gait.on_phase(entered, tick, s.d, s.h, s.d_dot, s.h_dot)
        return out

    def finish_tick(self, foot_height: float | None = None) -> float | None:
        """After the leg moved: count the tick, log the phase events, keep the hop's highest foot point
        (``foot_height`` [m] above the floor, None where unknown); returns the hop's lift [m] when it
        landed in this tick, else None."""
        st = self.state
        tick = int(st[_TICK]) + 1
        st[_TICK] = tick
        ctl = self.controller
        landed = None
        for event in ctl.machine.pop_events():
            self.events.append((tick, event.phase.name))
            if event.phase == Phase.RETRACTION:
                st[_DECIDED] = 0.0  # the retraction waits for the next decision
            elif event.phase == Phase.LANDING:
                landed = float(st[_HOP_PEAK])
                self.hop_lifts.append(landed)
                st[_HOP_PEAK] = 0.0
        if foot_height is not None and ctl.phase in FLIGHT_PHASES and foot_height > st[_HOP_PEAK]:
            st[_HOP_PEAK] = foot_height  # max(peak, foot) as Python's max picks
        return landed


__all__ = ["FLIGHT_PHASES", "STATE_FIELDS", "LegLoop"]
