"""The MuJoCo models of the VLLSA-leg and its two mounts, and their named indices.

Assets (``vllsa_gym/envs/assets``):

=============  =====================================================  ===========================
name           scene                                                  degrees of freedom (qpos)
=============  =====================================================  ===========================
``"inplace"``  hip on a vertical linear guide (paper Sec. V-A)        rail, hip, knee
``"boom"``     hip on a 2 m boom, obstacle at 1.5 m (Sec. V-B)         yaw, pitch, hip, knee
=============  =====================================================  ===========================

Both scenes attach the one leg file, ``vllsa_leg.xml``.  Joint values are the
controller's angles directly (:mod:`vllsa_gym.kinematics`): ``hip`` = θ_H,
``knee`` = θ_K (flexion, 0 = straight).  The knee carries no spring: an env adds
the VLLSA torque τ_knee (positive = flexing) to ``data.qfrc_applied[idx.knee_qvel]``.
Reset with ``mujoco.mj_resetDataKeyframe(model, data, idx.home_key)``: ``qpos0`` has
the knee at 0, outside its range.  Modelling choices: ``docs/mjcf.md``.

Example::

    model = load_model("inplace")
    idx = ModelIndices.from_model(model)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, idx.home_key)
    data.qfrc_applied[idx.knee_qvel] = tau_knee
"""

from __future__ import annotations

import math
import sys
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import mujoco

from vllsa_gym.forward_gait import check_knee_side

ASSETS_DIR = Path(__file__).resolve().parent / "assets"
"""Folder of the MJCF files."""

MODEL_NAMES = ("inplace", "boom")
"""Valid names for :func:`load_model`."""

LEG_FILE = "vllsa_leg.xml"
"""The leg, attached by every scene."""

_DEG = math.pi / 180.0  # rad per degree

KNEE_RANGE_RETRACT = (50 * _DEG, 140 * _DEG)
"""A widened knee range [rad], paper reading, that reaches the paper's retraction targets under
``knee_reading="flexion"`` (h_r = 255 mm needs a flexion of 137.3°); the default reading already reaches
them with Table I's 50°-110° (docs/model.md)."""

BOOM_RADIUS = 2.0
"""R, distance from the boom's yaw axis to the hip axis [m]; arc run = R·yaw."""

BOOM_PIVOT_HEIGHT = 0.47
"""Height of the boom's pitch axis above the floor [m]; hip height = this + R·sin(pitch)."""

OBSTACLE_ARC = 1.5
"""Arc length [m] at radius R from the start (yaw = 0) to the obstacle's near face."""

OBSTACLE_HEIGHT = 0.24
"""Height of the obstacle [m] (paper Sec. V-B)."""

OBSTACLE_DEPTH = 0.10
"""Depth of the obstacle along the arc [m] (chosen; boom.xml)."""

_EMPTY_PREFIX_WARNING = "empty prefix"  # MuJoCo's note on <attach prefix="">, harmless here


