"""Cross-validation of the monopod's two dynamics: the numpy/CasADi model and the MuJoCo env.

Two checks (``tests/test_monopod_replay.py``, numbers in ``docs/monopod.md``):

* :func:`open_loop_comparison`: from the same state and the same inputs
  (zero-order hold over the 1 ms control tick in both), integrate
  :func:`vllsa_gym.monopod.simulate.simulate_hop` (DOP853, rigid contact) and
  :class:`~vllsa_gym.envs.monopod_env.MonopodPhysics` (MuJoCo, soft contact) for
  a short horizon in one phase and compare the trajectories.  In flight the
  two are the same ODE (same M(q), h, springs), so they differ only by MuJoCo's
  integration error; in stance MuJoCo's soft contact lets the foot sink a little
  (millimetres) and slip a little, which the paper's rolling constraint forbids.
* :func:`replay_gait`: an optimal stride of :mod:`vllsa_gym.baselines.trajopt`
  replayed in ``MonopodHop-v0`` (``action_mode="full"``, one action per 1 ms
  tick): the planned feed-forward u(τ) of the phase the robot's own stance flag
  says it is in, plus a PD on the planned l(τ) and, through the hip, on the
  planned α(τ) in stance and the planned absolute leg angle γ(τ) = φ(τ) + α(τ)
  in flight; optionally (:func:`design_stride_controller`) a discrete LQR on
  the numpy model's lift-off-to-lift-off map corrects, once per stride, the
  touchdown leg angle, a stance hip-torque offset and a stance leg-force
  offset from the env's state at lift-off.  The strides that come out (counted
  from the env's touchdowns) are compared with the plan's v_avg and period.

Units: states and inputs of the plan and of these functions' arguments are the
paper's normalised units (m = l_o = g = 1); the MuJoCo side runs in SI
(``MonopodParams().physical()``) and is converted with
:meth:`MonopodParams.state_scale` and :meth:`MonopodParams.input_scale`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.linalg import solve_discrete_are

from vllsa_gym.envs.monopod_env import CONTROL_DT, MonopodHopEnv, MonopodPhysics
from vllsa_gym.monopod import dynamics as dyn
from vllsa_gym.monopod.params import K_L_MAX, K_L_MIN, MonopodParams
from vllsa_gym.monopod.simulate import FLIGHT, PHASES, STANCE, simulate_hop

InputFn = Callable[[float], np.ndarray]  # u(τ) [normalised] of the time since the start [√(l_o/g)]

_IPHI, _IALPHA, _IL = 2, 3, 4  # indices of φ, α and l in q
_REPLAY_INPUT_SCALE = 5.0  # "full" action scales: the actuator limits [m·g·l_o, m·g]
_MODEL_RTOL = 1e-6  # rtol = atol of the numpy model's stride map [-, state units]


@dataclass(frozen=True)
class TrackingGains:
    """PD on the planned joint trajectory, added to the feed-forward u (normalised units).

    The hip PD acts on α in stance; in flight it acts on the leg's absolute
    angle γ = φ + α (reference α_ref = γ_plan(τ) − φ, α̇_ref = γ̇_plan(τ) − φ̇),
    so that a torso pitched off the plan does not carry the foot's touchdown
    placement with it.
    """

    hip_kp: float = 5.0
    """On α (stance) or γ (flight) [m·g·l_o/rad]."""
    hip_kd: float = 0.5
    """On α̇ (stance) or γ̇ (flight) [m·g·l_o·√(l_o/g)/rad]."""
    leg_kp: float = 2.0
    """On l [m·g/l_o]."""
    leg_kd: float = 0.2
    """On l̇ [m·g/√(g·l_o)]."""
    pitch_kp: float = 2.0
    """On the torso pitch φ, through the hip in stance (the torso feels −τ_mot) [m·g·l_o/rad]."""
    pitch_kd: float = 0.5
    """On φ̇ in stance [m·g·l_o·√(l_o/g)/rad]."""
    flight_clearance: float = 0.03
    """The leg is tracked this much shorter than planned in flight [l_o]: the optimum's foot skims
    the floor (its clearance constraint is active), and MuJoCo's floor would catch it."""


