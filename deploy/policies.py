"""Policies the deploy runtime can run, and the file format of an exported network (numpy only).

:func:`load_policy` takes a built-in name or a file:

============  =====================================================================
``vs``        the paper's variable-stiffness schedule: high stiffness in every phase
              but RETRACTION (STANCE per the gain set), read from the phase one-hot
              of the observation; binary action, every tick
``chs``       constant high stiffness (the paper's cHS); binary action 1
``cls``       constant low stiffness (cLS); binary action 0
FILE          an MLP exported as ``NAME.npz`` (weights) + ``NAME.json`` (metadata);
              either path, or the common stem, may be given
============  =====================================================================

Exported MLP (format ``vllsa-mlp``, version 1).  ``NAME.npz`` holds only numeric
arrays ``w0, b0, w1, b1, ...`` with ``w_k`` of shape (in, out) and ``b_k`` of
shape (out,): ``y = x @ w_k + b_k``, the activation between layers, none after
the last.  It is read with ``np.load(allow_pickle=False)``: loading a policy
never unpickles anything.  ``NAME.json``::

    {
      "format": "vllsa-mlp", "version": 1,
      "n_layers": 2,                      # number of (w, b) pairs in the npz
      "activation": "tanh",               # tanh | relu | identity
      "obs_mean": [15 floats], "obs_std": [15 floats],   # x = (obs - mean) / std
      "obs_clip": 10.0,                   # then clipped to ±obs_clip (optional, default none)
      "action": {"mode": "continuous",    # binary | levels | continuous | stiffness+vmc
                 "n_levels": 5, "vmc_residual": 0.05},
      "decimation": 20,                   # control ticks per policy step
      "gains": "in_place"                 # the controller's gain set (optional)
    }

Discrete modes (``binary``, ``levels``) take the argmax of the output; box modes
take the output clipped to [-1, 1].  The action mapping is :mod:`vllsa_gym.actions`,
the one the environments use.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from vllsa_gym.actions import ACTION_MODES, BOX_SIZES, DEFAULT_N_LEVELS, DEFAULT_VMC_RESIDUAL, ActionMapping, Targets
from vllsa_gym.observation import OBS_SIZE, phase_of
from vllsa_gym.phases import vs_schedule
from vllsa_gym.vmc import gain_set

MLP_FORMAT = "vllsa-mlp"
"""Value of ``"format"`` in an exported policy's JSON."""
MLP_VERSION = 1
"""Supported version of the format."""
ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "tanh": np.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
    "identity": lambda x: x,
}
"""Hidden-layer activations an exported MLP may name."""
DEFAULT_DECIMATION = 20
"""Control ticks per policy step of an exported policy when the JSON does not say (the envs' default)."""
DEFAULT_GAINS = "in_place"
"""Gain set of the controller when the policy does not say."""
BUILTIN_NAMES = ("vs", "chs", "cls")
"""Names :func:`load_policy` accepts besides files."""


_ZIP_MAGIC = b"PK\x03\x04"
"""First bytes of a zip file (an .npz is one)."""


class PolicyFileError(ValueError):
    """An exported policy file is missing, corrupt, or inconsistent (the message says which and why)."""


# --------------------------------------------------------------------------- policies


class VsPolicy:
    """The paper's VS (bang-bang) schedule from the observation's phase: 1 = high, 0 = low.

    Args:
        gains: gain set name; decides the stance stiffness (``stance_high_stiffness``).
    """

    def __init__(self, gains: str = DEFAULT_GAINS) -> None:
        self._high = vs_schedule(gain_set(gains))

    def reset(self) -> None:
        """Stateless."""

    def act(self, obs) -> int:
        """1 (high stiffness) or 0 (low) for the phase in ``obs``."""
        return int(self._high[phase_of(obs)])


class ConstantPolicy:
    """Always the same action (cHS: 1, cLS: 0 in binary mode)."""

    def __init__(self, action: int) -> None:
        self.action = int(action)

    def reset(self) -> None:
        """Stateless."""

    def act(self, obs) -> int:
        """The constant action."""
        return self.action


