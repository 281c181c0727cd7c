/* The single leg env's control ticks in C: controller, plant and the env's per-tick bookkeeping.

   One call of vllsa_leg_ticks() runs up to n control ticks of a LegHopEnv
   (vllsa_gym.envs.hop_env) on its MjModel / MjData, with the same arithmetic,
   in the same order, as the Python tick it replaces:

     LegHopEnv._tick  ->  LegLoop.control (the ready rule, the phase's target offset, the forward gait's
                          offsets, its ready rule and phase events: ForwardGait.offsets,
                          retracts_at_once, on_phase)
                      ->  HopController.tick (VirtualModelController.foot_state_single,
                          vllsa_knee_torque, FootLoadObserver.update, HopPhaseMachine._update_single,
                          torques_single)
                      ->  command DelayLine  ->  LegPlant.tick (JointMotor, SliderDrive.step,
                          torque_unchecked, mj_step, EnergyMeter)  ->  sensor noise, feedback
                          DelayLine  ->  LegLoop.finish_tick (events, decision flag, hop lift),
                          TickTrace / PoseTrace rows
     LegHopEnv.step   ->  reward terms, BoomHopEnv._step_terms, the end and time-limit checks
     LegHopEnv.reset  ->  after the pose: the settling, the jump command (MODE_RESET, for the
                          vector env).

   vllsa_leg_ticks_batch() runs many such legs, one after another; vllsa_gym.envs.native_library
   spreads a batch's rows over a Python thread pool (ctypes releases the GIL during a call).

   The kernel is built with the package (setup.py) against the headers of the pinned mujoco
   wheel and does not link libmujoco: vllsa_init() takes mj_step's address from the library the
   mujoco Python module loaded, before any other call.

   The state and constants come in through three double arrays whose slots are
   named in layout.h, which vllsa_gym/envs/native_tick.py writes from its field
   lists (layout_header(); the file is committed, a test checks that it is
   current): cfg (constants of the episode), st (the state carried from call to
   call: the state blocks of the Python objects themselves, each in the order of
   its STATE_FIELDS, so the Python tick and this one share them) and out (what
   this call produced); the caller draws the sensor noise
   and takes in the trace rows.  Python's float semantics are kept: IEEE
   doubles, no FMA contraction (-ffp-contract=off), min/max as Python's
   builtins pick their operands.  tests/test_native_tick.py and
   tests/test_vector_env.py check that rollouts through this kernel equal the
   Python tick's bit for bit. */

#include <math.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "layout.h"

#ifdef _WIN32
#define VLLSA_API __declspec(dllexport)
#else
#define VLLSA_API __attribute__((visibility("default")))
#endif

/* mj_step of the mujoco library the Python module loaded (vllsa_init); not linked at build time. */
typedef void (*mj_step_fn)(const mjModel *m, mjData *d);
static mj_step_fn step_physics;

/* Set mj_step's address; call once, before any other entry. */
VLLSA_API void vllsa_init(mj_step_fn mj_step_address) { step_physics = mj_step_address; }

/* The digest of this kernel's sources (leg_ticks.c and layout.h) that setup.py compiled in: the loader
   refuses a library built from other sources than those next to it. */
VLLSA_API unsigned long long vllsa_source_digest(void) { return VLLSA_SOURCE_DIGEST; }

/* The mujoco version whose headers (mjModel / mjData layout) this kernel was compiled against. */
VLLSA_API int vllsa_mujoco_version(void) { return mjVERSION_HEADER; }

/* Python's min(a, b) / max(a, b): the first argument unless the second is strictly smaller / larger. */
static double py_min(double a, double b) { return b < a ? b : a; }
static double py_max(double a, double b) { return b > a ? b : a; }
static double clip(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }
static double sign(double v) { return v > 0 ? 1.0 : (v < 0 ? -1.0 : 0.0); }

/* -- the leaf spring, eq. 1-3 (vllsa_gym.actuator *_unchecked); g = (E, I, e, A = a/L, L) ------------- */
static double spring_gain(const double *g) { /* actuator._gain: 3·E·I·e² / L³ */
  return 3.0 * g[0] * g[1] * pow(g[2], 2.0) / pow(g[4], 3.0);
}

static double spring_D(const double *g, double x, double *u_out) {
  double A = g[3];
  double u = A + 1.0 - x / g[4];
  if (u_out) *u_out = u;
  return u * u * u - A * A * A;
}

static double spring_torque(const double *g, double q, double x) {
  double D = spring_D(g, x, NULL);
  return -spring_gain(g) * cos(q) * sin(q) / D;
}

static double spring_stiffness0(const double *g, double x) { /* K(0, x) */
  double D = spring_D(g, x, NULL);
  double c = cos(0.0), s = sin(0.0);
  return spring_gain(g) * (c * c - s * s) / D;
}

static double spring_slider_force(const double *g, double q, double x) {
  double u;
  double D = spring_D(g, x, &u);
  double s = sin(q);
  return -1.5 * spring_gain(g) / g[4] * u * u * s * s / (D * D);
}

/* -- EnergyMeter.add: trapezoid, the first sample counts as its own predecessor ------------------ */
static void meter_add(double *st, int energy, int last, int has_last, double power, double dt) {
  double previous = st[has_last] != 0.0 ? st[last] : power;
  st[energy] = st[energy] + 0.5 * (previous + power) * dt;
  st[last] = power;
  st[has_last] = 1.0;
}

/* -- JointMotor -------------------------------------------------------------------------------- */
/* JointMotor.saturate: the envelope, tau_s at rest or braking, the voltage equation's line when motoring */
static double motor_saturate(const double *cfg, int base, double tau, double omega) {
  double limit = cfg[base + M_PEAK];
  if (tau * omega > 0.0) {
    double emf = cfg[base + M_V_BUS] - cfg[base + M_K_E] * fabs(omega);
    double line = emf > 0.0 ? cfg[base + M_K_T] * emf / cfg[base + M_R] : 0.0;
    limit = line < limit ? line : limit;
  }
  return tau < -limit ? -limit : (tau > limit ? limit : tau);
}

static double motor_power(const double *cfg, int base, double tau, double omega) {
  double current = tau / cfg[base + M_K_T];
  double power = cfg[base + M_R] * current * current + tau * omega;
  if (cfg[base + M_REGEN] != 0.0) return power;
  return power > 0.0 ? power : 0.0;
}

