"""The one rerun logger of vllsa-gym: rollouts, bench episodes, the robot's live trace, CAN logs.

Everything goes through :func:`log_series` (per-tick columns → time series) and,
when a record carries body poses, :func:`log_scene` (the leg in 3D).  Callers:

* ``vllsa view`` and ``vllsa bench --rerun`` (:func:`log_record` per episode),
* training (:func:`log_record` of an evaluation episode's record),
* ``vllsa deploy --rerun``, live (:class:`TraceLogger` fed with batches of the
  controller's trace columns, :data:`vllsa_gym.deploy.logs.TRACE_COLUMNS`),
* a recorded CAN log (``vllsa view --can-log``: decoded frames → :func:`log_series`).

Entity layout under a ``root`` (one per episode, e.g. ``VS/seed0``)::

    <root>/world                   3D scene, z up [m]
    <root>/world/scene/<geom>      static shapes (floor, guide, boom post, obstacle)
    <root>/world/<body>            body pose per tick (Transform3D), its shapes as children
    <root>/world/foot              foot point per tick; <root>/world/foot_path: whole path
    <root>/plots/<group>/<column>  one Scalars series per column (:data:`SERIES`)
    <root>/events                  phase changes (TextLog)

Timelines: :data:`TIME_TIMELINE` (episode time [s], a duration) and
:data:`TICK_TIMELINE` (control tick, a sequence).  Logging is batched
(``send_columns``): one call per series.  :func:`read_recording` is the one
place that reads an ``.rrd`` back (rerun's own reader).

rerun-sdk is pinned to :data:`RERUN_MINOR` (``pip install 'vllsa-gym[viz]'``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence
from urllib.parse import quote

import numpy as np

from vllsa_gym.phases import Phase
from vllsa_gym.rollout_record import TIME_COLUMN, WORLD_BODY, RolloutRecord, phase_changes

RERUN_MINOR = "0.41"
"""The rerun-sdk minor version this module is written and tested against."""
APPLICATION_ID = "vllsa_gym"
"""Application id of every recording."""
TIME_TIMELINE = "sim_time"
"""Timeline of episode time [s] (simulated time, or run time on the robot)."""
TICK_TIMELINE = "tick"
"""Timeline of control ticks (1 kHz)."""
WEB_VIEWER_PORT = 9090
"""HTTP port of the web viewer of ``open_stream(serve=True)`` (rerun's default)."""
DEFAULT_ROOT = "rollout"
"""Entity root when the caller names none."""

SERIES: dict[str, tuple[str, str]] = {
    "theta_H": ("joint_angles", "θ_H hip"), "theta_K": ("joint_angles", "θ_K knee"),
    "dtheta_H": ("joint_rates", "θ̇_H hip"), "dtheta_K": ("joint_rates", "θ̇_K knee"),
    "tau_knee": ("knee_torque", "motor"), "tau_vllsa": ("knee_torque", "VLLSA"),
    "tau_knee_total": ("knee_torque", "motor + VLLSA"),
    "tau_knee_req": ("knee_torque", "controller"), "cmd_knee": ("knee_torque", "command sent"),
    "tau_hip": ("hip_torque", "motor"), "tau_hip_req": ("hip_torque", "controller"),
    "cmd_hip": ("hip_torque", "command sent"),
    "slider_x": ("slider", "position"), "slider_target": ("slider", "target"),
    "cmd_slider": ("slider", "command sent"),
    "stiffness": ("stiffness", "K(0, x)"),
    "power_hip": ("power", "hip motor"), "power_knee": ("power", "knee motor"),
    "power_slider": ("power", "stiffness motor"),
    "energy_hip": ("energy", "hip motor"), "energy_knee": ("energy", "knee motor"),
    "energy_slider": ("energy", "stiffness motor"),
    "current_hip": ("current", "hip motor"), "current_knee": ("current", "knee motor"),
    "current_slider": ("current", "stiffness motor"),
    "foot_height": ("height", "foot"), "hip_height": ("height", "hip"),
    "contact": ("contact", "foot contact"), "arc": ("arc", "boom arc"),
    "lateness_us": ("timing", "tick lateness"),
}
"""Column name → (plot group, legend label).  Columns not listed are not plotted."""
GROUPS: dict[str, str] = {
    "joint_angles": "joint angles [rad]", "joint_rates": "joint rates [rad/s]",
    "knee_torque": "knee torque [N·m]", "hip_torque": "hip torque [N·m]", "slider": "slider position [m]",
    "stiffness": "stiffness [N·m/rad]", "power": "electrical power [W]", "energy": "energy [J]",
    "current": "motor current [A]", "height": "height [m]", "contact": "contact [0/1]", "arc": "arc run [m]",
    "timing": "lateness [µs]",
}
"""Plot group → title of its time-series view, in the blueprint's order."""
BLUEPRINT_GROUPS = ("joint_angles", "knee_torque", "slider", "stiffness", "power", "energy")
"""Groups shown in the default blueprint (others stay in the entity tree, one click away)."""

_FOOT_RADIUS = 0.012  # radius of the drawn foot marker [m]
_PATH_RADIUS = 0.003  # line radius of the drawn foot path [m]
_FOOT_COLOR = (255, 80, 40)  # foot marker and path colour (RGB 0-255)
_RGB_MAX = 255  # colour scale of rerun's 8-bit colours
_THIN = 1e-3  # half-thickness of a drawn plane [m]
_EVENT_LEVEL = "INFO"  # rerun TextLog level of phase events
_FAULT_LEVEL = "WARN"  # rerun TextLog level of the robot's faults
_EYE_DISTANCE = 1.6  # 3D camera distance beside the leg's plane at the start [m]
_EYE_HEIGHT = 0.5  # 3D camera height [m]
_TRACKED_BODY = "hip"  # the body the 3D camera follows


class RecordingReadError(ValueError):
    """An ``.rrd`` that rerun cannot read; the message names the file and the reason."""


def rerun():
    """Import rerun-sdk, checking its version against :data:`RERUN_MINOR`.

    Raises:
        ImportError: rerun-sdk is missing or of another minor version (the message tells the fix).
    """
    try:
        import rerun as rr
    except ImportError:
        raise ImportError(f"the rerun viewer needs rerun-sdk {RERUN_MINOR}.x: pip install 'vllsa-gym[viz]'") from None
    if not rr.__version__.startswith(RERUN_MINOR + "."):
        raise ImportError(f"rerun-sdk {rr.__version__} is installed; vllsa-gym needs {RERUN_MINOR}.x: "
                          f"pip install 'rerun-sdk=={RERUN_MINOR}.*'")
    return rr


@dataclass
class Logged:
    """What was logged under one root, for the blueprint."""

    root: str
    groups: list[str] = field(default_factory=list)
    """Plot groups with at least one series."""
    world: bool = False
    """Whether a 3D scene was logged."""
    events: bool = False
    """Whether phase events were logged."""
    focus: tuple[float, float] | None = None
    """(x, y) of the leg's hip at the start [m], where the 3D camera looks first."""
    track: str | None = None
    """Entity the 3D camera follows (the hip body), if any."""

    def merge(self, other: "Logged") -> None:
        """Add what ``other`` (same root) logged."""
        self.groups += [g for g in other.groups if g not in self.groups]
        self.world |= other.world
        self.events |= other.events
        self.focus = self.focus or other.focus
        self.track = self.track or other.track


# -- sinks ----------------------------------------------------------------
def open_stream(*, save: str | Path | None = None, spawn: bool = False, serve: bool = False,
                recording_id: str | None = None):
    """A new recording stream with one sink: an ``.rrd`` file, a spawned viewer, or a served web viewer.

    With none of them the stream buffers in memory (``stream.memory_recording()``).
    ``serve`` starts a gRPC server and rerun's web viewer on localhost and prints the URL.
    """
    rr = rerun()
    if sum(map(bool, (save, spawn, serve))) > 1:
        raise ValueError("choose one of save=PATH, spawn=True, serve=True")
    stream = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    if save:
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        stream.save(str(save))
    elif spawn:
        stream.spawn()
    elif serve:
        uri = stream.serve_grpc()
        rr.serve_web_viewer(web_port=WEB_VIEWER_PORT, connect_to=uri, open_browser=False)
        print(f"rerun: gRPC at {uri}; web viewer at http://localhost:{WEB_VIEWER_PORT}/?url={quote(uri, safe='')}")
    return stream


def finish(stream, logged: Sequence[Logged]) -> None:
    """Send the blueprint for ``logged`` and flush the stream (for files: write the footer)."""
    if logged:
        stream.send_blueprint(blueprint(logged))
    stream.flush()


# -- the logger ------------------------------------------------------------
def record_root(record: RolloutRecord) -> str:
    """The entity root of a record: ``<env name>/<policy>/seed<k>`` (e.g. ``BoomHop-v0/VS/seed0``)."""
    meta = record.metadata
    env = str(meta.get("env_id") or "robot").split("/")[-1]
    return f"{env}/{meta.get('policy') or 'rollout'}/seed{meta.get('seed')}"


def log_record(stream, record: RolloutRecord, root: str = DEFAULT_ROOT) -> Logged:
    """Log one rollout record: time series, phase events, and the 3D scene when it has poses."""
    cols = record.columns
    dt = record.metadata.get("control_dt")
    ticks = np.rint(cols[TIME_COLUMN] / dt).astype(np.int64) if dt else np.arange(record.n_ticks)
    logged = log_series(stream, root, cols, ticks=ticks)
    if record.poses is not None:
        logged.merge(log_scene(stream, root, record, ticks))
    meta = ", ".join(f"{k}={record.metadata.get(k)!r}" for k in ("env_id", "policy", "seed"))
    stream.log(f"{root}/info", rerun().TextDocument(f"rollout record: {meta}"), static=True)
    return logged


def log_series(stream, root: str, columns: Mapping[str, np.ndarray], *, ticks: np.ndarray | None = None,
               time_column: str = TIME_COLUMN, time_timeline: str = TIME_TIMELINE, legend: str = "") -> Logged:
    """Log per-tick ``columns`` (any of :data:`SERIES`, plus ``phase``) as time series under ``root``.

    Args:
        columns: equal-length arrays, SI units; ``columns[time_column]`` is time [s].
            ``phase`` (int :class:`Phase` values or names) gives the events.
        ticks: control tick of each row (default: ``columns["tick"]`` if present, else none).
        time_column: name of the time column (``"t"`` in sim records, ``"time"`` in the robot's trace).
        time_timeline: timeline the time goes on.
        legend: appended to each series' legend label (e.g. " (fitted model)", where several sources share
            one plot).
    """
    rr = rerun()
    if time_column not in columns:
        raise ValueError(f"log_series needs a {time_column!r} column (time [s]); got {sorted(columns)}")
    t = np.asarray(columns[time_column], dtype=float)
    if ticks is None and "tick" in columns:
        ticks = np.asarray(columns["tick"], dtype=np.int64)
    indexes = _indexes(rr, t, ticks, time_timeline)
    cols = dict(columns)
    if "tau_knee" in cols and "tau_vllsa" in cols:
        cols["tau_knee_total"] = np.asarray(cols["tau_knee"], dtype=float) + np.asarray(cols["tau_vllsa"], dtype=float)
    logged = Logged(root)
    for name, (group, label) in SERIES.items():
        if name not in cols:
            continue
        path = f"{root}/plots/{group}/{name}"
        stream.log(path, rr.SeriesLines(names=label + legend), static=True)
        stream.send_columns(path, indexes=indexes, columns=rr.Scalars.columns(scalars=np.asarray(cols[name], dtype=float)))
        if group not in logged.groups:
            logged.groups.append(group)
    if "phase" in cols:
        logged.events = log_phase_events(stream, root, t, ticks, cols["phase"], time_timeline) > 0
    return logged


def log_phase_events(stream, root: str, t: np.ndarray, ticks: np.ndarray | None, phase: np.ndarray,
                     time_timeline: str = TIME_TIMELINE, previous=None) -> int:
    """One TextLog entry per phase change (``previous``: the phase before ``t[0]``, if any); returns the count."""
    phase = np.asarray(phase)
    at = phase_changes(phase)
    if previous is not None and len(at) and phase[0] == previous:
        at = at[1:]
    if not len(at):
        return 0
    names = [_phase_name(p) for p in phase[at]]
    text = [f"{name} at t = {t[k]:.3f} s" for name, k in zip(names, at)]
    return log_text_events(stream, root, t[at], text, ticks=None if ticks is None else np.asarray(ticks)[at],
                           time_timeline=time_timeline)


def log_text_events(stream, root: str, t: np.ndarray, text: Sequence[str], levels: Sequence[str] | None = None,
                    *, ticks: np.ndarray | None = None, time_timeline: str = TIME_TIMELINE) -> int:
    """Text annotations at times ``t`` [s] on ``<root>/events`` (levels: rerun's INFO, WARN, ERROR ...)."""
    rr = rerun()
    if not len(text):
        return 0
    levels = list(levels) if levels is not None else [_EVENT_LEVEL] * len(text)
    stream.send_columns(f"{root}/events", indexes=_indexes(rr, np.asarray(t, dtype=float), ticks, time_timeline),
                        columns=rr.TextLog.columns(text=list(text), level=levels))
    return len(text)


def log_scene(stream, root: str, record: RolloutRecord, ticks: np.ndarray | None = None,
              time_timeline: str = TIME_TIMELINE) -> Logged:
    """The 3D view: static shapes, body poses per tick, the foot point and its path."""
    rr = rerun()
    poses, geometry = record.poses, record.geometry
    t = np.asarray(record.columns[TIME_COLUMN], dtype=float)
    indexes = _indexes(rr, t, ticks, time_timeline)
    world = f"{root}/world"
    stream.log(world, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    if geometry is not None:
        for k, name in enumerate(geometry.names):
            b = int(geometry.body[k])
            parent = f"{world}/scene" if b == WORLD_BODY else f"{world}/{poses.names[b]}"
            stream.log(f"{parent}/{name}", _shape(rr, geometry.kind[k], geometry.size[k], geometry.pos[k],
                                                  geometry.quat[k], geometry.rgba[k]), static=True)
    for b, name in enumerate(poses.names):
        stream.send_columns(f"{world}/{name}", indexes=indexes, columns=rr.Transform3D.columns(
            translation=poses.pos[:, b], quaternion=_xyzw(poses.quat[:, b])))
    color = np.array(_FOOT_COLOR, dtype=np.uint8)
    stream.log(f"{world}/foot_path", rr.LineStrips3D([poses.foot], radii=_PATH_RADIUS, colors=color), static=True)
    stream.send_columns(f"{world}/foot", indexes=indexes, columns=rr.Points3D.columns(positions=poses.foot))
    stream.log(f"{world}/foot", rr.Points3D.from_fields(radii=_FOOT_RADIUS, colors=color), static=True)
    hip = poses.names.index(_TRACKED_BODY) if _TRACKED_BODY in poses.names else 0
    return Logged(root, world=True, focus=(float(poses.pos[0, hip, 0]), float(poses.pos[0, hip, 1])),
                  track=f"{world}/{poses.names[hip]}")


class TraceLogger:
    """Live logging of the robot's (or any controller's) trace, batch by batch.

    Args:
        stream: from :func:`open_stream`.
        root: entity root, e.g. ``"robot"``.
        time_column: name of the time column of the batches [s].

    Feed :meth:`log` with dicts of equal-length arrays (a few ms to a few hundred
    ms of ticks each); call :meth:`close` at the end to send the blueprint.
    """

    def __init__(self, stream, root: str = "robot", time_column: str = "time"):
        self.stream, self.root, self.time_column = stream, root, time_column
        self.logged = Logged(root)
        self._last_phase = None
        self._t0: float | None = None
        self._blueprint_groups: list[str] = []

    def log(self, columns: Mapping[str, Sequence]) -> None:
        """Log one batch of trace columns (SI units; ``phase`` as names or ints; ``faults`` as texts).

        Time is shown from the first batch's first row on (so a wall-clock time column starts at 0).
        """
        text_columns = ("phase", "faults", "stage", "state")
        cols = {k: np.asarray(v) for k, v in columns.items() if k not in text_columns}
        if not len(cols.get(self.time_column, ())):
            return
        raw_t = cols[self.time_column].astype(float)
        self._t0 = raw_t[0] if self._t0 is None else self._t0
        t = raw_t - self._t0
        cols[self.time_column] = t
        ticks = cols.get("tick")
        logged = log_series(self.stream, self.root, cols, time_column=self.time_column)
        if "phase" in columns:
            phase = np.asarray(columns["phase"])
            logged.events |= log_phase_events(self.stream, self.root, t, ticks, phase, previous=self._last_phase) > 0
            self._last_phase = phase[-1]
        if "faults" in columns:
            faults = np.asarray(columns["faults"], dtype=str)
            bad = np.flatnonzero(np.char.str_len(faults) > 0)
            logged.events |= log_text_events(self.stream, self.root, t[bad], [f"fault: {f}" for f in faults[bad]],
                                             [_FAULT_LEVEL] * len(bad), ticks=None if ticks is None else ticks[bad]) > 0
        self.logged.merge(logged)
        if self.logged.groups != self._blueprint_groups:  # a new plot: update the layout
            self._blueprint_groups = list(self.logged.groups)
            self.stream.send_blueprint(blueprint([self.logged]))

    def close(self) -> None:
        """Send the final blueprint and flush."""
        finish(self.stream, [self.logged])


# -- blueprint --------------------------------------------------------------
def blueprint(logged: Sequence[Logged]):
    """The layout: per root, the 3D view (and phase events) beside its plots; one tab per root."""
    import rerun.blueprint as rrb

    tabs = [_root_layout(rrb, item) for item in logged]
    main = tabs[0] if len(tabs) == 1 else rrb.Tabs(*tabs)
    return rrb.Blueprint(main, rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(timeline=TIME_TIMELINE, state="collapsed"))


def _root_layout(rrb, item: Logged):
    shown = [g for g in GROUPS if g in item.groups and g in BLUEPRINT_GROUPS] or [g for g in GROUPS if g in item.groups]
    plots = [rrb.TimeSeriesView(origin=f"{item.root}/plots/{g}", name=GROUPS[g]) for g in shown]
    right = rrb.Grid(*plots, grid_columns=2) if plots else None
    left = []
    if item.world:
        x, y = item.focus or (0.0, 0.0)
        eye = rrb.EyeControls3D(position=(x, y - _EYE_DISTANCE, _EYE_HEIGHT), look_target=(x, y, _EYE_HEIGHT / 2),
                                eye_up=(0.0, 0.0, 1.0), tracking_entity=item.track)
        left.append(rrb.Spatial3DView(origin=f"{item.root}/world", name="leg (3D)", eye_controls=eye))
    if item.events:
        left.append(rrb.TextLogView(origin=f"{item.root}/events", name="phase events"))
    if left and right is not None:
        column = rrb.Vertical(*left, row_shares=[3, 1][:len(left)]) if len(left) > 1 else left[0]
        return rrb.Horizontal(column, right, column_shares=[2, 3], name=item.root)
    parts = left + ([right] if right is not None else [])
    return rrb.Vertical(*parts, name=item.root)


# -- read-back --------------------------------------------------------------
@dataclass(frozen=True)
class RecordingSummary:
    """What :func:`read_recording` found in an ``.rrd``."""

    path: Path
    application_id: str
    recording_id: str
    samples: dict[str, int]
    """Entity path (as rerun writes it, with a leading ``/``) → temporal rows (samples) logged."""
    static: frozenset[str]
    """Entity paths with static data."""
    timelines: frozenset[str]
    """Names of the timelines with data."""

    @property
    def entity_paths(self) -> list[str]:
        """Every entity path with data, sorted."""
        return sorted(set(self.samples) | self.static)


def read_recording(path: str | Path) -> RecordingSummary:
    """Read an ``.rrd`` back with rerun's own reader (``rerun.chunk.RrdReader``): entity paths and sample counts.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        RecordingReadError: rerun cannot read it (not an ``.rrd``, truncated, no recording in it).
    """
    rr = rerun()
    source = Path(path)
    if not source.is_file():
        raise FileNotFoundError(f"rerun recording {str(source)!r} does not exist")
    samples: dict[str, int] = {}
    static: set[str] = set()
    timelines: set[str] = set()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # rerun warns about a missing footer; the read below decides
            reader = rr.chunk.RrdReader(source)
            stores = reader.recordings()
            if not stores:
                raise RecordingReadError(f"{source} holds no rerun recording (only {len(reader.blueprints())} blueprints)")
            for chunk in reader.stream(store=stores[0]):
                if chunk.is_static:
                    static.add(chunk.entity_path)
                else:
                    samples[chunk.entity_path] = samples.get(chunk.entity_path, 0) + chunk.num_rows
                    timelines.update(chunk.timeline_names)
    except RecordingReadError:
        raise
    except (RuntimeError, ValueError, OSError) as err:
        raise RecordingReadError(f"{source} is not a readable rerun {RERUN_MINOR} recording (.rrd): {err}") from None
    return RecordingSummary(source, stores[0].application_id, stores[0].recording_id, samples,
                            frozenset(static), frozenset(timelines))


# -- helpers ----------------------------------------------------------------
def _indexes(rr, t: np.ndarray, ticks: np.ndarray | None, time_timeline: str) -> list:
    out = [rr.TimeColumn(time_timeline, duration=np.asarray(t, dtype=float))]
    if ticks is not None:
        out.append(rr.TimeColumn(TICK_TIMELINE, sequence=np.asarray(ticks, dtype=np.int64)))
    return out


def _phase_name(value) -> str:
    if isinstance(value, (str, np.str_)):
        return str(value)
    try:
        return Phase(int(value)).name
    except ValueError:
        return f"phase {int(value)}"


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) quaternions as rerun's (x, y, z, w)."""
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


def _rotate(wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vector ``v`` rotated by unit quaternion ``wxyz``."""
    w, u = wxyz[0], np.asarray(wxyz[1:])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def _shape(rr, kind: str, size: np.ndarray, pos: np.ndarray, quat: np.ndarray, rgba: np.ndarray):
    """A rerun archetype for one MuJoCo geom (size conventions: rollout_record.GEOM_KINDS)."""
    color = (np.clip(rgba, 0.0, 1.0) * _RGB_MAX).astype(np.uint8)
    q = rr.Quaternion(xyzw=_xyzw(quat))
    if kind == "box":
        return rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[q], colors=color, fill_mode="solid")
    if kind == "plane":
        return rr.Boxes3D(half_sizes=[(size[0], size[1], _THIN)], centers=[pos], quaternions=[q], colors=color,
                          fill_mode="solid")
    if kind == "capsule":  # rerun's capsule starts at its translation and runs along +z
        start = pos + _rotate(quat, np.array([0.0, 0.0, -size[1]]))
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[start], quaternions=[q],
                             colors=color, fill_mode="solid")
    if kind == "cylinder":
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos], quaternions=[q], colors=color,
                              fill_mode="solid")
    if kind == "sphere":
        return rr.Ellipsoids3D(half_sizes=[(size[0],) * 3], centers=[pos], colors=color, fill_mode="solid")
    raise ValueError(f"geom kind {kind!r} is not drawable; valid: box, plane, capsule, cylinder, sphere")


__all__ = ["open_stream", "finish", "record_root", "log_record", "log_series", "log_phase_events", "log_text_events", "log_scene", "TraceLogger",
           "blueprint", "read_recording", "RecordingSummary", "RecordingReadError", "Logged", "SERIES", "GROUPS",
           "TIME_TIMELINE", "TICK_TIMELINE", "RERUN_MINOR"]
