"""The least-squares fit of plant parameters to deploy logs, with confidence intervals.

The decision variables are the chosen :data:`~vllsa_gym.envs.plant_params.PARAMETERS`, held in
``mujoco.sysid``'s :class:`~mujoco.sysid.ParameterDict` (value, default as nominal, bounds
[:data:`BOUND_LOW`, :data:`BOUND_HIGH`] × the default, or from 0 for a parameter that may be 0).
The residual is every predicted signal of every log (:func:`~vllsa_gym.sysid.predict.predict`) less the
logged one, over the signal's DBC resolution (so that each signal counts in its own quantisation steps).
``mujoco.sysid.optimize`` runs scipy's trust-region least squares on it (the plant is not a pure MuJoCo
model: its spring, slider and drives are outside MjModel, so ``mujoco.sysid``'s own rollout cannot replay
it); ``mujoco.sysid.calculate_intervals`` turns the Jacobian at the optimum into the 95 % intervals.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass

import numpy as np

from vllsa_gym.envs.plant_params import PARAMETERS, PlantParams, check_name, default_value
from vllsa_gym.params import RobotParams
from vllsa_gym.sysid.deploy_log import SIGNALS, resolution
from vllsa_gym.sysid.predict import BLOCKS, RunData, predict

DEFAULT_PARAMETERS = ("hip_motor.k_t", "knee_motor.k_t", "hip_motor.R", "knee_motor.R", "hip.damping",
                      "knee.damping", "slider.F_c0", "slider.mu", "slider.breakaway_per_stiffness")
"""What ``vllsa sysid`` fits without ``--params``: the drives' constants, the joints' damping, the slider's
friction law."""
BOUND_LOW, BOUND_HIGH = 0.1, 10.0
"""A parameter's search range as multiples of its default [-]."""
CONFIDENCE = 0.95
"""Confidence level of the reported intervals [-]."""
MAX_EVALUATIONS = 100
"""Most residual evaluations of one block's optimiser iterations (each one predicts every log once) [-]."""
DIFF_STEP = 1e-4
"""Relative finite-difference step of the Jacobian [-] (the replay is deterministic, so small steps are
clean; far above the float noise of a rollout)."""
TOLERANCE = 1e-10
"""Relative tolerance of the cost, the step and the gradient at which the optimiser stops [-]."""


@dataclass
class FitResult:
    """A fit: each parameter's default, value and 95 % half-interval, the residual before and after."""

    names: list[str]
    default: np.ndarray
    value: np.ndarray
    interval: np.ndarray
    """Half-width of the 95 % interval [the parameter's unit]; inf where the logs do not determine it."""
    rms_before: dict[str, float]
    """RMS residual per signal with the defaults [quantisation steps of the signal]."""
    rms_after: dict[str, float]
    """The same with the fitted values."""
    logs: list[str]
    evaluations: int = 0

    def plant_params(self) -> PlantParams:
        """The fitted values as plant parameters."""
        return PlantParams(dict(zip(self.names, self.value.tolist())), "fit")

    def to_json(self) -> dict:
        """The fit file's content (``plant_params=`` reads its ``parameters``)."""
        return {
            "format": "vllsa-sysid/1",
            "parameters": {n: {"value": float(v), "interval": _finite_or_none(i), "default": float(d),
                               "unit": PARAMETERS[n].unit}
                           for n, v, i, d in zip(self.names, self.value, self.interval, self.default)},
            "confidence": CONFIDENCE,
            "residual_rms_steps": {"before": self.rms_before, "after": self.rms_after},
            "logs": self.logs,
            "evaluations": self.evaluations,
        }


def _finite_or_none(value: float):
    return float(value) if np.isfinite(value) else None


_DIVERGED = 1e6
"""Residual [steps] of a prediction whose simulation failed (a finite, large value keeps the optimiser going)."""
STAGES = {"currents": ("hip_motor", "knee_motor"), "slider": ("slider", "spring")}
"""Which block fits which parameter groups (the rest, the joints' and links', the ``flight`` block)."""