/* -- SliderDrive.step (the float path) --------------------------------------------------------- */
static void slider_step(const double *cfg, double *st, double dt, double x_cmd, double q) {
  const double *g = cfg + CFG_P_SPRING;
  double ramp_dt = cfg[CFG_S_FORCE_RAMP] * dt;
  x_cmd = clip(x_cmd, cfg[CFG_S_X_MIN], cfg[CFG_S_X_MAX]);
  double x = st[ST_SL_X];
  double error = x_cmd - x;
  double direction = fabs(error) > cfg[CFG_S_TOLERANCE] ? sign(error) : 0.0;
  int restarted = direction != st[ST_SL_DIRECTION];
  double force_limit = restarted ? 0.0 : st[ST_SL_FORCE_LIMIT];
  int commanded = direction != 0.0;
  force_limit = commanded ? py_min(force_limit + ramp_dt, cfg[CFG_S_F_STALL]) : 0.0;
  double pull = spring_slider_force(g, q, x);
  double resistance = py_max(cfg[CFG_S_F_C0] + cfg[CFG_S_MU] * fabs(pull) - direction * pull, 0.0);
  /* breakaway_force: the measured law up to x_m, its growth beyond scaled by sigma */
  double stiffness = spring_stiffness0(g, x);
  double beyond = stiffness - spring_stiffness0(g, cfg[CFG_S_X_MEASURED_MAX]);
  beyond = beyond * (beyond > 0.0);
  double breakaway = py_max(cfg[CFG_S_BREAKAWAY] * (stiffness + (cfg[CFG_S_BREAKAWAY_SCALE_BEYOND] - 1.0) * beyond),
                            resistance);
  int was_moving = st[ST_SL_V] != 0.0 && !restarted;
  int moving = commanded && (was_moving || force_limit >= breakaway);
  double moving_fraction = was_moving ? 1.0 : clip((force_limit - breakaway) / ramp_dt, 0.0, 1.0);
  force_limit = moving ? py_max(force_limit, resistance) : force_limit;
  double line_speed = cfg[CFG_S_V_NL] * py_max(1.0 - resistance / cfg[CFG_S_F_STALL], 0.0);
  double speed = moving ? py_min(cfg[CFG_S_V_SET], line_speed) * moving_fraction : 0.0;
  double step = py_min(speed * dt, fabs(error)) * direction;
  double drive_force = moving ? resistance : force_limit;
  double power = commanded ? cfg[CFG_S_P_HOLD] + drive_force * cfg[CFG_S_V_NL] / cfg[CFG_S_ETA] : cfg[CFG_S_P_HOLD];
  meter_add(st, ST_SL_ENERGY, ST_SL_LAST_POWER, ST_SL_HAS_LAST, power, dt);
  st[ST_SL_POWER] = power;
  st[ST_SL_SPEED] = speed;
  st[ST_SL_X] = x + step;
  st[ST_SL_V] = step / dt;
  st[ST_SL_FORCE_LIMIT] = force_limit;
  st[ST_SL_DIRECTION] = direction;
}

/* -- DelayLine: ticks pushes of delay, holding the first value until filled ---------------------- */
static void delay_push(double *buf, int width, int ticks, double *start, double *count, double *value) {
  if (ticks == 0) return;
  int cap = ticks + 1, s = (int)*start, n = (int)*count;
  if (n < cap) {
    memcpy(buf + ((s + n) % cap) * width, value, sizeof(double) * width);
    *count = n + 1;
  } else {
    memcpy(buf + s * width, value, sizeof(double) * width); /* the oldest leaves, the new one enters */
    s = (s + 1) % cap;
    *start = s;
  }
  memcpy(value, buf + ((int)*start) * width, sizeof(double) * width);
}

/* -- FootLoadObserver.update ---------------------------------------------------------------------------- */
/* F̂_z [N], the ground's force on the foot over the last tick (vllsa_gym/leg_dynamics.py has the model); the
   tick's generalized momentum goes to momentum[2] (the caller stores it once the tick cannot fail). */
static double observe_load(const double *cfg, const double *st, double theta_H, double theta_K, double dtheta_H,
                           double dtheta_K, double j00, double j01, double j10, double j11, double tau_hip,
                           double tau_knee, double *momentum) {
  const double *c = cfg + CFG_OB_INERTIA;
  double a1 = c[0], a2 = c[1], a3 = c[2], a4 = c[3], b1 = c[4], b2 = c[5], w_xx = c[6], w_xz = c[7], w_zz = c[8];
  double shank = theta_H - theta_K;
  double c_s = cos(shank), s_s = sin(shank);
  double w_s = dtheta_H - dtheta_K;
  double vx_h = b1 * cos(theta_H) + b2 * c_s, vx_k = -(b2 * c_s);
  double vz_h = b1 * sin(theta_H) + b2 * s_s, vz_k = -(b2 * s_s);
  double ux_h = w_xx * vx_h + w_xz * vz_h, ux_k = w_xx * vx_k + w_xz * vz_k;
  double uz_h = w_xz * vx_h + w_zz * vz_h, uz_k = w_xz * vx_k + w_zz * vz_k;
  double c_k = cos(theta_K);
  double m11 = a1 + 2.0 * a3 * c_k - (vx_h * ux_h + vz_h * uz_h);
  double m12 = -(a4 + a3 * c_k) - (vx_h * ux_k + vz_h * uz_k);
  double m22 = a2 - (vx_k * ux_k + vz_k * uz_k);
  double p_hip = m11 * dtheta_H + m12 * dtheta_K;
  double p_knee = m12 * dtheta_H + m22 * dtheta_K;
  double sx = vx_h * dtheta_H + vx_k * dtheta_K;
  double sz = vz_h * dtheta_H + vz_k * dtheta_K;
  double wx = w_xx * sx + w_xz * sz, wz = w_xz * sx + w_zz * sz;
  double beta_hip = wx * sz - wz * sx;
  double beta_knee = -(a3 * sin(theta_K) * dtheta_H * w_s) - b2 * w_s * (wx * s_s - wz * c_s);
  momentum[0] = p_hip;
  momentum[1] = p_knee;
  if (st[ST_OB_PRIMED] == 0.0) return 0.0;
  double r_hip = (p_hip - st[ST_OB_P_HIP_LAST]) / cfg[CFG_OB_DT] - beta_hip - tau_hip;
  double r_knee = (p_knee - st[ST_OB_P_KNEE_LAST]) / cfg[CFG_OB_DT] - beta_knee - tau_knee;
  double l00 = j00 - ux_h, l01 = -j10 - uz_h;
  double l10 = j01 - ux_k, l11 = -j11 - uz_k;
  return (l00 * r_knee - l10 * r_hip) / (l00 * l11 - l01 * l10);
}

