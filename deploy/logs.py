"""Run logs: every CAN frame in a standard log file, and the controller's per-tick trace.

* :class:`FrameLog`: python-can's writer for the file's suffix (``.asc`` →
  ``ASCWriter``, ``.blf`` → ``BLFWriter``, via :class:`can.Logger`); received
  frames are stamped with the wall time at which the loop drained them, sent
  frames with the time they were sent, so both directions share one time base.
  Runtime events (start-up, enable, faults, safe stop) go in as the format's
  comment events (``ASCWriter.log_event``).
* :class:`TraceLog`: a CSV file, one row per tick (:data:`TRACE_COLUMNS`).

Both are flushed to the operating system at least every :data:`FLUSH_PERIOD_S`
of wall time, so a killed run loses at most its last second.  (A BLF file is
written in compressed containers; its writer is told to close the open one at
each flush.)
"""

from __future__ import annotations

import csv
import io
import time
from pathlib import Path
from typing import Iterable, Sequence

import can

FLUSH_PERIOD_S = 1.0
"""Longest wall-clock time between two flushes of a log [s]."""
FRAME_LOG_SUFFIXES = (".asc", ".blf")
"""Frame-log formats accepted."""
FRAME_LOG_STEM = "frames"
"""A log folder's frame log is ``frames.asc`` or ``frames.blf`` (``vllsa deploy --log-dir``)."""
TRACE_FILE = "trace.csv"
"""A log folder's per-tick trace."""
TRACE_COLUMNS = (
    "tick", "time", "lateness_us", "stage", "state", "phase",
    "theta_H", "theta_K", "dtheta_H", "dtheta_K", "slider_x", "current_hip", "current_knee",
    "slider_target", "tau_hip_req", "tau_knee_req",
    "cmd_hip", "cmd_knee", "cmd_slider", "cmd_enable", "faults",
)
"""Trace columns: tick [-], wall time [s], lateness [µs], run stage, safety state, phase name,
joint angles [rad] and rates [rad/s], slider position [m], motor currents [A], the policy's slider
target [m], the controller's torques [N·m], the command sent (torques [N·m], slider [m], enable 0/1),
faults detected this tick ("reason: cause: detail", ';'-separated; the cause names node, field, value
and limit)."""


def prepare_log_dir(path: str | Path) -> Path:
    """Make the log folder ``path`` (parents included) and check that files can be written in it.

    Raises:
        ValueError: ``path`` is a file, or the folder cannot be made or written (one line naming
            the path and the reason).
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"--log-dir {str(folder)!r} is a file; valid: a folder (it is made if missing)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".vllsa-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"--log-dir {str(folder)!r} is not writable ({exc.strerror or exc}); "
                         "valid: a folder this user may write") from None
    return folder


class FrameLog:
    """Every frame of a run in a python-can log file.

    Args:
        path: ``*.asc`` or ``*.blf``.

    Raises:
        ValueError: another suffix (the message lists the valid ones).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() not in FRAME_LOG_SUFFIXES:
            raise ValueError(f"frame log {self.path} has suffix {self.path.suffix!r}; "
                             f"valid: {', '.join(FRAME_LOG_SUFFIXES)}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = can.Logger(str(self.path))
        self._last_flush = time.monotonic()
        self.frames = 0
        """Frames written."""

    def rx(self, msg: can.Message, now: float) -> None:
        """Log a received frame, restamped with the wall time ``now`` [s]."""
        msg.timestamp = now
        msg.is_rx = True
        self.writer.on_message_received(msg)
        self.frames += 1

    def tx(self, msg: can.Message, now: float) -> None:
        """Log a sent frame at wall time ``now`` [s] (the message is restamped)."""
        msg.timestamp = now
        msg.is_rx = False
        self.writer.on_message_received(msg)
        self.frames += 1

    def event(self, text: str, now: float) -> None:
        """A comment event in the log (ignored by the formats that have none)."""
        log_event = getattr(self.writer, "log_event", None)
        if log_event is not None:
            log_event(text, now)

    def maybe_flush(self, monotonic_now: float | None = None) -> None:
        """Flush if :data:`FLUSH_PERIOD_S` has passed since the last flush."""
        now = time.monotonic() if monotonic_now is None else monotonic_now
        if now - self._last_flush >= FLUSH_PERIOD_S:
            self.flush()
            self._last_flush = now

    def flush(self) -> None:
        """Push what was written to the operating system."""
        close_container = getattr(self.writer, "_flush", None)  # BLFWriter: write the open container
        if close_container is not None:
            close_container()
        file = getattr(self.writer, "file", None)
        if file is not None and not file.closed:
            file.flush()

    def close(self) -> None:
        """Finish the file (idempotent)."""
        if self.writer is not None:
            self.writer.stop()
            self.writer = None


class TraceLog:
    """Per-tick CSV trace (:data:`TRACE_COLUMNS`)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: io.TextIOWrapper | None = open(self.path, "w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file)
        self._writer.writerow(TRACE_COLUMNS)
        self._last_flush = time.monotonic()
        self.rows = 0
        """Rows written."""

    def row(self, values: Sequence) -> None:
        """One tick, in the order of :data:`TRACE_COLUMNS`."""
        self._writer.writerow(values)
        self.rows += 1

    def maybe_flush(self, monotonic_now: float | None = None) -> None:
        """Flush if :data:`FLUSH_PERIOD_S` has passed since the last flush."""
        now = time.monotonic() if monotonic_now is None else monotonic_now
        if now - self._last_flush >= FLUSH_PERIOD_S and self._file is not None:
            self._file.flush()
            self._last_flush = now

    def close(self) -> None:
        """Flush and close (idempotent)."""
        if self._file is not None:
            self._file.close()
            self._file = None


def read_trace(path: str | Path) -> list[dict[str, str]]:
    """The rows of a trace CSV as dicts of strings (tests, reports)."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def read_frames(path: str | Path) -> list[can.Message]:
    """Every frame of a frame log (``can.LogReader``)."""
    return list(can.LogReader(str(path)))


def read_events(path: str | Path) -> list[tuple[float, str]]:
    """The runtime's comment events of an ASC log: (relative time [s], text)."""
    events = []
    with open(path, encoding="ascii", errors="replace") as f:
        for line in f:
            parts = line.strip().split(None, 1)
            if len(parts) == 2 and parts[1].startswith(EVENT_PREFIX):
                try:
                    events.append((float(parts[0]), parts[1][len(EVENT_PREFIX):].strip()))
                except ValueError:
                    continue
    return events


EVENT_PREFIX = "vllsa:"
"""Prefix of the runtime's events in a frame log (tells them from the writer's own)."""


def format_faults(faults: Iterable) -> str:
    """Faults as ``reason: cause: detail`` joined by ``; `` (the trace's ``faults`` column)."""
    return "; ".join(f"{f.reason.value}: {f.cause}: {f.detail}" for f in faults)
