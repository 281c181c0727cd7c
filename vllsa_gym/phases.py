"""Event-triggered hopping phase machine of Sec. IV-B (Fig. 5b), numpy only.

Phases, their VMC set-point, gains, contact assumption (F̂_c on/off, eq. 19
vs. 21) and the VS schedule's stiffness command:

============  ========  ========  =======  ==========  ==========================
phase         target    gains     contact  stiffness   leaves when
============  ========  ========  =======  ==========  ==========================
INITIAL       r_0       track     yes      high        :meth:`command_jump`
EXTENSION     r_e       track     yes      high        h ≥ h_e − reach_tol
RETRACTION    r_r (*)   track     no       low         h ≤ h_r + reach_tol, or
                                                       θ_K ≥ θ_K,max − margin
EXTEND_BACK   r_e       track     no       high        touchdown detected
LANDING       r_e (***) landing   yes      high        settled (|ḣ| small for a while); with
                                                       ``continuous_hops`` and hops left, once
                                                       crouched (h ≤ h_0 + stance_tol) → EXTENSION
STANCE        r_0       landing   yes      (**)        settled at r_0 → next hop,
                                                       terminal after n_hops (done once
                                                       held for ``stance_hold``)
============  ========  ========  =======  ==========  ==========================

(*) The paper's VS robot "waits for the change to low stiffness" before it
retracts (Sec. V, t_JL^VS ≈ t_JL^cHS + t_HS→LS).  ``update`` takes a
``stiffness_ready`` flag; until it has been true once in RETRACTION, or the
retraction bound has passed (the wait's limit, derived from the slider model:
``PhaseDetectorParams.retraction_timeout``), or the flight's apex has come
(predicted at the phase's entry from the rise ḣ, t_apex = ḣ/g: a tuck after the
apex no longer lifts the foot over anything), the target stays r_e (hold
extended).  The default True retracts at once.
(***) r_0 with ``continuous_hops``: every jump starts from the crouch, as the
first one from rest does (the paper's event-triggered cycle, docs/model.md).
(**) ``HopGainSet.stance_high_stiffness``.  EXTENSION, RETRACTION,
EXTEND_BACK and LANDING also leave for the next phase after a timeout (a
safety net, cause ``"timeout"``); INITIAL and STANCE wait indefinitely.

Everything is measured as the robot measures it: h and ḣ from the encoders
through the kinematics, θ_K the knee angle, and (touchdown) the drives' foot
force from the motor currents of their CAN feedback.

* Unreachable h_r.  With L_T = L_S = 0.35 m and θ_K ≤ 110° the shallowest foot
  depth is 0.70·cos 55° ≈ 0.40 m at d = 0, so the paper's h_r = 0.255/0.250 m
  cannot be reached; the VMC keeps pulling toward it and RETRACTION ends when
  the knee comes within ``knee_limit_margin`` of θ_K,max (cause
  ``"knee_limit"``), i.e. at full retraction.
* Touchdown detector (``PhaseDetectorParams.touchdown``).  In EXTEND_BACK the
  VMC pushes the foot toward h_e in the air.  The detector arms once the leg
  has started to re-extend (ḣ > 0: at the start of the phase the leg is still
  moving up from the retraction).  ``"current"`` (default): it then fires on
  the ground's force on the foot, F̂_z (the ``foot_load`` input: the drives'
  torques from their measured currents and the spring model, less what the
  leg's inertia needs for its measured motion,
  :class:`~vllsa_gym.leg_dynamics.FootLoadObserver`), of at least
  ``td_force_weights``·M_1·g, with the knee off both its stops (a stop's
  reaction is a load the observer cannot tell from the ground's).  In flight
  F̂_z is zero up to the inertia model's error.  ``"joints"`` (the
  detector before, from the encoders alone): compressed at least
  ``td_compression`` below h_e *and* shortening faster than ``td_speed``.
  Either needs the conditions for ``td_confirm_time`` in a row.  Thresholds
  and measurements: docs/model.md, "Touchdown from the motor current".
* Settled.  |ḣ| < ``settle_speed`` for ``settle_time`` in a row (in STANCE
  also |h − h_0| ≤ ``stance_tol``), after the compression has bottomed out and
  the rebound died.  The leg's length alone is measured, so a rebound's flight (in place, after
  the landing's re-extension toward h_e) can count as settled: the held final
  stance (``stance_hold``) then contains the re-landing.

Ticks: ``reset`` stamps tick 0; each ``update`` is the next tick (1, 2, ...);
``command_jump`` stamps the current tick.  Time in phase is
(tick − entry tick)·dt.  Events are :class:`PhaseEvent` tuples
(tick, phase, leg, cause), leg always 0; ``pop_events`` hands them over and clears the log.

The machine runs one leg (floats in, floats out, a few µs per tick); the C
kernel of the environments (``envs/native/leg_ticks.c``) mirrors
:meth:`HopPhaseMachine.update` for speed.  The stiffness command
``want_high_stiffness`` is only an output: a policy or a constant-stiffness
mode (dMD, cLS, cHS) simply ignores it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from vllsa_gym.params import LegParams
from vllsa_gym.vmc import HopGainSet, gain_set

_DEG = math.pi / 180.0  # rad per degree


class Phase(IntEnum):
    """Hopping phases of Sec. IV-B, in cycle order."""

    INITIAL = 0
    EXTENSION = 1
    RETRACTION = 2
    EXTEND_BACK = 3
    LANDING = 4
    STANCE = 5


PHASES = tuple(Phase)
"""Phase by integer value, without the enum's call overhead."""
_INITIAL, _EXTENSION, _RETRACTION, _EXTEND_BACK, _LANDING, _STANCE = (int(p) for p in Phase)