# ---- open loop ----------------------------------------------------------------------------------
@dataclass
class OpenLoopComparison:
    """Both trajectories on the control-tick grid, normalised: t (n,), x_model, x_mujoco (n, 10)."""

    phase: str
    t: np.ndarray
    x_model: np.ndarray
    x_mujoco: np.ndarray

    @property
    def max_error(self) -> np.ndarray:
        """max_t |x_mujoco − x_model| per state entry (10,), normalised units."""
        return np.max(np.abs(self.x_mujoco - self.x_model), axis=0)


def open_loop_comparison(x0, phase: str, u: InputFn, duration: float, k_l: float,
                         params: MonopodParams | None = None) -> OpenLoopComparison:
    """Integrate both dynamics from x0 (normalised) in ``phase`` for ``duration`` [s] with inputs u(τ).

    ``k_l`` is in m·g/l_o; ``u`` maps the normalised time since the start to
    normalised [τ_mot, f_mot] and is sampled once per 1 ms tick (zero-order
    hold) for both simulators.  A stance start must have the foot on the ground
    and q̇ consistent with rolling (as a trajopt stance node has).

    Raises:
        ValueError: for an unknown phase, k_l outside [1, 13] or a non-positive duration.
        RuntimeError: if the numpy simulator leaves the phase or fails before ``duration``.
    """
    if phase not in PHASES:
        raise ValueError(f"phase={phase!r} is not valid; valid: {PHASES}")
    if not (K_L_MIN <= k_l <= K_L_MAX):
        raise ValueError(f"k_l={k_l!r} is not valid; valid: [{K_L_MIN}, {K_L_MAX}] m·g/l_o")
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration={duration!r} is not valid; valid: a time > 0 s")
    norm = (params or MonopodParams()).with_leg_stiffness(k_l)
    si = norm.physical()
    T = si.time_unit
    n = int(round(duration / CONTROL_DT))
    tick = CONTROL_DT / T  # control tick [√(l_o/g)]

    def held(tau, _x=None):
        return np.asarray(u(math.floor(tau / tick + 1e-9) * tick), dtype=float)

    x0 = np.asarray(x0, dtype=float)
    run = simulate_hop(x0, norm, phase=phase, u_flight=held, u_stance=held, t_max=n * tick, max_phases=1,
                       max_step=tick / 4.0)
    if run.status != "t_max":
        raise RuntimeError(f"numpy simulation ended with {run.status!r} before {duration} s: {run.message}")
    t_grid = np.arange(n + 1) * tick
    t_run, keep = np.unique(run.t, return_index=True)
    x_model = np.array([np.interp(t_grid, t_run, run.x[keep, i]) for i in range(2 * dyn.NQ)]).T

    physics = MonopodPhysics(si, CONTROL_DT)
    scale_x, scale_u = si.state_scale(), si.input_scale()
    physics.reset(x0 * scale_x)
    x_mj = [x0.copy()]
    for k in range(n):
        physics.tick(held(k * tick) * scale_u, si.k_l)
        x_mj.append(np.r_[physics.q, physics.dq] / scale_x)
    return OpenLoopComparison(phase, t_grid * T, x_model, np.array(x_mj))


# ---- closed-loop replay of an optimal gait ---------------------------------------------------------
@dataclass
class ReplayResult:
    """Outcome of :func:`replay_gait` (speeds in √(g·l_o), times in s)."""

    planned_speed: float
    planned_period: float
    touchdown_times: list = field(default_factory=list)
    hop_speeds: list = field(default_factory=list)
    """Hip x travelled between consecutive touchdowns over their time [√(g·l_o)]."""
    hop_periods: list = field(default_factory=list)
    fell: str = ""
    """Why the episode ended early ("" if it did not)."""
    stride_inputs: list = field(default_factory=list)
    """δ = [δγ, δτ, δf] set at each lift-off by the :class:`StrideController` (none without one)."""

    @property
    def speed_errors(self) -> np.ndarray:
        """|v_hop − v_avg|/v_avg per hop [-]."""
        return np.abs(np.asarray(self.hop_speeds) - self.planned_speed) / self.planned_speed

    @property
    def period_errors(self) -> np.ndarray:
        """|T_hop − T_plan|/T_plan per hop [-], T_plan = t_S + t_F of the plan."""
        return np.abs(np.asarray(self.hop_periods) - self.planned_period) / self.planned_period

    def periodic_strides(self, rtol: float) -> int:
        """How many strides in a row, from the first, have speed and period both within ``rtol`` [-] of the plan."""
        ok = (self.speed_errors < rtol) & (self.period_errors < rtol)
        return int(ok.size if ok.all() else np.argmin(ok))


