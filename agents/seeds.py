"""``vllsa train --seeds 0 1 2 [--sweep NAME=V1,V2] [--ray local|ADDRESS]``: one training per seed and sweep point.

Every (sweep point, seed) is one ordinary run of :func:`vllsa_gym.agents.train.train`
with its own folder and card, named ``<base>[-<point>]-s<seed>``
(``base``: ``--name``, else ``<algo>-<env>-<mode>``; ``point``: e.g.
``learning_rate=0.001``).  The runs go through a ``mapper``
(:mod:`vllsa_gym.scale_out`): one after another in this process, or as
Ray tasks in parallel (``--ray local`` starts a Ray here with ``--workers``
CPUs; an address joins a running one, whose nodes must see the runs folder).

A rerun of the same command is a resume: a run with a card is skipped, a run
with a config (interrupted, or killed) continues from its newest checkpoint,
the rest start.  ``n_envs`` is fixed in the driver (default: one env per core
of this machine), so every seed of a group trains with the same number of envs.

When the runs are done, :func:`write_group_summary` writes
``<runs>/<base>-seeds/``: ``summary.md`` and ``summary.json`` (mean ± sd over the
seeds of the final evaluation: foot lift, energy, return; wall time and
samples/s) and ``learning_curves.png`` (mean and spread over the seeds).
"""

from __future__ import annotations

import ast
import itertools
import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from vllsa_gym.agents import runs as rf
from vllsa_gym.agents.config import AgentConfigError, DEFAULT_MODE, check_overrides, load_hyperparams

SUMMARY_SUFFIX = "-seeds"
"""The group's summary folder is ``<runs>/<base><SUMMARY_SUFFIX>/``."""
SUMMARY_KEYS = (("lift_mean", "foot lift [m]"), ("energy_mean", "energy [J]"), ("return_mean", "eval return [-]"))
"""(evaluation key, label) of the quantities summarised over the seeds."""
_NAME_UNSAFE = re.compile(r"[^A-Za-z0-9._=+-]")


def parse_sweep(items: list[str] | None) -> dict[str, list]:
    """``["learning_rate=3e-4,1e-3", ...]`` as ``{"learning_rate": [0.0003, 0.001]}`` (values as Python
    literals, else strings such as ``lin_3e-4``); AgentConfigError naming a malformed item."""
    sweep: dict[str, list] = {}
    for item in items or ():
        key, eq, values = item.partition("=")
        if not eq or not key or not values:
            raise AgentConfigError(f"--sweep {item!r} is not valid; valid: NAME=V1,V2,... e.g. learning_rate=3e-4,1e-3")
        if key in sweep:
            raise AgentConfigError(f"--sweep names {key!r} twice; valid: each hyper-parameter once")
        sweep[key] = [_literal(v) for v in _top_level_split(values)]
    return sweep


def _top_level_split(text: str) -> list[str]:
    """``text`` split at the commas outside brackets and quotes (``[64,64],[32]`` is two values)."""
    parts, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    return parts + [text[start:]]


def _literal(text: str):
    try:
        return ast.literal_eval(text.strip())
    except (ValueError, SyntaxError):
        return text.strip()


def sweep_points(sweep: dict[str, list]) -> list[dict]:
    """Every combination of the sweep's values (one empty point without a sweep)."""
    keys = list(sweep)
    return [dict(zip(keys, values)) for values in itertools.product(*(sweep[k] for k in keys))]


def point_label(point: dict) -> str:
    """A run-name fragment for a sweep point, e.g. ``learning_rate=0.001`` ("" for no point)."""
    return "-".join(_NAME_UNSAFE.sub("_", f"{k}={v!r}".replace("'", "")) for k, v in point.items())


def group_base(req) -> str:
    """The name every run of the group starts with: ``req.name``, else ``<algo>-<env>-<mode>``."""
    from vllsa_gym.agents.train import default_name

    if req.name:
        return req.name
    mode = req.action_mode or req.env_kwargs.get("action_mode") or DEFAULT_MODE.get(req.algo, "binary")
    return default_name(req.env_id, req.algo, mode, 0).rsplit("-s", 1)[0]


def plan_runs(req, seeds: list[int], sweep: dict[str, list] | None = None) -> list:
    """One TrainRequest per (sweep point, seed), ``n_envs`` resolved here; AgentConfigError for bad input."""
    from vllsa_gym.agents.config import check_algo, check_env
    from vllsa_gym.agents.train import default_n_envs

    check_env(req.env_id)
    check_algo(req.algo)
    if not seeds or len(set(seeds)) != len(seeds) or any(s < 0 for s in seeds):
        raise AgentConfigError(f"--seeds {seeds}; valid: distinct integers >= 0")
    points = sweep_points(sweep or {})
    for point in points:
        check_overrides(req.algo, point)
    n_envs = req.n_envs or default_n_envs(req.env_id, load_hyperparams(req.algo, req.env_id, req.hyperparams_dir).n_envs)
    base = group_base(req)
    return [replace(req, seed=int(seed), n_envs=n_envs, hyperparams={**req.hyperparams, **point},
                    name="-".join(part for part in (base, point_label(point), f"s{seed}") if part),
                    runs_dir=Path(req.runs_dir).resolve(), resume=False)
            for point in points for seed in seeds]