class PhaseEvent(NamedTuple):
    """One phase change: at ``tick`` leg ``leg`` entered ``phase`` because of ``cause``."""

    tick: int
    phase: Phase
    leg: int
    cause: str


_NEVER = 2**62  # deadline tick of a phase without timeout
STATE_FIELDS = ("tick", "phase", "start", "deadline", "hops", "td_n", "settle_n", "armed", "released",
                "release_by")
"""Slots of :attr:`HopPhaseMachine.state` (float64): ticks since the reset, the phase (int value), its entry
tick, the tick of its timeout, EXTENSIONs entered, touchdown and settle confirmations in a row, the flags
"touchdown detector armed" and "retraction released", and the tick by which RETRACTION releases the tuck
(the retraction bound or the flight's apex, whichever comes first).  The C kernel keeps the same slots."""
_TICK, _PHASE, _START, _DEADLINE, _HOPS, _TD_N, _SETTLE_N, _ARMED, _RELEASED, _RELEASE_BY = range(len(STATE_FIELDS))
TOUCHDOWN_DETECTORS = ("current", "joints")
"""Values of :attr:`PhaseDetectorParams.touchdown`: from the motor current and the joints (default), or from the
joints alone (the detector before)."""


@dataclass(frozen=True)
class PhaseDetectorParams:
    """Thresholds of the event detectors (docs/model.md gives each one's reason)."""

    touchdown: str = "current"
    """Touchdown detector: ``"current"`` (external load from the motor currents, and the joints) or ``"joints"``
    (compression and speed from the encoders only), see the module docstring."""

    reach_tol: float = 0.005
    """A target depth counts as reached within this distance [m]."""
    knee_limit_margin: float = 2 * _DEG
    """RETRACTION ends when θ_K ≥ θ_K,max − this [rad] (the knee stop)."""
    td_compression: float = 0.015
    """Touchdown (``"joints"``): compression h_e − h at least this [m]."""
    td_speed: float = 0.2
    """Touchdown (``"joints"``): shortening speed −ḣ at least this [m/s]."""
    td_confirm_time: float = 0.002
    """Touchdown: the conditions for this long in a row [s]."""
    td_force_weights: float = 2.0
    """Touchdown (``"current"``): the ground's force on the foot F̂_z at least this many times the robot's
    weight M_1·g [-] (2: 75 N; in free flight the estimate stays within ±5.4 N on both mounts with the gait on,
    over the first 2 ms of a contact above 490 N, docs/model.md)."""
    arm_speed: float = 0.0
    """Touchdown detector arms once ḣ exceeds this in EXTEND_BACK [m/s]."""
    stance_tol: float = 0.03
    """STANCE starts the next hop only with h within this of h_0 [m] (the VMC's landing
    gains leave a steady offset of a couple of centimetres under the leg's weight)."""
    settle_speed: float = 0.05
    """Settled: |ḣ| below this [m/s] ..."""
    settle_time: float = 0.05
    """... for this long in a row [s]."""
    extension_timeout: float = 0.5
    """Longest EXTENSION before RETRACTION anyway [s]."""
    retraction_timeout: float | None = None
    """The retraction bound: the longest RETRACTION waits for the slider before it tucks anyway [s]; None:
    derived from the slider model, (1 + ``retraction_margin``) × the modelled HS→LS switch at h_e
    (:func:`vllsa_gym.hop_controller.retraction_bound`)."""
    retraction_margin: float = 0.15
    """Margin of the derived retraction bound over the modelled switch time [-] (the slider model's largest
    per-deflection error against Fig. 4c is ±14 %)."""
    retraction_scale: float = 1.0
    """Factor on the derived retraction bound [-] (a sensitivity knob; 1 = as derived)."""
    until_apex: bool = True
    """The slider wait of RETRACTION ends at the flight's apex at the latest, t = ḣ/g from its entry (False: it
    waits for the slider up to the retraction bound alone, the rule before)."""
    tuck_timeout: float = 0.2
    """Longest tuck after the retraction is released [s]: RETRACTION times out at the bound plus this."""
    flight_timeout: float = 1.0
    """Longest EXTEND_BACK without a detected touchdown [s]."""
    landing_timeout: float = 1.5
    """Longest LANDING before STANCE anyway [s]."""
    stance_hold: float = 1.0
    """How long the last hop's STANCE is held before the machine is done [s] (the paper's stance after the
    hops, where Fig. 6i and 7d read the static power; 1 s outlasts the slowest modelled stiffness switch, the
    boom's 0.62 s at h_e, docs/model.md); 0: done on the stance's first tick."""

    def __post_init__(self):
        if self.touchdown not in TOUCHDOWN_DETECTORS:
            raise ValueError(f"PhaseDetectorParams.touchdown={self.touchdown!r} is invalid; valid: "
                             + " or ".join(repr(v) for v in TOUCHDOWN_DETECTORS))
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "touchdown" or (f.name == "retraction_timeout" and value is None):
                continue
            if f.name == "until_apex":
                if not isinstance(value, bool):
                    raise ValueError(f"PhaseDetectorParams.until_apex={value!r} is invalid; valid: True or False")
                continue
            valid = {"arm_speed": "a number > 0 (finite)",
                     "stance_hold": "a finite number >= 0"}.get(f.name, "a number > 0")
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"PhaseDetectorParams.{f.name}={value!r} is invalid; valid: {valid}")
            if f.name == "arm_speed":
                ok = math.isfinite(value)
            elif f.name == "stance_hold":
                ok = math.isfinite(value) and value >= 0
            else:
                ok = value > 0 and not math.isnan(value)  # timeouts may be math.inf
            if not ok:
                raise ValueError(f"PhaseDetectorParams.{f.name}={value!r} is invalid; valid: {valid}")


