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

from dataclasses import dataclass, field

import numpy as np

from vllsa_gym.envs.plant_params import PARAMETERS, PlantParams, check_name, default_value
from vllsa_gym.params import RobotParams
from vllsa_gym.sysid.deploy_log import SIGNALS, resolution
from vllsa_gym.sysid.predict import RunData, predict

DEFAULT_PARAMETERS = ("hip_motor.k_t", "knee_motor.k_t", "hip_motor.R", "knee_motor.R", "hip.damping",
                      "knee.damping", "slider.F_c0", "slider.mu", "slider.breakaway_per_stiffness")
"""What ``vllsa sysid`` fits without ``--params``: the drives' constants, the joints' damping, the slider's
friction law."""
BOUND_LOW, BOUND_HIGH = 0.1, 10.0
"""A parameter's search range as multiples of its default [-]."""
CONFIDENCE = 0.95
"""Confidence level of the reported intervals [-]."""
MAX_EVALUATIONS = 60
"""Most residual evaluations of the optimiser's iterations (each one predicts every log once) [-]."""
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
    extras: dict = field(default_factory=dict)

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


def errors(data: RunData, plant_params: PlantParams | None) -> np.ndarray:
    """Predicted less logged signals of a run in quantisation steps, shape (n, 8), NaN where not predicted."""
    return (predict(data, plant_params) - data.run.signals) / resolution()


def rms_per_signal(runs: list[RunData], plant_params: PlantParams | None) -> dict[str, float]:
    """The RMS of :func:`errors` per signal over every run [steps]."""
    stacked = np.concatenate([errors(d, plant_params) for d in runs])
    return {name: float(np.sqrt(np.nanmean(stacked[:, k] ** 2))) for k, name in enumerate(SIGNALS)}


def residual(runs: list[RunData], masks: list[np.ndarray], plant_params: PlantParams | None) -> np.ndarray:
    """The flat residual: :func:`errors` at the ``masks`` (what the blocks predict with the defaults, fixed
    through the fit), a failed simulation's NaN as a large number."""
    return np.nan_to_num(np.concatenate([errors(d, plant_params)[m] for d, m in zip(runs, masks)]), nan=_DIVERGED)


def fit(runs: list[RunData], names=DEFAULT_PARAMETERS, progress: bool = True) -> FitResult:
    """Fit ``names`` to ``runs`` (see the module docstring); a tqdm bar counts the residual evaluations."""
    from mujoco import sysid
    from tqdm import tqdm

    from vllsa_gym.envs.plant import LegPlant

    names = [check_name(n) for n in names]
    model = LegPlant("inplace").model
    defaults = np.array([default_value(n, RobotParams(), model) for n in names])
    params = sysid.ParameterDict()
    for name, d in zip(names, defaults):
        low = 0.0 if PARAMETERS[name].zero_valid else d * BOUND_LOW
        params.add(sysid.Parameter(name, d, low, d * BOUND_HIGH))
    masks = [np.isfinite(predict(d, None)) for d in runs]
    bar = tqdm(desc="sysid: replays", unit="replay", disable=not progress)

    def residual_fn(x, pdict):
        pdict.update_from_vector(np.asarray(x, dtype=float))
        bar.update(1)
        return [residual(runs, masks, PlantParams({n: float(pdict[n].value[0]) for n in names}))], None, None

    r0 = residual(runs, masks, None)
    opt, result = sysid.optimize(params, residual_fn, optimizer="scipy", verbose=False, max_iters=MAX_EVALUATIONS,
                                 diff_step=DIFF_STEP, x_scale="jac", ftol=TOLERANCE, xtol=TOLERANCE,
                                 gtol=TOLERANCE)
    bar.close()
    value = opt.as_vector()
    fitted = PlantParams(dict(zip(names, value.tolist())))
    r1 = residual(runs, masks, fitted)
    _, intervals = sysid.calculate_intervals([r1], np.asarray(result.jac), alpha=1.0 - CONFIDENCE)
    return FitResult(names, defaults, value, np.asarray(intervals, dtype=float), rms_per_signal(runs, None),
                     rms_per_signal(runs, fitted),
                     [d.run.path for d in runs], int(getattr(result, "nfev", 0)),
                     {"cost_before": float(r0 @ r0) / 2, "cost_after": float(r1 @ r1) / 2})