class MlpPolicy:
    """A feed-forward network on the normalised observation (numpy float64).

    Args:
        layers: (w, b) pairs, w of shape (in, out), b of shape (out,).
        activation: hidden activation name (:data:`ACTIVATIONS`).
        obs_mean, obs_std: normalisation, shape (15,); std > 0.
        obs_clip: clip the normalised observation to ±this (None: no clip).
        discrete: True to return the argmax of the output (an int), else the output clipped to [-1, 1].
    """

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]], activation: str, obs_mean: np.ndarray,
                 obs_std: np.ndarray, obs_clip: float | None, discrete: bool) -> None:
        self.layers = [(np.asarray(w, dtype=float), np.asarray(b, dtype=float)) for w, b in layers]
        self.activation = ACTIVATIONS[activation]
        self.obs_mean = np.asarray(obs_mean, dtype=float)
        self.obs_std = np.asarray(obs_std, dtype=float)
        self.obs_clip = obs_clip
        self.discrete = discrete

    def reset(self) -> None:
        """Stateless."""

    def forward(self, obs) -> np.ndarray:
        """The network's raw output for ``obs``."""
        x = (np.asarray(obs, dtype=float) - self.obs_mean) / self.obs_std
        if self.obs_clip is not None:
            x = np.clip(x, -self.obs_clip, self.obs_clip)
        last = len(self.layers) - 1
        for k, (w, b) in enumerate(self.layers):
            x = x @ w + b
            if k < last:
                x = self.activation(x)
        return x

    def act(self, obs):
        """argmax (discrete) or the output clipped to [-1, 1] (box); NaN passes through (the supervisor
        catches it)."""
        y = self.forward(obs)
        if self.discrete:
            if not np.isfinite(y).all():
                return float("nan")
            return int(np.argmax(y))
        return np.clip(y, -1.0, 1.0)


@dataclass
class LoadedPolicy:
    """A policy with what the runtime needs to run it."""

    name: str
    """Built-in name or file stem."""
    policy: Any
    """Implements :class:`vllsa_gym.policy.Policy` (``reset()``, ``act(obs)``)."""
    mode: str
    """Action mode (:data:`ACTION_MODES`)."""
    decimation: int = 1
    """Control ticks per policy step."""
    n_levels: int = DEFAULT_N_LEVELS
    vmc_residual: float = DEFAULT_VMC_RESIDUAL
    gains: str = DEFAULT_GAINS
    """The controller's gain set."""
    source: str = "built-in"
    """Where it came from (for the log)."""
    meta: dict = field(default_factory=dict)

    def mapping(self, x_low: float, x_high: float) -> ActionMapping:
        """The action mapping for the controller's slider positions [m]."""
        return ActionMapping(self.mode, x_low, x_high, self.n_levels, self.vmc_residual)


def load_policy(path_or_name: str | Path) -> LoadedPolicy:
    """A built-in policy (:data:`BUILTIN_NAMES`) or an exported MLP (``.npz`` + ``.json``).

    Raises:
        PolicyFileError: unknown name, missing file, corrupt JSON or npz, pickled
            arrays, wrong shapes, non-finite weights; the message names the file
            and what would be valid.
    """
    text = str(path_or_name)
    key = text.lower()
    if key == "vs":
        return LoadedPolicy("vs", VsPolicy(DEFAULT_GAINS), "binary", decimation=1)
    if key == "chs":
        return LoadedPolicy("chs", ConstantPolicy(1), "binary", decimation=1)
    if key == "cls":
        return LoadedPolicy("cls", ConstantPolicy(0), "binary", decimation=1)
    path = Path(text)
    stem = path.with_suffix("") if path.suffix.lower() in (".npz", ".json") else path
    npz, meta_path = stem.with_suffix(".npz"), stem.with_suffix(".json")
    if not npz.exists() and not meta_path.exists():
        raise PolicyFileError(
            f"policy {text!r} is neither a built-in name nor a file; valid: one of {list(BUILTIN_NAMES)}, "
            f"or an exported MLP NAME.npz + NAME.json (looked for {npz} and {meta_path})"
        )
    for needed in (npz, meta_path):
        if not needed.exists():
            raise PolicyFileError(f"policy file {needed} is missing; an exported MLP needs both {npz.name} "
                                  f"and {meta_path.name} side by side")
    meta = _read_meta(meta_path)
    arrays = _read_arrays(npz)
    return _build_mlp(stem.name, meta, arrays, meta_path, npz)