def block_of(name: str) -> str:
    """The block (:data:`~vllsa_gym.sysid.predict.BLOCKS`) whose signals determine parameter ``name``."""
    group = name.partition(".")[0]
    return next((block for block, groups in STAGES.items() if group in groups), "flight")


def errors(data: RunData, plant_params: PlantParams | None, blocks=tuple(BLOCKS)) -> np.ndarray:
    """Predicted less logged signals of a run in quantisation steps, shape (n, 8), NaN where not predicted."""
    return (predict(data, plant_params, blocks) - data.run.signals) / resolution()


def rms_per_signal(runs: list[RunData], plant_params: PlantParams | None) -> dict[str, float]:
    """The RMS of :func:`errors` per signal over every run [steps]."""
    stacked = np.concatenate([errors(d, plant_params) for d in runs])
    return {name: float(np.sqrt(np.nanmean(stacked[:, k] ** 2))) for k, name in enumerate(SIGNALS)}


def residual(runs: list[RunData], plant_params: PlantParams | None, block: str) -> np.ndarray:
    """The flat residual of ``block``: its signals' :func:`errors` where it predicts them, a failed
    simulation's NaN as a large number (the ticks a block predicts do not depend on the parameters)."""
    columns = [SIGNALS.index(name) for name in BLOCKS[block]]
    parts = []
    for data in runs:
        error, predicted = errors(data, plant_params, (block,))[:, columns], data.predicted[block]
        parts.append(np.nan_to_num(error[predicted], nan=_DIVERGED))
    return np.concatenate(parts)


def fit(runs: list[RunData], names=DEFAULT_PARAMETERS, progress: bool = True) -> FitResult:
    """Fit ``names`` to ``runs`` (see the module docstring), block by block in :data:`BLOCKS`' order (each
    with the values fitted before it); a tqdm bar counts the replays."""
    from mujoco import sysid
    from tqdm import tqdm

    from vllsa_gym.envs.plant import LegPlant

    if not hasattr(sysid, "optimize"):  # mujoco.sysid hides its missing optional dependencies
        raise ModuleNotFoundError("mujoco.sysid's optional dependencies are missing", name="mujoco_sysid")
    names = [check_name(n) for n in names]
    model = LegPlant("inplace").model
    defaults = {n: default_value(n, RobotParams(), model) for n in names}
    fitted, intervals, evaluations = {}, {}, 0
    bar = tqdm(desc="sysid: replays", unit="replay", disable=not progress)
    for block in BLOCKS:
        mine = [n for n in names if block_of(n) == block]
        if not mine:
            continue
        params = sysid.ParameterDict()
        for name in mine:
            d = defaults[name]
            params.add(sysid.Parameter(name, d, 0.0 if PARAMETERS[name].zero_valid else d * BOUND_LOW,
                                       d * BOUND_HIGH))

        def residual_fn(x, pdict, block=block, mine=mine):
            pdict.update_from_vector(np.asarray(x, dtype=float))
            bar.update(1)
            values = {**fitted, **{n: float(pdict[n].value[0]) for n in mine}}
            return [residual(runs, PlantParams(values), block)], None, None

        with contextlib.redirect_stdout(io.StringIO()):  # the scipy backend prints its iterations
            opt, result = sysid.optimize(params, residual_fn, optimizer="scipy", verbose=False,
                                         max_iters=MAX_EVALUATIONS, diff_step=DIFF_STEP, x_scale="jac",
                                         ftol=TOLERANCE, xtol=TOLERANCE, gtol=TOLERANCE)
        fitted.update({n: float(opt[n].value[0]) for n in mine})
        final = residual(runs, PlantParams(fitted), block)
        _, half = sysid.calculate_intervals([final], np.asarray(result.jac), alpha=1.0 - CONFIDENCE)
        intervals.update(zip(mine, np.asarray(half, dtype=float).tolist()))
        evaluations += int(getattr(result, "nfev", 0))
    bar.close()
    return FitResult(names, np.array([defaults[n] for n in names]), np.array([fitted[n] for n in names]),
                     np.array([intervals[n] for n in names]), rms_per_signal(runs, None),
                     rms_per_signal(runs, PlantParams(fitted)), [d.run.path for d in runs], evaluations)
