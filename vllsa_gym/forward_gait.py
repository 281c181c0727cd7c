"""The boom's forward gait: every hop from the crouch, the stance's no-slip paths, the obstacle hop (numpy only).

The paper (Sec. V-B) accelerates for two hops and retracts over the obstacle in
the third, with Fig. 7's set-points, but gives no foot placement.  This module
adds one, the same for every actuation mode, as target offsets (Δd, Δh) [m] on the
VMC's set-point (:class:`ForwardGait`, run by :class:`~vllsa_gym.leg_loop.LegLoop`,
so the environments and the robot runtime get the same gait; the C kernel
``envs/native/leg_ticks.c`` mirrors it).  The gains, the set-points and the phase
machine are Fig. 7's; with the boom's continuous hops every stance is a
compression to the crouch r_0 (LANDING) and a jump from it (EXTENSION), as the
first jump from rest is (:class:`~vllsa_gym.vmc.HopGainSet`, ``continuous_hops``).
Everything it uses is what the robot measures: the joint encoders through the
kinematics (d, h, ḣ) and the phase events (touchdown = LANDING entered, crouched
= EXTENSION entered after a touchdown, lift-off = RETRACTION entered).

Frames (SI): the controller's d is the foot's offset from the hip along the leg's
x axis, which points to the knee's side; the gait works along the direction of
travel, d_travel = s·d with s = :attr:`Course.travel` (−1: the knee trails, the
boom's mount; +1: it leads).  x is the hip's run along the arc, g gravity.

Rules (docs/model.md, "Forward gait (boom)", gives the reasons and the measurements):

* **Compression** (LANDING after a touchdown): d follows the no-slip path at the
  incoming speed, d = d_td − v_in·t (the foot stays where it landed while the hip
  goes on), held inside the reach (:func:`reach`).
* **Push** (EXTENSION): the no-slip path at the planned speed v*, d = d_c − v*·t
  from the crouch's measured d_c (the first push, from rest, from d_0 at
  :data:`FIRST_SPEED`), held inside the reach.
* **Speed and position**: v̂ = the push's sweep / its duration (the speed the hip
  leaves the ground with); x̂ = the compressions' and pushes' sweeps plus each
  flight's v̂·T_fl.
* **Placement** (EXTEND_BACK, before a touchdown): d_td = d_0 + v̂·T_c, T_c the last
  compression's duration (the last push's before any): the compression then ends
  with the foot under the hip, at r_0; within the reach and, while the hip is
  predicted to land before the obstacle, short of its near face.
* **The obstacle hop** (the ``obstacle_hop``-th, the boom's third): v* is chosen at
  each lift-off before it so that its apex is over the middle of the retracted
  leg's window (:func:`leg_window`, :func:`plan_speed`); in its flight the leg
  retracts at once, without waiting for the slider, holds the tuck r_r while the
  predicted retracted foot is short of the far face and the hip rising or above
  the clear height, then extends to land.  After it v* = 0.
* **The final stance** (STANCE, after the last hop has settled): the foot is held
  where the landing left it (its measured d at the stance's entry, within the
  reach), so the held stance starts without a step in the set-point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from vllsa_gym.params import LegParams
from vllsa_gym.phases import Phase
from vllsa_gym.vmc import HopGainSet

GAITS = ("forward",)
"""Valid names of a gait (``gait=`` of the boom env; None: Fig. 7's fixed set-points only)."""
STATE_FIELDS = ("lift_offs", "stance_start", "in_stance", "d_td", "push_start", "d_push", "t_c", "v_in", "v_hat",
                "v_star", "d_place", "x_hat", "lo_tick", "z0", "vz")
"""Slots of :attr:`ForwardGait.state` (float64), lengths along the travel [m]: lift-offs so far, the tick the
current (or last) stance began, 1 while a stance runs, the foot's d at its touchdown, the tick its push began
and the foot's d then, the last compression's duration [s], the speed the compression runs at, the
hip's speed over the last push, the speed the next push aims for [m/s], the next touchdown's placement, the
hip's estimated run along the arc at the last event, the last lift-off's tick, and the hip's height [m] and
rising speed [m/s] at it.  The C kernel keeps the same slots."""
(_LIFT_OFFS, _STANCE_START, _IN_STANCE, _D_TD, _PUSH_START, _D_PUSH, _T_C, _V_IN, _V_HAT, _V_STAR, _D_PLACE,
 _X_HAT, _LO_TICK, _Z0, _VZ) = range(len(STATE_FIELDS))

FIRST_SPEED = 0.5
"""The first push's no-slip speed, from rest [m/s].  Not derived: before the first hop the robot has measured
no stance or flight to plan with, and "accelerate for the first two steps" (Sec. IV-B) asks only that it be
below the obstacle hop's; docs/model.md gives how the boom's results move with it."""
THIGH_RADIUS = 0.03
"""The thigh's collision capsule radius [m] (vllsa_leg.xml, ``thigh_collision``): the knee's extent."""
KNEE_SIDES = ("trailing", "leading")
"""Which side of the hip the knee bends toward, against the direction of travel (``knee_side=`` of the boom)."""


@dataclass(frozen=True)
class Course:
    """What the gait knows of the track and of how the leg is mounted, as the robot's operator knows it (SI)."""

    obstacle_near: float
    """The obstacle's near face along the arc, from the hip's start [m]."""
    obstacle_depth: float
    """The obstacle's depth along the arc [m] (> 0)."""
    obstacle_height: float
    """The obstacle's height [m] (> 0)."""
    foot_radius: float
    """The foot's radius [m] (≥ 0)."""
    travel: int = -1
    """The direction of travel along the leg's d (whose +x is the knee's side): −1, the knee trails (the boom's
    mount, docs/model.md), or +1, it leads."""

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "travel":
                if isinstance(value, bool) or value not in (-1, 1):
                    raise ValueError(f"Course.travel={value!r} is not valid; valid: -1 (the knee trails) or 1 (it leads)")
                continue
            positive = f.name in ("obstacle_depth", "obstacle_height")
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and (
                value > 0 if positive else (value >= 0 if f.name == "foot_radius" else True))
            if not ok:
                valid = "a finite number" + (" > 0" if positive else (" >= 0" if f.name == "foot_radius" else ""))
                raise ValueError(f"Course.{f.name}={value!r} m is not valid; valid: {valid} m")


def check_gait(value) -> str | None:
    """``value`` as a gait name (None: no gait); ValueError naming it and the valid ones otherwise."""
    if value is not None and value not in GAITS:
        raise ValueError(f"gait={value!r} is not valid; valid: None or one of {list(GAITS)}")
    return value


def check_knee_side(value) -> str:
    """``value`` as a knee side (:data:`KNEE_SIDES`); ValueError naming it and the valid ones otherwise."""
    if value not in KNEE_SIDES:
        raise ValueError(f"knee_side={value!r} is not valid; valid: one of {list(KNEE_SIDES)}")
    return value


# ---------------------------------------------------------------------------
# the rules, as functions of their inputs
# ---------------------------------------------------------------------------


def no_slip_path(d_start: float, v: float, t: float, limit: float) -> float:
    """The stance's d reference [m] at ``t`` [s] after it starts at ``d_start``: the foot stays while the hip
    moves on at ``v`` [m/s], d = d_start − v·t, no further back than −``limit`` (the reach)."""
    d = d_start - v * t
    return d if d > -limit else -limit


def reach(leg: LegParams, h: float) -> float:
    """The largest |d| [m] the foot reaches at depth h [m]: the leg stretched to the knee's lower stop
    (θ_K,min as a flexion), length l = √(L_T² + L_S² + 2·L_T·L_S·cos θ), |d| = √(l² − h²) (0 if l < h)."""
    flexion = leg.knee_range[0]
    length = math.sqrt(leg.L_T ** 2 + leg.L_S ** 2 + 2.0 * leg.L_T * leg.L_S * math.cos(flexion))
    return math.sqrt(max(length * length - h * h, 0.0))


def knee_position(leg: LegParams, d: float, h: float, side: int) -> tuple[float, float]:
    """The knee's (forward offset, depth) below the hip [m] with the foot at (d, h) [m] along the travel: on the
    circle of both links, on the ``side`` (+1 ahead of the hip-foot line, −1 behind it) the knee bends to."""
    length = math.hypot(d, h)
    along = (leg.L_T ** 2 - leg.L_S ** 2 + length * length) / (2.0 * length)  # hip to the knee's foot point
    off = math.sqrt(max(leg.L_T ** 2 - along * along, 0.0))
    ux, uz = d / length, h / length  # unit hip -> foot (forward, down)
    return (along * ux + side * off * uz, along * uz - side * off * ux)


def leg_window(course: Course, leg: LegParams, d_r: float, h_r: float, side: int,
               thigh_radius: float = THIGH_RADIUS) -> tuple[float, float, float]:
    """The retracted leg over the obstacle: (front, back, clear height) [m].

    The leg's low parts at r_r = (d_r, h_r) (along the travel): the foot, with its radius, and the knee
    (:func:`knee_position` on ``side``), with the thigh's radius, where it hangs lower than the foot.  The hip
    must be above the clear height (obstacle + the lowest part's depth) while they pass; ``front`` is the
    hip's position when the foremost low part meets the near face, ``back`` when the hindmost leaves the far
    face.  A leading knee hangs lower than the foot (it sets front); a trailing one is near the hip's height."""
    foot = (d_r, h_r + course.foot_radius, course.foot_radius)
    knee_fwd, knee_depth = knee_position(leg, d_r, h_r, side)
    parts = [foot]
    if knee_depth + thigh_radius > foot[1]:
        parts.append((knee_fwd, knee_depth + thigh_radius, thigh_radius))
    near, far = course.obstacle_near, course.obstacle_near + course.obstacle_depth
    front = near - max(x + r for x, _, r in parts)
    back = far - min(x - r for x, _, r in parts)
    return front, back, course.obstacle_height + max(depth for _, depth, _ in parts)


def flight_time(z0: float, vz: float, z_land: float, g: float) -> float:
    """Time [s] from a take-off at height z0 [m] rising at vz [m/s] until the hip falls to z_land [m]
    (the later root of z0 + vz·t − g·t²/2 = z_land; the apex time vz/g if it never gets there)."""
    disc = vz * vz + 2.0 * g * (z0 - z_land)
    if disc < 0.0:
        return vz / g
    return (vz + math.sqrt(disc)) / g


def plan_speed(x_td: float, v_in: float, t_c: float, t_push: float, t_fl: float, vz: float, hops_left: int,
               aim: float, g: float) -> float:
    """v* [m/s] of the pushes so that the obstacle hop's apex (vz/g after its take-off) is over ``aim`` [m].

    Prediction, with the last compression time t_c, push time t_push, flight time t_fl [s] and take-off speed
    vz [m/s] as measured: the next touchdown at x_td [m], its compression at the incoming speed v_in (a sweep
    v_in·t_c), its push at v* (v*·t_push), each of the ``hops_left − 1`` hops after it a flight, a compression
    and a push at v*.  Linear in v*: v* = (aim − x_td − v_in·t_c)/(t_push + (hops_left − 1)·(t_fl + t_c +
    t_push) + vz/g), at least 0."""
    a = x_td + v_in * t_c
    b = t_push + (hops_left - 1) * (t_fl + t_c + t_push) + vz / g
    return max((aim - a) / b, 0.0)


# ---------------------------------------------------------------------------
# the gait, event by event and tick by tick
# ---------------------------------------------------------------------------


class ForwardGait:
    """The forward gait of one leg (see the module docstring).

    Args:
        gains: the gain set whose set-points it keeps (d_0, d_e, d_r, h_e, h_r, along the leg's d).
        leg: the leg's geometry and g (the reach, the knee, the parabola).
        course: the obstacle, the foot's radius and the direction of travel.
        obstacle_hop: the hop that goes over it (≥ 1; the boom's third).
        dt: control period [s].
        first_speed: the first push's speed from rest [m/s] (> 0), :data:`FIRST_SPEED`.
    """

    def __init__(self, gains: HopGainSet, leg: LegParams, course: Course, obstacle_hop: int, dt: float,
                 first_speed: float = FIRST_SPEED):
        if not isinstance(course, Course):
            raise ValueError(f"course={course!r} is not valid; valid: a Course")
        if isinstance(obstacle_hop, bool) or not isinstance(obstacle_hop, (int, np.integer)) or obstacle_hop < 1:
            raise ValueError(f"obstacle_hop={obstacle_hop!r} is not valid; valid: an integer >= 1")
        if isinstance(first_speed, bool) or not isinstance(first_speed, (int, float)) or not (
                math.isfinite(first_speed) and first_speed > 0):
            raise ValueError(f"first_speed={first_speed!r} m/s is not valid; valid: a finite number > 0 m/s")
        self.dt = float(dt)
        self.g = float(leg.g)
        self.travel = float(course.travel)
        """s: d along the travel = s·d along the leg's x."""
        s = self.travel
        self.h_e, self.h_r = float(gains.h_e), float(gains.h_r)
        self.d_0, self.d_e, self.d_r = s * float(gains.d_0), s * float(gains.d_e), s * float(gains.d_r)
        if self.d_e > 0.0:
            raise ValueError(f"Course.travel={course.travel!r} with the gains' d_e={gains.d_e!r} m puts the push-off "
                             "foot ahead of the hip along the travel; valid: the travel that has it behind (-1 for "
                             "the boom's gains, whose d points to the knee's side, +1 with their d negated)")
        self.landing_d = self.d_0 if gains.continuous_hops else self.d_e
        """LANDING's forward set-point along the travel [m]: r_0's with continuous hops (the compression to the
        crouch), r_e's otherwise."""
        self.course = course
        self.foot_radius = float(course.foot_radius)
        self.reach = reach(leg, self.h_e)
        """The largest |d| [m] of a placement or a stance path (:func:`reach` at h_e)."""
        self.front, self.back, self.clear_height = leg_window(course, leg, self.d_r, self.h_r, int(course.travel))
        """The retracted leg's window over the obstacle (:func:`leg_window`) [m]."""
        self.aim = 0.5 * (self.front + self.back)
        """Where the obstacle hop's apex is aimed [m]: the window's middle."""
        self.near = float(course.obstacle_near)
        self.far = self.near + float(course.obstacle_depth)
        self.obstacle_hop = int(obstacle_hop)
        self.first_speed = float(first_speed)
        self.state = np.zeros(len(STATE_FIELDS))
        self.reset()

    def bind_state(self, view: np.ndarray) -> None:
        """Keep the state in ``view`` (float64, :data:`STATE_FIELDS` long) from now on; copied in once."""
        view[:] = self.state
        self.state = view

    def reset(self) -> None:
        """A new experiment: no stance, no lift-off, the hip at x̂ = 0."""
        self.state[:] = 0.0

    # -- read-outs ---------------------------------------------------------
    @property
    def lift_offs(self) -> int:
        """Lift-offs since the reset."""
        return int(self.state[_LIFT_OFFS])

    @property
    def x_hat(self) -> float:
        """The hip's estimated run along the arc at the last phase event [m]."""
        return float(self.state[_X_HAT])

    @property
    def v_hat(self) -> float:
        """The hip's speed over the last push [m/s]."""
        return float(self.state[_V_HAT])

    @property
    def v_star(self) -> float:
        """The speed the next (or current) push aims for [m/s]."""
        return float(self.state[_V_STAR])

    @property
    def d_place(self) -> float:
        """The next touchdown's placement along the travel [m]."""
        return float(self.state[_D_PLACE])

    def retracts_at_once(self) -> bool:
        """Whether RETRACTION tucks without waiting for the slider: in the obstacle hop's flight the obstacle,
        not the stiffness, sets when the leg retracts (Sec. V-B: "in the third jump, the leg will retract to
        generate the best height for hopping over obstacles"); the other hops wait as the phase machine says."""
        return self.state[_LIFT_OFFS] == self.obstacle_hop

    def holding(self, tick: int) -> bool:
        """Whether the obstacle hop's flight still holds the tuck at loop tick ``tick``: the retracted foot,
        predicted from the lift-off (x̂ + v̂·t, the parabola), short of the far face, and the hip still rising
        or above the clear height (once it falls below, the leg extends to land)."""
        st = self.state
        t = (tick - st[_LO_TICK]) * self.dt
        foot = st[_X_HAT] + st[_V_HAT] * t + self.d_r - self.foot_radius
        z = st[_Z0] + st[_VZ] * t - 0.5 * self.g * t * t
        return foot < self.far and (st[_VZ] - self.g * t > 0.0 or z >= self.clear_height)

    # -- per tick ----------------------------------------------------------
    def offsets(self, phase: int, tick: int) -> tuple[float, float]:
        """(Δd, Δh) [m] on the phase's set-point (Δd along the leg's d) at loop tick ``tick``: in EXTEND_BACK
        the placement, or the tuck while the obstacle hop holds it; the compression's and the push's no-slip
        paths in a stance, and in the final STANCE the foot's d at its entry; (0, 0) elsewhere."""
        st = self.state
        if phase == Phase.EXTEND_BACK and st[_LIFT_OFFS] > 0.0:
            if st[_LIFT_OFFS] == self.obstacle_hop and self.holding(tick):
                return (self.travel * (self.d_r - self.d_e), self.h_r - self.h_e)
            return (self.travel * (st[_D_PLACE] - self.d_e), 0.0)
        if st[_IN_STANCE] != 0.0:
            if phase == Phase.LANDING or phase == Phase.STANCE:
                d = no_slip_path(st[_D_TD], st[_V_IN], (tick - st[_STANCE_START]) * self.dt, self.reach)
                return (self.travel * (d - (self.landing_d if phase == Phase.LANDING else self.d_0)), 0.0)
            if phase == Phase.EXTENSION:
                d = no_slip_path(st[_D_PUSH], st[_V_STAR], (tick - st[_PUSH_START]) * self.dt, self.reach)
                return (self.travel * (d - self.d_e), 0.0)
        return (0.0, 0.0)

    def on_jump(self, tick: int) -> None:
        """The jump command at loop tick ``tick``: the first push starts, from Fig. 7's d_0 at the first speed."""
        st = self.state
        st[_STANCE_START] = st[_PUSH_START] = tick
        st[_D_TD] = st[_D_PUSH] = self.d_0
        st[_IN_STANCE] = 1.0
        st[_V_STAR] = self.first_speed

    def on_phase(self, phase: int, tick: int, d: float, h: float, d_dot: float, h_dot: float) -> None:
        """The phase machine entered ``phase`` at loop tick ``tick`` with the foot at (d, h) [m] moving at
        (ḋ, ḣ) [m/s] (the encoders through the kinematics; d along the leg's x)."""
        st = self.state
        d = self.travel * d
        if phase == Phase.LANDING:  # touchdown: the flight's run, a compression from the measured foot
            if st[_LIFT_OFFS] > 0.0:
                st[_X_HAT] = st[_X_HAT] + st[_V_HAT] * ((tick - st[_LO_TICK]) * self.dt)
            st[_STANCE_START] = tick
            st[_D_TD] = d
            st[_IN_STANCE] = 1.0
            st[_V_IN] = st[_V_HAT]
        elif phase == Phase.EXTENSION and st[_IN_STANCE] != 0.0 and st[_LIFT_OFFS] > 0.0:  # crouched
            st[_T_C] = (tick - st[_STANCE_START]) * self.dt
            st[_X_HAT] = st[_X_HAT] + (st[_D_TD] - d)
            st[_PUSH_START] = tick
            st[_D_PUSH] = d
        elif phase == Phase.RETRACTION:  # lift-off: the push's sweep and speed, the plan, the placement
            self._lift_off(tick, d, h, h_dot)
        elif phase == Phase.STANCE:  # the final stance holds the foot where the landing left it
            st[_STANCE_START] = tick
            st[_D_TD] = d
            st[_V_IN] = 0.0
            st[_IN_STANCE] = 1.0

    def _lift_off(self, tick: int, d: float, h: float, h_dot: float) -> None:
        st = self.state
        ticks = tick - st[_PUSH_START]
        t_push = (ticks if ticks > 1.0 else 1.0) * self.dt  # at least a tick (a lift-off at the push's first)
        sweep = st[_D_PUSH] - d
        v_hat = sweep / t_push
        lift_offs = st[_LIFT_OFFS] + 1.0
        z0 = h + self.foot_radius
        x_lo = st[_X_HAT] + sweep
        hops_left = self.obstacle_hop - int(lift_offs)
        t_fl = flight_time(z0, h_dot, self.h_e + self.foot_radius, self.g)
        x_td = x_lo + v_hat * t_fl
        t_c = st[_T_C] if st[_T_C] > 0.0 else t_push
        v_star = 0.0
        if hops_left > 0:
            v_star = plan_speed(x_td, v_hat, t_c, t_push, t_fl, h_dot, hops_left, self.aim, self.g)
        d_place = self.d_0 + v_hat * t_c
        top = self.reach  # within reach, and short of the obstacle's near face while the hip lands before it
        if x_td < self.near and self.near - self.foot_radius - x_td < top:
            top = self.near - self.foot_radius - x_td
        d_place = top if d_place > top else d_place
        d_place = -self.reach if d_place < -self.reach else d_place
        st[_LIFT_OFFS] = lift_offs
        st[_IN_STANCE] = 0.0
        st[_T_C] = t_c
        st[_V_HAT] = v_hat
        st[_V_STAR] = v_star
        st[_D_PLACE] = d_place
        st[_X_HAT] = x_lo
        st[_LO_TICK] = tick
        st[_Z0] = z0
        st[_VZ] = h_dot


__all__ = ["FIRST_SPEED", "GAITS", "KNEE_SIDES", "STATE_FIELDS", "THIGH_RADIUS", "Course", "ForwardGait",
           "check_gait", "check_knee_side", "flight_time", "knee_position", "leg_window", "no_slip_path",
           "plan_speed", "reach"]
