"""The 1 kHz deploy loop: CAN feedback in, controller and policy, safety, command out.

One :class:`DeployRuntime` runs one experiment on one bus.  Every tick k:

1. drain the bus without blocking (``recv(timeout=0)`` until it returns None,
   at most :attr:`RuntimeConfig.max_frames_per_tick` frames), log and decode
   each frame, hand it to the :class:`~vllsa_gym.deploy.safety.SafetySupervisor`,
   which lets through only feedback that answers one of this session's commands
   at most 3 ticks ago (:mod:`~vllsa_gym.deploy.freshness`);
2. by stage: STARTUP sends disabled commands and waits until every node has
   answered ``enable_answers`` of them in a row and ``enable()`` is accepted
   (what was on the bus before the first command is drained and never used); SETTLE runs the controller in its initial stance for
   ``settle_time``; HOP gives the jump command, then runs the policy every
   ``decimation`` ticks on the observation of :mod:`vllsa_gym.observation` and
   the controller every tick (as :class:`vllsa_gym.envs.hop_env.LegHopEnv` does);
3. the supervisor turns the controller's request into what may be sent (the safe
   command once anything faulted); exactly one COMMAND frame goes out per tick,
   so in the frame log COMMAND number k is tick k.  No bus call blocks: a send
   waits at most :data:`SEND_TIMEOUT_S`, and a frame that cannot go out is the
   fault SEND_FAILED;
4. heartbeat every ``heartbeat_period_ticks``; trace row; logs flushed each second.

Stops: the run completes (the phase machine is done, or ``max_time`` since
enable, in ticks and in wall time, whichever comes first), a fault
latches (safe command for ``fault_hold_time``, exit code 3), SIGINT/SIGTERM
(the handlers only set a flag; the loop sends the safe command and ends), or an
exception (the safe command is sent, then the exception propagates).  Start-up
that does not succeed within ``startup_timeout`` never enables torque (exit 4).

Timing comes from a clock of :mod:`vllsa_gym.deploy.timing`: real-time
deadlines on the robot, lockstep against a simulated leg, stepped in tests.
"""

from __future__ import annotations

import enum
import gc
import math
import secrets
import signal
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import can

from vllsa_gym.deploy.logs import EVENT_PREFIX, FrameLog, TraceLog, format_faults
from vllsa_gym.deploy.policies import LoadedPolicy
from vllsa_gym.deploy.protocol import (
    Heartbeat,
    JointFeedback,
    LegProtocol,
    NodeId,
    NodeState,
    SliderFeedback,
    VllsaDbcProtocol,
)
from vllsa_gym.deploy.safety import (
    SESSION_ID_MAX,
    SESSION_ID_MIN,
    WATCHED_SOURCES,
    FaultReason,
    SafetyLimits,
    SafetySupervisor,
    Setpoint,
)
from vllsa_gym.deploy.timing import NS_PER_S, NS_PER_US, Clock, RealtimeClock, TimingStats
from vllsa_gym.hop_controller import HopController
from vllsa_gym.forward_gait import Course, ForwardGait
from vllsa_gym.leg_loop import LegLoop
from vllsa_gym.observation import build_observation
from vllsa_gym.params import RobotParams
from vllsa_gym.phases import Phase

COUNTER_JUMP_MIN, COUNTER_JUMP_MAX = 16, 60
"""Range of the random start-up jump of the command counter [-]: below half the modulus, so drivers accept
it as a gap, and small enough that any 128 ticks (at most two jumps) advance the counter by less than 256:
the last 128 commands keep distinct counters."""
COUNTER_JUMP_PERIOD = 128
"""Start-up: ticks between two counter jumps (the first at tick ``enable_answers // 2``) [tick]."""
SEND_TIMEOUT_S = 200e-6
"""Longest wait of one ``bus.send`` [s], a fifth of a tick: a frame that cannot go out by then is a fault."""

