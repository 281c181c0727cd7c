"""The simulated leg as a CAN node: the in-place plant answering on the bus with our DBC.

:class:`SimLeg` wraps :class:`vllsa_gym.envs.plant.LegPlant` (mount
``"inplace"``; the only deploy module that imports the simulator) and plays the
three drivers (HIP, KNEE, SLIDER) as ``docs/protocol.md`` specifies them: it
applies received COMMAND frames (torques, slider target, enable), answers each
accepted COMMAND with one HIP_/KNEE_/SLIDER_FEEDBACK frame each whose counter
echoes the command's (no feedback without a command), and sends a heartbeat per
node every ``heartbeat_period_ticks``.  With ``enable = 0``, no command for
``command_timeout_ticks`` (the DBC's ``DriverCommandTimeoutMs``), or after an
e-stop, it applies zero joint torque and holds the slider where it is.  Like the
real drivers it binds to the first session that enables it and ignores commands
of any other session (its heartbeats report the bound session); it unbinds after
``unbind_timeout`` (the DBC's ``DriverUnbindTimeoutMs``) of wall time without a
command of that session.  A repeated or backwards COMMAND counter is refused
and not answered.

With ``motors="lktech"`` the hip and knee are LK-TECH MG8016 motors
(:mod:`vllsa_gym.deploy.lktech`): each 0xA1 torque request sets that joint's
torque (τ = s · iq · K_T), each request is answered with its reply (0xA1:
temperature, the current a real MG8016 draws for the applied torque, motor-shaft
speed and 14-bit encoder; 0x92: the multi-turn motor-shaft angle) when the
bridge's COMMAND of the tick arrives, and the slider answers on the DBC as the
bridge node.  The joints' torque is applied only while the bridge's COMMAND
enables (the simulated drivers' command timeout and e-stop included).

Clocks:

==========  ============================================================================
realtime    the plant steps on wall-clock time at 1 kHz (sleep-then-spin deadlines);
            each tick applies the newest command received and answers it (a tick
            without a new command sends no feedback)
lockstep    each received COMMAND advances the plant one tick, then the feedback of
            that tick is sent: the controller's tick k always sees the plant after
            its command k − 1, deterministic on a loaded machine
==========  ============================================================================

Fault injection (:class:`FaultSpec`, ``KIND@TICK[:TICKS]``, TICK = plant tick):

==========  ============================================================================
drop        feedback frames not sent for TICKS ticks (default: for ever); heartbeats go on
delay       from TICK on, every feedback frame is sent TICKS ticks late (default 5)
replay      from TICK on, every feedback frame is sent again TICKS ticks later (default 50),
            besides the fresh ones: a man-in-the-middle replaying recorded frames
corrupt     feedback frames sent malformed for TICKS ticks: alternately one byte short
            (bad length) and all bytes 0xFF (temperature 215 °C: out of range)
silence     nothing at all sent for TICKS ticks (default: for ever): a dead node
==========  ============================================================================
"""

from __future__ import annotations

import collections
import gc
import math
import time
from dataclasses import dataclass
from typing import Callable, Iterable

import can

from vllsa_gym.deploy.protocol import (
    Command,
    DriverStatus,
    EStop,
    JointFeedback,
    MalformedFrame,
    MSG_HIP_FEEDBACK,
    MSG_KNEE_FEEDBACK,
    MSG_SLIDER_FEEDBACK,
    NodeId,
    NodeState,
    SliderFeedback,
    VllsaDbcProtocol,
)
from vllsa_gym.deploy.lktech import (
    CMD_READ_MULTI_TURN,
    CMD_TORQUE,
    ENCODER_COUNTS,
    IQ_COMMAND_AMPS,
    IQ_COMMAND_RAW,
    MG8016_TORQUE_CONSTANT,
    MotorRequest,
    angle_reply,
    motor_shaft,
    parse_request,
    torque_reply,
)
from vllsa_gym.deploy.timing import NS_PER_S, RealtimeClock, TICK_PERIOD_S