/* -- HopPhaseMachine._enter_single --------------------------------------------------------------- */
static void enter_phase(const double *cfg, double *st, double *out, int phase) {
  st[ST_PM_PHASE] = phase;
  st[ST_PM_START] = st[ST_PM_TICK];
  st[ST_PM_DEADLINE] = st[ST_PM_TICK] + cfg[CFG_TIMEOUT + phase];
  st[ST_PM_TD_N] = st[ST_PM_SETTLE_N] = 0.0;
  st[ST_PM_ARMED] = st[ST_PM_RELEASED] = 0.0;
  if (phase == PHASE_EXTENSION) st[ST_PM_HOPS] += 1.0;
  out[OUT_NEW_PHASE] = phase;
}

/* HopPhaseMachine._update_single: advances st's machine; returns 1 and sets out[OUT_NEW_PHASE] on a change. */
static int machine_update(const double *cfg, double *st, double *out, double h, double h_dot, double theta_K,
                          int ready, double foot_load) {
  double tick = st[ST_PM_TICK] = st[ST_PM_TICK] + 1.0;
  int p = (int)st[ST_PM_PHASE];
  int next = -1, td = 0, quiet = 0;
  if (p == PHASE_EXTENSION) {
    if (h >= cfg[CFG_H_E_REACHED]) next = PHASE_RETRACTION;
  } else if (p == PHASE_RETRACTION) {
    if (ready || tick >= st[ST_PM_RELEASE_BY]) st[ST_PM_RELEASED] = 1.0; /* ready, or the bound or the apex */
    if (st[ST_PM_RELEASED] != 0.0) {
      if (h <= cfg[CFG_H_R_REACHED]) next = PHASE_EXTEND_BACK;
      else if (theta_K >= cfg[CFG_KNEE_LIMIT]) next = PHASE_EXTEND_BACK;
    }
  } else if (p == PHASE_EXTEND_BACK) {
    if (h_dot > cfg[CFG_ARM_RATE]) st[ST_PM_ARMED] = 1.0;
    if (cfg[CFG_TD_CURRENT] != 0.0) /* an external load (the ground), the knee off its stops */
      td = st[ST_PM_ARMED] != 0.0 && cfg[CFG_KNEE_CLEAR] <= theta_K && theta_K < cfg[CFG_KNEE_LIMIT] &&
           foot_load >= cfg[CFG_TD_LOAD];
    else /* compressed and shortening (joints only) */
      td = st[ST_PM_ARMED] != 0.0 && h <= cfg[CFG_TD_DEPTH] && h_dot <= cfg[CFG_TD_RATE];
  } else if (p == PHASE_LANDING) {
    quiet = fabs(h_dot) < cfg[CFG_SETTLE_RATE];
    if (cfg[CFG_CONTINUOUS_HOPS] != 0.0 && st[ST_PM_HOPS] < cfg[CFG_N_HOPS] && h <= cfg[CFG_H0_HIGH])
      next = PHASE_EXTENSION; /* crouched: the next jump, from the crouch as from rest */
  } else if (p == PHASE_STANCE && st[ST_PM_HOPS] < cfg[CFG_N_HOPS]) {
    quiet = fabs(h_dot) < cfg[CFG_SETTLE_RATE] && cfg[CFG_H0_LOW] <= h && h <= cfg[CFG_H0_HIGH];
  }
  st[ST_PM_TD_N] = td ? st[ST_PM_TD_N] + 1.0 : 0.0;
  st[ST_PM_SETTLE_N] = quiet ? st[ST_PM_SETTLE_N] + 1.0 : 0.0;
  if (next < 0) {
    if (st[ST_PM_TD_N] >= cfg[CFG_N_TD]) next = PHASE_LANDING;
    else if (st[ST_PM_SETTLE_N] >= cfg[CFG_N_SETTLE]) next = p == PHASE_LANDING ? PHASE_STANCE : PHASE_EXTENSION;
    else if (tick >= st[ST_PM_DEADLINE]) next = p + 1;
  }
  if (next < 0) return 0;
  enter_phase(cfg, st, out, next);
  if (next == PHASE_RETRACTION) { /* the wait ends at the bound or at the flight's apex, t = h_dot/g */
    if (cfg[CFG_APEX_RATE] > 0.0) {
      double apex = h_dot > 0.0 ? ceil(h_dot * cfg[CFG_APEX_RATE] - 1e-9) : 1.0;
      st[ST_PM_RELEASE_BY] = tick + py_min(cfg[CFG_WAIT_TICKS], py_max(1.0, apex));
    } else {
      st[ST_PM_RELEASE_BY] = tick + cfg[CFG_WAIT_TICKS];
    }
  }
  return 1;
}

/* One event of LegLoop.finish_tick's loop over the machine's events: logged at the loop's tick count; entering
   RETRACTION withdraws the policy's decision, LANDING pays the hop's peak foot height as its lift. */
static void record_event(double *st, double *out, int phase) {
  int n = (int)out[OUT_N_EVENTS];
  double *row = out + OUT_EVENTS + EVENT_WIDTH * n;
  row[0] = st[ST_LOOP_TICK];
  row[1] = phase;
  row[2] = 0.0;
  if (phase == PHASE_RETRACTION) st[ST_LOOP_DECIDED] = 0.0;
  if (phase == PHASE_LANDING) {
    row[2] = out[OUT_LANDED] = st[ST_LOOP_HOP_PEAK];
    st[ST_LOOP_HOP_PEAK] = 0.0;
  }
  out[OUT_N_EVENTS] = n + 1;
}

