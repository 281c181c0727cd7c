"""Rollout records from the simulator: the per-tick trace plus MuJoCo body poses and shapes.

The file format is :mod:`vllsa_gym.rollout_record` (numpy only); this module
fills it from a :class:`~vllsa_gym.envs.hop_env.LegHopEnv`:

* :func:`enable_pose_trace` swaps the env's tick trace for a :class:`PoseTrace`,
  which also keeps every moving body's world pose and the foot point each tick;
* :func:`scene_geometry` lists the drawable shapes of the model;
* :func:`record_from_env` turns the episode just run into a
  :class:`~vllsa_gym.rollout_record.RolloutRecord`.

Example::

    env = gym.make("vllsa_gym/InPlaceHop-v0", record_ticks=True)
    enable_pose_trace(env)
    obs, _ = env.reset(seed=0)
    ...  # step until the episode ends
    record_from_env(env, env_id="vllsa_gym/InPlaceHop-v0", policy="VS", seed=0).save("ep0.npz")
"""

from __future__ import annotations

import mujoco
import numpy as np

from vllsa_gym.actuator import reported_stiffness
from vllsa_gym.envs.trace import TickTrace
from vllsa_gym.rollout_record import WORLD_BODY, BodyPoses, Geometry, RolloutRecord

DRAWN_GROUPS = (0, 1, 2)
"""MJCF geom groups drawn in the 3D view (floor, scene parts, the leg's visual geoms; 3 is collision)."""
ALWAYS_DRAWN = ("foot",)
"""Geoms drawn whatever their group (the foot sphere is a collision geom with no visual twin)."""
FLOOR_MARGIN = 0.5
"""An unbounded floor plane is drawn as a square of half-width ``model.stat.extent`` + this [m]."""
_KINDS = {mujoco.mjtGeom.mjGEOM_BOX: "box", mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
          mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder", mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
          mujoco.mjtGeom.mjGEOM_PLANE: "plane"}


class PoseTrace(TickTrace):
    """A :class:`TickTrace` that also stores, per tick, the world pose of every body but the world.

    Args:
        model: the env's compiled model (``env.unwrapped.plant.model``).
        foot_site: id of the foot site (``plant.idx.foot_site``).
    """

    def __init__(self, model: mujoco.MjModel, foot_site: int):
        super().__init__()
        self.body_ids = np.arange(1, model.nbody)
        self.body_names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(b)) for b in self.body_ids)
        self.foot_site = int(foot_site)
        self._pos: list[np.ndarray] = []
        self._quat: list[np.ndarray] = []
        self._foot: list[np.ndarray] = []

    def clear(self) -> None:
        """Drop every stored tick and pose."""
        super().clear()
        self._pos.clear()
        self._quat.clear()
        self._foot.clear()

    def append(self, env, out) -> None:
        """Store the trace row and the body poses of the tick ``env`` just ran."""
        super().append(env, out)
        d = env.plant.data
        self._pos.append(d.xpos[self.body_ids].copy())
        self._quat.append(d.xquat[self.body_ids].copy())
        self._foot.append(d.site_xpos[self.foot_site].copy())

    def row_width(self) -> int:
        """Values per tick in a row of :meth:`extend`: the trace row, then every body's position and
        quaternion (world frame), then the foot point."""
        return super().row_width() + 7 * len(self.body_ids) + 3

    def extend(self, rows: np.ndarray) -> None:
        """Store ticks given as rows of :meth:`row_width` values (the C tick's trace with poses)."""
        base, nb = super().row_width(), len(self.body_ids)
        super().extend(rows[:, :base])
        self._pos.extend(rows[:, base:base + 3 * nb].reshape(-1, nb, 3).copy())
        self._quat.extend(rows[:, base + 3 * nb:base + 7 * nb].reshape(-1, nb, 4).copy())
        self._foot.extend(rows[:, base + 7 * nb:base + 7 * nb + 3].copy())

    def poses(self) -> BodyPoses:
        """The stored poses as arrays (ticks first)."""
        n, b = len(self._pos), len(self.body_ids)
        return BodyPoses(self.body_names, _stack(self._pos, (n, b, 3)), _stack(self._quat, (n, b, 4)),
                         _stack(self._foot, (n, 3)))


