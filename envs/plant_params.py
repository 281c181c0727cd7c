"""Named plant parameters: a fitted (or hand-set) value for each constant of the simulated leg.

The plant has two kinds of constants: the fields of :class:`~vllsa_gym.params.RobotParams` (the joint
motors' torque constant k_t and resistance R, the slider's friction law, the spring's lever arms) and the
fields of the compiled MuJoCo model (the joints' damping and friction loss, the links' masses).  Each has one
name here (:data:`PARAMETERS`), with its unit; a :class:`PlantParams` holds values for any of them and
gives them to a plant: :meth:`PlantParams.robot` to the parameter set, :meth:`PlantParams.apply_model` to
the model.  ``vllsa sysid`` writes them (``fit.json``), ``gym.make(id, plant_params="fit.json")``,
``vllsa sim-leg --plant-params`` and :class:`~vllsa_gym.envs.plant.LegPlant` read them.

A file is JSON: ``{"parameters": {NAME: VALUE | {"value": VALUE, ...}, ...}, ...}`` (what ``vllsa sysid``
writes: the value with its interval and default; other keys are left alone), or a flat ``{NAME: VALUE}``.
Every value is in SI units (:data:`PARAMETERS` lists them).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import numpy as np

from vllsa_gym.params import RobotParams

ROBOT_GROUPS = ("hip_motor", "knee_motor", "slider", "spring")
"""The :class:`~vllsa_gym.params.RobotParams` groups whose fields are plant parameters (``GROUP.FIELD``)."""
JOINTS = ("hip", "knee")
"""The leg's actuated joints (MJCF joint names) whose dof constants are plant parameters (``JOINT.FIELD``)."""
LINKS = ("hip", "thigh", "shank")
"""The leg's bodies (MJCF body names) whose mass is a plant parameter (``BODY.mass``)."""
FRICTIONLOSS_SEARCH_MAX = 2.0
"""Largest dry friction of a joint ``vllsa sysid`` searches [N·m] (the model's default is 0; an 8016 drive's
6:1 reducer loses a few tenths of a newton-metre, under 6 % of its 35 N·m peak at 2 N·m)."""


@dataclass(frozen=True)
class PlantParameter:
    """One named constant of the plant."""

    unit: str
    """Its SI unit."""
    doc: str
    """What it is."""
    zero_valid: bool = False
    """Whether 0 is a valid value (else it must be > 0)."""
    search_max: float | None = None
    """Upper end of ``vllsa sysid``'s search range where the default is 0 (no multiple of it to search) [its
    unit]; None: a range relative to the default."""


PARAMETERS = MappingProxyType({
    **{f"{motor}.k_t": PlantParameter("N·m/A", f"{motor.split('_')[0]} drive's torque constant at the output")
       for motor in ROBOT_GROUPS[:2]},
    **{f"{motor}.R": PlantParameter("Ω", f"{motor.split('_')[0]} drive's phase resistance (voltage equation)")
       for motor in ROBOT_GROUPS[:2]},
    "slider.F_c0": PlantParameter("N", "slider's no-load Coulomb friction while moving"),
    "slider.mu": PlantParameter("-", "slider's friction per newton of the spring's pull", zero_valid=True),
    "slider.breakaway_per_stiffness": PlantParameter("N per N·m/rad", "slider's static friction per unit of K(0, x)",
                                                     zero_valid=True),
    "slider.breakaway_scale_beyond": PlantParameter("-", "scale of the breakaway friction's growth beyond 70 mm",
                                                    zero_valid=True),
    "spring.e": PlantParameter("m", "lever arm OB of the crank"),
    "spring.a": PlantParameter("m", "connector link BC"),
    **{f"{joint}.damping": PlantParameter("N·m·s/rad", f"{joint} joint's viscous damping (MJCF dof_damping)",
                                          zero_valid=True) for joint in JOINTS},
    **{f"{joint}.frictionloss": PlantParameter("N·m", f"{joint} joint's dry friction (MJCF dof_frictionloss)",
                                               zero_valid=True, search_max=FRICTIONLOSS_SEARCH_MAX)
       for joint in JOINTS},
    **{f"{body}.mass": PlantParameter("kg", f"{body} body's mass; its inertia scales with it (same density)")
       for body in LINKS},
})
"""Every plant parameter by name."""
_MODEL_FIELDS = {"damping": "dof_damping", "frictionloss": "dof_frictionloss"}
"""MJCF dof arrays of the joint parameters."""


class PlantParamsError(ValueError):
    """A bad plant-parameter file, name or value (the message names it and what is valid)."""


def check_name(name: str) -> str:
    """``name`` if it is a plant parameter.

    Raises:
        PlantParamsError: an unknown name; the message lists the valid ones.
    """
    if name not in PARAMETERS:
        raise PlantParamsError(f"plant parameter {name!r} is not known; valid: {', '.join(PARAMETERS)}")
    return name


def check_value(name: str, value) -> float:
    """``value`` as a float if it is valid for parameter ``name`` (finite, > 0 or >= 0).

    Raises:
        PlantParamsError: an unknown name or a bad value (the message names both and what is valid).
    """
    spec = PARAMETERS[check_name(name)]
    bound = ">= 0" if spec.zero_valid else "> 0"
    number = not isinstance(value, bool) and isinstance(value, (int, float))
    if not number or not math.isfinite(value) or value < 0 or (value == 0 and not spec.zero_valid):
        raise PlantParamsError(f"plant parameter {name} = {value!r} is not valid; valid: a finite number {bound} "
                               f"[{spec.unit}]")
    return float(value)