/* -- the forward gait (vllsa_gym.forward_gait; its functions of the same names) -------------------- */
static double no_slip_path(double d_start, double v, double t, double limit) {
  double d = d_start - v * t;
  return d > -limit ? d : -limit;
}

static double flight_time(double z0, double vz, double z_land, double g) {
  double disc = vz * vz + 2.0 * g * (z0 - z_land);
  if (disc < 0.0) return vz / g;
  return (vz + sqrt(disc)) / g;
}

static double plan_speed(double x_td, double v_in, double t_c, double t_push, double t_fl, double vz, int hops_left,
                         double aim, double g) {
  double a = x_td + v_in * t_c;
  double b = t_push + (double)(hops_left - 1) * (t_fl + t_c + t_push) + vz / g;
  return py_max((aim - a) / b, 0.0);
}

/* ForwardGait.holding: the obstacle hop's flight still holds the tuck at the loop's tick count. */
static int gait_holding(const double *cfg, const double *st) {
  double t = (st[ST_LOOP_TICK] - st[ST_GT_LO_TICK]) * cfg[CFG_GT_DT];
  double foot = st[ST_GT_X_HAT] + st[ST_GT_V_HAT] * t + cfg[CFG_GT_D_R] - cfg[CFG_GT_FOOT_RADIUS];
  double z = st[ST_GT_Z0] + st[ST_GT_VZ] * t - 0.5 * cfg[CFG_GT_G] * t * t;
  return foot < cfg[CFG_GT_FAR] && (st[ST_GT_VZ] - cfg[CFG_GT_G] * t > 0.0 || z >= cfg[CFG_GT_CLEAR_HEIGHT]);
}

/* ForwardGait.offsets: the gait's (Δd, Δh) in the phase the tick starts in, at the loop's tick count. */
static void gait_offsets(const double *cfg, const double *st, int phase, double *dd, double *dh) {
  double s = cfg[CFG_GT_TRAVEL];
  *dd = 0.0;
  *dh = 0.0;
  if (phase == PHASE_EXTEND_BACK && st[ST_GT_LIFT_OFFS] > 0.0) {
    if (st[ST_GT_LIFT_OFFS] == cfg[CFG_GT_OBSTACLE_HOP] && gait_holding(cfg, st)) {
      *dd = s * (cfg[CFG_GT_D_R] - cfg[CFG_GT_D_E]);
      *dh = cfg[CFG_GT_H_R] - cfg[CFG_GT_H_E];
    } else {
      *dd = s * (st[ST_GT_D_PLACE] - cfg[CFG_GT_D_E]);
    }
  } else if (st[ST_GT_IN_STANCE] != 0.0) {
    if (phase == PHASE_LANDING || phase == PHASE_STANCE) {
      double t = (st[ST_LOOP_TICK] - st[ST_GT_STANCE_START]) * cfg[CFG_GT_DT];
      *dd = s * (no_slip_path(st[ST_GT_D_TD], st[ST_GT_V_IN], t, cfg[CFG_GT_REACH])
                 - (phase == PHASE_LANDING ? cfg[CFG_GT_LANDING_D] : cfg[CFG_GT_D_0]));
    } else if (phase == PHASE_EXTENSION) {
      double t = (st[ST_LOOP_TICK] - st[ST_GT_PUSH_START]) * cfg[CFG_GT_DT];
      *dd = s * (no_slip_path(st[ST_GT_D_PUSH], st[ST_GT_V_STAR], t, cfg[CFG_GT_REACH]) - cfg[CFG_GT_D_E]);
    }
  }
}

/* ForwardGait._lift_off: the push's sweep and speed, the plan, the next placement (d along the travel). */
static void gait_lift_off(const double *cfg, double *st, double d, double h, double h_dot) {
  double tick = st[ST_LOOP_TICK], g = cfg[CFG_GT_G], r = cfg[CFG_GT_FOOT_RADIUS];
  double ticks = tick - st[ST_GT_PUSH_START];
  double t_push = (ticks > 1.0 ? ticks : 1.0) * cfg[CFG_GT_DT];
  double sweep = st[ST_GT_D_PUSH] - d;
  double v_hat = sweep / t_push;
  double lift_offs = st[ST_GT_LIFT_OFFS] + 1.0;
  double z0 = h + r;
  double x_lo = st[ST_GT_X_HAT] + sweep;
  int hops_left = (int)cfg[CFG_GT_OBSTACLE_HOP] - (int)lift_offs;
  double t_fl = flight_time(z0, h_dot, cfg[CFG_GT_H_E] + r, g);
  double x_td = x_lo + v_hat * t_fl;
  double t_c = st[ST_GT_T_C] > 0.0 ? st[ST_GT_T_C] : t_push;
  double v_star = 0.0;
  if (hops_left > 0) v_star = plan_speed(x_td, v_hat, t_c, t_push, t_fl, h_dot, hops_left, cfg[CFG_GT_AIM], g);
  double d_place = cfg[CFG_GT_D_0] + v_hat * t_c;
  double reach = cfg[CFG_GT_REACH], near = cfg[CFG_GT_NEAR], top = reach;
  if (x_td < near && near - r - x_td < top) top = near - r - x_td;
  d_place = d_place > top ? top : d_place;
  d_place = d_place < -reach ? -reach : d_place;
  st[ST_GT_LIFT_OFFS] = lift_offs;
  st[ST_GT_IN_STANCE] = 0.0;
  st[ST_GT_T_C] = t_c;
  st[ST_GT_V_HAT] = v_hat;
  st[ST_GT_V_STAR] = v_star;
  st[ST_GT_D_PLACE] = d_place;
  st[ST_GT_X_HAT] = x_lo;
  st[ST_GT_LO_TICK] = tick;
  st[ST_GT_Z0] = z0;
  st[ST_GT_VZ] = h_dot;
}

/* ForwardGait.on_phase: the machine entered phase this tick, the foot at (d, h) (d along the leg's x) moving
   at h_dot. */
