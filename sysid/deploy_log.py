"""A ``vllsa deploy`` frame log read back as the commands sent and the leg's answers, tick by tick.

The runtime sends exactly one COMMAND per tick and each driver answers each command with one feedback frame
echoing its counter (docs/protocol.md), so tick k of a log is COMMAND k and the HIP_, KNEE_ and
SLIDER_FEEDBACK frames that echo its counter: the leg's state after it applied that command.  The frames
come from the file (``frames.asc`` or ``frames.blf``, python-can's reader), decoded with the leg's DBC
(:class:`~vllsa_gym.deploy.protocol.VllsaDbcProtocol`); the trace CSV is not needed.

A log the replay cannot use ends in :class:`LogError`, one line naming the file, the frame and what is
valid: a truncated file (an ASC file without python-can's closing ``End TriggerBlock``, a BLF file its
reader cannot finish), a frame that is not this leg's (an id, length or value outside the DBC: a log of
another leg or protocol), no command at all, or a command left without one of its answers before the last
answered one (a dropped frame: the replay would skip a tick of the leg).  Commands after the last answered
one (the run's final safe commands, sent as it stopped) are not part of the run.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vllsa_gym.deploy import protocol as pr
from vllsa_gym.deploy.logs import FRAME_LOG_STEM, FRAME_LOG_SUFFIXES
from vllsa_gym.deploy.timing import TICK_PERIOD_S

SIGNALS = ("theta_H", "theta_K", "dtheta_H", "dtheta_K", "slider_x", "current_hip", "current_knee", "current_slider")
"""The logged signals, in their column order: joint angles [rad], joint rates [rad/s], slider position [m],
hip, knee and stiffness-motor currents [A]."""
SIGNAL_SOURCES = {
    "theta_H": (pr.MSG_HIP_FEEDBACK, "angle"), "theta_K": (pr.MSG_KNEE_FEEDBACK, "angle"),
    "dtheta_H": (pr.MSG_HIP_FEEDBACK, "velocity"), "dtheta_K": (pr.MSG_KNEE_FEEDBACK, "velocity"),
    "slider_x": (pr.MSG_SLIDER_FEEDBACK, "position"),
    "current_hip": (pr.MSG_HIP_FEEDBACK, "current"), "current_knee": (pr.MSG_KNEE_FEEDBACK, "current"),
    "current_slider": (pr.MSG_SLIDER_FEEDBACK, "current"),
}
"""Each signal's (feedback message, DBC signal)."""
COMMAND_FIELDS = ("hip_torque", "knee_torque", "slider_target", "enable")
"""The command's columns: joint torques [N·m], slider target [m], enable (0/1)."""
ASC_END = "End TriggerBlock"
"""The line python-can's ASCWriter closes a file with."""
_ANSWERS = (pr.NodeId.HIP, pr.NodeId.KNEE, pr.NodeId.SLIDER)


class LogError(ValueError):
    """A log the replay cannot use (one line: the file, the frame, what is valid)."""


@dataclass(frozen=True)
class LoggedRun:
    """One deploy run: per tick the command sent and the leg's answer to it."""

    path: str
    """The frame log it was read from."""
    time: np.ndarray
    """Send time of each command from the first [s], shape (n,)."""
    commands: np.ndarray
    """Per tick :data:`COMMAND_FIELDS`, shape (n, 4)."""
    signals: np.ndarray
    """Per tick the answer, :data:`SIGNALS`, shape (n, 8)."""

    @property
    def ticks(self) -> int:
        """Ticks in the run."""
        return len(self.time)

    @property
    def tick_time(self) -> np.ndarray:
        """Time of each tick on the leg's clock, k·Δt with Δt = :data:`~vllsa_gym.deploy.timing.TICK_PERIOD_S`
        [s] (the replay's clock; :attr:`time`, the send times, runs faster on a lockstep simulated leg)."""
        return np.arange(self.ticks) * TICK_PERIOD_S


@functools.lru_cache(maxsize=1)
def _resolution() -> tuple[float, ...]:
    db = pr.load_database()
    return tuple(db.get_message_by_name(m).get_signal_by_name(s).scale for m, s in
                 (SIGNAL_SOURCES[name] for name in SIGNALS))


def resolution() -> np.ndarray:
    """Each signal's DBC resolution (the scale of its raw value) [its unit], in :data:`SIGNALS` order."""
    return np.array(_resolution(), dtype=float)


