"""Grid continuation over (k_l, v_avg), the families 𝒜 and 𝒞, plots and the reproduction report.

The exploration of Sec. III-C of the monopod paper: an optimal gait g_0 (the NLP
𝒮 at v_avg = 1, :func:`vllsa_gym.baselines.trajopt.best_stiffness`) seeds the
grid point nearest to it; every other point is solved (NLP 𝒮̃) from its
best-cost solved neighbour (4-neighbourhood); a solved point is re-checked
from a neighbour whose CoT is lower than its own, and the better solution is
kept, which in turn re-checks its neighbours.  Work is done in waves of
independent tasks that go through a ``mapper`` (builtin ``map`` locally, a
process pool, or Ray), so the exploration itself stays serial and simple.

Every finished solve is appended at once to a JSON-lines file
(:class:`ResultStore`); a new run on the same file skips solved points and the
(target, source) pairs already tried.

Family 𝒜: at each speed the grid's lowest-CoT stiffness k_l*(v).  Family 𝒞: the
constant k_𝒞 = mean over v of k_l*(v), solved at each speed from the nearest
solved grid point of that speed (Sec. III-C, IV).
"""

from __future__ import annotations

import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from vllsa_gym.baselines.trajopt import (
    TrajoptConfig,
    K_WARM_START,
    TrajoptResult,
    best_stiffness,
    warm_start_seed,
    check_speed,
    check_stiffness,
    get_nlp,
    resample,
)
from vllsa_gym.plotting import pyplot, save_figure
from vllsa_gym.scale_out import (  # noqa: F401 - the grid's Ray and worker helpers live in the core
    RAY_AUTO,
    RAY_LOCAL,
    Mapper,
    check_workers as _check_workers,
    default_workers,
    ray_mapper,
)
from vllsa_gym.monopod.params import K_L_MAX, K_L_MIN, K_L_OPTIMAL_V1

# ---- paper values (Sec. III-C, IV) -------------------------------------------------------
PAPER_V_SEED = 1.0
"""v_avg of the gait g_0 [√(l_o·g)]."""
PAPER_K_STAR = K_L_OPTIMAL_V1
"""k_l* of g_0 [m·g/l_o]."""
PAPER_T_STANCE = 1.3
"""t^S of g_0 [√(l_o/g)] (printed as seconds, read as normalised)."""
PAPER_T_FLIGHT = 1.1
"""t^F of g_0 [√(l_o/g)]."""
PAPER_GAP_MAX = 0.20
"""Largest CoT increase of 𝒞 over 𝒜 [-] (abstract, Sec. IV)."""
PAPER_GAP_MAX_SPEED = 0.3
"""Speed of the largest gap [√(l_o·g)] (Sec. IV)."""
PAPER_GAP_MEAN = (0.06, 0.068)
"""Average CoT increase of 𝒞 over 𝒜 [-]: 6 % in Sec. IV, 6.8 % in the abstract."""
PAPER_K_GRID = (K_L_MIN, K_L_MAX, 0.1)
"""(lowest, highest, step) of the paper's k_l grid [m·g/l_o]."""
PAPER_V_GRID = (0.14, 1.4, 0.01)
"""(lowest, highest, step) of the paper's v_avg grid [√(l_o·g)]."""

COARSE_K_GRID = (K_L_MIN, K_L_MAX, 2.0)
"""Default coarse k_l grid (lowest, highest, step) [m·g/l_o]: 7 values."""
COARSE_V_GRID = (0.2, 1.4, 0.2)
"""Default coarse v_avg grid (lowest, highest, step) [√(l_o·g)]: 7 values."""
COARSE_N = 15
"""Segments per phase of the coarse grid (the paper: 30)."""
MAX_SLICES = 8
"""Most speed slices drawn in Fig. 5 (every n-th speed of a finer grid)."""
MAX_RECHECKS = 2
"""Re-checks of one point from better neighbours, per run."""
_KEY_DIGITS = 6  # grid coordinates are compared rounded to this many decimals
_COST_RTOL = 1e-6  # a re-check counts as an improvement only beyond this relative CoT drop

KIND_SEED = "seed"
SEED_SOURCE = "warm start"
"""``source`` of a seed line: [SEED_SOURCE, seed of the warm-start simulation]."""
KIND_POINT = "point"
KIND_FAMILY_C = "family_c"