CLOCKS = ("realtime", "lockstep")
"""Clocks of the simulated leg."""
FAULT_KINDS = ("drop", "delay", "replay", "corrupt", "silence")
"""Injectable faults."""
DEFAULT_DELAY_TICKS = {"delay": 5, "replay": 50}
"""Delay of ``delay`` and ``replay`` faults without a TICKS part [tick]."""
DRIVER_NODES = (NodeId.HIP, NodeId.KNEE, NodeId.SLIDER)
"""The drivers this node plays."""
TEMPERATURE_C = 25.0
"""Reported driver temperature [°C] (the plant has no thermal model)."""
SLIDER_SUPPLY_V = 24.0
"""Supply voltage of the stiffness motor [V] (paper: 24 V); current = electrical power / this."""
DEFAULT_HEARTBEAT_TICKS = 100
"""Ticks between heartbeats (DBC: 100 ms)."""
DBC_COMMAND_TIMEOUT = "DriverCommandTimeoutMs"
"""DBC attribute: realtime clock, ms (ticks) without a command before the drivers go limp."""
DBC_UNBIND_TIMEOUT = "DriverUnbindTimeoutMs"
"""DBC attribute: wall time without a command of the bound session before the drivers unbind [ms]."""
LOCKSTEP_RECV_TIMEOUT_S = 0.01
"""Blocking receive timeout of the lockstep loop [s] (the simulated leg may block; the controller never does)."""
IDLE_HEARTBEAT_S = 0.1
"""Lockstep: a heartbeat at least this often [s] while no command comes."""
MOTOR_PROTOCOLS = ("vllsa", "lktech")
"""How the hip and knee talk: our DBC frames, or LK-TECH's motor protocol (the slider stays on the DBC)."""
LK_MOTOR_IDS = {NodeId.HIP: 1, NodeId.KNEE: 2}
"""LK-TECH mode: motor ids of the simulated joints."""
POSES = ("stance", "home")
"""Initial poses of the plant."""
STANCE_GAINS = "in_place"
"""Gain set whose initial stance r_0 and high-stiffness slider position the leg starts in."""
CORRUPT_FILL = 0xFF
"""Byte value of an all-ones corrupt frame (decodes with temperature 215 °C: out of range)."""


class SimLegError(ValueError):
    """A bad sim-leg option (the message names it and what is valid)."""


@dataclass(frozen=True)
class FaultSpec:
    """One injected fault: ``kind`` from plant tick ``start`` for ``ticks`` ticks (None: for ever)."""

    kind: str
    start: int
    ticks: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise SimLegError(f"fault kind {self.kind!r} is not valid; valid: {', '.join(FAULT_KINDS)}")
        if not (isinstance(self.start, int) and self.start >= 0):
            raise SimLegError(f"fault start tick {self.start!r}; valid: an integer >= 0")
        if self.ticks is not None and not (isinstance(self.ticks, int) and self.ticks >= 1):
            raise SimLegError(f"fault length {self.ticks!r} ticks; valid: an integer >= 1")

    @classmethod
    def parse(cls, text: str) -> "FaultSpec":
        """``KIND@TICK[:TICKS]``, e.g. ``drop@500:10``, ``silence@800``, ``delay@300:6``."""
        form = "KIND@TICK[:TICKS] with KIND one of " + ", ".join(FAULT_KINDS)
        kind, at, rest = text.partition("@")
        if not at:
            raise SimLegError(f"fault {text!r} is not valid; valid: {form}, e.g. drop@500:10")
        start_text, colon, ticks_text = rest.partition(":")
        try:
            start = int(start_text)
            ticks = int(ticks_text) if colon else None
        except ValueError:
            raise SimLegError(f"fault {text!r} is not valid; valid: {form} (integers)") from None
        return cls(kind.strip().lower(), start, ticks)

    def active(self, tick: int) -> bool:
        """Whether the fault acts at plant tick ``tick`` (a delay acts for ever from its start)."""
        if tick < self.start:
            return False
        if self.kind in DEFAULT_DELAY_TICKS or self.ticks is None:
            return True
        return tick < self.start + self.ticks

    @property
    def delay(self) -> int:
        """Delay of a ``delay`` or ``replay`` fault [tick]."""
        return self.ticks if self.ticks is not None else DEFAULT_DELAY_TICKS.get(self.kind, 0)


