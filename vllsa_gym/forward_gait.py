"""The boom's forward gait: foot placement, the stance's no-slip path and the obstacle hop (numpy only).

The paper (Sec. V-B) accelerates for two hops and retracts over the obstacle in
the third, with Fig. 7's set-points, but gives no foot placement.  This module
adds one, the same for every actuation mode, as a target offset Δd [m] on the
VMC's forward set-point (:class:`ForwardGait`, run by
:class:`~vllsa_gym.leg_loop.LegLoop`, so the environments and the robot runtime
get the same gait; the C kernel ``envs/native/leg_ticks.c`` mirrors it).  Only d
changes; h, the gains and the phase machine are Fig. 7's.  Everything it uses
is what the robot measures: the joint encoders through the kinematics (d, h, ḋ,
ḣ) and the phase events (lift-off = RETRACTION entered, touchdown = LANDING
entered).  Symbols (SI): d forward foot offset from the hip, h foot depth below
the hip, x the hip's run along the arc, g gravity.

Rules (docs/model.md, "Forward gait", gives the reasons):

* **Speed and stance time** from the last stance (touchdown, or the jump, to
  lift-off), with the foot fixed on the ground: its sweep s = d_td − d_lo, its
  measured duration T_st and the hip's mean speed v̂ = s / T_st.
* **Position** x̂: the summed stance sweeps plus each flight's v̂ · T_fl
  (T_fl measured between lift-off and touchdown).
* **Foot placement** in the flight before a touchdown (the EXTEND_BACK target):
  d_td = v̂·T_st/2 + (h_e/(g·T_st))·(v̂ − v*) (:func:`placement`: Raibert's
  neutral point plus the inverted pendulum's correction toward the speed v*),
  held inside the reach at h_e (:func:`reach`) and, while the hip is predicted to
  land before the obstacle, short of its near face.
* **Stance** (LANDING and the EXTENSION after a touchdown): d follows the no-slip
  path from the touchdown's measured d toward Fig. 7's d_e, the foot fixed while the
  hip moves on at the stance's mean speed (v̂ + v*)/2 (:func:`no_slip_path`).  The
  first push-off, from rest, is Fig. 7's set-point.
* **The obstacle hop** (the ``obstacle_hop``-th, the boom's third) takes off
  inside the window whose flight parabola carries the retracted foot
  (h_r + foot radius below the hip) over the obstacle (:func:`takeoff_window`);
  v* is chosen at each lift-off before it so that the predicted take-off lands
  in the window's middle (:func:`plan_speed`).  After the obstacle hop v* = 0:
  the leg brakes and settles.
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
STATE_FIELDS = ("lift_offs", "stance_start", "in_stance", "d_td", "t_st", "v_hat", "v_star", "d_place", "x_hat",
                "lo_tick", "z0", "vz")
"""Slots of :attr:`ForwardGait.state` (float64): lift-offs so far, the tick the current (or last) stance began,
1 while a stance after a touchdown runs, the foot's d at its start [m], the last stance's duration [s], the
hip's speed over it [m/s], the speed the next stance aims for [m/s], the foot placement of the next touchdown
[m], the hip's estimated run along the arc [m] at the last event, the last lift-off's tick, and the hip's
height [m] and rising speed [m/s] at it.  The C kernel keeps the same slots."""
(_LIFT_OFFS, _STANCE_START, _IN_STANCE, _D_TD, _T_ST, _V_HAT, _V_STAR, _D_PLACE, _X_HAT, _LO_TICK, _Z0,
 _VZ) = range(len(STATE_FIELDS))


@dataclass(frozen=True)
class Course:
    """What the gait knows of the track, as the operator of the robot knows it (SI)."""

    obstacle_near: float
    """The obstacle's near face along the arc, from the hip's start [m]."""
    obstacle_depth: float
    """The obstacle's depth along the arc [m] (> 0)."""
    obstacle_height: float
    """The obstacle's height [m] (> 0)."""
    foot_radius: float
    """The foot's radius [m] (≥ 0)."""

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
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


# ---------------------------------------------------------------------------
# the rules, as functions of their inputs
# ---------------------------------------------------------------------------


def placement(v_hat: float, v_star: float, t_st: float, h_e: float, g: float) -> float:
    """The foot's forward offset at touchdown d_td = v̂·T_st/2 + (h_e/(g·T_st))·(v̂ − v*) [m].

    v̂ the hip's speed [m/s], v* the speed to reach [m/s], T_st the stance time [s], h_e the leg's depth at
    touchdown [m], g [m/s²].  The first term is the neutral point (the foot where the hip's stance sweep is
    symmetric); the second is the linear inverted pendulum's: a foot Δd ahead of it takes
    Δv ≈ g·T_st·Δd/h_e of speed out in one stance."""
    return v_hat * t_st / 2.0 + h_e / (g * t_st) * (v_hat - v_star)


