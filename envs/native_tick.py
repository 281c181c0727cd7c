"""The single leg env's control ticks in C (``envs/native/leg_ticks.c``), compiled with the package.

:class:`NativeTicker` runs a :class:`~vllsa_gym.envs.hop_env.LegHopEnv`'s ticks
(controller, plant, the env's per-tick reward terms and end checks) in one C
call per ``step``: MuJoCo's ``mj_step`` is then called from C, and the Python
left per tick is none.  The kernel does the Python tick's arithmetic in the same
order (``tests/test_native_tick.py`` checks whole rollouts bit for bit), so a
rollout does not depend on which path ran it.  The Python classes stay the
reference: the robot (``vllsa_gym.deploy``) runs them, and the env falls back
to them wherever the kernel does not apply (:func:`unsupported_reason`).

The kernel's numbers travel in three float64 arrays whose slots are named
below (``_CFG``, ``_ST``, ``_OUT``); :func:`layout_header` turns the lists into
the C header ``layout.h``, so the layout is written once.  The state array
``st`` is made of the state blocks of the Python objects themselves, each in
the object's own field order (``STATE_FIELDS`` of the phase machine, the leg
loop, the forward gait (zeros without one), the plant, the env, and the delay lines' ring buffers): a
:class:`NativeTicker` binds each object to its block (``bind_state``), so the
kernel and the Python tick read and write the same numbers and nothing of
theirs is copied per step.  Only the slider drive's and the energy meters'
state (``vllsa_gym.slider``, ``vllsa_gym.joint_motor``, which keep theirs in
plain attributes) and the phase events queued between ticks are copied, through
their public attributes, before and after each call.

The shared library is compiled when the package is built (``setup.py``; the
committed ``envs/native/layout.h`` is :func:`layout_header`'s text) and loaded by
:mod:`vllsa_gym.envs.native_library`, which also says where it is missing.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from vllsa_gym import forward_gait, leg_dynamics, leg_loop, phases
from vllsa_gym.envs import plant as leg_plant
from vllsa_gym.envs.models import BOOM_RADIUS
from vllsa_gym.envs.native_library import (SOURCE, kernel_available, load_kernel,  # noqa: F401  (SOURCE: re-exported)
                                            stage_timers_paused)
from vllsa_gym.envs.sim2real import DelayLine
from vllsa_gym.envs.trace import TRACE_FIELDS
from vllsa_gym.phases import PHASES, Phase

N_PENDING = 2
"""Most phase events queued between ticks (a reset's and the jump command's, with no settling between)."""
MAX_LATENCY = 64
"""Longest command or feedback latency [ticks] the kernel's delay buffers hold."""

_SENSORS = tuple(f.name for f in dataclasses.fields(leg_plant.Sensors))  # in Sensors.values()' order
_MOTOR = ("PEAK", "K_T", "R", "REGEN", "V_BUS", "K_E")  # slots of a joint-motor block (PEAK: τ_s)
_N_PHASES = len(Phase)