def frame_file(path: str | Path) -> Path:
    """The frame log of ``path``: the file itself, or a ``vllsa deploy`` log folder's ``frames.asc``/``.blf``.

    Raises:
        LogError: no such file or folder, no frame log in the folder, or another suffix.
    """
    source = Path(path)
    if source.is_dir():
        found = [source / f"{FRAME_LOG_STEM}{suffix}" for suffix in FRAME_LOG_SUFFIXES
                 if (source / f"{FRAME_LOG_STEM}{suffix}").is_file()]
        if not found:
            raise LogError(f"log {str(source)!r} holds no frame log; valid: a vllsa deploy --log-dir folder with "
                           f"{' or '.join(FRAME_LOG_STEM + s for s in FRAME_LOG_SUFFIXES)}, or such a file")
        return found[0]
    if not source.is_file():
        raise LogError(f"log {str(source)!r} does not exist; valid: a vllsa deploy --log-dir folder or its frame log")
    if source.suffix.lower() not in FRAME_LOG_SUFFIXES:
        raise LogError(f"log {str(source)!r} has suffix {source.suffix!r}; valid: {', '.join(FRAME_LOG_SUFFIXES)}")
    return source


def _messages(source: Path) -> list:
    import can

    if source.suffix.lower() == ".asc":
        with open(source, "rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - 4 * len(ASC_END)))
            tail = f.read().decode("ascii", errors="replace").strip()
        if not tail.endswith(ASC_END):
            raise LogError(f"log {str(source)!r} is truncated (it does not end with {ASC_END!r}); valid: a frame log "
                           "that vllsa deploy closed")
    try:
        return list(can.LogReader(str(source)))
    except Exception as exc:  # noqa: BLE001 - python-can's readers raise many kinds on a broken file
        raise LogError(f"log {str(source)!r} is truncated or corrupt ({type(exc).__name__}: {exc}); valid: a frame "
                       "log that vllsa deploy closed") from None


def read_run(path: str | Path) -> LoggedRun:
    """The run of the frame log at ``path`` (see the module docstring).

    Raises:
        LogError: the log cannot be replayed (the message says why, naming the file and the frame).
    """
    source = frame_file(path)
    proto = pr.VllsaDbcProtocol()
    rows: list[dict] = []
    by_counter: dict[int, int] = {}
    last_answered = -1
    for msg in _messages(source):
        frame = proto.decode(msg)
        if isinstance(frame, pr.MalformedFrame):
            raise LogError(f"log {str(source)!r}: the frame at {msg.timestamp:.6f} s is not this leg's "
                           f"({frame.reason.value}: {frame.detail}); valid: a log of vllsa deploy --protocol vllsa "
                           "on the VLLSA leg")
        if isinstance(frame, pr.Command) and not msg.is_rx:
            by_counter[frame.counter] = len(rows)
            rows.append({"time": msg.timestamp, "command": frame, "answers": {}})
        elif isinstance(frame, (pr.JointFeedback, pr.SliderFeedback)) and frame.counter in by_counter:
            index = by_counter[frame.counter]
            node = frame.joint if isinstance(frame, pr.JointFeedback) else pr.NodeId.SLIDER
            rows[index]["answers"][node] = frame
            if len(rows[index]["answers"]) == len(_ANSWERS):
                last_answered = max(last_answered, index)
    if last_answered < 0:
        raise LogError(f"log {str(source)!r} holds no answered COMMAND frame; valid: a log of vllsa deploy on the "
                       "VLLSA leg (COMMAND 0x100 and its HIP/KNEE/SLIDER feedback)")
    rows = rows[:last_answered + 1]
    for tick, row in enumerate(rows):
        missing = [n.name for n in _ANSWERS if n not in row["answers"]]
        if missing:
            raise LogError(f"log {str(source)!r}: COMMAND of tick {tick} (counter {row['command'].counter}, "
                           f"{row['time']:.6f} s) has no {' or '.join(missing)} feedback (a dropped frame); valid: "
                           "a log where every command up to the last answered one is answered by every node")
    return LoggedRun(str(source), np.array([r["time"] - rows[0]["time"] for r in rows]),
                     np.array([[float(getattr(r["command"], f)) for f in COMMAND_FIELDS] for r in rows]),
                     np.array([_signals(r["answers"]) for r in rows]))


def _signals(answers: dict) -> list[float]:
    hip, knee, slider = (answers[n] for n in _ANSWERS)
    return [hip.angle, knee.angle, hip.velocity, knee.velocity, slider.position, hip.current, knee.current,
            slider.current]
