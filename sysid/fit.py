"""The least-squares fit of plant parameters to deploy logs, with confidence intervals.

The decision variables are the chosen :data:`~vllsa_gym.envs.plant_params.PARAMETERS`, held in
``mujoco.sysid``'s :class:`~mujoco.sysid.ParameterDict` (bounds: :func:`_search_range`), and in the
``flight`` block one nuisance value per flight window, the rail's velocity at its start
(:data:`RAIL_VELOCITY`: not logged, but it moves the joints through the rail's damping; taken as 0 it
biases the joints' damping). The residual is every predicted
signal of every log (:func:`~vllsa_gym.sysid.predict.predict`) less the logged one, over the signal's DBC
resolution (so that each signal counts in its own quantisation steps). ``mujoco.sysid.optimize`` runs
scipy's trust-region least squares on it, block by block (the plant is not a pure MuJoCo model: its spring,
slider and drives are outside MjModel, so ``mujoco.sysid``'s own rollout cannot replay it), from the
defaults or, for the slider's friction law, from its linear solution (:mod:`~vllsa_gym.sysid.start`). The
fit is then polished on the distinct informative rows and its intervals are the cluster-robust ones of
:mod:`~vllsa_gym.sysid.intervals`, over the groups of :func:`_groups`.
"""

from __future__ import annotations

import contextlib
import functools
import io
from dataclasses import dataclass, field, replace

import numpy as np

from vllsa_gym.envs.plant_params import PARAMETERS, PlantParams, check_name, default_value
from vllsa_gym.params import RobotParams
from vllsa_gym.sysid.deploy_log import SIGNALS, resolution
from vllsa_gym.sysid.intervals import distinct_rows, robust_intervals
from vllsa_gym.sysid.predict import BLOCKS, RunData, predict
from vllsa_gym.sysid.start import FRICTION_LAW, friction_start

DEFAULT_PARAMETERS = ("hip_motor.k_t", "knee_motor.k_t", "hip_motor.R", "knee_motor.R", "hip.damping",
                      "knee.damping", "hip.frictionloss", "knee.frictionloss", "slider.F_c0", "slider.mu",
                      "slider.breakaway_per_stiffness")
"""What ``vllsa sysid`` fits without ``--params``: the drives' constants, the joints' damping and dry
friction, the slider's friction law."""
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
RANGE_END_TOLERANCE = 1e-6
"""A fitted value this fraction of its search range or closer to an end lies on that end [-]: the optimum
is outside the range, and an interval from the Jacobian there does not hold."""
RAIL_VELOCITY = "rail_velocity"
"""The ``flight`` block's nuisance parameter: the rail's velocity at the start of each window [m/s]."""
RAIL_VELOCITY_BOUND = 5.0
"""Its search range, ± [m/s] (a hop's take-off speed is under 3 m/s)."""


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
    rail_velocity: list[list[float]] = field(default_factory=list)
    """Per log the fitted rail velocity at the start of each flight window [m/s] (the nuisance values)."""
    correlation: dict[tuple[str, str], float] = field(default_factory=dict)
    """Correlation of the estimates of each pair of determined parameters fitted in one block [-]."""

    def runs(self, runs: list[RunData]) -> list[RunData]:
        """``runs`` (the fitted logs, in order) with their fitted rail velocities."""
        return [replace(d, rail_velocity=tuple(v)) for d, v in zip(runs, self.rail_velocity)] if \
            self.rail_velocity else runs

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
            "rail_velocity_m_s": self.rail_velocity,
            "correlation": [{"parameters": list(pair), "value": value} for pair, value in self.correlation.items()],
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
    return {name: _rms(stacked[:, k]) for k, name in enumerate(SIGNALS)}


def _rms(values: np.ndarray) -> float:
    """RMS of the finite ``values``; NaN where none is (a signal no block predicted)."""
    finite = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(finite ** 2))) if finite.size else float("nan")


def _with_rail(runs: list[RunData], rail_velocity: np.ndarray | None) -> list[RunData]:
    """``runs`` with their windows' rail velocities taken in order from ``rail_velocity`` (None: as they are)."""
    if rail_velocity is None:
        return runs
    bounds = np.cumsum([0] + [len(d.windows) for d in runs])
    return [replace(d, rail_velocity=tuple(rail_velocity[a:b].tolist())) for d, a, b in zip(runs, bounds, bounds[1:])]


def _rows(data: RunData, block: str) -> tuple[np.ndarray, np.ndarray]:
    """The (tick, column) of each of ``block``'s residual rows in ``data``, in :func:`residual`'s order."""
    columns = np.array([SIGNALS.index(name) for name in BLOCKS[block]])
    ticks, which = np.nonzero(data.predicted[block])
    return ticks, columns[which]