EXIT_OK = 0
"""Run completed, or stopped by SIGINT/SIGTERM after the safe command."""
EXIT_ERROR = 1
"""An exception (the safe command was sent first)."""
EXIT_USAGE = 2
"""Bad command line, config or policy file (nothing was sent)."""
EXIT_FAULT = 3
"""A safety fault latched; the leg was put in the safe state."""
EXIT_STARTUP = 4
"""Start-up checks failed; torque was never enabled."""


class Stage(enum.Enum):
    """Where a run is."""

    STARTUP = "startup"
    SETTLE = "settle"
    HOP = "hop"
    STOPPING = "stopping"
    FINISHED = "finished"


class Outcome(enum.Enum):
    """How a run ended."""

    COMPLETED = "completed"
    FAULT = "fault"
    SIGNAL = "signal"
    STARTUP_FAILED = "startup_failed"
    ERROR = "error"


EXIT_CODES = {Outcome.COMPLETED: EXIT_OK, Outcome.SIGNAL: EXIT_OK, Outcome.FAULT: EXIT_FAULT,
              Outcome.STARTUP_FAILED: EXIT_STARTUP, Outcome.ERROR: EXIT_ERROR}
"""Exit status of each outcome."""


@dataclass(frozen=True)
class RuntimeConfig:
    """Settings of one run (SI units; ticks of the control period).

    The defaults mirror :class:`vllsa_gym.envs.hop_env.InPlaceHopEnv`.
    """

    n_hops: int = 1
    """Hops after the jump command."""
    settle_time: float = 0.3
    """Stance under the controller after enable, before the jump command [s] (env: ``settle_time``)."""
    max_time: float = 3.0
    """Longest run after enable [s]; then it completes (env: ``max_time``)."""
    startup_timeout: float = 1.0
    """Longest wait for every node's feedback and an accepted enable [s] (wall time and ticks)."""
    listen_time: float = 0.02
    """Listen-only time before the first frame is sent, to find another controller [s]."""
    fault_hold_time: float = 0.1
    """Safe command kept on the bus after a fault before the run ends [s]."""
    stop_hold_ticks: int = 3
    """Safe commands sent at a normal end or a signal before the run ends [tick]."""
    heartbeat_period_ticks: int = 100
    """Ticks between two controller heartbeats (DBC: 100 ms)."""
    max_frames_per_tick: int = 256
    """Most frames drained per tick, so a babbling node cannot stall the loop [-]."""
    session_id: int | None = None
    """Controller session 1-255; None draws one at random."""
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    """Safety limits and watchdog settings."""
    gait: Course | None = None
    """The boom's forward gait over this course (:class:`~vllsa_gym.forward_gait.ForwardGait`, the env's
    ``gait="forward"``; the obstacle hop is the ``n_hops``-th); None: the gain set's set-points only."""

    def __post_init__(self) -> None:
        for name in ("settle_time", "max_time", "startup_timeout", "listen_time", "fault_hold_time"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} = {value!r} s; valid: a finite time >= 0 s")
        for name in ("n_hops", "stop_hold_ticks", "heartbeat_period_ticks", "max_frames_per_tick"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ValueError(f"{name} = {value!r}; valid: an integer >= 1")
        if self.gait is not None and not isinstance(self.gait, Course):
            raise ValueError(f"gait = {self.gait!r}; valid: None or a vllsa_gym.forward_gait.Course")
        sid = self.session_id
        if sid is not None and not (isinstance(sid, int) and SESSION_ID_MIN <= sid <= SESSION_ID_MAX):
            raise ValueError(f"session_id = {sid!r}; valid: an integer {SESSION_ID_MIN}-{SESSION_ID_MAX} or None")


@dataclass
class RunResult:
    """What a run did (printed by ``vllsa deploy``, asserted by tests)."""

    outcome: Outcome
    detail: str
    """Why it ended, in words."""
    ticks: int
    session_id: int
    faults: list
    """:class:`~vllsa_gym.deploy.safety.Fault` records, oldest first."""
    enabled_tick: int | None
    jump_tick: int | None
    safe_stop_tick: int | None
    """First tick of the stop (fault, signal, end): its COMMAND has enable = 0."""
    timing: dict[str, float]
    """:meth:`TimingStats.summary` [µs and counts]."""
    frames: dict[str, int]
    """Decoded / malformed counts of the protocol, bus receive errors, frames sent."""
    phases: list[str]
    """Phases the controller went through, in order."""
    heartbeats: list[str]
    """Nodes heard by heartbeat."""

    @property
    def exit_code(self) -> int:
        """Process exit status of this outcome."""
        return EXIT_CODES[self.outcome]


class StartupError(RuntimeError):
    """Start-up checks failed; the message names the missing node or the refusal."""


class DeployRuntime:
    """One run of the leg over a CAN bus (see the module docstring).

    Args:
        bus: an open python-can bus (any interface).
        policy: the policy and its action mapping (:func:`~vllsa_gym.deploy.policies.load_policy`).
        clock: tick clock; default a :class:`~vllsa_gym.deploy.timing.RealtimeClock` at 1 kHz.
        config: run settings.
        frame_log: where every frame goes (optional).
        trace: where the per-tick trace goes (optional).
        params: robot parameters of the controller (nominal).
        protocol: the wire protocol (default our DBC; :class:`~vllsa_gym.deploy.lktech.LkTechProtocol` for
            LK-TECH joint motors).
    """

    def __init__(self, bus: can.BusABC, policy: LoadedPolicy, clock: Clock | None = None,
                 config: RuntimeConfig | None = None, frame_log: FrameLog | None = None,
                 trace: TraceLog | None = None, params: RobotParams | None = None,
                 protocol: LegProtocol | None = None) -> None:
        self.bus = bus
        self.loaded = policy
        self.policy = policy.policy
        self.clock = clock if clock is not None else RealtimeClock()
        self.config = config if config is not None else RuntimeConfig()
        self.frame_log = frame_log
        self.trace = trace
        self.params = params if params is not None else RobotParams()
        self.protocol = protocol if protocol is not None else VllsaDbcProtocol()
        cfg = self.config
        self.session_id = cfg.session_id if cfg.session_id is not None else SESSION_ID_MIN + secrets.randbelow(
            SESSION_ID_MAX - SESSION_ID_MIN + 1)
        modulus = self.protocol.command_counter_modulus
        self.protocol.start_command_counter(secrets.randbelow(modulus))
        self.supervisor = SafetySupervisor(self.session_id, cfg.limits, modulus, self.protocol.feedback_ids)
        self._jump_first = max(1, cfg.limits.enable_answers // 2) if self.protocol.counter_on_wire else None
        """Start-up: tick of the first counter jump (then every COUNTER_JUMP_PERIOD ticks); None: no jumps."""
        period_s = self.clock.period_ns / 1e9
        self.controller = HopController(policy.gains, self.params, n_hops=cfg.n_hops, dt=period_s)
        self.mapping = policy.mapping(self.controller.x_low, self.controller.x_high)
        self.decimation = int(policy.decimation)
        self._ticks_of = lambda seconds: int(round(seconds / period_s))
        gait = None if cfg.gait is None else ForwardGait(self.controller.gains, self.params.leg, cfg.gait,
                                                           cfg.n_hops, period_s)
        self.loop = LegLoop(self.controller, self.params.slider.tolerance, self.decimation,
                            self._ticks_of(cfg.settle_time), gait)
        self.stage = Stage.STARTUP
        self.tick = 0
        self.stats = TimingStats()
        self.feedback: dict[NodeId, Any] = {}
        self.heartbeats_seen: set[NodeId] = set()
        self.bus_errors = 0
        self.frames_sent = 0
        self.enabled_tick: int | None = None
        self.jump_tick: int | None = None
        self.safe_stop_tick: int | None = None
        self.outcome: Outcome | None = None
        self.detail = ""
        self._stop_at: int | None = None
        self._signal: int | None = None
        self._signal_wall = 0.0
        self._outstanding = False
        self._last_command_tick: int | None = None
        self._last_send_ns: int | None = None
        self._enabled_wall: float | None = None
        self._no_answer = False
        self.send_failures = 0
        """Frames that could not go out within :data:`SEND_TIMEOUT_S`."""
        self.drained_at_start = 0
        """Frames found on the bus before the first command (never used)."""
        self._startup_wall: float | None = None
        self._phases = [self.controller.phase.name]
        self._compute_ns = 0
        self._policy_ns = 0
        self._fault_count = 0
        self._last_request = (0.0, 0.0)

    # ------------------------------------------------------------------ public API

    @property
    def slider_target(self) -> float:
        """The commanded slider position [m] (the policy's last decision)."""
        return self.loop.slider_target

    @property
    def finished(self) -> bool:
        """True once the run has ended."""
        return self.stage is Stage.FINISHED

    def request_stop(self, signum: int = signal.SIGTERM) -> None:
        """Ask the loop to send the safe command and end (what the signal handlers call)."""
        if self._signal is None:
            self._signal_wall = time.time()
        self._signal = signum

    def run(self) -> RunResult:
        """Start-up, the loop until the run ends, and the result; the safe command on any exception."""
        handlers = self._install_signal_handlers()
        gc_was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        try:
            try:
                self.start()
            except StartupError as exc:
                self.outcome, self.detail = Outcome.STARTUP_FAILED, str(exc)
                self.stage = Stage.FINISHED
                self._event(f"end {self.outcome.value}: {self.detail}")
            while not self.finished:
                self.step()
        except BaseException as exc:
            self._emergency_stop(exc)
            raise
        finally:
            if gc_was_enabled:
                gc.enable()
            gc.unfreeze()
            self._restore_signal_handlers(handlers)
            self.close_logs()
        return self.result()

    def start(self) -> None:
        """Listen for another controller, then anchor the clock (tick 0 follows)."""
        self._event(f"start session={self.session_id} policy={self.loaded.name} clock={type(self.clock).__name__}")
        self._listen()
        self._drain_backlog()
        self._startup_wall = time.monotonic()
        self.clock.start()

    def step(self) -> None:
        """Wait for the tick, run it, time it."""
        timeouts = getattr(self.clock, "timeouts", 0)
        lateness = self.clock.wait(self._poll_ready)
        self._no_answer = getattr(self.clock, "timeouts", 0) > timeouts
        wake = time.perf_counter_ns()
        self._compute_ns = self._policy_ns = 0
        self._tick(self.tick, lateness)
        end = time.perf_counter_ns()
        missed = self.clock.realtime and end > self.clock.deadline_ns + self.clock.period_ns
        self.stats.add(lateness, self._compute_ns, end - wake, missed, self._policy_ns)
        self.tick += 1

    def result(self) -> RunResult:
        """The result so far."""
        frames = self.protocol.counts.as_dict()
        frames.update(bus_errors=self.bus_errors, sent=self.frames_sent, malformed=self.protocol.counts.total,
                      send_failures=self.send_failures, refused_feedback=self.supervisor.refused_feedback,
                      drained_at_start=self.drained_at_start)
        return RunResult(
            outcome=self.outcome if self.outcome is not None else Outcome.ERROR,
            detail=self.detail,
            ticks=self.tick,
            session_id=self.session_id,
            faults=list(self.supervisor.faults),
            enabled_tick=self.enabled_tick,
            jump_tick=self.jump_tick,
            safe_stop_tick=self.safe_stop_tick,
            timing=self.stats.summary(self.clock.skipped),
            frames=frames,
            phases=list(self._phases),
            heartbeats=sorted(n.name for n in self.heartbeats_seen),
        )

    def close_logs(self) -> None:
        """Flush and close the logs (idempotent)."""
        if self.frame_log is not None:
            self.frame_log.close()
        if self.trace is not None:
            self.trace.close()

    # ------------------------------------------------------------------ reception

    def _listen(self) -> None:
        end = time.monotonic() + self.config.listen_time
        while time.monotonic() < end:
            self._drain(0)
            if any(f.reason is FaultReason.FOREIGN_SESSION for f in self.supervisor.faults):
                break
            time.sleep(self.config.listen_time / 10)
        foreign = [f for f in self.supervisor.faults if f.reason is FaultReason.FOREIGN_SESSION]
        if foreign:
            raise StartupError(f"another controller is on the bus ({foreign[0].detail}); "
                               "valid: one controller per bus: stop the other one first")

    def _drain_backlog(self) -> None:
        """Discard (and log) everything on the bus before the first command: it answers nothing of ours."""
        log = self.frame_log
        for _ in range(1 << 20):
            try:
                msg = self.bus.recv(timeout=0)
            except Exception:  # noqa: BLE001 - counted like any receive error
                self.bus_errors += 1
                break
            if msg is None:
                break
            self.drained_at_start += 1
            if log is not None:
                log.rx(msg, time.time())
        self.protocol.reset_counters()
        if self.drained_at_start:
            self._event(f"drained {self.drained_at_start} frames received before the first command (not used)")

    def _poll_ready(self) -> bool:
        """Drain; True when every node has answered the last command (lockstep clocks)."""
        if not self._outstanding:
            return True
        if self.stage is Stage.STOPPING and (self.send_failures or self._no_answer):
            return True  # the bus is gone: hold the safe command without waiting for answers
        self._drain(self.tick)
        last, answers = self._last_command_tick, self.supervisor.answers
        return all(answers.last_answered(n) == last for n in WATCHED_SOURCES)

    def _drain(self, tick: int) -> None:
        recv, decode, observe = self.bus.recv, self.protocol.decode, self.supervisor.observe
        log = self.frame_log
        for _ in range(self.config.max_frames_per_tick):
            try:
                msg = recv(timeout=0)
            except Exception as exc:  # noqa: BLE001 - an interface error (e.g. a serial desync) must not stop the loop
                self.bus_errors += 1
                if self.supervisor.armed:
                    self.supervisor.report_fault(tick, FaultReason.BUS_ERROR,
                                                 f"receive on {self.bus.channel_info} failed: "
                                                 f"{type(exc).__name__}: {exc}", "CONTROLLER", "recv",
                                                 type(exc).__name__, "no error")
                break
            if msg is None:
                break
            if log is not None:
                log.rx(msg, time.time())
            frame = decode(msg)
            fresh = observe(frame, tick)
            if fresh and isinstance(frame, JointFeedback):
                self.feedback[frame.joint] = frame
            elif fresh and isinstance(frame, SliderFeedback):
                self.feedback[NodeId.SLIDER] = frame
            elif isinstance(frame, Heartbeat):
                self.heartbeats_seen.add(frame.node)

    # ------------------------------------------------------------------ the tick

    def _tick(self, k: int, lateness_ns: int) -> None:
        sup = self.supervisor
        self._drain(k)
        if self._signal is not None and self.stage is not Stage.STOPPING:
            try:
                name = signal.Signals(self._signal).name
            except ValueError:
                name = f"signal {self._signal}"
            self._event(f"tick={k} {name} received at {self._signal_wall:.6f}")
            self._begin_stop(k, Outcome.SIGNAL, f"stopped by {name}", self.config.stop_hold_ticks)
        if self._no_answer and sup.armed:
            last = self._last_command_tick
            silent = [n.name for n in WATCHED_SOURCES if sup.answers.last_answered(n) != last]
            wait_ms = getattr(self.clock, "timeout_ns", 0) / 1e6
            sup.report_fault(k, FaultReason.STALE_FEEDBACK,
                             f"no answer from {', '.join(silent) or 'a node'} to the command of tick {last} "
                             f"within the {wait_ms:g} ms lockstep wait", ", ".join(silent), "answer",
                             f"none within {wait_ms:g} ms", f"{wait_ms:g} ms")
        if self.stage is Stage.STARTUP:
            self._startup(k)
        request = None
        if self.stage in (Stage.SETTLE, Stage.HOP) and len(self.feedback) == len(WATCHED_SOURCES):
            request = self._control(k)
            self._check_max_time(k)
        hold = sup.safe_command().slider_target
        hip, knee, target = request if request is not None else (0.0, 0.0, hold)
        self._last_request = (hip, knee)
        gap = None
        if self.clock.realtime and self._last_send_ns is not None:
            gap = (time.perf_counter_ns() - self._last_send_ns) / NS_PER_S
        setpoint = sup.step(k, hip, knee, target, command_gap_s=gap)
        if len(sup.faults) > self._fault_count:
            new = sup.faults[self._fault_count:]
            self._fault_count = len(sup.faults)
            for fault in new:
                self._event(f"tick={k} fault {fault.reason.value}: {fault.cause}: {fault.detail}")
            if self.stage not in (Stage.STOPPING, Stage.STARTUP):
                self._begin_stop(k, Outcome.FAULT, f"fault {new[0].reason.value}: {new[0].detail}",
                                 max(1, self._ticks_of(self.config.fault_hold_time)))
        else:
            new = ()
        if self.stage is Stage.STOPPING:
            setpoint = sup.safe_command()
        first = self._jump_first
        if first is not None and self.stage is Stage.STARTUP and k >= first and (k - first) % COUNTER_JUMP_PERIOD == 0:
            self._jump_counter(k)
        if self._send_command(setpoint, k):
            self._outstanding = True
            self._last_command_tick = k
        if k % self.config.heartbeat_period_ticks == 0:
            self._send(self.protocol.encode_heartbeat(NodeId.CONTROLLER, self._node_state(), self.session_id))
        if self.trace is not None:
            self._trace_row(k, lateness_ns, setpoint, new)
        if self.frame_log is not None:
            self.frame_log.maybe_flush()
        if self.trace is not None:
            self.trace.maybe_flush()
        if len(sup.faults) > self._fault_count:  # a send that failed in this tick
            fault = sup.faults[self._fault_count]
            self._fault_count = len(sup.faults)
            self._event(f"tick={k} fault {fault.reason.value}: {fault.cause}: {fault.detail}")
            self._begin_stop(k, Outcome.FAULT, f"fault {fault.reason.value}: {fault.detail}",
                             max(1, self._ticks_of(self.config.fault_hold_time)))
        if self.stage is Stage.STOPPING and k >= self._stop_at:
            self.stage = Stage.FINISHED
            if self.send_failures and self.outcome is Outcome.FAULT:
                self.detail += (f"; {self.send_failures} frame(s) could not be sent, the safe command "
                                "included: the drivers' command timeout disables torque")
            self._event(f"tick={k} end {self.outcome.value}: {self.detail}")

    def _jump_counter(self, k: int) -> None:
        """Make the command counter jump by a random step: an echo follows it, a node streaming its own does not."""
        proto = self.protocol
        step = COUNTER_JUMP_MIN + secrets.randbelow(COUNTER_JUMP_MAX - COUNTER_JUMP_MIN + 1)
        proto.start_command_counter((proto.command_counter + step) % proto.command_counter_modulus)
        self.supervisor.answers.jump_ticks.append(k)
        self._event(f"tick={k} command counter jumps by {step}")

    def _check_max_time(self, k: int) -> None:
        """Complete the run once ``max_time`` has passed since enable: by ticks, and by the wall clock where the
        clock says a leg moves in wall time (:attr:`Clock.wall_time_bounds`)."""
        if self.outcome is not None or self.stage not in (Stage.SETTLE, Stage.HOP):
            return
        max_time = self.config.max_time
        wall = time.monotonic() - self._enabled_wall
        ticks = k - self.enabled_tick
        if (self.clock.wall_time_bounds and wall >= max_time) or ticks >= self._ticks_of(max_time):
            self._begin_stop(k, Outcome.COMPLETED, f"max_time {max_time} s reached ({wall:.3f} s of wall time, "
                             f"{ticks} ticks since enable)", self.config.stop_hold_ticks)

    def _startup(self, k: int) -> None:
        sup = self.supervisor
        if len(self.feedback) == len(WATCHED_SOURCES) and sup.enable(k):
            self.stage = Stage.SETTLE
            self.enabled_tick = k
            self._enabled_wall = time.monotonic()
            self.loop.reset(self.controller.x_high)
            self.policy.reset()
            self._phases = []
            self._event(f"tick={k} enabled; nodes heard by heartbeat: "
                        f"{sorted(n.name for n in self.heartbeats_seen) or 'none yet'}")
            return
        waited = time.monotonic() - (self._startup_wall or time.monotonic())
        if k >= self._ticks_of(self.config.startup_timeout) or waited >= self.config.startup_timeout:
            missing = [n.name for n in WATCHED_SOURCES if n not in self.feedback]
            if missing:
                why = f"no fresh feedback from {', '.join(missing)}"
                if sup.last_refusal:
                    why += f" (last refused: {sup.last_refusal})"
            else:
                why = f"enable refused: {sup.refusal or 'feedback not fresh'}"
            self._begin_stop(k, Outcome.STARTUP_FAILED, f"start-up checks failed after {k} ticks: {why}",
                             self.config.stop_hold_ticks)

    def _control(self, k: int) -> tuple[float, float, float]:
        """One tick of the leg loop (:class:`~vllsa_gym.leg_loop.LegLoop`, as the env runs it): the jump
        after the settling, the policy at its decimation, the controller; returns the requested torques
        [N·m] and slider target [m]."""
        clock = time.perf_counter_ns
        t0 = clock()
        ctl, loop = self.controller, self.loop
        if self.stage is Stage.SETTLE and loop.jump_due:
            loop.command_jump()
            self.stage = Stage.HOP
            self.jump_tick = k
            self._event(f"tick={k} jump")
        hip = self.feedback[NodeId.HIP]
        knee = self.feedback[NodeId.KNEE]
        slider = self.feedback[NodeId.SLIDER]
        if self.stage is Stage.HOP and loop.decision_due:
            obs = build_observation(hip.angle, knee.angle, hip.velocity, knee.velocity, slider.position,
                                    loop.slider_target, hip.current, knee.current, ctl.phase,
                                    ctl.machine.time_in_phase)
            action = self.policy.act(obs)
            if self.supervisor.check_action(action, k):
                loop.decide(self.mapping.decode(action))
        t1 = clock()
        out = loop.control(hip.angle, knee.angle, hip.velocity, knee.velocity, slider.position, hip.current,
                           knee.current)
        t2 = clock()
        logged = len(loop.events)
        loop.finish_tick()  # the robot does not measure the foot height
        self._phases.extend(name for _, name in loop.events[logged:])
        self._policy_ns = t1 - t0
        self._compute_ns = t2 - t1
        if self.stage is Stage.HOP and self.outcome is None and ctl.machine.done:
            self._begin_stop(k, Outcome.COMPLETED, f"{self.config.n_hops} hop(s) done", self.config.stop_hold_ticks)
        return out.tau_hip, out.tau_knee, self.slider_target

    def _begin_stop(self, k: int, outcome: Outcome, detail: str, hold_ticks: int) -> None:
        """From tick ``k`` on the safe command, for ``hold_ticks`` ticks, then the run ends."""
        if self.outcome is None:
            self.outcome, self.detail = outcome, detail
        if self.stage is Stage.STOPPING:
            return
        self.stage = Stage.STOPPING
        self.safe_stop_tick = k
        self._stop_at = k + hold_ticks - 1
        self._event(f"tick={k} safe stop ({outcome.value}): {detail}")

    # ------------------------------------------------------------------ sending

    def _send_command(self, sp: Setpoint, k: int | None = None) -> bool:
        """Encode and send one COMMAND; True if it went out (then feedback may answer it)."""
        lim = self.supervisor.limits
        target = min(max(sp.slider_target, lim.slider_min), lim.slider_max)
        frames = self.protocol.encode_command_frames(sp.hip_torque, sp.knee_torque, target, sp.enable,
                                                     self.session_id)
        tick = self.tick if k is None else k
        if not all([self._send(msg, tick) for msg in frames]):
            return False
        self._last_send_ns = time.perf_counter_ns()
        self.supervisor.command_sent(self.protocol.command_counter, tick)
        return True

    def _send(self, msg: can.Message, tick: int | None = None) -> bool:
        """Send with :data:`SEND_TIMEOUT_S`; a frame that cannot go out is the fault SEND_FAILED (False)."""
        try:
            self.bus.send(msg, timeout=SEND_TIMEOUT_S)
        except Exception as exc:  # noqa: BLE001 - any interface error; the loop must go on to the safe stop
            self.send_failures += 1
            self.supervisor.report_fault(
                self.tick if tick is None else tick, FaultReason.SEND_FAILED,
                f"frame 0x{msg.arbitration_id:03X} could not go out on {self.bus.channel_info} within "
                f"{SEND_TIMEOUT_S * 1e3:g} ms: {type(exc).__name__}: {exc}", "CONTROLLER",
                f"send 0x{msg.arbitration_id:03X}", type(exc).__name__, f"{SEND_TIMEOUT_S * 1e3:g} ms")
            return False
        self.frames_sent += 1
        if self.frame_log is not None:
            self.frame_log.tx(msg, time.time())
        return True

    def _node_state(self) -> NodeState:
        if self.supervisor.faulted:
            return NodeState.FAULT
        if self.supervisor.armed and self.stage in (Stage.SETTLE, Stage.HOP):
            return NodeState.ACTIVE
        return NodeState.BOOT if self.stage is Stage.STARTUP else NodeState.IDLE

    def _emergency_stop(self, exc: BaseException) -> None:
        """After an exception: the safe command on the bus, the outcome recorded; never raises."""
        if self.outcome is None or self.stage is not Stage.FINISHED:
            self.outcome = Outcome.ERROR
            self.detail = f"{type(exc).__name__}: {exc}"
        if self.safe_stop_tick is None:
            self.safe_stop_tick = self.tick
        try:
            self._send_command(self.supervisor.safe_command())
            self._event(f"tick={self.tick} safe stop (error): {type(exc).__name__}: {exc}")
        except Exception:  # noqa: BLE001 - the bus itself may be what failed
            pass

    # ------------------------------------------------------------------ logs and signals

    def _event(self, text: str) -> None:
        if self.frame_log is not None:
            self.frame_log.event(f"{EVENT_PREFIX} {text}", time.time())

    def _trace_row(self, k: int, lateness_ns: int, sp: Setpoint, new_faults) -> None:
        fb = self.feedback
        hip, knee, slider = fb.get(NodeId.HIP), fb.get(NodeId.KNEE), fb.get(NodeId.SLIDER)
        sensed = (
            hip.angle if hip else "", knee.angle if knee else "", hip.velocity if hip else "",
            knee.velocity if knee else "", slider.position if slider else "", hip.current if hip else "",
            knee.current if knee else "",
        )
        self.trace.row((
            k, f"{time.time():.6f}", f"{lateness_ns / NS_PER_US:.1f}", self.stage.value,
            self.supervisor.state.value, self.controller.phase.name, *sensed, self.slider_target,
            *self._last_request, sp.hip_torque, sp.knee_torque, sp.slider_target, int(sp.enable),
            format_faults(new_faults),
        ))

    def _install_signal_handlers(self) -> dict:
        if threading.current_thread() is not threading.main_thread():
            return {}
        old = {}
        for signum in (signal.SIGINT, signal.SIGTERM):
            old[signum] = signal.signal(signum, lambda s, _frame: self.request_stop(s))
        return old

    @staticmethod
    def _restore_signal_handlers(old: dict) -> None:
        for signum, handler in old.items():
            signal.signal(signum, handler)


def run_phases_hopped(phases: list[str]) -> bool:
    """True if the phase list contains a whole hop (extension, flight, landing)."""
    wanted = [Phase.EXTENSION.name, Phase.RETRACTION.name, Phase.EXTEND_BACK.name, Phase.LANDING.name]
    it = iter(phases)
    return all(any(p == w for p in it) for w in wanted)