_CFG = (  # constants of an episode: (name, size)
    ("CONTROL_DT", 1), ("SUBSTEPS", 1), ("HIP_QPOS", 1), ("KNEE_QPOS", 1), ("HIP_QVEL", 1), ("KNEE_QVEL", 1),
    ("HIP_ACTUATOR", 1), ("KNEE_ACTUATOR", 1), ("FOOT_SITE", 1), ("HIP_SITE", 1), ("FOOT_RADIUS", 1),
    ("FOOT_GEOM", 1), ("FLOOR_GEOM", 1),
    # the plant: its (possibly randomised) spring (E, I, e, a/L, L), slider and motors; θ0, i, q_max as
    # LegPlant takes them
    ("P_THETA0", 1), ("P_I", 1), ("P_Q_MAX", 1), ("P_SPRING", 5), ("P_CONNECTED", 1),
    ("S_X_MIN", 1), ("S_X_MAX", 1), ("S_TOLERANCE", 1), ("S_FORCE_RAMP", 1), ("S_F_STALL", 1), ("S_F_C0", 1),
    ("S_MU", 1), ("S_BREAKAWAY", 1), ("S_V_NL", 1), ("S_V_SET", 1), ("S_P_HOLD", 1), ("S_ETA", 1),
    ("S_X_MEASURED_MAX", 1), ("S_BREAKAWAY_SCALE_BEYOND", 1),
    ("HIP_MOTOR", len(_MOTOR)), ("KNEE_MOTOR", len(_MOTOR)),
    # the controller: nominal model, VMC, phase machine
    ("C_THETA0", 1), ("C_I", 1), ("C_Q_MAX", 1), ("C_SPRING", 5), ("C_CONNECTED", 1),
    ("OB_INERTIA", 9), ("OB_DT", 1),  # the foot-load observer (vllsa_gym.leg_dynamics)
    ("L_T", 1), ("L_S", 1), ("WEIGHT", 1), ("C_PEAK_HIP", 1), ("C_PEAK_KNEE", 1), ("C_K_T_HIP", 1), ("C_K_T_KNEE", 1),
    ("H_E_REACHED", 1), ("H_R_REACHED", 1), ("KNEE_LIMIT", 1), ("KNEE_CLEAR", 1), ("WAIT_TICKS", 1), ("N_TD", 1), ("N_SETTLE", 1), ("N_HOLD", 1), ("TD_DEPTH", 1),
    ("TD_RATE", 1), ("TD_CURRENT", 1), ("TD_LOAD", 1), ("ARM_RATE", 1), ("SETTLE_RATE", 1), ("H0_LOW", 1), ("H0_HIGH", 1), ("CONTINUOUS_HOPS", 1),
    ("APEX_RATE", 1),
    ("N_HOPS", 1), ("TIMEOUT", _N_PHASES), ("TARGETS", 2 * _N_PHASES), ("KP", 2 * _N_PHASES),
    ("KD", 2 * _N_PHASES), ("CONTACT", _N_PHASES),
    # the forward gait (vllsa_gym.forward_gait.ForwardGait; GAIT 0: none)
    ("GAIT", 1), ("GT_DT", 1), ("GT_G", 1), ("GT_TRAVEL", 1), ("GT_H_E", 1), ("GT_H_R", 1), ("GT_D_E", 1),
    ("GT_D_R", 1), ("GT_D_0", 1), ("GT_LANDING_D", 1), ("GT_FOOT_RADIUS", 1), ("GT_REACH", 1), ("GT_NEAR", 1),
    ("GT_FAR", 1), ("GT_AIM", 1), ("GT_CLEAR_HEIGHT", 1), ("GT_OBSTACLE_HOP", 1), ("GT_FIRST_SPEED", 1),
    # the env
    ("TOLERANCE", 1), ("CMD_LATENCY", 1), ("FB_LATENCY", 1), ("MAX_TICKS", 1), ("W_LIFT", 1),
    ("BOOM", 1), ("BOOM_RADIUS", 1), ("YAW_QPOS", 1), ("OBSTACLE_GEOM", 1), ("ARC_START", 1), ("CLEAR_SITES", 3),
    ("CLEAR_MARGINS", 3),
    ("FALL_HEIGHT", 1), ("W_PROGRESS", 1), ("W_COLLISION", 1), ("W_CLEARANCE", 1),
)
_SLIDER = ("SL_X", "SL_V", "SL_FORCE_LIMIT", "SL_DIRECTION", "SL_POWER", "SL_SPEED", "SL_ENERGY",
           "SL_LAST_POWER", "SL_HAS_LAST")
_METERS = ("HIP_ENERGY", "HIP_LAST_POWER", "HIP_HAS_LAST", "KNEE_ENERGY", "KNEE_LAST_POWER", "KNEE_HAS_LAST")
_N_SENSORS = leg_plant.SENSOR_COUNT
ENV_STATE_FIELDS = (("arc_last", 1), ("collided", 1), ("cleared", 1), ("sensors", _N_SENSORS),
                    ("measured", _N_SENSORS))