# ---- grid ---------------------------------------------------------------------------------------
def grid_values(lo: float, hi: float, step: float, name: str, valid: tuple) -> tuple:
    """lo, lo + step, …, ≤ hi (rounded), checked against the valid range ``valid``.

    Raises:
        ValueError: naming the parameter when step ≤ 0, lo > hi or an end lies outside ``valid``.
    """
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"{name} step = {step!r}; valid: a step > 0")
    if not (valid[0] <= lo <= hi <= valid[1]):
        raise ValueError(f"{name} range [{lo!r}, {hi!r}]; valid: {valid[0]:g} <= low <= high <= {valid[1]:g}")
    count = int(math.floor((hi - lo) / step + 1e-9)) + 1
    return tuple(round(lo + i * step, _KEY_DIGITS) for i in range(count))


@dataclass(frozen=True)
class GridSpec:
    """The (k_l, v_avg) grid: sorted k values [m·g/l_o] and v values [√(l_o·g)]."""

    k_values: tuple
    v_values: tuple

    @classmethod
    def from_ranges(cls, k_range=COARSE_K_GRID[:2], k_step=COARSE_K_GRID[2], v_range=COARSE_V_GRID[:2],
                    v_step=COARSE_V_GRID[2]) -> "GridSpec":
        from vllsa_gym.baselines.trajopt import V_AVG_MAX

        k = grid_values(k_range[0], k_range[1], k_step, "k_l", (K_L_MIN, K_L_MAX))
        v = grid_values(v_range[0], v_range[1], v_step, "v_avg", (0.0, V_AVG_MAX))
        if v[0] <= 0.0:
            raise ValueError(f"v_avg range starts at {v[0]!r}; valid: speeds > 0 (the CoT needs Δx > 0)")
        return cls(k, v)

    @classmethod
    def paper(cls) -> "GridSpec":
        """The paper's fine grid: k_l 1..13 step 0.1, v_avg 0.14..1.4 step 0.01 (121 × 127 = 15 367 points)."""
        return cls.from_ranges(PAPER_K_GRID[:2], PAPER_K_GRID[2], PAPER_V_GRID[:2], PAPER_V_GRID[2])

    @property
    def points(self) -> list:
        return [(k, v) for v in self.v_values for k in self.k_values]

    def neighbours(self, point) -> list:
        """The 4-neighbours of a grid point."""
        i, j = self.k_values.index(point[0]), self.v_values.index(point[1])
        out = []
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            if 0 <= i + di < len(self.k_values) and 0 <= j + dj < len(self.v_values):
                out.append((self.k_values[i + di], self.v_values[j + dj]))
        return out

    def nearest(self, k: float, v: float):
        """The grid point nearest to (k, v) (distances in grid steps)."""
        ks, vs = np.asarray(self.k_values), np.asarray(self.v_values)
        dk = (ks[-1] - ks[0]) / max(len(ks) - 1, 1) or 1.0
        dv = (vs[-1] - vs[0]) / max(len(vs) - 1, 1) or 1.0
        return min(self.points, key=lambda p: ((p[0] - k) / dk) ** 2 + ((p[1] - v) / dv) ** 2)


def point_key(k: float, v: float) -> tuple:
    """The rounded (k_l, v_avg) used as a dictionary key."""
    return (round(float(k), _KEY_DIGITS), round(float(v), _KEY_DIGITS))