def residual(runs: list[RunData], plant_params: PlantParams | None, block: str) -> np.ndarray:
    """The flat residual of ``block``: its signals' :func:`errors` where it predicts them, a failed
    simulation's NaN as a large number (the ticks a block predicts do not depend on the parameters)."""
    parts = []
    for data in runs:
        ticks, columns = _rows(data, block)
        parts.append(np.nan_to_num(errors(data, plant_params, (block,))[ticks, columns], nan=_DIVERGED))
    return np.concatenate(parts)


def _window_of_rows(runs: list[RunData], block: str) -> np.ndarray:
    """For each residual row of ``block`` the flight window (numbered over every run) its tick lies in, or
    −1 outside every window (the ``currents`` and ``slider`` rows)."""
    labels, offset = [], 0
    for data in runs:
        ticks, _ = _rows(data, block)
        window = np.full(data.run.ticks, -1)
        for k, (first, end) in enumerate(data.windows):
            window[first + 1:end] = offset + k
        labels.append(window[ticks])
        offset += len(data.windows)
    return np.concatenate(labels)


def _groups(block: str, windows: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """The group (:func:`~vllsa_gym.sysid.intervals.robust_intervals`) of each kept residual row of ``block``:
    rows whose errors share a replayed state. ``flight``: its window (restarted from one logged state);
    ``slider``: its move, a run of consecutive rows that depend on the parameters (the replayed drive
    carries a timing error from breakaway to arrival, where the slider rests on its target again);
    ``currents``: each row alone (a tick's current depends on that tick's inputs only)."""
    if block == "flight":
        return windows[keep]
    rows = np.flatnonzero(keep)
    if block == "slider":  # a tick without a row that depends on the parameters ends a move
        return np.cumsum(np.diff(rows, prepend=rows[:1] - 1) > len(BLOCKS[block]))
    return rows


def _start(runs: list[RunData], names: list[str], ranges: dict, plant) -> dict[str, float]:
    """Each parameter's starting value: the linear solution of the slider's friction law where both of its
    parameters are fitted (:mod:`~vllsa_gym.sysid.start`) and inside the search range, else that of
    ``ranges`` (:func:`_search_range`)."""
    start = {n: r[0] for n, r in ranges.items()}
    if all(n in names for n in FRICTION_LAW):
        solved = friction_start(runs, plant) or {}
        start.update({n: v for n, v in solved.items() if ranges[n][1] < v < ranges[n][2]})
    return start


def _search_range(name: str, default: float) -> tuple[float, float, float]:
    """(start, low, high) of parameter ``name`` with ``default``: [:data:`BOUND_LOW`, :data:`BOUND_HIGH`] ×
    the default (from 0 where 0 is valid), started at the default; where the default is 0, [0, its
    ``search_max``] started at :data:`BOUND_LOW` × that."""
    spec = PARAMETERS[name]
    if default == 0.0:
        return spec.search_max * BOUND_LOW, 0.0, spec.search_max
    return default, 0.0 if spec.zero_valid else default * BOUND_LOW, default * BOUND_HIGH


def _solve(params, residual_fn, sparsity):
    """``mujoco.sysid.optimize`` (scipy) on ``residual_fn`` from ``params``, its dense Jacobian at the optimum."""
    from mujoco import sysid

    with contextlib.redirect_stdout(io.StringIO()):  # the scipy backend prints its iterations
        opt, result = sysid.optimize(params, residual_fn, optimizer="scipy", verbose=False,
                                     max_iters=MAX_EVALUATIONS, diff_step=DIFF_STEP, x_scale="jac",
                                     ftol=TOLERANCE, xtol=TOLERANCE, gtol=TOLERANCE, jac_sparsity=sparsity)
    jac = result.jac.toarray() if hasattr(result.jac, "toarray") else np.asarray(result.jac)
    return opt, jac, int(getattr(result, "nfev", 0))


@dataclass
class _BlockFit:
    """One solve of a block: the fitted values, 95 % half-intervals and correlations of its free parameters,
    the rail velocities (``flight``), the residual evaluations it took."""

    values: dict[str, float]
    half: dict[str, float]
    correlation: dict[tuple[str, str], float]
    """Correlation of each pair of determined free parameters [-]."""
    rail: np.ndarray | None
    evaluations: int


def _fit_block(runs: list[RunData], block: str, free: list[str], start: dict, ranges: dict, fixed: dict,
               bar) -> _BlockFit:
    """Fit ``free`` (each from ``start`` within ``ranges``: (start, low, high)) to ``block``'s residual with
    ``fixed`` the values of every other parameter named so far; polish on the distinct rows and take the
    intervals there (module docstring). A value that ends on an end of its range gets an infinite interval."""
    from mujoco import sysid

    windows = _window_of_rows(runs, block)
    n_rail = sum(len(d.windows) for d in runs) if block == "flight" else 0
    params = sysid.ParameterDict()
    for name in free:
        params.add(sysid.Parameter(name, start[name], ranges[name][1], ranges[name][2]))
    if n_rail:
        params.add(sysid.Parameter(RAIL_VELOCITY, np.zeros(n_rail), -np.full(n_rail, RAIL_VELOCITY_BOUND),
                                   np.full(n_rail, RAIL_VELOCITY_BOUND)))
    sparsity = np.ones((len(windows), len(free) + n_rail), dtype=bool)
    if n_rail:  # a window's rail velocity moves only that window's rows
        sparsity[:, len(free):] = windows[:, None] == np.arange(n_rail)[None, :]

    def residual_fn(x, pdict, rows=None):
        pdict.update_from_vector(np.asarray(x, dtype=float))
        bar.update(1)
        values = {**fixed, **{n: float(pdict[n].value[0]) for n in free}}
        velocity = np.asarray(pdict[RAIL_VELOCITY].value, dtype=float) if n_rail else None
        r = residual(_with_rail(runs, velocity), PlantParams(values), block)
        return [r if rows is None else r[rows]], None, None

    opt, jac, evaluations = _solve(params, residual_fn, sparsity)
    values = {n: float(opt[n].value[0]) for n in free}
    on_end = {n for n in free if _on_range_end(values[n], ranges[n])}
    keep = distinct_rows(residual_fn(opt.as_vector(), opt.copy())[0][0], jac)
    if not on_end and not keep.all():  # polish on the distinct rows, take the intervals there
        opt, jac, more = _solve(opt, functools.partial(residual_fn, rows=keep), sparsity[keep])
        values, evaluations = {n: float(opt[n].value[0]) for n in free}, evaluations + more
    final = residual_fn(opt.as_vector(), opt.copy(), rows=keep)[0][0]
    found = robust_intervals(final, jac[keep] if on_end else jac, _groups(block, windows, keep), CONFIDENCE)
    rail = np.asarray(opt[RAIL_VELOCITY].value, dtype=float) if n_rail else None
    half = {n: np.inf if n in on_end else float(h) for n, h in zip(free, found.half)}
    correlation = {(a, b): float(found.correlation[i, k]) for i, a in enumerate(free) for k, b in enumerate(free)
                   if i < k and np.isfinite(half[a]) and np.isfinite(half[b])}
    return _BlockFit(values, half, correlation, rail, evaluations)


def _on_range_end(value: float, search: tuple[float, float, float]) -> bool:
    _, low, high = search
    return min(value - low, high - value) <= RANGE_END_TOLERANCE * (high - low)


def fit(runs: list[RunData], names=DEFAULT_PARAMETERS, progress: bool = True) -> FitResult:
    """Fit ``names`` to ``runs`` (see the module docstring), block by block in :data:`BLOCKS`' order (each
    with the values fitted before it); a tqdm bar counts the replays.

    A parameter the logs do not determine (an infinite interval: :mod:`~vllsa_gym.sysid.intervals`, or a
    value on an end of its search range, where the optimum lies outside it) keeps its default, and its
    block is fitted again without it until every free parameter is determined."""
    from mujoco import sysid
    from tqdm import tqdm

    from vllsa_gym.envs.plant import LegPlant

    if not hasattr(sysid, "optimize"):  # mujoco.sysid hides its missing optional dependencies
        raise ModuleNotFoundError("mujoco.sysid's optional dependencies are missing", name="mujoco_sysid")
    names = [check_name(n) for n in names]
    plant = LegPlant("inplace")
    defaults = {n: default_value(n, RobotParams(), plant.model) for n in names}
    ranges = {n: _search_range(n, v) for n, v in defaults.items()}
    start = _start(runs, names, ranges, plant)
    fitted, intervals, correlation, evaluations, rail = {}, {}, {}, 0, None
    bar = tqdm(desc="sysid: replays", unit="replay", disable=not progress)
    for block in BLOCKS:
        free = [n for n in names if block_of(n) == block]
        while free:
            solved = _fit_block(runs, block, free, start, ranges, fitted, bar)
            evaluations += solved.evaluations
            lost = [n for n in free if not np.isfinite(solved.half[n])]
            fitted.update({n: defaults[n] if n in lost else solved.values[n] for n in free})
            intervals.update(solved.half)
            if not lost:
                correlation.update(solved.correlation)
            rail = solved.rail if solved.rail is not None else rail
            free = [n for n in free if n not in lost] if lost else []
    bar.close()
    after = _with_rail(runs, rail)
    return FitResult(names, np.array([defaults[n] for n in names]), np.array([fitted[n] for n in names]),
                     np.array([intervals[n] for n in names]), rms_per_signal(runs, None),
                     rms_per_signal(after, PlantParams(fitted)), [d.run.path for d in runs], evaluations,
                     [list(d.rail_velocity) for d in after], correlation)