def _plan_state(phase, tau: float) -> np.ndarray:
    """The planned state at phase time τ [√(l_o/g)], linear between the collocation nodes, clipped."""
    tau = min(max(tau, 0.0), phase.duration)
    k = min(int(np.searchsorted(phase.t, tau, side="right")) - 1, phase.t.size - 2)
    w = (tau - phase.t[k]) / (phase.t[k + 1] - phase.t[k])
    return (1.0 - w) * phase.x[k] + w * phase.x[k + 1]


def _measured(x) -> np.ndarray:
    """What the robot measures of x = [q; q̇]: [φ, φ̇, α, α̇, l, l̇] (the env's observation 0-5)."""
    return np.asarray(x, dtype=float)[[_IPHI, dyn.NQ + _IPHI, _IALPHA, dyn.NQ + _IALPHA, _IL, dyn.NQ + _IL]]


def _tracking_input(phase, stance: bool, tau: float, meas, g: TrackingGains, offset) -> np.ndarray:
    """The in-stride law: u = u_plan(τ) + PD [τ_mot, f_mot] (normalised, clipped to the replay's limits).

    ``phase`` is the plan's stance or flight, τ [√(l_o/g)] the time since it
    began, ``meas`` = [φ, φ̇, α, α̇, l, l̇] (:func:`_measured`), ``offset`` the
    stride's δ = [δγ, δτ, δf] of :class:`StrideController`: δγ [rad] shifts the
    flight's leg-angle reference, δτ [m·g·l_o] and δf [m·g] are added to the
    stance's hip torque and leg force.
    """
    phi, dphi, alpha, dalpha, l, dl = meas
    x_plan = _plan_state(phase, tau)
    u = np.array(phase.input_at(tau), dtype=float)
    if stance:
        u += [offset[1] - g.pitch_kp * (x_plan[_IPHI] - phi) - g.pitch_kd * (x_plan[dyn.NQ + _IPHI] - dphi),
              offset[2]]
    else:
        x_plan[_IL] -= g.flight_clearance
        x_plan[_IALPHA] += x_plan[_IPHI] - phi + offset[0]
        x_plan[dyn.NQ + _IALPHA] += x_plan[dyn.NQ + _IPHI] - dphi
    u += [g.hip_kp * (x_plan[_IALPHA] - alpha) + g.hip_kd * (x_plan[dyn.NQ + _IALPHA] - dalpha),
          g.leg_kp * (x_plan[_IL] - l) + g.leg_kd * (x_plan[dyn.NQ + _IL] - dl)]
    return np.clip(u, -_REPLAY_INPUT_SCALE, _REPLAY_INPUT_SCALE)


def _model_stride(result, x_liftoff, offset, g: TrackingGains) -> np.ndarray | None:
    """The numpy model's lift-off-to-lift-off map under :func:`_tracking_input`: the next lift-off state.

    x_liftoff = [q; q̇] (normalised) with the foot on the ground; the flight and
    stance that follow run with the stride input ``offset`` (δ, see
    :func:`_tracking_input`).  None if the model does not reach the next lift-off.
    """
    norm = MonopodParams().with_leg_stiffness(result.k_l)
    S, F = result.stance, result.flight
    run = simulate_hop(x_liftoff, norm, phase=FLIGHT, max_phases=2, rtol=_MODEL_RTOL, atol=_MODEL_RTOL,
                       t_max=4.0 * (S.duration + F.duration),
                       u_flight=lambda tau, x: _tracking_input(F, False, tau, _measured(x), g, offset),
                       u_stance=lambda tau, x: _tracking_input(S, True, tau, _measured(x), g, offset))
    return run.segments[-1].x[-1].copy() if run.status == "max_phases" else None