def _read_meta(path: Path) -> dict:
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PolicyFileError(f"policy metadata {path} is not valid JSON ({exc}); valid: the "
                              f"{MLP_FORMAT!r} JSON described in vllsa_gym.deploy.policies") from None
    if not isinstance(meta, dict):
        raise PolicyFileError(f"policy metadata {path} holds a {type(meta).__name__}; valid: a JSON object")
    if meta.get("format") != MLP_FORMAT or meta.get("version") != MLP_VERSION:
        raise PolicyFileError(f"policy metadata {path} has format {meta.get('format')!r} version "
                              f"{meta.get('version')!r}; valid: format {MLP_FORMAT!r} version {MLP_VERSION}")
    return meta


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    with open(path, "rb") as f:
        magic = f.read(len(_ZIP_MAGIC))
    if magic != _ZIP_MAGIC:
        raise PolicyFileError(f"policy weights {path} are not a readable .npz (no zip header); "
                              "valid: a file written by np.savez")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: np.array(data[name]) for name in data.files}
    except ValueError as exc:
        raise PolicyFileError(f"policy weights {path} hold pickled objects or corrupt arrays ({exc}); "
                              "valid: a .npz of plain numeric arrays (np.savez)") from None
    except Exception as exc:  # zipfile.BadZipFile, OSError, EOFError ...
        raise PolicyFileError(f"policy weights {path} are not a readable .npz ({type(exc).__name__}: {exc}); "
                              "valid: a file written by np.savez") from None


def _vector(meta: dict, key: str, path: Path) -> np.ndarray:
    try:
        value = np.asarray(meta[key], dtype=float)
    except KeyError:
        raise PolicyFileError(f"policy metadata {path} lacks {key!r}; valid: a list of {OBS_SIZE} floats") from None
    except (TypeError, ValueError):
        raise PolicyFileError(f"policy metadata {path}: {key} = {meta[key]!r}; valid: {OBS_SIZE} floats") from None
    if value.shape != (OBS_SIZE,) or not np.isfinite(value).all():
        raise PolicyFileError(f"policy metadata {path}: {key} has shape {value.shape} or non-finite values; "
                              f"valid: {OBS_SIZE} finite floats")
    return value