static void gait_on_phase(const double *cfg, double *st, int phase, double d, double h, double h_dot) {
  double tick = st[ST_LOOP_TICK];
  d = cfg[CFG_GT_TRAVEL] * d;
  if (phase == PHASE_LANDING) {
    if (st[ST_GT_LIFT_OFFS] > 0.0)
      st[ST_GT_X_HAT] = st[ST_GT_X_HAT] + st[ST_GT_V_HAT] * ((tick - st[ST_GT_LO_TICK]) * cfg[CFG_GT_DT]);
    st[ST_GT_STANCE_START] = tick;
    st[ST_GT_D_TD] = d;
    st[ST_GT_IN_STANCE] = 1.0;
    st[ST_GT_V_IN] = st[ST_GT_V_HAT];
  } else if (phase == PHASE_EXTENSION && st[ST_GT_IN_STANCE] != 0.0 && st[ST_GT_LIFT_OFFS] > 0.0) {
    st[ST_GT_T_C] = (tick - st[ST_GT_STANCE_START]) * cfg[CFG_GT_DT];
    st[ST_GT_X_HAT] = st[ST_GT_X_HAT] + (st[ST_GT_D_TD] - d);
    st[ST_GT_PUSH_START] = tick;
    st[ST_GT_D_PUSH] = d;
  } else if (phase == PHASE_RETRACTION) {
    gait_lift_off(cfg, st, d, h, h_dot);
  } else if (phase == PHASE_STANCE) { /* the final stance holds the foot where the landing left it */
    st[ST_GT_STANCE_START] = tick;
    st[ST_GT_D_TD] = d;
    st[ST_GT_V_IN] = 0.0;
    st[ST_GT_IN_STANCE] = 1.0;
  }
}

/* ForwardGait.on_jump: the first push starts from d_0 at the first speed. */
static void gait_on_jump(const double *cfg, double *st) {
  st[ST_GT_STANCE_START] = st[ST_GT_PUSH_START] = st[ST_LOOP_TICK];
  st[ST_GT_D_TD] = st[ST_GT_D_PUSH] = cfg[CFG_GT_D_0];
  st[ST_GT_IN_STANCE] = 1.0;
  st[ST_GT_V_STAR] = cfg[CFG_GT_FIRST_SPEED];
}

/* HopPhaseMachine.command_jump: INITIAL -> EXTENSION, its event logged by the next tick. */
static void command_jump(const double *cfg, double *st, double *out) {
  if ((int)st[ST_PM_PHASE] != PHASE_INITIAL) return;
  enter_phase(cfg, st, out, PHASE_EXTENSION);
  st[ST_PENDING + (st[ST_PENDING] >= 0.0)] = PHASE_EXTENSION; /* after a reset's, when no tick ran since */
}

/* -- the env's MuJoCo-side quantities ------------------------------------------------------------ */
static int touches(const mjData *d, int geom) {
  for (int k = 0; k < d->ncon; k++)
    if (d->contact[k].geom[0] == geom || d->contact[k].geom[1] == geom) return 1;
  return 0;
}

/* LegPlant.beyond_obstacle: the hip, knee and foot, each less its half-thickness, past the obstacle's far face
   in the obstacle box's frame. */
static int beyond_obstacle(const mjModel *m, const mjData *d, const double *cfg) {
  int g = (int)cfg[CFG_OBSTACLE_GEOM];
  const double *c = d->geom_xpos + 3 * g, *e = d->geom_xmat + 9 * g;
  double a = m->geom_size[3 * g];
  for (int k = 0; k < 3; k++) {
    const double *p = d->site_xpos + 3 * (int)cfg[CFG_CLEAR_SITES + k];
    if ((p[0] - c[0]) * e[0] + (p[1] - c[1]) * e[3] + (p[2] - c[2]) * e[6] - cfg[CFG_CLEAR_MARGINS + k] <= a) return 0;
  }
  return 1;
}

static double arc(const double *cfg, const mjData *d) {
  return cfg[CFG_BOOM_RADIUS] * d->qpos[(int)cfg[CFG_YAW_QPOS]];
}

/* LegPlant.tick after the torques are known: slider, spring torque, physics, checks, power.
   sens receives the Sensors fields (SENS_*). */
static void plant_tick(const mjModel *m, mjData *d, const double *cfg, double *st, double tau_hip, double tau_knee,
                       double slider_target, double *sens) {
  const double dt = cfg[CFG_CONTROL_DT];
  const int knee_qpos = (int)cfg[CFG_KNEE_QPOS], knee_qvel = (int)cfg[CFG_KNEE_QVEL];
  const int hip_qpos = (int)cfg[CFG_HIP_QPOS], hip_qvel = (int)cfg[CFG_HIP_QVEL];
  tau_hip = motor_saturate(cfg, CFG_HIP_MOTOR, tau_hip, d->qvel[hip_qvel]);
  tau_knee = motor_saturate(cfg, CFG_KNEE_MOTOR, tau_knee, d->qvel[knee_qvel]);
  /* LegPlant.deflection (the plant's nominal θ0, i, q_max), for the slider and then the spring torque */
  double q = (d->qpos[knee_qpos] - cfg[CFG_P_THETA0]) / cfg[CFG_P_I];
  q = q < 0.0 ? 0.0 : (q > cfg[CFG_P_Q_MAX] ? cfg[CFG_P_Q_MAX] : q);
  slider_step(cfg, st, dt, slider_target, q);
  double tau_vllsa = 0.0;
  if (cfg[CFG_P_CONNECTED] != 0.0) tau_vllsa = spring_torque(cfg + CFG_P_SPRING, q, st[ST_SL_X]) / cfg[CFG_P_I];
  st[ST_TAU_VLLSA] = tau_vllsa;
  d->qfrc_applied[knee_qvel] = tau_vllsa;
  d->ctrl[(int)cfg[CFG_HIP_ACTUATOR]] = tau_hip;
  d->ctrl[(int)cfg[CFG_KNEE_ACTUATOR]] = tau_knee;
  for (int k = 0; k < (int)cfg[CFG_SUBSTEPS]; k++) step_physics(m, d);
  st[ST_TAU_MOTOR_HIP] = tau_hip;
  st[ST_TAU_MOTOR_KNEE] = tau_knee;
  double sum_q = 0.0, sum_v = 0.0;
  for (int k = 0; k < m->nq; k++) sum_q += d->qpos[k];
  for (int k = 0; k < m->nv; k++) sum_v += d->qvel[k];
  if (!isfinite(sum_q + sum_v)) {
    st[ST_SIM_ERROR] = SIM_ERROR_NON_FINITE;
  } else {
    static const int unstable[3] = {mjWARN_BADQACC, mjWARN_BADQVEL, mjWARN_BADQPOS};
    for (int k = 0; k < 3; k++)
      if (d->warning[unstable[k]].number) {
        st[ST_SIM_ERROR] = SIM_ERROR_UNSTABLE + k;
        break;
      }
  }
  double w_hip = d->qvel[hip_qvel], w_knee = d->qvel[knee_qvel];
  double p_hip = motor_power(cfg, CFG_HIP_MOTOR, tau_hip, w_hip);
  double p_knee = motor_power(cfg, CFG_KNEE_MOTOR, tau_knee, w_knee);
  meter_add(st, ST_HIP_ENERGY, ST_HIP_LAST_POWER, ST_HIP_HAS_LAST, p_hip, dt);
  meter_add(st, ST_KNEE_ENERGY, ST_KNEE_LAST_POWER, ST_KNEE_HAS_LAST, p_knee, dt);
  st[ST_POWER_HIP] = p_hip;
  st[ST_POWER_KNEE] = p_knee;
  sens[SENS_THETA_H] = d->qpos[hip_qpos];
  sens[SENS_THETA_K] = d->qpos[knee_qpos];
  sens[SENS_DTHETA_H] = w_hip;
  sens[SENS_DTHETA_K] = w_knee;
  sens[SENS_SLIDER_X] = st[ST_SL_X];
  sens[SENS_CURRENT_HIP] = tau_hip / cfg[CFG_HIP_MOTOR + M_K_T];
  sens[SENS_CURRENT_KNEE] = tau_knee / cfg[CFG_KNEE_MOTOR + M_K_T];
}