"""Slots of :attr:`LegHopEnv.state <vllsa_gym.envs.hop_env.LegHopEnv.state>` (float64), (name, size): the
boom's arc at the last tick [m], the obstacle touched / passed (0/1), the sensors after the last tick and what
the controller measures of them (noise and latency), in :class:`~vllsa_gym.envs.plant.Sensors`' field order."""


def _block(prefix: str, fields) -> tuple:
    """Slots of a Python object's state block, its ``STATE_FIELDS`` as (C name, size)."""
    return tuple((prefix + (name if isinstance(name, str) else name[0]).upper(),
                  1 if isinstance(name, str) else name[1]) for name in fields)


def _delay_block(prefix: str, width: int) -> tuple:
    """A :class:`~vllsa_gym.envs.sim2real.DelayLine`'s state: start, count, ring buffer of MAX_LATENCY + 1 rows."""
    size = DelayLine.state_size(MAX_LATENCY, width)
    return ((f"{prefix}_START", 1), (f"{prefix}_COUNT", 1), (f"{prefix}_BUFFER", size - 2))


_BLOCKS = {  # state blocks bound to the Python objects: name -> (C slots, the object of a LegHopEnv)
    "machine": (_block("PM_", phases.STATE_FIELDS), lambda env: env.controller.machine),
    "observer": (_block("OB_", leg_dynamics.STATE_FIELDS), lambda env: env.controller.observer),
    "loop": (_block("LOOP_", leg_loop.STATE_FIELDS), lambda env: env.loop),
    "gait": (_block("GT_", forward_gait.STATE_FIELDS), lambda env: env.loop.gait),  # None: no gait, zeros
    "plant": (_block("", leg_plant.STATE_FIELDS), lambda env: env.plant),
    "env": (_block("", ENV_STATE_FIELDS), lambda env: env),
    "command_delay": (_delay_block("CMD", 2), lambda env: env.command_delay),
    "feedback_delay": (_delay_block("FB", _N_SENSORS), lambda env: env.feedback_delay),
}
_ST = (  # the state carried from call to call: (name, size)
    *(slot for slots, _ in _BLOCKS.values() for slot in slots),
    *((name, 1) for name in _SLIDER + _METERS),  # copied from and to the slider drive and the meters
    ("PENDING", N_PENDING),  # phases of the events queued from outside the ticks, -1 for none
)
EVENT_WIDTH = 3  # an event row: env tick count, entered phase, the hop's lift [m] (LANDING) or 0
_OUT = (("STATUS", 1), ("DONE", 1), ("N_EVENTS", 1), ("NEW_PHASE", 1), ("LANDED", 1), ("LIFT", 1),
        ("PROGRESS", 1), ("CLEARANCE", 1), ("COLLISION", 1), ("HIP_HEIGHT", 1), ("FOOT_HEIGHT", 1), ("CONTACT", 1),
        ("ARC", 1), ("EVENTS", 0))  # EVENTS: EVENT_WIDTH per event, at most one per tick and one queued
_NOISE_SCALES = ("encoder_noise", "encoder_noise", "rate_noise", "rate_noise", "current_noise", "current_noise")
# the standard deviation of each noise sample of a tick, in LegHopEnv._measure's order of draws
# (θ_H, θ_K, θ̇_H, θ̇_K, hip current, knee current)
_STATUS = ("OK", "TERMINATED", "TRUNCATED", "CONTROLLER_INPUT", "CONTROLLER_OUTPUT")
MODES = ("SETTLE", "STEP", "RESET")
"""The kernel's modes (``leg_ticks.c``): reset's settling, a step, the rest of a reset (settle and jump)."""
MAX_THREADS = 64
"""Most threads one batch call uses."""
_SIM_ERRORS = leg_plant.SIM_ERRORS


def _offsets(fields) -> dict[str, int]:
    offsets, at = {}, 0
    for name, size in fields:
        offsets[name] = at
        at += size
    offsets["SIZE"] = at
    return offsets