def _build_mlp(name: str, meta: dict, arrays: dict[str, np.ndarray], meta_path: Path, npz: Path) -> LoadedPolicy:
    n_layers = meta.get("n_layers")
    if not (isinstance(n_layers, int) and not isinstance(n_layers, bool) and n_layers >= 1):
        raise PolicyFileError(f"policy metadata {meta_path}: n_layers = {n_layers!r}; valid: an integer >= 1")
    activation = meta.get("activation", "tanh")
    if activation not in ACTIVATIONS:
        raise PolicyFileError(f"policy metadata {meta_path}: activation = {activation!r}; "
                              f"valid: {sorted(ACTIVATIONS)}")
    action = meta.get("action")
    if not isinstance(action, dict) or action.get("mode") not in ACTION_MODES:
        raise PolicyFileError(f"policy metadata {meta_path}: action = {action!r}; valid: an object with "
                              f"\"mode\" one of {list(ACTION_MODES)}")
    mode = action["mode"]
    n_levels = action.get("n_levels", DEFAULT_N_LEVELS)
    vmc_residual = action.get("vmc_residual", DEFAULT_VMC_RESIDUAL)
    decimation = meta.get("decimation", DEFAULT_DECIMATION)
    if not (isinstance(decimation, int) and not isinstance(decimation, bool) and decimation >= 1):
        raise PolicyFileError(f"policy metadata {meta_path}: decimation = {decimation!r}; valid: an integer >= 1")
    gains = meta.get("gains", DEFAULT_GAINS)
    try:
        gain_set(gains)
        ActionMapping(mode, 0.0, 1.0, n_levels, vmc_residual)
    except (ValueError, TypeError) as exc:
        raise PolicyFileError(f"policy metadata {meta_path}: {exc}") from None
    obs_clip = meta.get("obs_clip")
    if obs_clip is not None and not (isinstance(obs_clip, (int, float)) and math.isfinite(obs_clip) and obs_clip > 0):
        raise PolicyFileError(f"policy metadata {meta_path}: obs_clip = {obs_clip!r}; valid: a number > 0 or null")
    mean, std = _vector(meta, "obs_mean", meta_path), _vector(meta, "obs_std", meta_path)
    if not (std > 0).all():
        raise PolicyFileError(f"policy metadata {meta_path}: obs_std has entries <= 0; valid: all > 0")
    out_size = 2 if mode == "binary" else n_levels if mode == "levels" else BOX_SIZES[mode]
    layers, width = [], OBS_SIZE
    for k in range(n_layers):
        wk, bk = f"w{k}", f"b{k}"
        if wk not in arrays or bk not in arrays:
            raise PolicyFileError(f"policy weights {npz} lack {wk!r} or {bk!r} (n_layers = {n_layers}); "
                                  f"they hold {sorted(arrays)}")
        w, b = arrays[wk], arrays[bk]
        if not (np.issubdtype(w.dtype, np.floating) and np.issubdtype(b.dtype, np.floating)):
            raise PolicyFileError(f"policy weights {npz}: {wk}/{bk} have dtype {w.dtype}/{b.dtype}; valid: floats")
        if w.ndim != 2 or w.shape[0] != width or b.shape != (w.shape[1],):
            raise PolicyFileError(f"policy weights {npz}: {wk} has shape {w.shape} and {bk} {b.shape}; "
                                  f"valid: ({width}, n) and (n,)")
        if not (np.isfinite(w).all() and np.isfinite(b).all()):
            raise PolicyFileError(f"policy weights {npz}: {wk} or {bk} hold NaN or inf; valid: finite weights")
        layers.append((w, b))
        width = w.shape[1]
    if width != out_size:
        raise PolicyFileError(f"policy weights {npz}: the last layer has {width} outputs; action mode {mode!r} "
                              f"needs {out_size}")
    discrete = mode in ("binary", "levels")
    policy = MlpPolicy(layers, activation, mean, std, obs_clip, discrete)
    return LoadedPolicy(name, policy, mode, decimation, int(n_levels), float(vmc_residual), gains,
                        source=str(npz), meta=meta)


def save_mlp(stem: str | Path, layers: list[tuple[np.ndarray, np.ndarray]], obs_mean, obs_std, mode: str,
             decimation: int = DEFAULT_DECIMATION, activation: str = "tanh", obs_clip: float | None = None,
             n_levels: int = DEFAULT_N_LEVELS, vmc_residual: float = DEFAULT_VMC_RESIDUAL,
             gains: str = DEFAULT_GAINS) -> tuple[Path, Path]:
    """Write ``stem.npz`` + ``stem.json`` in the format :func:`load_policy` reads; returns both paths."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    arrays = {}
    for k, (w, b) in enumerate(layers):
        arrays[f"w{k}"] = np.asarray(w, dtype=np.float64)
        arrays[f"b{k}"] = np.asarray(b, dtype=np.float64)
    npz = stem.with_suffix(".npz")
    np.savez(npz, **arrays)
    meta = {"format": MLP_FORMAT, "version": MLP_VERSION, "n_layers": len(layers), "activation": activation,
            "obs_mean": [float(v) for v in obs_mean], "obs_std": [float(v) for v in obs_std],
            "obs_clip": obs_clip, "action": {"mode": mode, "n_levels": n_levels, "vmc_residual": vmc_residual},
            "decimation": decimation, "gains": gains}
    meta_path = stem.with_suffix(".json")
    meta_path.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    return npz, meta_path