/* One LegHopEnv._tick.  Returns STATUS_OK, or STATUS_CONTROLLER_INPUT / STATUS_CONTROLLER_OUTPUT when
   the controller would raise (nothing of the tick is done then: Python reruns it and raises). */
static int env_tick(const mjModel *m, mjData *d, const double *cfg, double *st, double *out, const double *noise) {
  const double *in = st + ST_MEASURED;
  double theta_H = in[SENS_THETA_H], theta_K = in[SENS_THETA_K];
  double dtheta_H = in[SENS_DTHETA_H], dtheta_K = in[SENS_DTHETA_K], slider_x = in[SENS_SLIDER_X];
  int phase = (int)st[ST_PM_PHASE];
  /* LegLoop.control: actions.phase_offset, then the ready rule (LegLoop.ready) */
  double off_d = 0.0, off_h = 0.0;
  if (phase != PHASE_INITIAL) {
    off_d = st[ST_LOOP_DD];
    off_h = phase == PHASE_RETRACTION ? st[ST_LOOP_DH_RETRACT] : st[ST_LOOP_DH_EXTEND];
  }
  int ready = st[ST_LOOP_DECIDED] != 0.0 && fabs(slider_x - st[ST_LOOP_SLIDER_TARGET]) <= cfg[CFG_TOLERANCE];
  if (cfg[CFG_GAIT] != 0.0) { /* the gait's offsets; ForwardGait.retracts_at_once */
    double gait_d, gait_h;
    gait_offsets(cfg, st, phase, &gait_d, &gait_h);
    off_d = off_d + gait_d;
    off_h = off_h + gait_h;
    ready = ready || st[ST_GT_LIFT_OFFS] == cfg[CFG_GT_OBSTACLE_HOP];
  }
  /* VirtualModelController.foot_state_single */
  if (!isfinite(theta_H + theta_K + dtheta_H + dtheta_K)) return STATUS_CONTROLLER_INPUT;
  double L_T = cfg[CFG_L_T], L_S = cfg[CFG_L_S];
  double shank = theta_H - theta_K;
  double c_t = L_T * cos(theta_H), s_t = L_T * sin(theta_H);
  double c_s = L_S * cos(shank), s_s = L_S * sin(shank);
  double j00 = c_t + c_s, j10 = -s_t - s_s, j01 = -c_s, j11 = s_s;
  double fd = s_t + s_s, fh = c_t + c_s;
  double fd_dot = j00 * dtheta_H - c_s * dtheta_K, fh_dot = j10 * dtheta_H + s_s * dtheta_K;
  /* HopController.vllsa_knee_torque: the controller's nominal spring */
  double tau_est = 0.0;
  if (cfg[CFG_C_CONNECTED] != 0.0) {
    double q = py_min(py_max((theta_K - cfg[CFG_C_THETA0]) / cfg[CFG_C_I], 0.0), cfg[CFG_C_Q_MAX]);
    tau_est = spring_torque(cfg + CFG_C_SPRING, q, slider_x) / cfg[CFG_C_I];
  }
  /* FootLoadObserver.update: the ground's force on the foot from the drives' torques and the joints */
  double momentum[2];
  double foot_load = observe_load(cfg, st, theta_H, theta_K, dtheta_H, dtheta_K, j00, j01, j10, j11,
                                  cfg[CFG_C_K_T_HIP] * in[SENS_CURRENT_HIP],
                                  cfg[CFG_C_K_T_KNEE] * in[SENS_CURRENT_KNEE] + tau_est, momentum);
  if (!isfinite(fh + fh_dot + theta_K + foot_load)) return STATUS_CONTROLLER_INPUT;
  double saved[N_MACHINE]; /* the machine's slots: the only state changed before the torque check */
  memcpy(saved, st + ST_PM_TICK, sizeof saved);
  out[OUT_NEW_PHASE] = -1.0;
  int changed = machine_update(cfg, st, out, fh, fh_dot, theta_K, ready, foot_load);
  /* HopPhaseMachine.r_d, kp, kd, contact; VirtualModelController.torques_single */
  int p = (int)st[ST_PM_PHASE];
  int target = (p == PHASE_RETRACTION && st[ST_PM_RELEASED] == 0.0) ? PHASE_EXTENSION : p;
  double r0 = cfg[CFG_TARGETS + 2 * target], r1 = cfg[CFG_TARGETS + 2 * target + 1];
  if (off_d != 0.0 || off_h != 0.0) {
    r0 = r0 + off_d;
    r1 = r1 + off_h;
  }
  double F_d = cfg[CFG_KP + 2 * p] * (r0 - fd) - cfg[CFG_KD + 2 * p] * fd_dot;
  double F_h = cfg[CFG_KP + 2 * p + 1] * (r1 - fh) - cfg[CFG_KD + 2 * p + 1] * fh_dot;
  if (cfg[CFG_CONTACT + p] != 0.0) F_h += cfg[CFG_WEIGHT];
  double tau_hip = j00 * F_d + j10 * F_h;
  double tau_kn = j01 * F_d + j11 * F_h - tau_est;
  if (!isfinite(tau_hip + tau_kn)) {
    memcpy(st + ST_PM_TICK, saved, sizeof saved);
    return STATUS_CONTROLLER_OUTPUT;
  }
  double peak_h = cfg[CFG_C_PEAK_HIP], peak_k = cfg[CFG_C_PEAK_KNEE];
  tau_hip = tau_hip > peak_h ? peak_h : (tau_hip < -peak_h ? -peak_h : tau_hip);
  tau_kn = tau_kn > peak_k ? peak_k : (tau_kn < -peak_k ? -peak_k : tau_kn);
  st[ST_OB_P_HIP_LAST] = momentum[0]; /* the observer's state, once the tick cannot fail */
  st[ST_OB_P_KNEE_LAST] = momentum[1];
  st[ST_OB_PRIMED] = 1.0;
  if (changed && cfg[CFG_GAIT] != 0.0) gait_on_phase(cfg, st, p, fd, fh, fh_dot); /* LegLoop.control */
  /* command delay, plant, feedback delay */
  double command[2] = {tau_hip, tau_kn};
  delay_push(st + ST_CMD_BUFFER, 2, (int)cfg[CFG_CMD_LATENCY], st + ST_CMD_START, st + ST_CMD_COUNT, command);
  double sens[SENS_SIZE];
  plant_tick(m, d, cfg, st, command[0], command[1], st[ST_LOOP_SLIDER_TARGET], sens);
  memcpy(st + ST_SENSORS, sens, sizeof sens);
  if (noise) { /* LegHopEnv._measure: encoder, rate and current noise, drawn by the caller in this order */
    static const int noisy[N_NOISE] = {SENS_THETA_H, SENS_THETA_K, SENS_DTHETA_H, SENS_DTHETA_K, SENS_CURRENT_HIP,
                                       SENS_CURRENT_KNEE};
    for (int k = 0; k < N_NOISE; k++) sens[noisy[k]] = sens[noisy[k]] + noise[k];
  }
  delay_push(st + ST_FB_BUFFER, SENS_SIZE, (int)cfg[CFG_FB_LATENCY], st + ST_FB_START, st + ST_FB_COUNT, sens);
  memcpy(st + ST_MEASURED, sens, sizeof sens);
  st[ST_LOOP_TICK] += 1.0;
  /* the env's events: those queued from outside the ticks (reset, jump command), then this tick's */
  out[OUT_LANDED] = -1.0;
  for (int k = 0; k < N_PENDING && st[ST_PENDING + k] >= 0.0; k++) {
    record_event(st, out, (int)st[ST_PENDING + k]);
    st[ST_PENDING + k] = -1.0;
  }
  if (changed) record_event(st, out, p);
  if (p == PHASE_EXTENSION || p == PHASE_RETRACTION || p == PHASE_EXTEND_BACK) {
    double foot = d->site_xpos[3 * (int)cfg[CFG_FOOT_SITE] + 2] - cfg[CFG_FOOT_RADIUS];
    st[ST_LOOP_HOP_PEAK] = py_max(st[ST_LOOP_HOP_PEAK], foot);
  }
  return STATUS_OK;
}