# ---- result store (JSON lines) -----------------------------------------------------------------
class ResultStore:
    """Append-only JSON-lines file of solves; keeps the best success per (kind, k_l, v_avg).

    A line is :meth:`TrajoptResult.to_record` plus ``kind`` (seed, point,
    family_c) and ``source`` ([k, v, cot] of the start gait, or null for a
    warm start).  Lines of another N or foot-clearance setting than the
    config are ignored (counted in ``skipped``).
    """

    def __init__(self, path, config: TrajoptConfig):
        self.path = Path(path)
        self.config = config
        self.best: dict = {}
        self.tried: set = set()
        self.seeds_tried: set = set()
        self.failed_count: dict = {}
        self.skipped = 0
        self.lines = 0
        if self.path.exists():
            self._load()

    def _load(self) -> None:
        for number, line in enumerate(self.path.read_text().splitlines(), start=1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as err:
                raise ValueError(f"{self.path}:{number} is not a JSON line ({err}); valid: a file written by this tool")
            if record.get("N") != self.config.N or record.get("foot_clearance") != self.config.foot_clearance:
                self.skipped += 1
                continue
            self._remember(record.get("kind", KIND_POINT), TrajoptResult.from_record(record), record.get("source"))

    def _remember(self, kind: str, result: TrajoptResult, source) -> bool:
        self.lines += 1
        key = (kind, *point_key(result.k_l if kind == KIND_SEED else _target_k(result), result.v_avg))
        if kind == KIND_SEED and source is not None and source[0] == SEED_SOURCE:
            self.seeds_tried.add((KIND_SEED, source[1]))
        elif source is not None:
            self.tried.add((key, tuple(source)))
        if not result.success:
            self.failed_count[key] = self.failed_count.get(key, 0) + 1
            return False
        old = self.best.get(key)
        if old is None or result.cot < old.cot * (1.0 - _COST_RTOL):
            self.best[key] = result
            return True
        return False

    def add(self, kind: str, result: TrajoptResult, source=None) -> bool:
        """Append one solve to the file at once; True if it is the best so far for its point."""
        record = result.to_record()
        record["kind"] = kind
        record["source"] = None if source is None else list(source)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a") as fh:
            fh.write(json.dumps(record) + "\n")
        return self._remember(kind, result, source)

    def get(self, kind: str, k: float, v: float) -> Optional[TrajoptResult]:
        return self.best.get((kind, *point_key(k, v)))

    def solved_points(self, kind: str = KIND_POINT) -> dict:
        """{(k, v): best result} of one kind."""
        return {key[1:]: r for key, r in self.best.items() if key[0] == kind}


def _target_k(result: TrajoptResult) -> float:
    """The grid k of a result: its fixed k_l (𝒮̃); for 𝒮 the solution's k_l."""
    return result.k_l


# ---- tasks (picklable, for any mapper) ----------------------------------------------------------
@dataclass(frozen=True)
class Task:
    """Solve 𝒮̃(k_l, v_avg) from the decision vector ``guess`` of ``guess_N`` segments."""

    kind: str
    k_l: float
    v_avg: float
    guess: tuple
    guess_N: int
    source: tuple
    config: TrajoptConfig
    multipliers: Optional[tuple] = None
    """(lam_x, lam_g) of the guess's solve, for IPOPT's warm start (None: the guess alone)."""


def run_task(task: Task) -> TrajoptResult:
    """Solve one task (top-level, so a process pool or Ray can ship it)."""
    a0 = resample(np.asarray(task.guess), task.guess_N, task.config.N)
    same_n = task.guess_N == task.config.N and task.multipliers is not None
    multipliers = tuple(np.asarray(m) for m in task.multipliers) if same_n else None
    return get_nlp(task.config).solve(task.k_l, task.v_avg, a0, multipliers)


def process_mapper(workers: int) -> Mapper:
    """A mapper over a pool of ``workers`` processes (each compiles its own NLP once)."""
    pool = ProcessPoolExecutor(max_workers=_check_workers(workers))

    def mapper(fn, items):
        return pool.map(fn, list(items))

    mapper.pool = pool
    return mapper


# ---- exploration ------------------------------------------------------------------------------------
def prepare_solver(config: TrajoptConfig, log: Callable = print) -> str:
    """Build the grid's NLP (𝒮̃, k_l fixed) in this process and return its backend.

    With ``config.compiled == "auto"`` this compiles the C library once per
    machine (minutes), before any worker of this machine needs it: the workers
    then load the cached file instead of each compiling it at once.
    """
    fixed = replace(config, free_k=False)
    log(f"building the NLP for N = {config.N} (compiled C is built once per machine and cached) ...")
    nlp = get_nlp(fixed)
    log(f"NLP backend: {nlp.backend}" + (f" ({nlp.codegen_error})" if nlp.codegen_error else ""))
    return nlp.backend


def seed_gait(store: ResultStore, config: TrajoptConfig, v_seed: float = PAPER_V_SEED, seeds=(0, 1, 2),
              log: Callable = print, mapper: Mapper = map) -> TrajoptResult:
    """g_0: the NLP 𝒮 at v_seed, the best of several warm starts (Sec. III-C).

    Each warm start is stored as it finishes (kind "seed", ``source`` =
    ["warm start", seed]); a resumed run runs only the seeds not yet in the
    store.  ``mapper`` runs them (in parallel on a pool or Ray).

    Raises:
        ValueError: when no warm start succeeded.
    """
    free = replace(config, free_k=True, compiled="never")  # one solve per warm start: a compile would not pay
    todo = [s for s in seeds if (KIND_SEED, s) not in store.seeds_tried]
    if todo:
        log(f"seed gait g_0: NLP 𝒮 at v_avg = {v_seed:g} from {len(todo)} warm starts ...")
    tasks = [(K_WARM_START, v_seed, free, s) for s in todo]
    for (_, _, _, s), result in zip(tasks, mapper(warm_start_seed, tasks)):
        store.add(KIND_SEED, result, [SEED_SOURCE, s])
    stored = [r for key, r in store.best.items() if key[0] == KIND_SEED and math.isclose(key[2], v_seed)]
    if not stored:
        raise ValueError(f"none of the {len(seeds)} warm starts of g_0 at v_avg = {v_seed:g} solved; "
                         "valid: more --seeds")
    return min(stored, key=lambda r: r.cot)


def explore_grid(spec: GridSpec, config: TrajoptConfig, store: ResultStore, seed: TrajoptResult,
                 mapper: Mapper = map, max_rechecks: int = MAX_RECHECKS, progress=None) -> dict:
    """Solve every grid point by continuation from ``seed`` (g_0); returns {(k, v): best result}.

    ``progress`` is a tqdm-like bar (``update``, ``set_postfix_str``) over the
    grid points; it advances when a point is first solved or given up.
    """
    if not seed.success:
        raise ValueError(f"the seed gait did not solve ({seed.status}); valid: a successful g_0")
    fixed = replace(config, free_k=False)
    grid = set(spec.points)
    rechecks: dict = {}
    given_up: set = set()
    start = spec.nearest(seed.k_l, seed.v_avg)
    if start not in store.solved_points():
        _run_wave([_task(KIND_POINT, start, seed, fixed)], store, mapper)
    improved = set(store.solved_points()) & grid
    _advance(progress, improved, given_up, rechecks)
    while True:
        tasks = _frontier_tasks(spec, store, fixed, given_up)
        tasks += _recheck_tasks(spec, store, fixed, improved, rechecks, max_rechecks)
        if not tasks:
            break
        improved = _run_wave(tasks, store, mapper)
        solved = set(store.solved_points()) & grid
        given_up = {p for p in grid - solved
                    if _has_solved_neighbour(spec, solved, p) and not _untried_sources(spec, store, p)}
        _advance(progress, solved, given_up, rechecks)
    return {p: r for p, r in store.solved_points().items() if p in grid}


def _has_solved_neighbour(spec: GridSpec, solved: set, point) -> bool:
    return any(n in solved for n in spec.neighbours(point))


def _advance(progress, solved: set, given_up: set, rechecks: dict) -> None:
    """Move a tqdm-like bar to the number of finished (solved or given-up) points."""
    if progress is None:
        return
    progress.update(max(len(solved | given_up) - progress.n, 0))
    progress.set_postfix_str(f"solved {len(solved)}, failed {len(given_up)}, re-checks {sum(rechecks.values())}")


def _task(kind: str, target, source: TrajoptResult, config: TrajoptConfig) -> Task:
    k, v = target
    multipliers = None if source.multipliers is None else tuple(tuple(m.tolist()) for m in source.multipliers)
    return Task(kind, k, v, tuple(source.a.tolist()), source.N, _source_id(source), config, multipliers)


def _source_id(result: TrajoptResult) -> tuple:
    """(k, v, CoT) identifying the start gait (a re-solved neighbour counts as a new source)."""
    return (*point_key(result.k_l, result.v_avg), round(result.cot, 9))


def _untried_sources(spec: GridSpec, store: ResultStore, point) -> list:
    """Solved neighbours of ``point`` not yet used as its start gait, best CoT first."""
    solved = store.solved_points()
    key = (KIND_POINT, *point)
    options = [solved[n] for n in spec.neighbours(point) if n in solved]
    options = [r for r in options if (key, _source_id(r)) not in store.tried]
    return sorted(options, key=lambda r: r.cot)


def _frontier_tasks(spec, store, config, given_up) -> list:
    """One task per unsolved point with an untried solved neighbour (its best-cost one)."""
    solved = store.solved_points()
    tasks = []
    for point in spec.points:
        if point in solved:
            continue
        sources = _untried_sources(spec, store, point)
        if sources:
            tasks.append(_task(KIND_POINT, point, sources[0], config))
    return tasks


def _recheck_tasks(spec, store, config, improved, rechecks, max_rechecks) -> list:
    """Re-check solved points next to a just improved neighbour whose CoT is lower (paper, Sec. III-C)."""
    solved = store.solved_points()
    tasks = []
    targets = {n for p in improved for n in spec.neighbours(p) if n in solved}
    for point in sorted(targets):
        if rechecks.get(point, 0) >= max_rechecks:
            continue
        better = [r for r in _untried_sources(spec, store, point) if r.cot < solved[point].cot]
        if better:
            rechecks[point] = rechecks.get(point, 0) + 1
            tasks.append(_task(KIND_POINT, point, better[0], config))
    return tasks


def _run_wave(tasks: list, store: ResultStore, mapper: Mapper) -> set:
    """Run tasks through the mapper, store each result as it arrives; the points whose best improved."""
    improved = set()
    for task, result in zip(tasks, mapper(run_task, tasks)):
        if store.add(task.kind, result, task.source):
            improved.add(point_key(task.k_l, task.v_avg))
    return improved


def wave_sizes(spec: GridSpec, start) -> list:
    """Points per wave of :func:`explore_grid` when every solve succeeds and no re-check runs.

    Wave i holds the points i grid steps (4-neighbour, Manhattan) from ``start``:
    each needs a neighbour of wave i − 1 as its start gait, so a wave can run
    on as many workers as it has points and no more.
    """
    i0, j0 = spec.k_values.index(start[0]), spec.v_values.index(start[1])
    counts: dict = {}
    for i in range(len(spec.k_values)):
        for j in range(len(spec.v_values)):
            d = abs(i - i0) + abs(j - j0)
            counts[d] = counts.get(d, 0) + 1
    return [counts[d] for d in sorted(counts)]


def projected_seconds(waves: list, workers: int, seconds_per_point: float) -> float:
    """Wall time of solving ``waves`` (points per wave) on ``workers`` workers at ``seconds_per_point`` each [s]."""
    return seconds_per_point * sum(math.ceil(n / _check_workers(workers)) for n in waves)


# ---- families 𝒜 and 𝒞 ---------------------------------------------------------------------------
@dataclass
class Families:
    """𝒜 (optimal k_l per speed) and 𝒞 (constant k_𝒞 = mean of 𝒜's k_l*), with the CoT gap.

    ``speeds`` [√(l_o·g)], ``k_star`` [m·g/l_o], ``cot_a``, ``cot_c`` [-] (NaN
    where 𝒞 failed), ``k_c`` [m·g/l_o], ``gap`` = CoT_𝒞/CoT_𝒜 − 1 [-].
    """

    speeds: np.ndarray
    k_star: np.ndarray
    cot_a: np.ndarray
    k_c: float
    cot_c: np.ndarray

    @property
    def gap(self) -> np.ndarray:
        return self.cot_c / self.cot_a - 1.0

    def gap_summary(self) -> dict:
        """max gap and its speed, mean gap over the speeds where 𝒞 solved."""
        gap = self.gap
        ok = np.isfinite(gap)
        if not ok.any():
            return {"max": float("nan"), "max_speed": float("nan"), "mean": float("nan"), "speeds": 0}
        i = int(np.nanargmax(gap))
        return {"max": float(gap[i]), "max_speed": float(self.speeds[i]), "mean": float(np.mean(gap[ok])),
                "speeds": int(ok.sum())}


def family_a(spec: GridSpec, solved: dict):
    """(speeds, k_l*, CoT) of the lowest-CoT solved grid point at each speed."""
    speeds, ks, cots = [], [], []
    for v in spec.v_values:
        row = [(r.cot, k) for (k, vv), r in solved.items() if vv == v and math.isfinite(r.cot)]
        if row:
            cot, k = min(row)
            speeds.append(v), ks.append(k), cots.append(cot)
    return np.array(speeds), np.array(ks), np.array(cots)


def solve_families(spec: GridSpec, config: TrajoptConfig, store: ResultStore, mapper: Mapper = map) -> Families:
    """𝒜 from the grid, then 𝒞 at k_𝒞 = mean(k_l*) for every speed of 𝒜, from the two nearest grid k."""
    fixed = replace(config, free_k=False)
    solved = {p: r for p, r in store.solved_points().items() if p in set(spec.points)}
    known = families_from_store(spec, store)
    k_c, tasks = known.k_c, []
    for v in known.speeds:
        if store.get(KIND_FAMILY_C, k_c, v) is not None:
            continue
        near = sorted((r for (k, vv), r in solved.items() if vv == v), key=lambda r: abs(r.k_l - k_c))[:2]
        tasks += [_task(KIND_FAMILY_C, (k_c, float(v)), r, fixed) for r in near
                  if ((KIND_FAMILY_C, *point_key(k_c, v)), _source_id(r)) not in store.tried]
    _run_wave(tasks, store, mapper)
    return families_from_store(spec, store)


def families_from_store(spec: GridSpec, store: ResultStore) -> Families:
    """𝒜 and 𝒞 as they stand in ``store`` (𝒞 NaN at speeds without a solved family-𝒞 line); nothing is solved."""
    solved = {p: r for p, r in store.solved_points().items() if p in set(spec.points)}
    speeds, k_star, cot_a = family_a(spec, solved)
    if speeds.size == 0:
        raise ValueError("no grid point is solved; valid: run explore_grid first")
    k_c = round(float(np.mean(k_star)), _KEY_DIGITS)
    cot_c = []
    for v in speeds:
        r = store.get(KIND_FAMILY_C, k_c, v)
        cot_c.append(r.cot if r is not None else float("nan"))
    return Families(speeds, k_star, cot_a, k_c, np.array(cot_c))


# ---- plots -----------------------------------------------------------------------------------------------
def write_plots(spec: GridSpec, solved: dict, families: Families, out: Path) -> list:
    """Fig. 3 (CoT map over (v, k)), Fig. 4 (𝒜 against 𝒞), Fig. 5 (speed slices) as PNG files."""
    plt = pyplot()

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pts = [(v, k, r.cot) for (k, v), r in solved.items() if math.isfinite(r.cot)]
    cot_map = np.full((len(spec.k_values), len(spec.v_values)), np.nan)
    for v, k, c in pts:
        cot_map[spec.k_values.index(k), spec.v_values.index(v)] = c
    paths = []

    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    mesh = ax.pcolormesh(spec.v_values, spec.k_values, cot_map, cmap="viridis", shading="nearest")
    fig.colorbar(mesh, ax=ax, label="cost of transport [-]")
    ax.plot(families.speeds, families.k_star, "r-o", label="A (optimal $k_l$)")
    ax.axhline(families.k_c, color="orange", label=f"C ($k_l$ = {families.k_c:.2f})")
    ax.set(xlabel=r"$v_{avg}$ [$\sqrt{l_o g}$]", ylabel=r"$k_l$ [$m g / l_o$]", title="Map of optimal gaits (Fig. 3)")
    ax.legend(loc="upper right")
    paths.append(save_figure(fig, out / "fig3_cot_map.png"))

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(families.speeds, families.cot_a, "r-o", label="A (optimal $k_l$)")
    ax.plot(families.speeds, families.cot_c, "-s", color="orange", label=f"C ($k_l$ = {families.k_c:.2f})")
    ax.set(xlabel=r"$v_{avg}$ [$\sqrt{l_o g}$]", ylabel="cost of transport [-]", title="Families A and C (Fig. 4)")
    ax.legend()
    paths.append(save_figure(fig, out / "fig4_families.png"))

    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    shown = spec.v_values[:: max(1, math.ceil(len(spec.v_values) / MAX_SLICES))]
    for speed in shown:
        row = sorted((kk, cc) for vv, kk, cc in pts if vv == speed)
        if row:
            ax.plot(*zip(*row), "-o", ms=3, label=f"$v_{{avg}}$ = {speed:g}")
    ax.set(xlabel=r"$k_l$ [$m g / l_o$]", ylabel="cost of transport [-]", title="Slices of constant speed (Fig. 5)")
    ax.legend(fontsize="small", ncol=2)
    paths.append(save_figure(fig, out / "fig5_speed_slices.png"))
    return paths




# ---- reproduction report -----------------------------------------------------------------------------
def _pct(ours: float, paper: float) -> str:
    return f"{100.0 * (ours / paper - 1.0):+.1f} %"


def _values(values: tuple) -> str:
    """A grid axis as a set (few values) or as lo..hi step s (n values)."""
    if len(values) <= 10:
        return "{" + ", ".join(f"{x:g}" for x in values) + "}"
    step = round((values[-1] - values[0]) / (len(values) - 1), _KEY_DIGITS)
    return f"{values[0]:g}..{values[-1]:g} step {step:g} ({len(values)} values)"


COARSE_NOTES = (
    "𝒜 is the minimum over the grid's k values only; on a grid with step 2 m g/l_o, k_l*(v) is coarse "
    "and 𝒞 can even be cheaper than 𝒜 at a speed where k_𝒞 lies between grid values (a negative gap). "
    "The paper's 0.1 step makes 𝒜 a true minimum over k.",
    "The paper picks g_0 from 50 warm starts and re-checks grid points by hand (Sec. V); here a few "
    "seeds and an automatic re-check from better-cost neighbours. Different local minima (Fig. 5 shows "
    "two per slice) change k_l* and the families.",
    "The bounds b of eq. 16 are not published; ours are `TrajoptBounds`. The leg-length bound l ≥ 0.5 l_o is "
    "active in stance on soft legs (k_l ≤ 3) and at v_avg ≥ 1.2 (also for k_l = 5 and k_𝒞), and |u̇| ≤ 100 once "
    "(k_l = 1, v_avg = 0.2): those CoT values, and the gap at high speed, depend on our bounds.",
)
"""The reading of the coarse default grid's numbers (``write_reproduction_doc``)."""


def reproduction_report(seed_results: dict, spec: GridSpec, config: TrajoptConfig, families: Families,
                        solved: dict, command: str, timings: dict, notes=COARSE_NOTES) -> str:
    """The Markdown of ``docs/reproduction_monopod.md``.

    ``seed_results``: {label: TrajoptResult of 𝒮 at v_avg = 1}, e.g. one with the
    paper's problem (foot may pass the ground in flight) and one with foot
    clearance; ``timings``: {label: seconds}; ``notes``: the bullets that
    explain the differences to the paper.
    """
    lines = ["# Monopod: reproduction of the trajectory-optimisation results", "",
             "Generated by `vllsa_gym.baselines.trajopt_grid.reproduction_report` with", "",
             "```", command, "```", "",
             "Source: Khemakhem et al., *Impact of Leg Stiffness on Energy Efficiency in One Legged Hopping*, "
             "Sec. III-C and IV. Everything normalised (m = l_o = g = 1). The numbers are as computed; nothing "
             "was tuned to match the paper.", "",
             "## Optimal gait g_0 at v_avg = 1·√(l_o·g) (NLP 𝒮, k_l free)", "",
             "| problem | N | starts | k_l* [m g/l_o] | t^S | t^F | CoT | IPOPT status |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
             f"| paper (Fig. 2) | 30 | 50 | {PAPER_K_STAR:.2f} | {PAPER_T_STANCE:.1f} | {PAPER_T_FLIGHT:.1f} | - | - |"]
    for label, (r, n_starts) in seed_results.items():
        lines.append(f"| {label} | {r.N} | {n_starts} | {r.k_l:.3f} ({_pct(r.k_l, PAPER_K_STAR)}) | "
                     f"{r.t_S:.3f} ({_pct(r.t_S, PAPER_T_STANCE)}) | {r.t_F:.3f} ({_pct(r.t_F, PAPER_T_FLIGHT)}) | "
                     f"{r.cot:.4f} | {r.status} |")
    gap = families.gap_summary()
    lines += ["", "## Families 𝒜 and 𝒞 on the grid", "",
              f"Grid: k_l ∈ {_values(spec.k_values)} m g/l_o, v_avg ∈ {_values(spec.v_values)} √(l_o g); N = {config.N}, "
              f"foot clearance in flight: {'on' if config.foot_clearance else 'off (the paper’s problem)'}. "
              f"{len(solved)} of {len(spec.points)} points solved. 𝒞 uses k_𝒞 = mean(k_l*) = {families.k_c:.3f} m g/l_o.",
              "", "| quantity | ours | paper |", "| --- | ---: | ---: |",
              f"| largest CoT increase 𝒞 over 𝒜 | {100 * gap['max']:.1f} % at v_avg = {gap['max_speed']:g} | "
              f"{100 * PAPER_GAP_MAX:.0f} % at v_avg ≈ {PAPER_GAP_MAX_SPEED:g} |",
              f"| mean CoT increase over the speeds | {100 * gap['mean']:.1f} % ({gap['speeds']} speeds) | "
              f"{100 * PAPER_GAP_MEAN[0]:.0f} % (Sec. IV) / {100 * PAPER_GAP_MEAN[1]:.1f} % (abstract) |",
              "", "| v_avg | k_l* (𝒜) | CoT 𝒜 | CoT 𝒞 | gap |", "| ---: | ---: | ---: | ---: | ---: |"]
    for v, k, a, c, g in zip(families.speeds, families.k_star, families.cot_a, families.cot_c, families.gap):
        lines.append(f"| {v:g} | {k:g} | {a:.4f} | {c:.4f} | {100 * g:+.1f} % |")
    lines += ["", "## Solve times (this machine)", "", "| step | wall time [s] |", "| --- | ---: |"]
    lines += [f"| {label} | {seconds:.1f} |" for label, seconds in timings.items()]
    times = [r.solve_time_s for r in solved.values()]
    if times:
        lines.append(f"| one grid point, median (IPOPT only) | {float(np.median(times)):.2f} |")
    lines += ["", "## Reading the differences", ""] + [f"* {note}" for note in notes]
    lines += ["* Formulation choices that the paper leaves open are listed in the docstring of "
              "`vllsa_gym/baselines/trajopt.py`.", ""]
    return "\n".join(lines)


def timed(fn, *args, **kwargs):
    """(fn(*args, **kwargs), wall seconds)."""
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - start


__all__ = [
    "Families", "GridSpec", "ResultStore", "Task", "explore_grid", "family_a", "grid_values", "process_mapper",
    "ray_mapper", "reproduction_report", "run_task", "seed_gait", "solve_families", "write_plots",
    "check_speed", "check_stiffness",
]


def write_reproduction_doc(path="out/optimal/reproduction/report.md", out="out/optimal/reproduction", seeds=2,
                           workers: int = 1) -> str:
    """Compute the quick reproduction (coarse grid, minutes) and write its report to ``path``.

    ``docs/reproduction_monopod.md`` comes from the committed fine grid instead
    (``python -m vllsa_gym.baselines.trajopt_data report``).

    g_0 at v_avg = 1 with N = 30 for the paper's problem and with foot
    clearance (``seeds`` warm starts each), then the coarse default grid (N =
    :data:`COARSE_N`, paper's problem) with families 𝒜, 𝒞 and the plots in
    ``out``.  Command: ``python -m vllsa_gym.baselines.trajopt_grid``.
    """
    from tqdm import tqdm

    from vllsa_gym.baselines.trajopt import N_PAPER

    seed_results, timings = {}, {}
    for clearance in (False, True):
        config = TrajoptConfig(N=N_PAPER, foot_clearance=clearance)
        label = f"N = {N_PAPER}, " + ("foot clearance in flight" if clearance else "paper's problem (no clearance)")
        result, seconds = timed(best_stiffness, PAPER_V_SEED, config, seeds=tuple(range(seeds)))
        seed_results[label], timings[f"g_0, {label}, {seeds} warm starts"] = (result, seeds), seconds
    config = TrajoptConfig(N=COARSE_N, foot_clearance=False)
    spec = GridSpec.from_ranges()
    store = ResultStore(Path(out) / "grid.jsonl", config)
    mapper = process_mapper(workers) if workers > 1 else map
    seed, timings["grid seed g_0"] = timed(seed_gait, store, config, seeds=tuple(range(seeds)))
    with tqdm(total=len(spec.points), desc="grid", unit="point") as bar:
        solved, timings["grid exploration"] = timed(explore_grid, spec, config, store, seed, mapper, MAX_RECHECKS, bar)
    families, timings["family 𝒞"] = timed(solve_families, spec, config, store, mapper)
    write_plots(spec, solved, families, Path(out))
    command = f"python -m vllsa_gym.baselines.trajopt_grid  # write_reproduction_doc(seeds={seeds}, workers={workers})"
    text = reproduction_report(seed_results, spec, config, families, solved, command, timings)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(text)
    return text


if __name__ == "__main__":
    print(write_reproduction_doc())
