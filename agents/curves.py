"""Learning curves (PNG) from the runs' ``eval_log.jsonl``: return, foot lift and energy over timesteps.

``python -m vllsa_gym.agents.curves RUN [RUN ...] --out curve.png [--ref VS=0.094,96.0] [--seeds]``
draws several runs on one figure; ``--ref NAME=LIFT,ENERGY`` adds a baseline's
lift [m] and energy [J] as horizontal lines; ``--seeds`` groups the runs by name
without their ``-s<seed>`` suffix and draws each group's mean over its seeds
with the spread (± one sd) as a band.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from vllsa_gym.agents import runs as rf
from vllsa_gym.agents.callbacks import read_eval_log

PANELS = (("return_mean", "eval return [-]"), ("lift_mean", "foot lift [m]"), ("energy_mean", "energy [J]"))
"""(eval_log key, axis label) of each panel."""
_REF_PANELS = {"lift_mean": 0, "energy_mean": 1}
"""Which reference value goes on which panel."""
FIGURE_SIZE = (10, 3.2)
DPI = 110


def plot_runs(runs: list[Path], out: Path, refs: dict[str, tuple[float, float]] | None = None) -> Path:
    """One PNG with a panel per quantity of :data:`PANELS`, a line per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(PANELS), figsize=FIGURE_SIZE)
    for run in runs:
        log = read_eval_log(Path(run) / rf.EVAL_LOG)
        if not log:
            continue
        steps = [e["timesteps"] for e in log]
        for ax, (key, _) in zip(axes, PANELS):
            ax.plot(steps, [e[key] for e in log], "o-", ms=3, label=Path(run).name)
    _finish(fig, axes, refs, out)
    return out


def _curve(run: Path, key: str) -> tuple[np.ndarray, np.ndarray]:
    log = read_eval_log(Path(run) / rf.EVAL_LOG)
    return np.array([e["timesteps"] for e in log], dtype=float), np.array([e[key] for e in log], dtype=float)


def seed_band(runs: list[Path], key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(timesteps, mean, sd) of ``key`` over the seeds ``runs``, on the evaluation timesteps of the first run
    that every run reached (each run's log interpolated there; sd with ddof 1, 0 for one run)."""
    curves = [c for c in (_curve(r, key) for r in runs) if c[0].size]
    if not curves:
        return np.array([]), np.array([]), np.array([])
    end = min(t[-1] for t, _ in curves)
    grid = curves[0][0][curves[0][0] <= end]
    values = np.stack([np.interp(grid, t, v) for t, v in curves])
    sd = values.std(axis=0, ddof=1) if len(curves) > 1 else np.zeros(len(grid))
    return grid, values.mean(axis=0), sd


def plot_seed_groups(groups: dict[str, list[Path]], out: Path,
                     refs: dict[str, tuple[float, float]] | None = None) -> Path:
    """One PNG with a panel per quantity of :data:`PANELS`: per group (several seeds of one agent) the mean
    over its seeds as a line, ± one sd as a band, and each seed as a thin line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(PANELS), figsize=FIGURE_SIZE)
    for k, (name, runs) in enumerate(groups.items()):
        color = f"C{k % 10}"
        for ax, (key, _) in zip(axes, PANELS):
            for run in runs:
                ax.plot(*_curve(run, key), color=color, lw=0.6, alpha=0.35)
            steps, mean, sd = seed_band(runs, key)
            if steps.size:
                ax.plot(steps, mean, "-", color=color, lw=1.6, label=f"{name} ({len(runs)} seeds)")
                ax.fill_between(steps, mean - sd, mean + sd, color=color, alpha=0.2, lw=0)
    _finish(fig, axes, refs, out)
    return out


def _finish(fig, axes, refs, out: Path) -> None:
    """Reference lines, labels, legend, and the PNG."""
    import matplotlib.pyplot as plt

    for name, values in (refs or {}).items():
        for key, index in _REF_PANELS.items():
            ax = axes[[k for k, _ in PANELS].index(key)]
            ax.axhline(values[index], ls="--", color="gray")
            ax.annotate(name, (ax.get_xlim()[0], values[index]), fontsize=8, color="gray")
    for ax, (_, label) in zip(axes, PANELS):
        ax.set(xlabel="timesteps", ylabel=label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=DPI)
    plt.close(fig)


def _ref(text: str) -> tuple[str, tuple[float, float]]:
    name, _, values = text.partition("=")
    lift, _, energy = values.partition(",")
    try:
        return name, (float(lift), float(energy))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--ref {text!r} is not valid; valid: NAME=LIFT_M,ENERGY_J") from None


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m vllsa_gym.agents.curves RUN ... --out PNG``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="run folders or names")
    parser.add_argument("--out", required=True, help="PNG to write")
    parser.add_argument("--ref", action="append", type=_ref, default=[], help="NAME=LIFT_M,ENERGY_J reference lines")
    parser.add_argument("--seeds", action="store_true", help="one mean curve and spread band per seed group")
    args = parser.parse_args(argv)
    try:
        runs = [rf.resolve_run(r) for r in args.runs]
    except rf.AgentFileError as err:
        parser.exit(2, f"{parser.prog}: {err}\n")
    if args.seeds:
        from vllsa_gym.agents.seeds import group_key

        groups: dict[str, list[Path]] = {}
        for run in runs:
            groups.setdefault(group_key(run), []).append(run)
        path = plot_seed_groups(groups, Path(args.out), dict(args.ref))
    else:
        path = plot_runs(runs, Path(args.out), dict(args.ref))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