/* What the env's info reads from MuJoCo after the call (LegPlant.hip_height, foot_height, foot_in_contact,
   the boom's arc). */
static void row_info(const mjData *d, const double *cfg, double *info) {
  info[0] = d->site_xpos[3 * (int)cfg[CFG_HIP_SITE] + 2];
  info[1] = d->site_xpos[3 * (int)cfg[CFG_FOOT_SITE] + 2] - cfg[CFG_FOOT_RADIUS];
  int foot = (int)cfg[CFG_FOOT_GEOM], floor = (int)cfg[CFG_FLOOR_GEOM];
  info[2] = 0.0;
  for (int k = 0; k < d->ncon; k++) {
    const int *g = d->contact[k].geom;
    if ((g[0] == foot && g[1] == floor) || (g[1] == foot && g[0] == floor)) {
      info[2] = 1.0;
      break;
    }
  }
  info[3] = cfg[CFG_BOOM] != 0.0 ? arc(cfg, d) : 0.0;
}

static void row_outputs(const mjData *d, const double *cfg, double *out) {
  double info[4];
  row_info(d, cfg, info);
  out[OUT_HIP_HEIGHT] = info[0];
  out[OUT_FOOT_HEIGHT] = info[1];
  out[OUT_CONTACT] = info[2];
  out[OUT_ARC] = info[3];
}

/* TickTrace.append (and PoseTrace.append when width holds the poses): one row of the tick just run. */
static void trace_row(const mjModel *m, const mjData *d, const double *cfg, const double *st, double *row,
                      int width) {
  const double *s = st + ST_SENSORS;
  double values[TRACE_BASIC] = {
      st[ST_LOOP_TICK] * 1e-3, s[SENS_THETA_H], s[SENS_THETA_K], s[SENS_DTHETA_H], s[SENS_DTHETA_K],
      s[SENS_SLIDER_X], st[ST_LOOP_SLIDER_TARGET], st[ST_TAU_MOTOR_HIP], st[ST_TAU_MOTOR_KNEE], st[ST_TAU_VLLSA],
      st[ST_POWER_HIP], st[ST_POWER_KNEE], st[ST_SL_POWER], st[ST_HIP_ENERGY], st[ST_KNEE_ENERGY],
      st[ST_SL_ENERGY], st[ST_PM_PHASE], 0.0, 0.0, 0.0, 0.0};
  double info[4];
  row_info(d, cfg, info);
  values[TRACE_BASIC - 4] = info[1]; /* foot height */
  values[TRACE_BASIC - 3] = info[0]; /* hip height */
  values[TRACE_BASIC - 2] = info[2]; /* contact */
  values[TRACE_BASIC - 1] = info[3] - cfg[CFG_ARC_START];
  memcpy(row, values, sizeof values);
  if (width == TRACE_BASIC) return;
  int nb = m->nbody - 1; /* every body but the world: positions, quaternions, then the foot point */
  memcpy(row + TRACE_BASIC, d->xpos + 3, sizeof(double) * 3 * nb);
  memcpy(row + TRACE_BASIC + 3 * nb, d->xquat + 4, sizeof(double) * 4 * nb);
  memcpy(row + TRACE_BASIC + 7 * nb, d->site_xpos + 3 * (int)cfg[CFG_FOOT_SITE], sizeof(double) * 3);
}