def _stack(rows: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
    """Per-tick rows as one float array of ``shape`` (also when there are no rows)."""
    return np.array(rows, dtype=float).reshape(shape)


def enable_pose_trace(env) -> PoseTrace:
    """Make ``env`` (made with ``record_ticks=True``) keep body poses; call before ``reset``."""
    u = env.unwrapped
    if getattr(u, "trace", None) is None:
        raise ValueError("enable_pose_trace needs the env made with record_ticks=True, "
                         "e.g. gym.make(env_id, record_ticks=True)")
    if not isinstance(u.trace, PoseTrace):
        u.trace = PoseTrace(u.plant.model, u.plant.idx.foot_site)
    return u.trace


def scene_geometry(model: mujoco.MjModel, body_names: tuple[str, ...]) -> Geometry:
    """The drawable geoms of ``model``, each in its body's frame (indices into ``body_names``)."""
    index = {name: k for k, name in enumerate(body_names)}
    rows = []
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
        kind = _KINDS.get(mujoco.mjtGeom(int(model.geom_type[g])))
        if kind is None or (int(model.geom_group[g]) not in DRAWN_GROUPS and name not in ALWAYS_DRAWN):
            continue
        body = int(model.geom_bodyid[g])
        body_name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
        size = np.array(model.geom_size[g], dtype=float)
        if kind == "plane" and not size[:2].all():
            size[:2] = float(model.stat.extent) + FLOOR_MARGIN
        rows.append((name, index.get(body_name, WORLD_BODY) if body else WORLD_BODY, kind, size,
                     np.array(model.geom_pos[g]), np.array(model.geom_quat[g]), np.array(model.geom_rgba[g])))
    if not rows:
        return Geometry((), np.zeros(0, dtype=int), (), *(np.zeros((0, k)) for k in (3, 3, 4, 4)))
    names, body, kind, size, pos, quat, rgba = zip(*rows)
    return Geometry(tuple(names), np.array(body, dtype=int), tuple(kind), np.array(size), np.array(pos),
                    np.array(quat), np.array(rgba))


def record_from_env(env, *, env_id: str, policy: str, seed: int | None, env_kwargs: dict | None = None,
                    reset_options: dict | None = None) -> RolloutRecord:
    """The episode ``env`` has just run as a record (body poses when :func:`enable_pose_trace` was called)."""
    u = env.unwrapped
    columns = u.rollout()
    columns.update(derived_columns(u, columns))
    trace = u.trace
    poses = trace.poses() if isinstance(trace, PoseTrace) else None
    geometry = scene_geometry(u.plant.model, poses.names) if poses is not None else None
    metadata = {
        "env_id": env_id, "policy": policy, "seed": seed, "env_kwargs": dict(env_kwargs or {}),
        "reset_options": dict(reset_options or {}), "control_dt": float(u.plant.control_dt),
        "mount": u.mount, "vllsa_connected": bool(u.vllsa_connected), "gait": u.gait, "source": "sim",
    }
    return RolloutRecord(columns=columns, metadata=metadata, poses=poses, geometry=geometry)


def derived_columns(u, trace: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Columns computed from the trace: ``stiffness`` K(0, x) [N·m/rad] and motor currents [A]."""
    spring = u.controller.actuator.params
    x = trace["slider_x"]
    return {
        "stiffness": reported_stiffness(spring, x) if u.vllsa_connected else np.zeros_like(x),
        "current_hip": np.asarray(u.plant.hip_motor.current(trace["tau_hip"]), dtype=float),
        "current_knee": np.asarray(u.plant.knee_motor.current(trace["tau_knee"]), dtype=float),
    }


__all__ = ["PoseTrace", "enable_pose_trace", "scene_geometry", "record_from_env", "derived_columns"]