def vs_schedule(gains: HopGainSet) -> tuple[bool, ...]:
    """The paper's VS (bang-bang) schedule, the stiffness command by phase (indexed by the phase's integer value,
    True = high): low while the leg retracts (Sec. IV-B), high otherwise, and in STANCE
    ``gains.stance_high_stiffness`` (the boom's stance lowers it, Sec. V-B).  The one definition the phase
    machine's ``want_high_stiffness``, the bench's VS baseline and the robot runtime's VS policy all read."""
    high = {Phase.RETRACTION: False, Phase.STANCE: bool(gains.stance_high_stiffness)}
    return tuple(high.get(p, True) for p in Phase)


class HopPhaseMachine:
    """The hopping phase machine of one leg.

    Args:
        gains: a :class:`~vllsa_gym.vmc.HopGainSet` or its name ("in_place", "boom").
        dt: controller tick [s].
        n_hops: hops to perform after the jump command; STANCE is terminal after them (held for
            ``detector.stance_hold``, then :attr:`done`).
        detector: event thresholds, default :class:`PhaseDetectorParams`.
        leg: leg parameters (θ_K,max for the knee-limit event, M_1 for the touchdown load).
        retraction_bound: the derived bound on RETRACTION [s] where ``detector.retraction_timeout`` is None
            (:class:`~vllsa_gym.hop_controller.HopController` derives it from its slider model); None derives it
            for the default robot (:func:`vllsa_gym.hop_controller.retraction_bound`).

    After each :meth:`update`: ``phase``, ``time_in_phase``, ``r_d``, ``kp``,
    ``kd``, ``contact`` (feed these to :class:`~vllsa_gym.vmc.VirtualModelController`)
    and ``want_high_stiffness`` (the VS schedule's command).

    Example (one tick):
        >>> from vllsa_gym.vmc import VirtualModelController
        >>> vmc, machine = VirtualModelController(), HopPhaseMachine("in_place")
        >>> machine.command_jump()
        True
        >>> s = vmc.foot_state_single(0.87, 1.74, 0.0, 0.0)  # encoders [rad, rad/s]
        >>> machine.update(s.h, s.h_dot, 1.74).name
        'EXTENSION'
        >>> tau_hip, tau_knee = vmc.torques_single(s, machine.r_d, machine.kp, machine.kd, machine.contact, -2.0)
    """

    def __init__(self, gains: HopGainSet | str = "in_place", dt: float = 0.001,
                 n_hops: int = 1, detector: PhaseDetectorParams | None = None, leg: LegParams | None = None,
                 retraction_bound: float | None = None):
        self.gains = gain_set(gains) if isinstance(gains, str) else gains
        if not isinstance(self.gains, HopGainSet):
            raise ValueError(f"gains={gains!r} is invalid; valid: a HopGainSet or one of 'in_place', 'boom'")
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt={dt!r} s is invalid; valid: a finite tick > 0 s")
        if isinstance(n_hops, bool) or not isinstance(n_hops, (int, np.integer)) or n_hops < 1:
            raise ValueError(f"n_hops={n_hops!r} is invalid; valid: an integer >= 1")
        self.dt = float(dt)
        self.n_hops = int(n_hops)
        self.detector = det = detector if detector is not None else PhaseDetectorParams()
        if not isinstance(det, PhaseDetectorParams):
            raise ValueError(f"detector={detector!r} is invalid; valid: None or a PhaseDetectorParams")
        leg = leg if leg is not None else LegParams()
        g = self.gains
        # thresholds, precomputed once (public: the C kernel takes them as its configuration)
        self.h_e_reached = g.h_e - det.reach_tol
        self.h_r_reached = g.h_r + det.reach_tol
        self.knee_limit = leg.knee_range[1] - det.knee_limit_margin  # the stop as a flexion
        self.knee_clear = leg.knee_range[0] + det.knee_limit_margin  # "current": off the extension stop (flexion)
        self.n_td = max(1, math.ceil(det.td_confirm_time / self.dt - 1e-9))
        self.n_settle = max(1, math.ceil(det.settle_time / self.dt - 1e-9))
        self.n_hold = math.ceil(det.stance_hold / self.dt - 1e-9)  # ticks the last STANCE is held (0: none)
        self.td_depth = g.h_e - det.td_compression  # touchdown needs h <= this [m]
        self.td_rate = -det.td_speed  # ... and h_dot <= this [m/s]
        self.arm_rate = det.arm_speed
        self.td_current = det.touchdown == "current"
        self.td_load = det.td_force_weights * leg.M1 * leg.g  # "current": F̂_z >= this [N]
        self.settle_rate = det.settle_speed
        self.h_0_low, self.h_0_high = g.h_0 - det.stance_tol, g.h_0 + det.stance_tol
        self.apex_rate = 1.0 / (leg.g * self.dt) if det.until_apex else 0.0  # ticks per m/s of rise, 1/(g·dt)
        # per-phase outputs, indexed by Phase
        P = Phase
        targets = {P.INITIAL: g.r_0, P.EXTENSION: g.r_e, P.RETRACTION: g.r_r, P.EXTEND_BACK: g.r_e,
                   P.LANDING: g.r_0 if g.continuous_hops else g.r_e, P.STANCE: g.r_0}
        gain_of = {P.INITIAL: g.track, P.EXTENSION: g.track, P.RETRACTION: g.track, P.EXTEND_BACK: g.track,
                   P.LANDING: g.landing, P.STANCE: g.landing}
        contact = {P.INITIAL: True, P.EXTENSION: True, P.RETRACTION: False, P.EXTEND_BACK: False,
                   P.LANDING: True, P.STANCE: True}
        # per-phase tables, indexed by the phase's integer value
        self.target_t = tuple(tuple(map(float, targets[p])) for p in P)
        self.kp_t = tuple(gain_of[p].kp for p in P)
        self.kd_t = tuple(gain_of[p].kd for p in P)
        self.contact_t = tuple(contact[p] for p in P)
        self.high_t = vs_schedule(g)
        if det.retraction_timeout is not None:
            self.retraction_timeout = det.retraction_timeout
        else:
            if retraction_bound is None:
                from vllsa_gym.hop_controller import retraction_bound as derive  # the controller's module imports this one
                retraction_bound = derive(self.gains, det)
            self.retraction_timeout = float(retraction_bound)
        """The bound on RETRACTION [s]: the detector's explicit one, or the derived one."""
        self.wait_ticks = (_NEVER if math.isinf(self.retraction_timeout)
                           else max(1, math.ceil(self.retraction_timeout / self.dt - 1e-9)))
        """Ticks RETRACTION waits for the slider at most (the retraction bound)."""
        timeouts = (math.inf, det.extension_timeout, self.retraction_timeout + det.tuck_timeout, det.flight_timeout,
                    det.landing_timeout, math.inf)
        self.timeout_ticks = tuple(_NEVER if math.isinf(t) else max(1, math.ceil(t / self.dt - 1e-9))
                                    for t in timeouts)  # ticks in phase before its timeout
        self.state = np.zeros(len(STATE_FIELDS))
        self.reset()

    # -- lifecycle ----------------------------------------------------------
    def bind_state(self, view: np.ndarray) -> None:
        """Keep the state in ``view`` (float64, :data:`STATE_FIELDS` long) from now on, e.g. a block of
        the C kernel's state array; the current state is copied into it once."""
        view[:] = self.state
        self.state = view

    def reset(self) -> None:
        """Back in INITIAL: the tick count restarts at 0, the event log holds the reset's event only."""
        self.state[:] = 0.0
        self.state[_DEADLINE] = _NEVER
        self.events: list[PhaseEvent] = [PhaseEvent(0, PHASES[_INITIAL], 0, "reset")]

    def command_jump(self) -> bool:
        """Start the hop(s): INITIAL enters EXTENSION; returns whether it started (any other phase
        ignores the command)."""
        if self.state[_PHASE] != _INITIAL:
            return False
        self._enter(_EXTENSION, "jump_command", self.state[_TICK])
        return True

    def pop_events(self) -> list[PhaseEvent]:
        """Return the events logged so far and clear the log."""
        events, self.events = self.events, []
        return events

    # -- outputs ------------------------------------------------------------
    @property
    def tick(self) -> int:
        """Ticks since the reset."""
        return int(self.state[_TICK])

    @property
    def phase(self) -> Phase:
        """Current :class:`Phase`."""
        return PHASES[int(self.state[_PHASE])]

    @property
    def time_in_phase(self) -> float:
        """Time since the current phase was entered [s]."""
        tick, _, start = self.state[:3].tolist()
        return (tick - start) * self.dt

    @property
    def hops_started(self) -> int:
        """Number of EXTENSION phases entered since the last reset."""
        return int(self.state[_HOPS])

    @property
    def done(self) -> bool:
        """True once the last hop's STANCE has been held for ``detector.stance_hold``."""
        st = self.state
        return st[_PHASE] == _STANCE and st[_HOPS] >= self.n_hops and st[_TICK] - st[_START] >= self.n_hold

    @property
    def r_d(self):
        """VMC target (d, h) [m] (the extension's while RETRACTION waits for the ready flag)."""
        p = int(self.state[_PHASE])
        hold = p == _RETRACTION and not self.state[_RELEASED]
        return self.target_t[_EXTENSION if hold else p]

    @property
    def kp(self):
        """diag(K_p) [N/m] of the phase's gain set."""
        return self.kp_t[int(self.state[_PHASE])]

    @property
    def kd(self):
        """diag(K_d) [N·s/m] of the phase's gain set."""
        return self.kd_t[int(self.state[_PHASE])]

    @property
    def contact(self) -> bool:
        """Whether the phase assumes ground contact (apply F̂_c in the VMC)."""
        return self.contact_t[int(self.state[_PHASE])]

    @property
    def want_high_stiffness(self) -> bool:
        """The VS (bang-bang) schedule's stiffness command: True = high, False = low."""
        return self.high_t[int(self.state[_PHASE])]

    # -- the tick -----------------------------------------------------------
    def update(self, h: float, h_dot: float, theta_K: float, stiffness_ready: bool = True,
               foot_load: float = 0.0) -> Phase:
        """Advance one tick with the measured foot depth h [m], its rate ḣ [m/s]
        and the knee angle θ_K [rad]; returns the (new) phase.

        ``stiffness_ready``: the slider has reached the commanded stiffness
        (releases the retraction, see the module docstring).  ``foot_load``: F̂_z [N], the ground's force
        on the foot (up) over the last tick, from the drives' measured currents and the joints
        (:class:`~vllsa_gym.leg_dynamics.FootLoadObserver`); the ``"current"`` touchdown detector needs it.

        Raises:
            ValueError: on a non-finite input.
        """
        if not math.isfinite(h + h_dot + theta_K + foot_load):
            raise _non_finite(h=h, h_dot=h_dot, theta_K=theta_K, foot_load=foot_load)
        st = self.state
        tick, p, start, deadline, hops, td_n, settle_n, armed, released, release_by = st.tolist()
        tick += 1.0
        st[_TICK] = tick
        p = int(p)
        new = -1
        td = quiet = False
        if p == _EXTENSION:
            if h >= self.h_e_reached:
                new, cause = _RETRACTION, "h_e_reached"
        elif p == _RETRACTION:
            if (stiffness_ready or tick >= release_by) and not released:  # ready, or the bound or the apex
                st[_RELEASED] = released = 1.0
            if released:
                if h <= self.h_r_reached:
                    new, cause = _EXTEND_BACK, "h_r_reached"
                elif theta_K >= self.knee_limit:
                    new, cause = _EXTEND_BACK, "knee_limit"
        elif p == _EXTEND_BACK:
            if h_dot > self.arm_rate and not armed:
                st[_ARMED] = armed = 1.0
            if self.td_current:  # an external load (the ground), the knee off its stops
                td = armed and self.knee_clear <= theta_K < self.knee_limit and foot_load >= self.td_load
            else:  # compressed and shortening (joints only)
                td = armed and h <= self.td_depth and h_dot <= self.td_rate
        elif p == _LANDING:
            quiet = abs(h_dot) < self.settle_rate
            if self.gains.continuous_hops and hops < self.n_hops and h <= self.h_0_high:
                new, cause = _EXTENSION, "crouched"  # the next jump, from the crouch as from rest
        elif p == _STANCE and hops < self.n_hops:
            quiet = abs(h_dot) < self.settle_rate and self.h_0_low <= h <= self.h_0_high
        td_n = td_n + 1.0 if td else 0.0
        settle_n = settle_n + 1.0 if quiet else 0.0
        st[_TD_N] = td_n
        st[_SETTLE_N] = settle_n
        if new < 0:
            if td_n >= self.n_td:
                new, cause = _LANDING, "touchdown"
            elif settle_n >= self.n_settle:
                new, cause = (_STANCE, "settled") if p == _LANDING else (_EXTENSION, "next_hop")
            elif tick >= deadline:
                new, cause = p + 1, "timeout"
        if new >= 0:
            self._enter(new, cause, tick)
            if new == _RETRACTION:  # the wait ends at the bound or at the flight's apex, t = ḣ/g
                if self.apex_rate > 0.0:
                    apex = math.ceil(h_dot * self.apex_rate - 1e-9) if h_dot > 0.0 else 1
                    st[_RELEASE_BY] = tick + min(self.wait_ticks, max(1, apex))
                else:
                    st[_RELEASE_BY] = tick + self.wait_ticks
            return PHASES[new]
        return PHASES[p]

    # -- transitions --------------------------------------------------------
    def _enter(self, phase: int, cause: str, tick: float) -> None:
        st = self.state
        hops = st[_HOPS] + 1.0 if phase == _EXTENSION else st[_HOPS]
        # the counters and flags restart; the ready flag of the entering tick predates this phase's command
        st[_PHASE:_RELEASE_BY] = (phase, tick, tick + self.timeout_ticks[phase], hops, 0.0, 0.0, 0.0, 0.0)
        self.events.append(PhaseEvent(int(tick), PHASES[phase], 0, cause))


def _non_finite(**named) -> ValueError:
    for name, value in named.items():
        if not np.all(np.isfinite(np.asarray(value, dtype=float))):
            return ValueError(f"phase machine input {name}={value!r} is not finite; valid: finite numbers")
    return ValueError("phase machine inputs overflow; valid: finite numbers")