def no_slip_path(d_td: float, d_e: float, v: float, t: float) -> float:
    """The stance's d reference [m] at ``t`` [s] after touchdown: the foot stays where it landed, d_td, while
    the hip moves on at ``v`` [m/s], d = d_td − v·t, held between d_td and d_e (d_e once reached)."""
    d = d_td - v * t
    lo, hi = (d_e, d_td) if d_e <= d_td else (d_td, d_e)
    return lo if d < lo else (hi if d > hi else d)


def reach(leg: LegParams, h: float) -> float:
    """The largest |d| [m] the foot reaches at depth h [m]: the leg stretched to the knee's lower stop
    (θ_K,min as a flexion), length l = √(L_T² + L_S² + 2·L_T·L_S·cos θ), |d| = √(l² − h²) (0 if l < h)."""
    flexion = leg.knee_range[0]
    length = math.sqrt(leg.L_T ** 2 + leg.L_S ** 2 + 2.0 * leg.L_T * leg.L_S * math.cos(flexion))
    return math.sqrt(max(length * length - h * h, 0.0))


def flight_time(z0: float, vz: float, z_land: float, g: float) -> float:
    """Time [s] from a take-off at height z0 [m] rising at vz [m/s] until the hip falls to z_land [m]
    (the later root of z0 + vz·t − g·t²/2 = z_land; the apex time vz/g if it never gets there)."""
    disc = vz * vz + 2.0 * g * (z0 - z_land)
    if disc < 0.0:
        return vz / g
    return (vz + math.sqrt(disc)) / g


def takeoff_window(z0: float, vz: float, vx: float, clear_height: float, g: float, near: float, far: float,
                   d_foot: float, foot_radius: float) -> tuple[float, float] | None:
    """The hip's take-off positions x_lo [m] whose flight carries the foot over an obstacle, or None.

    The hip leaves at height z0 [m] with vertical speed vz and horizontal speed vx [m/s]; it is above
    ``clear_height`` (obstacle + h_r + foot radius) between the roots t1 < t2 of
    z0 + vz·t − g·t²/2 = clear_height.  The foot, ``d_foot`` [m] ahead of the hip (the retraction's d_r),
    with its radius must pass the obstacle's near face at ``near`` [m] after t1 and its far face ``far``
    [m] before t2: x_lo + vx·t1 + d_foot + r ≤ near and x_lo + vx·t2 + d_foot − r ≥ far.  Returns
    (lowest, highest) x_lo, None when the parabola never gets that high or the window is empty."""
    disc = vz * vz - 2.0 * g * (clear_height - z0)
    if disc < 0.0:
        return None
    root = math.sqrt(disc)
    t1, t2 = (vz - root) / g, (vz + root) / g
    lowest = far + foot_radius - d_foot - vx * t2
    highest = near - foot_radius - d_foot - vx * t1
    return (lowest, highest) if lowest <= highest else None


def plan_speed(x_td: float, v_hat: float, t_st: float, t_fl: float, vz: float, hops_left: int, d_foot: float,
               centre: float, g: float) -> float:
    """v* [m/s] for the next stance so that the obstacle hop's predicted take-off sits in the middle of its
    window (:func:`takeoff_window`: the middle is where the apex, vz/g after take-off, lies over the
    obstacle's centre, x_lo = centre − d_foot − v*·vz/g).

    Prediction, with T_st, T_fl and vz as measured last: the next touchdown at x_td [m]; in the next stance
    the hip's speed goes from v̂ to v* (the placement's aim), a sweep (v̂ + v*)/2·T_st; each of the
    ``hops_left − 1`` hops after it a flight and a stance at v*, v*·(T_fl + T_st).  The take-off is
    linear in v*, a + b·v*, so v* = (centre − d_foot − a)/(b + vz/g), at least 0."""
    a = x_td + v_hat * t_st / 2.0
    b = t_st / 2.0 + (hops_left - 1) * (t_fl + t_st)
    return max((centre - d_foot - a) / (b + vz / g), 0.0)


# ---------------------------------------------------------------------------
# the gait, event by event and tick by tick
# ---------------------------------------------------------------------------