@dataclass(frozen=True)
class ModelIndices:
    """Addresses of the named parts of a compiled model, so envs hard-code no index.

    ``*_qpos`` index ``data.qpos``; ``*_qvel`` index ``data.qvel``, ``qfrc_applied``
    and every other dof-sized array.  Mount joints a model lacks are ``None``.
    """

    hip_qpos: int
    """θ_H [rad] in qpos."""
    knee_qpos: int
    """θ_K [rad] in qpos."""
    hip_qvel: int
    """θ̇_H [rad/s] in qvel (the hip dof)."""
    knee_qvel: int
    """θ̇_K [rad/s] in qvel (the knee dof: apply the spring torque here)."""
    rail_qpos: int | None
    """Hip height above the floor [m] (in-place only)."""
    rail_qvel: int | None
    yaw_qpos: int | None
    """Boom yaw [rad], positive forward (boom only)."""
    yaw_qvel: int | None
    pitch_qpos: int | None
    """Boom pitch [rad], positive raises the hip (boom only)."""
    pitch_qvel: int | None
    hip_actuator: int
    """Hip motor, torque θ_H-ward [N·m] in ctrl."""
    knee_actuator: int
    """Knee motor, torque θ_K-ward (flexing) [N·m] in ctrl."""
    hip_site: int
    knee_site: int
    foot_site: int
    """The foot point of the kinematics (centre of the foot sphere)."""
    foot_geom: int
    hip_collision_geom: int
    """The hip housing's collision box, centred on the hip axis along the leg's x."""
    thigh_collision_geom: int
    """The thigh's collision capsule, hip to knee."""
    hip_body: int
    """The leg's root body (hip housing); its subtree is the leg, M1 = 3.82 kg."""
    floor_geom: int
    obstacle_geom: int | None
    home_key: int
    """Keyframe to reset to."""

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "ModelIndices":
        """Look the names up in ``model``; raise ValueError naming a missing one."""

        def lookup(kind: mujoco.mjtObj, name: str, required: bool = True) -> int | None:
            i = mujoco.mj_name2id(model, kind, name)
            if i < 0:
                if required:
                    raise ValueError(f"model has no {kind.name[6:].lower()} named {name!r}")
                return None
            return i

        def joint(name: str, required: bool = True) -> tuple[int | None, int | None]:
            j = lookup(mujoco.mjtObj.mjOBJ_JOINT, name, required)
            if j is None:
                return None, None
            return int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])

        hip_q, hip_v = joint("hip")
        knee_q, knee_v = joint("knee")
        rail_q, rail_v = joint("rail", required=False)
        yaw_q, yaw_v = joint("yaw", required=False)
        pitch_q, pitch_v = joint("pitch", required=False)
        site, geom, body = mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_BODY
        return cls(
            hip_qpos=hip_q,
            knee_qpos=knee_q,
            hip_qvel=hip_v,
            knee_qvel=knee_v,
            rail_qpos=rail_q,
            rail_qvel=rail_v,
            yaw_qpos=yaw_q,
            yaw_qvel=yaw_v,
            pitch_qpos=pitch_q,
            pitch_qvel=pitch_v,
            hip_actuator=lookup(mujoco.mjtObj.mjOBJ_ACTUATOR, "hip"),
            knee_actuator=lookup(mujoco.mjtObj.mjOBJ_ACTUATOR, "knee"),
            hip_site=lookup(site, "hip"),
            knee_site=lookup(site, "knee"),
            foot_site=lookup(site, "foot"),
            foot_geom=lookup(geom, "foot"),
            hip_collision_geom=lookup(geom, "hip_collision"),
            thigh_collision_geom=lookup(geom, "thigh_collision"),
            hip_body=lookup(body, "hip"),
            floor_geom=lookup(geom, "floor"),
            obstacle_geom=lookup(geom, "obstacle", required=False),
            home_key=lookup(mujoco.mjtObj.mjOBJ_KEY, "home"),
        )


def model_path(name: str) -> Path:
    """Path of the scene file for ``name``.

    Raises:
        ValueError: ``name`` is not one of :data:`MODEL_NAMES`.
        FileNotFoundError: the scene or the leg file is missing from the assets.
    """
    if name not in MODEL_NAMES:
        raise ValueError(f"unknown model {name!r}; valid: {', '.join(map(repr, MODEL_NAMES))}")
    for file in (f"{name}.xml", LEG_FILE):
        path = ASSETS_DIR / file
        if not path.is_file():
            raise FileNotFoundError(
                f"MJCF asset {str(path)!r} for model {name!r} is missing; "
                "reinstall vllsa-gym (the package data includes envs/assets/*.xml)"
            )
    return ASSETS_DIR / f"{name}.xml"


def check_range(label: str, value, low: float, high: float) -> tuple[float, float]:
    """``value`` as a pair (lo, hi) [rad] with ``low`` <= lo < hi <= ``high``.

    Raises:
        ValueError: naming ``label``, the value and the valid interval.
    """
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{label} must be a pair (low, high) in rad, got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and low <= lo < hi <= high):
        raise ValueError(
            f"{label} {value!r} rad is invalid; valid: {low:.4f} <= low < high <= {high:.4f} rad"
        )
    return lo, hi


@contextmanager
def quiet_empty_prefix():
    """Drop MuJoCo's one warning about ``<attach prefix="">``; pass others on."""
    previous = mujoco.get_mju_user_warning()

    def handler(message: str) -> None:
        if _EMPTY_PREFIX_WARNING in message:
            return
        if previous is not None:
            previous(message)
        else:
            sys.stderr.write(f"WARNING: {message}\n")

    mujoco.set_mju_user_warning(handler)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=f".*{_EMPTY_PREFIX_WARNING}.*")
            yield
    finally:
        mujoco.set_mju_user_warning(previous)