def run_state(req) -> str:
    """``done`` (the run has a card), ``resume`` (a config: started, not finished) or ``new``."""
    run = Path(req.runs_dir) / req.name
    if (run / rf.CARD).is_file():
        return "done"
    return "resume" if (run / rf.CONFIG).is_file() else "new"


def train_task(req) -> dict:
    """Train (or resume) one run of the group; top-level, so a Ray task can ship it.  Returns its card."""
    from vllsa_gym.agents.train import train

    run = train(replace(req, resume=run_state(req) == "resume"))
    return rf.read_json(run / rf.CARD)


def train_group(requests: list, mapper=map, progress: bool = True, log=print) -> list[Path]:
    """Run every request not yet done through ``mapper`` (builtin ``map``: one after another); return the
    run folders of all requests, in their order."""
    from tqdm import tqdm

    todo = []
    for req in requests:
        state = run_state(req)
        log(f"{req.name}: {'finished, skipped' if state == 'done' else 'resumed' if state == 'resume' else 'new'}")
        if state != "done":
            todo.append(replace(req, progress=progress and mapper is map))
    with tqdm(total=len(todo), disable=not progress or not todo, desc="runs", unit="run") as bar:
        for card in mapper(train_task, todo):
            bar.set_postfix_str(f"{card['name']}: lift {card['evaluation']['lift_mean']:.3f} m")
            bar.update()
    return [Path(r.runs_dir) / r.name for r in requests]


def group_key(run: Path) -> str:
    """The seed group of a run: its name without the ``-s<seed>`` suffix."""
    return re.sub(r"-s\d+$", "", run.name)


def summarize_seeds(runs: list[Path]) -> dict:
    """Per group (:func:`group_key`): the seeds, and mean / sd (ddof 1) over them of each
    :data:`SUMMARY_KEYS` of the final evaluation, of the wall time and of the samples/s."""
    groups: dict[str, list[dict]] = {}
    for run in runs:
        groups.setdefault(group_key(Path(run)), []).append(rf.read_json(Path(run) / rf.CARD))
    out = {}
    for name, cards in groups.items():
        row = {"seeds": [c["seed"] for c in cards], "runs": [c["name"] for c in cards],
               "n_envs": sorted({c["n_envs"] for c in cards}), "timesteps": [c["timesteps"] for c in cards],
               "hyperparam_overrides": cards[0].get("hyperparam_overrides", {})}
        checked = [c["robot_path"] for c in cards if c.get("robot_path", {}).get("supported")]
        row["robot_path"] = (f"{sum(bool(v['passed']) for v in checked)}/{len(checked)} passed" if checked
                             else "not checked")
        series = {key: [c["evaluation"][key] for c in cards] for key, _ in SUMMARY_KEYS}
        series["wall_time_s"] = [c["wall_time_s"] for c in cards]
        series["samples_per_s"] = [c["samples_per_s"] for c in cards]
        for key, values in series.items():
            values = np.asarray(values, dtype=float)
            row[key] = {"mean": float(values.mean()), "sd": float(values.std(ddof=1)) if len(values) > 1 else 0.0,
                        "values": values.tolist()}
        out[name] = row
    return out


def summary_markdown(summary: dict) -> str:
    """The summary as a Markdown table, a row per group (mean ± sd over its seeds)."""
    head = ["group", "seeds", *(label for _, label in SUMMARY_KEYS), "wall [s]", "samples/s", "n_envs", "robot path"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for name, row in summary.items():
        cells = [name, " ".join(map(str, row["seeds"]))]
        cells += [f"{row[key]['mean']:.4g} ± {row[key]['sd']:.2g}" for key, _ in SUMMARY_KEYS]
        cells += [f"{row['wall_time_s']['mean']:.0f}", f"{row['samples_per_s']['mean']:.0f}",
                  ",".join(map(str, row["n_envs"])), row["robot_path"]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_group_summary(runs: list[Path], out_dir: Path) -> list[Path]:
    """``summary.md``, ``summary.json`` and ``learning_curves.png`` of ``runs`` in ``out_dir``."""
    from vllsa_gym.agents.curves import plot_seed_groups

    summary = summarize_seeds(runs)
    out_dir.mkdir(parents=True, exist_ok=True)
    md = out_dir / "summary.md"
    md.write_text(f"# {out_dir.name}\n\nFinal evaluation, mean ± sd over seeds (sd with ddof 1).\n\n"
                  + summary_markdown(summary) + "\n\n![learning curves](learning_curves.png)\n")
    js = out_dir / "summary.json"
    js.write_text(json.dumps(summary, indent=1) + "\n")
    groups = {name: [Path(r) for r in runs if group_key(Path(r)) == name] for name in summary}
    png = plot_seed_groups(groups, out_dir / "learning_curves.png")
    return [md, js, png]


def summary_dir(req) -> Path:
    """``<runs>/<base>-seeds``: the summary folder of the group ``req`` asks for."""
    return Path(req.runs_dir) / f"{group_base(req)}{SUMMARY_SUFFIX}"


__all__ = ["parse_sweep", "plan_runs", "summarize_seeds", "train_group", "train_task", "write_group_summary"]