class ForwardGait:
    """The forward gait of one leg (see the module docstring).

    Args:
        gains: the gain set whose set-points it keeps (h_e, d_e, d_r, h_r, d_0).
        leg: the leg's geometry and g (the reach, the pendulum).
        course: the obstacle and the foot's radius.
        obstacle_hop: the hop that goes over it (≥ 1; the boom's third).
        dt: control period [s].
    """

    def __init__(self, gains: HopGainSet, leg: LegParams, course: Course, obstacle_hop: int, dt: float):
        if not isinstance(course, Course):
            raise ValueError(f"course={course!r} is not valid; valid: a Course")
        if isinstance(obstacle_hop, bool) or not isinstance(obstacle_hop, (int, np.integer)) or obstacle_hop < 1:
            raise ValueError(f"obstacle_hop={obstacle_hop!r} is not valid; valid: an integer >= 1")
        self.dt = float(dt)
        self.g = float(leg.g)
        self.h_e, self.d_e, self.d_r, self.d_0 = float(gains.h_e), float(gains.d_e), float(gains.d_r), float(gains.d_0)
        self.course = course
        self.foot_radius = float(course.foot_radius)
        self.reach = reach(leg, self.h_e)
        """The largest |d_td| [m] (:func:`reach` at h_e)."""
        self.clear_height = float(course.obstacle_height) + float(gains.h_r) + self.foot_radius
        """The hip's height that carries the retracted foot over the obstacle [m]."""
        self.near = float(course.obstacle_near)
        self.far = self.near + float(course.obstacle_depth)
        self.centre = 0.5 * (self.near + self.far)
        self.obstacle_hop = int(obstacle_hop)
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
        """The hip's speed over the last stance [m/s]."""
        return float(self.state[_V_HAT])

    @property
    def v_star(self) -> float:
        """The speed the next (or current) stance aims for [m/s]."""
        return float(self.state[_V_STAR])

    @property
    def d_place(self) -> float:
        """The foot placement of the next touchdown [m]."""
        return float(self.state[_D_PLACE])

    def window(self) -> tuple[float, float] | None:
        """The obstacle hop's take-off window [m] at the last lift-off's height and rising speed and v*."""
        z0, vz = self.state[_Z0:_VZ + 1].tolist()
        return takeoff_window(z0, vz, self.v_star, self.clear_height, self.g, self.near, self.far, self.d_r,
                              self.foot_radius)

    # -- per tick ----------------------------------------------------------
    def offset(self, phase: int, tick: int) -> float:
        """Δd [m] on the phase's forward set-point at loop tick ``tick``: the placement in EXTEND_BACK (after a
        lift-off), the no-slip path in LANDING and EXTENSION after a touchdown, 0 elsewhere."""
        st = self.state
        if phase == Phase.EXTEND_BACK and st[_LIFT_OFFS] > 0.0:
            return st[_D_PLACE] - self.d_e
        if (phase == Phase.LANDING or phase == Phase.EXTENSION) and st[_IN_STANCE] != 0.0:
            t = (tick - st[_STANCE_START]) * self.dt
            return no_slip_path(st[_D_TD], self.d_e, 0.5 * (st[_V_HAT] + st[_V_STAR]), t) - self.d_e
        return 0.0

    def on_jump(self, tick: int) -> None:
        """The jump command at loop tick ``tick``: the first stance starts, its foot at Fig. 7's d_0."""
        self.state[_STANCE_START] = tick
        self.state[_D_TD] = self.d_0

    def on_phase(self, phase: int, tick: int, d: float, h: float, d_dot: float, h_dot: float) -> None:
        """The phase machine entered ``phase`` at loop tick ``tick`` with the foot at (d, h) [m] moving at
        (ḋ, ḣ) [m/s] (the encoders through the kinematics)."""
        st = self.state
        if phase == Phase.LANDING:  # touchdown: the flight's run, a stance from the measured foot
            if st[_LIFT_OFFS] > 0.0:
                st[_X_HAT] = st[_X_HAT] + st[_V_HAT] * ((tick - st[_LO_TICK]) * self.dt)
            st[_STANCE_START] = tick
            st[_D_TD] = d
            st[_IN_STANCE] = 1.0
        elif phase == Phase.RETRACTION:  # lift-off: the stance's sweep and speed, the next placement
            self._lift_off(tick, d, h, h_dot)
        elif phase == Phase.STANCE:
            st[_IN_STANCE] = 0.0

    def _lift_off(self, tick: int, d: float, h: float, h_dot: float) -> None:
        st = self.state
        ticks = tick - st[_STANCE_START]
        t_st = (ticks if ticks > 1.0 else 1.0) * self.dt  # at least a tick (a lift-off at the stance's first)
        sweep = st[_D_TD] - d
        v_hat = sweep / t_st
        lift_offs = st[_LIFT_OFFS] + 1.0
        z0 = h + self.foot_radius
        x_lo = st[_X_HAT] + sweep
        hops_left = self.obstacle_hop - int(lift_offs)
        t_fl = flight_time(z0, h_dot, self.h_e + self.foot_radius, self.g)
        x_td = x_lo + v_hat * t_fl
        v_star = 0.0
        if hops_left > 0:
            v_star = plan_speed(x_td, v_hat, t_st, t_fl, h_dot, hops_left, self.d_r, self.centre, self.g)
        d_place = placement(v_hat, v_star, t_st, self.h_e, self.g)
        top = self.reach  # within reach, and short of the obstacle's near face while the hip lands before it
        if x_td < self.near and self.near - self.foot_radius - x_td < top:
            top = self.near - self.foot_radius - x_td
        d_place = top if d_place > top else d_place
        d_place = -self.reach if d_place < -self.reach else d_place
        st[:] = (lift_offs, st[_STANCE_START], 0.0, st[_D_TD], t_st, v_hat, v_star, d_place, x_lo, tick, z0,
                 h_dot)


__all__ = ["GAITS", "STATE_FIELDS", "Course", "ForwardGait", "check_gait", "flight_time", "no_slip_path", "placement",
           "plan_speed", "reach", "takeoff_window"]