CFG, ST, OUT = _offsets(_CFG), _offsets(_ST), _offsets(_OUT)
"""Slot offsets of the three arrays by name (``"SIZE"``: the length; OUT grows by the events)."""
BLOCKS = {name: (ST[slots[0][0]], sum(size for _, size in slots)) for name, (slots, _) in _BLOCKS.items()}
"""The state blocks bound to the Python objects: name -> (offset, length) in ``st``."""
_DRIVES = slice(ST[_SLIDER[0]], ST[_METERS[-1]] + 1)  # the slots NativeTicker copies (slider drive, meters)


def layout_header() -> str:
    """The C header ``layout.h`` of the kernel: every slot offset and code as a ``#define``."""
    lines = ["/* written by vllsa_gym/envs/native_tick.py: do not edit */"]
    for prefix, offsets in (("CFG", CFG), ("ST", ST), ("OUT", OUT)):
        lines += [f"#define {prefix}_{name} {at}" for name, at in offsets.items()]
    lines += [f"#define SENS_{name.upper()} {k}" for k, name in enumerate(_SENSORS)]
    lines.append(f"#define SENS_SIZE {_N_SENSORS}")
    lines += [f"#define M_{name} {k}" for k, name in enumerate(_MOTOR)]
    lines += [f"#define PHASE_{p.name} {int(p)}" for p in Phase]
    lines += [f"#define STATUS_{name} {k}" for k, name in enumerate(_STATUS)]
    lines += ["#define SIM_ERROR_NON_FINITE 1", "#define SIM_ERROR_UNSTABLE 2", f"#define EVENT_WIDTH {EVENT_WIDTH}",
              f"#define N_NOISE {len(_NOISE_SCALES)}",
              f"#define N_PENDING {N_PENDING}", f"#define TRACE_BASIC {len(TRACE_FIELDS)}",
              f"#define N_MACHINE {len(phases.STATE_FIELDS)}"]
    lines += [f"#define MODE_{name} {k}" for k, name in enumerate(MODES)]
    return "\n".join(lines) + "\n"


def unsupported_reason(sim2real) -> str:
    """Why an env with these sim-to-real options must tick in Python ("" when the kernel applies)."""
    if max(sim2real.command_latency, sim2real.feedback_latency) > MAX_LATENCY:
        return f"a latency over {MAX_LATENCY} ticks"
    return ""


def check_native_tick(value) -> None:
    """Raise ValueError unless ``value`` is a valid ``native_tick`` option."""
    if value not in (None, True, False):
        raise ValueError(f"native_tick={value!r} is not valid; valid: None (where it applies), True or False")


def kernel_applies(sim2real, required: bool | None) -> bool:
    """Whether the kernel runs an env with these sim-to-real options: never for required=False; for
    options it does not cover, False, or ValueError when required=True; else whether it builds
    (:func:`kernel_available`)."""
    if required is False:
        return False
    reason = unsupported_reason(sim2real)
    if reason:
        if required:
            raise ValueError(f"native_tick=True is not valid with {reason}; valid: native_tick=None or False")
        return False
    return kernel_available(required)


def kernel_or_none(env, required: bool | None):
    """The ticker for ``env`` where :func:`kernel_applies`, else None."""
    return NativeTicker(env) if kernel_applies(env.sim2real, required) else None