@dataclass
class SimLegStats:
    """What the simulated leg saw and did; heights are privileged simulator values [m]."""

    ticks: int = 0
    commands: int = 0
    enabled_commands: int = 0
    foreign_commands: int = 0
    estops: int = 0
    malformed: int = 0
    frames_sent: int = 0
    frames_suppressed: int = 0
    hip_height_start: float = math.nan
    """Hip height at the first enabled command [m]."""
    max_hip_height: float = -math.inf
    max_foot_height: float = -math.inf
    """Highest foot point above the floor since the first enabled command [m]."""

    @property
    def jump_height(self) -> float:
        """Highest hip rise above its height at the first enabled command [m]."""
        return self.max_hip_height - self.hip_height_start


class SimLeg:
    """The in-place plant as the leg's three CAN drivers (see the module docstring).

    Args:
        bus: an open python-can bus.
        clock: ``"lockstep"`` or ``"realtime"``.
        faults: faults to inject (:class:`FaultSpec` or their text form).
        plant: a plant to use instead of a new ``LegPlant("inplace")`` (tests); needs
            ``reset(x)``, ``tick(tau_hip, tau_knee, target) -> Sensors``, ``slider``,
            ``power``, ``hip_height()``, ``foot_height()``.
        slider_x0: initial slider position [m]; default the in-place high-stiffness one.
        pose: ``"stance"``: the controller's initial stance r_0 with the foot on the floor (as the
            environments reset); ``"home"``: the model's home keyframe.
        heartbeat_period_ticks, command_timeout_ticks, unbind_timeout: see the module docstring
            (None: the DBC's attributes).
        plant_params: the new plant's constants (a ``vllsa sysid`` fit or hidden test values): a JSON file's
            path or a dict of names to values (:func:`vllsa_gym.envs.plant_params.load_plant_params`); None:
            the default plant.  Not with ``plant``.

    Raises:
        SimLegError: an unknown clock or a bad fault.
        PlantParamsError: a bad ``plant_params`` (a ValueError naming the file or value).
    """

    def __init__(self, bus: can.BusABC, clock: str = "lockstep", faults: Iterable[FaultSpec | str] = (),
                 plant=None, slider_x0: float | None = None, pose: str = "stance", heartbeat_period_ticks: int = DEFAULT_HEARTBEAT_TICKS,
                 command_timeout_ticks: int | None = None, unbind_timeout: float | None = None,
                 protocol: VllsaDbcProtocol | None = None, motors: str = "vllsa", plant_params=None) -> None:
        if clock not in CLOCKS:
            raise SimLegError(f"clock {clock!r} is not valid; valid: {', '.join(CLOCKS)}")
        self.bus = bus
        self.clock = clock
        self.faults = [f if isinstance(f, FaultSpec) else FaultSpec.parse(f) for f in faults]
        self.protocol = protocol if protocol is not None else VllsaDbcProtocol()
        if motors not in MOTOR_PROTOCOLS:
            raise SimLegError(f"motors {motors!r} is not valid; valid: {', '.join(MOTOR_PROTOCOLS)}")
        self.lktech = motors == "lktech"
        self._lk_requests: dict[int, MotorRequest] = {}
        """LK-TECH mode: motor id -> its newest request not answered yet."""
        if plant is None:
            from vllsa_gym.envs.plant import LegPlant
            from vllsa_gym.envs.plant_params import load_plant_params

            plant = LegPlant("inplace", control_dt=TICK_PERIOD_S, plant_params=load_plant_params(plant_params))
        elif plant_params is not None:
            raise SimLegError("plant_params with a plant of one's own is not valid; valid: one of them")
        self.plant = plant
        if slider_x0 is None:
            from vllsa_gym.hop_controller import HopController

            slider_x0 = HopController(STANCE_GAINS).x_high
        if pose not in POSES:
            raise SimLegError(f"pose {pose!r} is not valid; valid: {', '.join(POSES)}")
        if pose == "stance":
            from vllsa_gym.kinematics import inverse_kinematics
            from vllsa_gym.params import LegParams
            from vllsa_gym.vmc import gain_set

            leg = LegParams()
            theta_H, theta_K = inverse_kinematics(*gain_set(STANCE_GAINS).r_0, leg.L_T, leg.L_S)
            self.sensors = plant.reset(slider_x0, float(theta_H), float(theta_K))
        else:
            self.sensors = plant.reset(slider_x0)
        attributes = self.protocol.db.dbc.attributes
        self.heartbeat_period_ticks = int(heartbeat_period_ticks)
        self.command_timeout_ticks = int(command_timeout_ticks if command_timeout_ticks is not None
                                         else attributes[DBC_COMMAND_TIMEOUT].value)
        self.unbind_timeout = float(unbind_timeout if unbind_timeout is not None
                                    else attributes[DBC_UNBIND_TIMEOUT].value / 1000.0)
        self.stats = SimLegStats()
        self.bound_session: int | None = None
        self.estopped = False
        self._command: Command | None = None
        self._command_tick = -1
        self._last_bound_wall = time.monotonic()
        self._last_heartbeat_wall = 0.0
        self._delayed: collections.deque[tuple[int, can.Message]] = collections.deque()
        self._replayed: collections.deque[tuple[int, can.Message]] = collections.deque()
        self._applied = (0.0, 0.0)
        """Joint torques [N·m] applied in the last plant tick."""
        self._corrupt_toggle = False
        self._ranges = self._signal_ranges()

    # ------------------------------------------------------------------ encoding

    def _signal_ranges(self) -> dict[tuple[str, str], tuple[float, float]]:
        out = {}
        for name in (MSG_HIP_FEEDBACK, MSG_KNEE_FEEDBACK, MSG_SLIDER_FEEDBACK):
            message = self.protocol.db.get_message_by_name(name)
            for sig in message.signals:
                out[(name, sig.name)] = (float(sig.minimum), float(sig.maximum))
        return out

    def _clip(self, message: str, signal: str, value: float) -> float:
        lo, hi = self._ranges[(message, signal)]
        if not math.isfinite(value):
            value = 0.0
        return min(max(float(value), lo), hi)

    def feedback_frames(self, answer: int) -> list[can.Message]:
        """The three feedback frames of the current plant state answering the command with counter ``answer``
        (values clipped to the DBC ranges)."""
        s, clip = self.sensors, self._clip
        enabled = self._enabled_now()
        status = DriverStatus.OK if enabled else DriverStatus.DISABLED
        frames = []
        for joint, name, angle, rate, current in (
            (NodeId.HIP, MSG_HIP_FEEDBACK, s.theta_H, s.dtheta_H, s.current_hip),
            (NodeId.KNEE, MSG_KNEE_FEEDBACK, s.theta_K, s.dtheta_K, s.current_knee),
        ):
            fb = JointFeedback(joint, clip(name, "angle", angle), clip(name, "velocity", rate),
                               clip(name, "current", current), TEMPERATURE_C, status, answer)
            frames.append(self.protocol.encode_frame(fb))
        plant = self.plant
        name = MSG_SLIDER_FEEDBACK
        velocity = float(getattr(plant.slider.state, "v", 0.0))
        current = float(plant.power[2]) / SLIDER_SUPPLY_V
        fb = SliderFeedback(clip(name, "position", s.slider_x), clip(name, "velocity", velocity),
                            clip(name, "current", current), TEMPERATURE_C, status, answer)
        frames.append(self.protocol.encode_frame(fb))
        return frames

    def _heartbeats(self) -> list[can.Message]:
        state = NodeState.ESTOP if self.estopped else NodeState.ACTIVE if self._enabled_now() else NodeState.IDLE
        session = self.bound_session or 0
        return [self.protocol.encode_heartbeat(node, state, session) for node in DRIVER_NODES]

    # ------------------------------------------------------------------ reception

    def _enabled_now(self) -> bool:
        cmd = self._command
        if cmd is None or self.estopped or not cmd.enable:
            return False
        if self.clock == "realtime" and self.stats.ticks - self._command_tick > self.command_timeout_ticks:
            return False
        return True

    def _accept(self, msg: can.Message) -> Command | None:
        """Decode one frame; returns an accepted command of the bound (or binding) session."""
        if self.lktech:
            request = parse_request(msg)
            if request is not None and request.motor_id in LK_MOTOR_IDS.values():
                self._lk_requests[request.motor_id] = request
                return None
        frame = self.protocol.decode(msg)
        if isinstance(frame, EStop) or (isinstance(frame, MalformedFrame) and frame.is_estop):
            self.estopped = True
            self.stats.estops += 1
            return None
        if not isinstance(frame, Command):
            if isinstance(frame, MalformedFrame):
                self.stats.malformed += 1
            return None
        self.stats.commands += 1
        if self.bound_session is None and frame.enable:
            self.bound_session = frame.session_id
        if self.bound_session is not None and frame.session_id != self.bound_session:
            self.stats.foreign_commands += 1
            return None
        self._last_bound_wall = time.monotonic()
        return frame

    def _check_unbind(self) -> None:
        if self.bound_session is not None and time.monotonic() - self._last_bound_wall > self.unbind_timeout:
            self.bound_session = None
            self._command = None
            self.protocol.reset_counters()

    # ------------------------------------------------------------------ one tick

    def step(self, command: Command | None = None, answer: bool = True) -> None:
        """Advance the plant one tick under ``command`` (or the last one), then send this tick's frames:
        the feedback answering ``command`` (none without a new command, or with ``answer`` False)."""
        if command is not None:
            self._command = command
            self._command_tick = self.stats.ticks
        plant = self.plant
        if self._enabled_now():
            cmd = self._command
            tau_hip, tau_knee, target = cmd.hip_torque, cmd.knee_torque, cmd.slider_target
            if self.lktech:
                tau_hip, tau_knee = (self._lk_torque(LK_MOTOR_IDS[n]) for n in (NodeId.HIP, NodeId.KNEE))
            self.stats.enabled_commands += 1
            if math.isnan(self.stats.hip_height_start):
                self.stats.hip_height_start = plant.hip_height()
        else:
            tau_hip, tau_knee, target = 0.0, 0.0, float(self.sensors.slider_x)
        self.sensors = plant.tick(tau_hip, tau_knee, target)
        self.stats.ticks += 1
        if not math.isnan(self.stats.hip_height_start):
            st = self.stats
            st.max_hip_height = max(st.max_hip_height, plant.hip_height())
            st.max_foot_height = max(st.max_foot_height, plant.foot_height())
        self._applied = (tau_hip, tau_knee)
        self._emit(self.stats.ticks, command.counter if command is not None and answer else None)

    def _lk_torque(self, motor_id: int) -> float:
        """LK-TECH mode: the output torque [N·m] of the motor's newest torque request (0 without one)."""
        request = self._lk_requests.get(motor_id)
        if request is None or request.command != CMD_TORQUE:
            return 0.0
        return request.iq_raw * IQ_COMMAND_AMPS / IQ_COMMAND_RAW * MG8016_TORQUE_CONSTANT

    def _lk_replies(self) -> list[can.Message]:
        """LK-TECH mode: the reply to each motor's pending request, from the current plant state."""
        s, out = self.sensors, []
        applied = dict(zip((NodeId.HIP, NodeId.KNEE), self._applied))
        for node, angle, rate in ((NodeId.HIP, s.theta_H, s.dtheta_H), (NodeId.KNEE, s.theta_K, s.dtheta_K)):
            motor_id = LK_MOTOR_IDS[node]
            request = self._lk_requests.pop(motor_id, None)
            if request is None:
                continue
            shaft_deg, speed_dps = motor_shaft(float(angle), float(rate))
            if request.command == CMD_READ_MULTI_TURN:
                out.append(angle_reply(motor_id, shaft_deg))
            else:
                encoder = round(shaft_deg / 360.0 * ENCODER_COUNTS)
                out.append(torque_reply(motor_id, TEMPERATURE_C, applied[node] / MG8016_TORQUE_CONSTANT,
                                        speed_dps, encoder))
        return out

    def _emit(self, tick: int, answer: int | None) -> None:
        """Send the feedback answering the command with counter ``answer`` (through the faults) and, when
        due, the heartbeats."""
        active = {f.kind: f for f in self.faults if f.active(tick)}
        if "silence" in active:
            self.stats.frames_suppressed += len(DRIVER_NODES)
            self._delayed.clear()
            self._replayed.clear()
            return
        frames = self.feedback_frames(answer) if answer is not None else []
        if self.lktech and answer is not None:
            frames = frames[2:] + self._lk_replies()  # the slider's DBC frame (bridge), the motors' replies
        if "replay" in active:
            self._replayed.extend((tick + active["replay"].delay, m) for m in frames)
        if "drop" in active:
            self.stats.frames_suppressed += len(frames)
            frames = []
        elif "corrupt" in active:
            frames = [self._corrupt(m) for m in frames]
        if "delay" in active:
            release = tick + active["delay"].delay
            self._delayed.extend((release, m) for m in frames)
            frames = []
        while self._delayed and self._delayed[0][0] <= tick:
            frames.append(self._delayed.popleft()[1])
        while self._replayed and self._replayed[0][0] <= tick:
            frames.append(self._replayed.popleft()[1])
        if tick % self.heartbeat_period_ticks == 0:
            frames.extend(self._heartbeats())
            self._last_heartbeat_wall = time.monotonic()
        for msg in frames:
            self._send(msg)

    def _corrupt(self, msg: can.Message) -> can.Message:
        self._corrupt_toggle = not self._corrupt_toggle
        data = bytes(msg.data)
        if self._corrupt_toggle:
            data = data[:-1]
        else:
            data = bytes([CORRUPT_FILL]) * len(data)
        return can.Message(arbitration_id=msg.arbitration_id, is_extended_id=False, data=data, dlc=len(data))

    def _send(self, msg: can.Message) -> None:
        try:
            self.bus.send(msg)
            self.stats.frames_sent += 1
        except can.CanError:
            self.stats.frames_suppressed += 1

    # ------------------------------------------------------------------ loops

    def poll(self) -> int:
        """Lockstep, without blocking: handle every frame waiting; one plant tick per accepted command.

        Returns the number of ticks advanced.  (In-process tests call this from
        the controller's clock; :meth:`run` calls it in a loop.)
        """
        advanced = 0
        while True:
            msg = self.bus.recv(timeout=0)
            if msg is None:
                break
            advanced += self._handle_lockstep(msg)
        return advanced

    def _handle_lockstep(self, msg: can.Message) -> int:
        command = self._accept(msg)
        if command is None:
            is_command = msg.arbitration_id == self.protocol.db.get_message_by_name("COMMAND").frame_id
            if not (is_command and not msg.is_extended_id):
                return 0
            # a command of another session or a malformed one: the plant still moves on, unpowered, unanswered
            self.step(Command(0.0, 0.0, float(self.sensors.slider_x), False, 1), answer=False)
            return 1
        self.step(command)
        return 1

    def run(self, duration: float | None = None, stop: Callable[[], bool] | None = None) -> SimLegStats:
        """Serve the bus until ``duration`` [s] of wall time passed or ``stop()`` is true (None: for ever).

        The cyclic garbage collector is off while serving (as in the deploy loop): its pauses of several ms
        would delay answers past the controller's 3 ms freshness limit; the frames made per tick hold no cycles.
        """
        gc_was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        try:
            return self._serve(duration, stop)
        finally:
            gc.unfreeze()
            if gc_was_enabled:
                gc.enable()

    def _serve(self, duration: float | None, stop: Callable[[], bool] | None) -> SimLegStats:
        end = None if duration is None else time.monotonic() + duration
        should_stop = stop if stop is not None else (lambda: False)

        def done() -> bool:
            return should_stop() or (end is not None and time.monotonic() >= end)

        if self.clock == "lockstep":
            while not done():
                msg = self.bus.recv(timeout=LOCKSTEP_RECV_TIMEOUT_S)
                if msg is not None:
                    self._handle_lockstep(msg)
                elif time.monotonic() - self._last_heartbeat_wall >= IDLE_HEARTBEAT_S:
                    self._idle_heartbeat()
                self._check_unbind()
            return self.stats
        clock = RealtimeClock()
        clock.start()
        check_every = max(1, int(round(IDLE_HEARTBEAT_S * NS_PER_S / clock.period_ns)))
        while not done():
            clock.wait()
            newest = None
            while True:
                try:
                    msg = self.bus.recv(timeout=0)
                except can.CanError:
                    break
                if msg is None:
                    break
                command = self._accept(msg)
                if command is not None:
                    newest = command
            self.step(newest)
            if self.stats.ticks % check_every == 0:
                self._check_unbind()
        return self.stats

    def _idle_heartbeat(self) -> None:
        if not any(f.kind == "silence" and f.active(self.stats.ticks) for f in self.faults):
            for msg in self._heartbeats():
                self._send(msg)
        self._last_heartbeat_wall = time.monotonic()


__all__ = ["SimLeg", "FaultSpec", "SimLegStats", "SimLegError", "CLOCKS", "FAULT_KINDS"]