def load_spec(
    name: str,
    *,
    knee_range: tuple[float, float] | None = None,
    hip_range: tuple[float, float] | None = None,
    obstacle_height: float | None = None,
    knee_side: str | None = None,
) -> mujoco.MjSpec:
    """The editable :class:`mujoco.MjSpec` of scene ``name`` (leg attached), joint ranges, obstacle and the
    boom's mount as in :func:`load_model`."""
    knee = check_range("knee_range", knee_range, 0.0, math.pi) if knee_range is not None else None
    hip = check_range("hip_range", hip_range, -math.pi, math.pi) if hip_range is not None else None
    height = check_obstacle_height(name, obstacle_height) if obstacle_height is not None else None
    side = check_boom_knee_side(name, knee_side) if knee_side is not None else None
    path = model_path(name)
    with quiet_empty_prefix():
        spec = mujoco.MjSpec.from_file(str(path))
    if knee is not None:
        spec.joint("knee").range = list(knee)
    if hip is not None:
        spec.joint("hip").range = list(hip)
    if height is not None:  # the box stands on the floor: half-height and centre both h/2
        box, face = spec.geom("obstacle"), spec.site("obstacle_face")
        box.size = [box.size[0], box.size[1], height / 2]
        box.pos = [box.pos[0], box.pos[1], height / 2]
        face.pos = [face.pos[0], face.pos[1], height / 2]
    if side == "leading":  # the clamp without its half turn: hip x (the knee's side) along the travel
        spec.frame("clamp").quat = [1.0, 0.0, 0.0, 0.0]
    return spec


def check_boom_knee_side(name: str, side) -> str:
    """A valid ``knee_side`` for scene ``name``: the boom's mount (:data:`vllsa_gym.forward_gait.KNEE_SIDES`).

    Raises:
        ValueError: not the boom scene, or not one of the sides.
    """
    if name != "boom":
        raise ValueError(f"knee_side={side!r} is not valid for the {name!r} scene; valid: only on the boom")
    return check_knee_side(side)


MAX_OBSTACLE_HEIGHT = 1.0
"""Tallest obstacle :func:`load_model` builds [m] (the hip stands 0.47 m above the floor at the start)."""


def check_obstacle_height(name: str, height) -> float:
    """A valid obstacle height [m] for scene ``name``.

    Raises:
        ValueError: not the boom scene, or not a number in (0, :data:`MAX_OBSTACLE_HEIGHT`] m.
    """
    if name != "boom":
        raise ValueError(f"obstacle_height={height!r} is not valid for the {name!r} scene; valid: only on the boom")
    if isinstance(height, bool) or not isinstance(height, (int, float)) or not 0 < height <= MAX_OBSTACLE_HEIGHT:
        raise ValueError(f"obstacle_height={height!r} m is not valid; valid: a number in (0, {MAX_OBSTACLE_HEIGHT}] m")
    return float(height)


def load_model(
    name: str,
    *,
    knee_range: tuple[float, float] | None = None,
    hip_range: tuple[float, float] | None = None,
    obstacle_height: float | None = None,
    knee_side: str | None = None,
) -> mujoco.MjModel:
    """Compile scene ``name`` ("inplace" or "boom") into a :class:`mujoco.MjModel`.

    Args:
        name: one of :data:`MODEL_NAMES`.
        knee_range: mechanical range of θ_K [rad], within [0, π]; default the file's,
            Table I's [50°, 110°] read with the default knee offset (as flexion).
        hip_range: mechanical range of θ_H [rad], within [−π, π]; default the
            file's [−60°, 120°].
        obstacle_height: the boom's obstacle height [m], in (0, 1] m; default the file's,
            the paper's :data:`OBSTACLE_HEIGHT` = 0.24 m.
        knee_side: how the leg is clamped to the boom: ``"trailing"`` (the file's: the knee trails, hip x
            against the travel) or ``"leading"`` (hip x along it); boom only.

    Raises:
        ValueError: unknown ``name`` (the message lists the valid ones) or a bad range.
        FileNotFoundError: an asset file is missing.
    """
    spec = load_spec(name, knee_range=knee_range, hip_range=hip_range, obstacle_height=obstacle_height,
                     knee_side=knee_side)
    with quiet_empty_prefix():
        return spec.compile()