@dataclass(frozen=True)
class StrideController:
    """Discrete LQR on the lift-off-to-lift-off (Poincaré) map of the numpy model, one correction per stride.

    The section is lift-off; its coordinates are z = x[1:] = [y, φ, α, l, ẋ, ẏ,
    φ̇, α̇, l̇] (normalised; x is dropped: the map does not depend on it).  Near
    the plan's lift-off z* the model's map under :func:`_tracking_input` is
    z' ≈ z* + r + A (z − z*) + B δ, with δ = [δγ, δτ, δf] (rad, m·g·l_o, m·g)
    the stride's input; (z_ref, δ_ref) is that affine map's fixed point nearest
    (z*, 0) (one Newton step towards the closed loop's periodic orbit), and each
    stride applies δ = δ_ref − K (z − z_ref), clipped to ±``limits``.
    """

    z_ref: np.ndarray
    delta_ref: np.ndarray
    gain: np.ndarray
    """K (3, 9)."""
    a: np.ndarray
    """A = ∂z'/∂z (9, 9) [-]."""
    b: np.ndarray
    """B = ∂z'/∂δ (9, 3)."""
    limits: np.ndarray
    """|δ| bounds [rad, m·g·l_o, m·g]."""

    def input(self, z) -> np.ndarray:
        """δ = δ_ref − K (z − z_ref), clipped; z the measured lift-off state x[1:] (normalised)."""
        delta = self.delta_ref - self.gain @ (np.asarray(z, dtype=float) - self.z_ref)
        return np.clip(delta, -self.limits, self.limits)

    @property
    def closed_loop_radius(self) -> float:
        """Spectral radius of A − B K [-] (< 1: the linearised stride map is stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.a - self.b @ self.gain))))

    @property
    def open_loop_radius(self) -> float:
        """Spectral radius of A [-]."""
        return float(np.max(np.abs(np.linalg.eigvals(self.a))))


_FD_STEP = 1e-3  # finite-difference step on z and δ [normalised units]
_STRIDE_LIMITS = np.array([0.15, 1.0, 1.0])  # |δγ| [rad], |δτ| [m·g·l_o], |δf| [m·g]
_LQR_INPUT_WEIGHT = 1.0  # R = this · I against Q = I (normalised units)


def design_stride_controller(result, gains: TrackingGains | None = None) -> StrideController:
    """Linearise the model's stride map at the plan's lift-off by forward differences and design K by DLQR.

    Costs 1 + 9 + 3 simulated strides of :func:`_model_stride`.  Raises
    ValueError for a failed result, RuntimeError if a perturbed model stride
    does not reach lift-off.
    """
    _check_result(result)
    g = gains or TrackingGains()
    x_star = result.stance.x[-1].astype(float)

    def stride(dz, delta):
        x1 = _model_stride(result, x_star + np.r_[0.0, dz], delta, g)
        if x1 is None:
            raise RuntimeError(f"the model stride from the plan's lift-off + {dz}, δ = {delta} did not lift off")
        return x1[1:]

    n, m = x_star.size - 1, _STRIDE_LIMITS.size
    z0 = stride(np.zeros(n), np.zeros(m))
    a = np.column_stack([(stride(_FD_STEP * e, np.zeros(m)) - z0) / _FD_STEP for e in np.eye(n)])
    b = np.column_stack([(stride(np.zeros(n), _FD_STEP * e) - z0) / _FD_STEP for e in np.eye(m)])
    # fixed point of z' = z* + r + A dz + B δ nearest (dz, δ) = 0: [A − I, B] [dz; δ] = −r, r = z0 − z*
    step = np.linalg.lstsq(np.hstack([a - np.eye(n), b]), -(z0 - x_star[1:]), rcond=None)[0]
    r_lqr = _LQR_INPUT_WEIGHT * np.eye(m)
    p = solve_discrete_are(a, b, np.eye(n), r_lqr)
    gain = np.linalg.solve(r_lqr + b.T @ p @ b, b.T @ p @ a)
    return StrideController(x_star[1:] + step[:n], step[n:], gain, a, b, _STRIDE_LIMITS.copy())


def _check_result(result) -> None:
    if not getattr(result, "success", False) or result.a is None:
        raise ValueError(f"result ({getattr(result, 'status', result)!r}) is not a solved gait; valid: a "
                         "successful TrajoptResult")


def replay_gait(result, n_hops: int = 4, gains: TrackingGains | None = None,
                stride: StrideController | None = None) -> ReplayResult:
    """Replay a :class:`~vllsa_gym.baselines.trajopt.TrajoptResult` in ``MonopodHop-v0`` for ``n_hops`` strides.

    The run starts from the plan's stance start x^S(0) (right after touchdown).
    Each 1 ms tick the controller takes the stance or flight plan according to
    the env's stance flag (observation 6), with τ the time since that flag last
    switched, and commands :func:`_tracking_input` (feed-forward u_plan(τ) + the
    PD of :class:`TrackingGains` on α and φ in stance, on γ = φ + α in flight,
    on l in both); k_l is the plan's.  With ``stride`` (see
    :func:`design_stride_controller`, with the same ``gains``), each switch to flight reads the env's
    state z = x[1:] and sets the stride input δ for the flight and stance that
    follow (the first stance gets δ_ref).  Raises ValueError for a failed or
    empty result.
    """
    _check_result(result)
    g = gains or TrackingGains()
    S, F = result.stance, result.flight
    period_norm = S.duration + F.duration
    env = MonopodHopEnv(action_mode="full", decimation=1, target_speed=min(result.v_avg, 2.0),
                        reset_noise_scale=0.0, torque_scale=_REPLAY_INPUT_SCALE, force_scale=_REPLAY_INPUT_SCALE,
                        max_time=(n_hops + 1.5) * period_norm * MonopodParams().physical().time_unit)
    p = env.p
    T, V = p.time_unit, p.velocity_unit
    scale_x = p.state_scale()
    obs, info = env.reset(options={"initial_state": S.x[0]})
    k_action = (result.k_l - 0.5 * (K_L_MIN + K_L_MAX)) / (0.5 * (K_L_MAX - K_L_MIN))
    out = ReplayResult(result.v_avg, period_norm * T)
    stance, switch_time = bool(obs[6]), 0.0
    delta = stride.delta_ref if stride is not None else np.zeros(_STRIDE_LIMITS.size)
    marks = [(0.0, info["x"])]
    while True:
        tau = (info["time"] - switch_time) / T
        u = _tracking_input(S if stance else F, stance, tau, obs[:6], g, delta)
        action = np.array([u[0] / _REPLAY_INPUT_SCALE, u[1] / _REPLAY_INPUT_SCALE, k_action], dtype=np.float32)
        obs, _, terminated, truncated, info = env.step(action)
        if bool(obs[6]) != stance:
            stance, switch_time = bool(obs[6]), info["time"]
            if stance:
                marks.append((info["time"], info["x"]))
            elif stride is not None:
                delta = stride.input((np.r_[env.physics.q, env.physics.dq] / scale_x)[1:])
                out.stride_inputs.append(delta)
        if terminated:
            out.fell = info["fall"]
        if terminated or truncated or len(marks) > n_hops:
            break
    env.close()
    out.touchdown_times = [t for t, _ in marks]
    for (t0, x0), (t1, x1) in zip(marks[:-1], marks[1:]):
        out.hop_periods.append(t1 - t0)
        out.hop_speeds.append((x1 - x0) / (t1 - t0) / V)
    return out


__all__ = ["OpenLoopComparison", "ReplayResult", "StrideController", "TrackingGains", "design_stride_controller",
           "open_loop_comparison", "replay_gait"]