class NativeTicker:
    """Runs a :class:`~vllsa_gym.envs.hop_env.LegHopEnv`'s ticks in the C kernel.

    The env's phase machine, leg loop, plant, delay lines and the env itself keep their state in the
    blocks of :attr:`st` (:data:`BLOCKS`); the kernel reads and writes them in place.  The slider drive's
    and the meters' state and the queued phase events are copied in before a call and back after it.
    It holds no pointer to MuJoCo between calls, and rebinds the blocks when the env was copied or
    unpickled (the copies' arrays are no longer views of :attr:`st`), so such an env ticks its own data.
    """

    def __init__(self, env, cfg: np.ndarray | None = None, st: np.ndarray | None = None):
        self.env = env
        self.cfg = np.zeros(CFG["SIZE"]) if cfg is None else cfg  # a row of a batch's arrays, or its own
        self.st = np.zeros(ST["SIZE"]) if st is None else st
        self.out = np.zeros(OUT["SIZE"])
        o = env.sim2real
        self.noise_scales = (np.array([getattr(o, name) for name in _NOISE_SCALES])
                             if o.encoder_noise or o.rate_noise or o.current_noise else None)
        """The standard deviation of each tick's noise samples (:func:`noise_draws`), None without noise."""
        self.bind()

    def bind(self) -> None:
        """Bind the env's objects to their blocks of :attr:`st` (their current state is copied in once)."""
        for name, (_, owner_of) in _BLOCKS.items():
            at, size = BLOCKS[name]
            owner = owner_of(self.env)
            if owner is not None:  # an env without a gait leaves the gait's block at zeros
                owner.bind_state(self.st[at:at + size])
        self._owner = self.st if self.st.base is None else self.st.base

    def _bound(self) -> bool:
        owner = self._owner
        return all(obj is None or obj.state.base is owner
                   for obj in (owner_of(self.env) for _, owner_of in _BLOCKS.values()))

    # -- packing -------------------------------------------------------------
    def configure(self) -> None:
        """Copy the episode's constants (call after the plant's parameters and the arc start are set)."""
        env, plant, ctl = self.env, self.env.plant, self.env.controller
        c, idx, machine = self.cfg, plant.idx, ctl.machine
        slider = plant.params.slider

        def put(name, value):
            c[CFG[name]:CFG[name] + np.size(value)] = value

        put("CONTROL_DT", plant.control_dt)
        put("SUBSTEPS", plant.substeps)
        for name in ("hip_qpos", "knee_qpos", "hip_qvel", "knee_qvel", "hip_actuator", "knee_actuator", "foot_site",
                     "hip_site"):
            put(name.upper(), getattr(idx, name))
        put("FOOT_RADIUS", plant.foot_radius)
        put("FOOT_GEOM", idx.foot_geom)
        put("FLOOR_GEOM", idx.floor_geom)
        # the plant's (possibly randomised) spring and the controller's nominal one, with the knee geometry
        # (θ0, i, q_max) each takes
        for prefix, owner, model in (("P", plant, plant.params.spring), ("C", ctl, ctl.params.spring)):
            put(f"{prefix}_THETA0", owner.theta0)
            put(f"{prefix}_I", owner.ratio)
            put(f"{prefix}_Q_MAX", owner.q_max)
            put(f"{prefix}_SPRING", (model.E, model.I, model.e, model.a / model.L, model.L))
            put(f"{prefix}_CONNECTED", owner.vllsa_connected)
        for name, attr in (("X_MIN", "x_min"), ("X_MAX", "x_max"), ("TOLERANCE", "tolerance"),
                           ("FORCE_RAMP", "force_ramp"), ("F_STALL", "F_stall"), ("F_C0", "F_c0"), ("MU", "mu"),
                           ("BREAKAWAY", "breakaway_per_stiffness"), ("V_NL", "v_nl"), ("V_SET", "v_set"),
                           ("P_HOLD", "P_hold"), ("ETA", "eta"), ("X_MEASURED_MAX", "x_measured_max"),
                           ("BREAKAWAY_SCALE_BEYOND", "breakaway_scale_beyond")):
            put(f"S_{name}", getattr(slider, attr))
        for name, motor in (("HIP_MOTOR", plant.params.hip_motor), ("KNEE_MOTOR", plant.params.knee_motor)):
            put(name, (motor.tau_static, motor.k_t, motor.R, motor.regeneration, motor.V_bus, motor.k_e))
        vmc = ctl.vmc
        put("L_T", vmc.L_T)
        put("L_S", vmc.L_S)
        put("WEIGHT", vmc.weight)
        put("C_PEAK_HIP", vmc.tau_peak_hip)
        put("C_PEAK_KNEE", vmc.tau_peak_knee)
        put("C_K_T_HIP", ctl.k_t_hip)
        put("C_K_T_KNEE", ctl.k_t_knee)
        put("OB_INERTIA", ctl.observer.inertia.values())
        put("OB_DT", ctl.observer.dt)
        for name in ("h_e_reached", "h_r_reached", "knee_limit", "knee_clear", "wait_ticks", "n_td", "n_settle", "n_hold", "td_depth", "td_rate",
                     "td_current", "td_load", "arm_rate", "settle_rate", "apex_rate"):
            put(name.upper(), getattr(machine, name))
        put("H0_LOW", machine.h_0_low)
        put("H0_HIGH", machine.h_0_high)
        put("CONTINUOUS_HOPS", machine.gains.continuous_hops)
        put("N_HOPS", machine.n_hops)
        put("TIMEOUT", machine.timeout_ticks)
        put("TARGETS", np.ravel(machine.target_t))
        put("KP", np.ravel(machine.kp_t))
        put("KD", np.ravel(machine.kd_t))
        put("CONTACT", machine.contact_t)
        gait = env.loop.gait
        put("GAIT", gait is not None)
        if gait is not None:
            for name in ("dt", "g", "travel", "h_e", "h_r", "d_e", "d_r", "d_0", "landing_d", "foot_radius", "reach",
                         "near", "far", "aim", "clear_height", "obstacle_hop", "first_speed"):
                put(f"GT_{name.upper()}", getattr(gait, name))
        put("TOLERANCE", env.loop.tolerance)
        put("CMD_LATENCY", env.sim2real.command_latency)
        put("FB_LATENCY", env.sim2real.feedback_latency)
        put("MAX_TICKS", env.max_ticks)
        put("W_LIFT", env.weights["lift"])
        boom = idx.yaw_qpos is not None
        put("BOOM", boom)
        put("BOOM_RADIUS", BOOM_RADIUS)
        put("YAW_QPOS", idx.yaw_qpos if boom else 0)
        put("OBSTACLE_GEOM", idx.obstacle_geom if idx.obstacle_geom is not None else -2)
        put("ARC_START", env.arc_start)
        put("CLEAR_SITES", [site for site, _ in plant.clearance_points])
        put("CLEAR_MARGINS", [r for _, r in plant.clearance_points])
        put("FALL_HEIGHT", env.fall_hip_height if boom else 0.0)
        put("W_PROGRESS", env.weights["progress"])
        put("W_COLLISION", env.weights["collision"])
        put("W_CLEARANCE", env.weights["clearance"])

    def pack(self) -> None:
        """Before a call: the slider drive's and the meters' state and the queued phase events into :attr:`st`."""
        if not self._bound():
            self.bind()
        plant = self.env.plant
        slider, s = plant.slider, plant.slider.state
        queued = [int(event.phase) for event in self.env.controller.machine.events]  # at most N_PENDING
        self.st[_DRIVES] = (s.x, s.v, s.force_limit, s.direction, slider.power, slider.speed,
                            *_meter_values(slider.meter), *_meter_values(plant.hip_meter),
                            *_meter_values(plant.knee_meter))
        self.st[ST["PENDING"]:ST["PENDING"] + N_PENDING] = queued + [-1] * (N_PENDING - len(queued))

    def unpack(self) -> None:
        """After a call: the slider drive's and the meters' state back; the queued events gone once ticked."""
        plant = self.env.plant
        slider, s = plant.slider, plant.slider.state
        (s.x, s.v, s.force_limit, s.direction, slider.power, slider.speed, *meters) = self.st[_DRIVES].tolist()
        for k, meter in enumerate((slider.meter, plant.hip_meter, plant.knee_meter)):
            energy, last, has_last = meters[3 * k:3 * k + 3]
            meter.energy, meter.last_power = energy, last if has_last else None
        if self.st[ST["PENDING"]] < 0:
            self.env.controller.machine.events.clear()  # the queued events went out with the first tick

    # -- running -------------------------------------------------------------
    def run(self, n: int, terms: dict | None) -> tuple[int, str]:
        """Run up to ``n`` ticks; with ``terms`` (a step's reward terms, updated in place) the step's
        end checks apply, without them (reset's settling) all n ticks run.

        Returns (ticks done, status): ``"OK"``, ``"TERMINATED"``, ``"TRUNCATED"``, or
        ``"CONTROLLER_INPUT"`` / ``"CONTROLLER_OUTPUT"`` when the next tick's controller would raise
        (that tick is left to the Python path, which raises its error).
        """
        size = out_size(n)
        if self.out.size < size:
            self.out = np.zeros(size)
        out = self.out
        if terms is not None:
            for name in ("lift", "progress", "clearance", "collision"):
                out[OUT[name.upper()]] = terms.get(name, 0.0)
        self.pack()
        env, plant, noise = self.env, self.env.plant, None
        if self.noise_scales is not None:
            # the generator is rewound below to the ticks that ran, so it ends where the Python tick leaves it
            before = env.np_random.bit_generator.state
            noise = noise_draws(env, n)
        mode = MODES.index("SETTLE" if terms is None else "STEP")
        trace = env.trace
        rows = None if trace is None else np.empty((n, trace.row_width()))
        kernel = load_kernel()
        with stage_timers_paused():
            done = kernel.vllsa_leg_ticks(plant.model._address, plant.data._address, self.cfg.ctypes.data,
                                          self.st.ctypes.data, out.ctypes.data,
                                          None if noise is None else noise.ctypes.data,
                                          None if rows is None else rows.ctypes.data,
                                          0 if rows is None else rows.shape[1], n, mode)
        if rows is not None:
            trace.extend(rows[:done])
        if noise is not None and done < n:
            env.np_random.bit_generator.state = before
            noise_draws(env, done)
        self.unpack()
        rows = out[OUT["EVENTS"]:OUT["EVENTS"] + EVENT_WIDTH * int(out[OUT["N_EVENTS"]])].reshape(-1, EVENT_WIDTH)
        for tick, phase, lift in rows.tolist():
            phase = PHASES[int(phase)]
            env.loop.events.append((int(tick), phase.name))
            if phase == Phase.LANDING:
                env.loop.hop_lifts.append(lift)
        if terms is not None:
            for name in terms:
                if name.upper() in OUT:
                    terms[name] = float(out[OUT[name.upper()]])
        return done, status_name(out[OUT["STATUS"]])