static int run_ticks(const mjModel *m, mjData *d, const double *cfg, double *st, double *out, const double *noise,
                     double *trace, int trace_width, int n, int check_end);

/* Up to n ticks in one of three modes:
   MODE_SETTLE  all n ticks, no end checks (LegHopEnv.reset's settling);
   MODE_STEP    LegHopEnv.step: reward terms (OUT_LIFT ... OUT_COLLISION come in as the step's terms so far),
                stopping at the episode's end or time limit;
   MODE_RESET   the rest of LegHopEnv.reset after the pose is set: n settling ticks, their events dropped,
                the jump command, and (boom) the arc as the first step's reference.
   noise: NULL, or N_NOISE sensor-noise samples per tick; trace: NULL, or trace_width values per tick
   (TRACE_BASIC: TickTrace's row; more: PoseTrace's poses after it).  Returns the ticks done;
   out[OUT_STATUS] says why it stopped; out[OUT_HIP_HEIGHT ...] hold the info's MuJoCo quantities
   afterwards. */
VLLSA_API int vllsa_leg_ticks(const mjModel *m, mjData *d, const double *cfg, double *st, double *out, const double *noise,
                    double *trace, int trace_width, int n, int mode) {
  out[OUT_N_EVENTS] = 0.0;
  out[OUT_STATUS] = STATUS_OK;
  int done = run_ticks(m, d, cfg, st, out, noise, trace, trace_width, n, mode == MODE_STEP);
  if (mode == MODE_RESET && out[OUT_STATUS] == STATUS_OK) {
    out[OUT_N_EVENTS] = 0.0;
    command_jump(cfg, st, out);
    if (cfg[CFG_GAIT] != 0.0) gait_on_jump(cfg, st); /* LegLoop.command_jump: ForwardGait.on_jump */
    if (cfg[CFG_BOOM] != 0.0) st[ST_ARC_LAST] = arc(cfg, d);
  }
  out[OUT_DONE] = done;
  row_outputs(d, cfg, out);
  return done;
}

static int run_ticks(const mjModel *m, mjData *d, const double *cfg, double *st, double *out, const double *noise,
                     double *trace, int trace_width, int n, int check_end) {
  int done = 0;
  while (done < n) {
    int status = env_tick(m, d, cfg, st, out, noise ? noise + N_NOISE * done : NULL);
    if (status != STATUS_OK) {
      out[OUT_STATUS] = status;
      return done;
    }
    if (trace) trace_row(m, d, cfg, st, trace + (size_t)trace_width * done, trace_width);
    done++;
    if (!check_end) continue;
    if (out[OUT_LANDED] >= -0.5) out[OUT_LIFT] = out[OUT_LIFT] + cfg[CFG_W_LIFT] * out[OUT_LANDED];
    int ended = st[ST_PM_PHASE] == PHASE_STANCE && st[ST_PM_HOPS] >= cfg[CFG_N_HOPS]
                && st[ST_PM_TICK] - st[ST_PM_START] >= cfg[CFG_N_HOLD]; /* HopPhaseMachine.done */
    if (cfg[CFG_BOOM] != 0.0) { /* BoomHopEnv._step_terms and _ended */
      double a = arc(cfg, d);
      out[OUT_PROGRESS] += cfg[CFG_W_PROGRESS] * (a - st[ST_ARC_LAST]);
      st[ST_ARC_LAST] = a;
      if (touches(d, (int)cfg[CFG_OBSTACLE_GEOM]) && st[ST_COLLIDED] == 0.0) {
        st[ST_COLLIDED] = 1.0;
        out[OUT_COLLISION] -= cfg[CFG_W_COLLISION];
      }
      if (st[ST_CLEARED] == 0.0 && st[ST_COLLIDED] == 0.0 && beyond_obstacle(m, d, cfg)) {
        st[ST_CLEARED] = 1.0;
        out[OUT_CLEARANCE] += cfg[CFG_W_CLEARANCE];
      }
      ended = ended || st[ST_COLLIDED] != 0.0 || d->site_xpos[3 * (int)cfg[CFG_HIP_SITE] + 2] < cfg[CFG_FALL_HEIGHT];
    }
    if (st[ST_SIM_ERROR] != 0.0 || ended) {
      out[OUT_STATUS] = STATUS_TERMINATED;
      return done;
    }
    if (st[ST_LOOP_TICK] >= cfg[CFG_MAX_TICKS]) {
      out[OUT_STATUS] = STATUS_TRUNCATED;
      return done;
    }
  }
  return done;
}

/* -- many legs at once ---------------------------------------------------------------------------- */
/* vllsa_leg_ticks for rows r = 0 .. rows-1 (n[r] ticks in mode[r]), each on its own MjModel / MjData and
   its row of cfg, st, out (out_stride doubles a row) and noise (noise_stride); n[r] < 0 skips row r (a reset
   with 0 settling ticks still gives the jump command).  Rows share nothing, so calls on disjoint row
   ranges may run at once on several threads, and the result does not depend on the threads. */
VLLSA_API void vllsa_leg_ticks_batch(const mjModel **m, mjData **d, const double *cfg, double *st, double *out,
                                     const double *noise, const int *n, const int *mode, int rows, int out_stride,
                                     int noise_stride) {
  for (int r = 0; r < rows; r++) {
    if (n[r] < 0) continue;
    vllsa_leg_ticks(m[r], d[r], cfg + (size_t)r * CFG_SIZE, st + (size_t)r * ST_SIZE, out + (size_t)r * out_stride,
                    noise ? noise + (size_t)r * noise_stride : NULL, NULL, 0, n[r], mode[r]);
  }
}