def _split(name: str) -> tuple[str, str]:
    group, _, attribute = name.partition(".")
    return group, attribute


def _dof(model, joint: str) -> int:
    return int(model.joint(joint).dofadr[0])


def default_value(name: str, params: RobotParams, model) -> float:
    """The value of plant parameter ``name`` in ``params`` or the compiled ``model`` [SI]."""
    group, attribute = _split(check_name(name))
    if group in ROBOT_GROUPS:
        return float(getattr(getattr(params, group), attribute))
    if attribute == "mass":
        return float(model.body(group).mass[0])
    return float(getattr(model, _MODEL_FIELDS[attribute])[_dof(model, group)])


def scale_bodies(model, bodies, scale) -> None:
    """Scale the mass and the inertia of ``bodies`` (indices) of ``model`` by ``scale`` (same density)."""
    scale = np.asarray(scale, dtype=float)
    model.body_mass[bodies] *= scale
    model.body_inertia[bodies] *= scale[..., None]


@dataclass(frozen=True)
class PlantParams:
    """Values for some plant parameters (:data:`PARAMETERS`), checked on construction.

    Raises:
        PlantParamsError: an unknown name or a bad value.
    """

    values: Mapping[str, float] = field(default_factory=dict)
    """Parameter name -> value [SI]."""
    source: str = ""
    """Where they came from (a file name, or "" for a dict)."""

    def __post_init__(self):
        checked = {name: check_value(name, value) for name, value in dict(self.values).items()}
        object.__setattr__(self, "values", MappingProxyType(checked))

    def __reduce__(self):
        """Pickled and copied as its plain values (a vector env copies its first env; subprocesses pickle)."""
        return PlantParams, (dict(self.values), self.source)

    def robot(self, base: RobotParams) -> RobotParams:
        """``base`` with this set's :class:`~vllsa_gym.params.RobotParams` fields applied."""
        groups = {}
        for name, value in self.values.items():
            group, attribute = _split(name)
            if group in ROBOT_GROUPS:
                groups.setdefault(group, {})[attribute] = value
        return replace(base, **{g: replace(getattr(base, g), **changes) for g, changes in groups.items()})

    def apply_model(self, model) -> None:
        """Write this set's model fields into the compiled ``model`` (once, on a freshly loaded model)."""
        for name, value in self.values.items():
            group, attribute = _split(name)
            if group in ROBOT_GROUPS:
                continue
            if attribute == "mass":
                body = model.body(group).id
                scale_bodies(model, [body], [value / float(model.body_mass[body])])
            else:
                getattr(model, _MODEL_FIELDS[attribute])[_dof(model, group)] = value


def load_plant_params(value) -> PlantParams | None:
    """A :class:`PlantParams` from a file path (JSON, see the module docstring), a dict, or one already made
    (None stays None: the default plant).

    Raises:
        PlantParamsError: a file that is missing or not such JSON, an unknown name or a bad value; the
            message names the file and the value.
    """
    if value is None or isinstance(value, PlantParams):
        return value
    if isinstance(value, Mapping):
        return PlantParams(_values(value, "plant_params"))
    if not isinstance(value, (str, Path)):
        raise PlantParamsError(f"plant_params={value!r} is not valid; valid: None, a JSON file's path or a dict of "
                               f"parameter names to values")
    path = Path(value)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PlantParamsError(f"plant_params file {str(path)!r} does not exist; valid: a JSON file "
                               f"(vllsa sysid --out writes one)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PlantParamsError(f"plant_params file {str(path)!r} is not JSON ({exc}); valid: "
                               '{"parameters": {NAME: VALUE, ...}}') from None
    if not isinstance(data, dict):
        raise PlantParamsError(f"plant_params file {str(path)!r} holds {type(data).__name__}; valid: "
                               '{"parameters": {NAME: VALUE, ...}}')
    return PlantParams(_values(data.get("parameters", data), str(path)), str(path))


def plant_params_record(value) -> dict | None:
    """What a model card keeps of a ``plant_params=`` value so that it stands alone: the values it sets and,
    for a file, its path and the SHA-256 of its bytes; None for None (the default plant).

    Raises:
        PlantParamsError: as :func:`load_plant_params`.
    """
    params = load_plant_params(value)
    if params is None:
        return None
    record = {"parameters": dict(params.values)}
    if isinstance(value, (str, Path)):
        record.update(file=str(value), sha256=hashlib.sha256(Path(value).read_bytes()).hexdigest())
    return record


def _values(entries, where: str) -> dict:
    if not isinstance(entries, Mapping):
        raise PlantParamsError(f"{where}: parameters {entries!r} are not valid; valid: {{NAME: VALUE, ...}}")
    out = {}
    for name, entry in entries.items():
        value = entry.get("value") if isinstance(entry, Mapping) else entry
        try:
            out[name] = check_value(name, value)
        except PlantParamsError as exc:
            raise PlantParamsError(f"{where}: {exc}") from None
    return out