def noise_draws(env, n: int) -> np.ndarray:
    """The sensor noise of ``n`` ticks of ``env`` (its ticker has noise scales), (n, N_NOISE): the draws of
    ``LegHopEnv._measure``, in its order, from the env's generator."""
    scales = env._native.noise_scales
    return env.np_random.normal(0, scales, size=(n, len(scales)))


STATUS_NAMES = np.array(_STATUS, dtype=object)
"""Kernel status names by code (``"OK"``, ``"TERMINATED"``, ...): index it with the codes of a batch."""
SIM_ERROR_TEXTS = np.array(_SIM_ERRORS, dtype=object)
"""``LegPlant.sim_error``'s texts by kernel sim-error code ("" for none)."""


def status_name(code: float) -> str:
    """The name of a kernel status code."""
    return _STATUS[int(code)]


def sim_error_text(code: float) -> str:
    """``LegPlant.sim_error``'s text of a kernel sim-error code."""
    return _SIM_ERRORS[int(code)]


def out_size(n: int) -> int:
    """Length of an ``out`` row for a call of up to ``n`` ticks."""
    return OUT["SIZE"] + EVENT_WIDTH * (n + 1)


def _meter_values(meter) -> tuple:
    """An EnergyMeter's (energy, last power, has a last power) slots."""
    has = meter.last_power is not None
    return meter.energy, meter.last_power if has else 0.0, has


__all__ = ["BLOCKS", "ENV_STATE_FIELDS", "NativeTicker", "SIM_ERROR_TEXTS", "STATUS_NAMES", "check_native_tick",
           "kernel_applies", "kernel_available", "kernel_or_none", "layout_header", "load_kernel", "noise_draws",
           "out_size", "sim_error_text", "status_name", "unsupported_reason"]
