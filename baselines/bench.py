"""``vllsa bench``: every baseline (and every trained agent) on the same seeds, per environment.

Per episode the per-tick trace of the env gives (SI units, powers electrical):

* ``lift``: the foot's highest point above the floor in the measured hop [m]
  (in-place: the hop; boom: the last hop, the one over the obstacle) — the
  paper's measure; tucking the leg raises it as much as jumping higher does;
* ``hip_rise``: how far the hip rises above its height at the jump command [m],
  the jump itself;
* ``peak_power``: the largest hip and knee motor power in each phase of the
  paper's figures: jump (EXTENSION), retraction (RETRACTION), landing
  (LANDING) and stance (STANCE) [W];
* ``static_power``: the hip and knee power of the held final stance once the
  slider is at its setting, over its last second at most [W] (the paper's "static
  power in stance");
* ``energy``: electrical energy of the hip, knee and stiffness motors [J], and
  the stiffness motor's share of the total; ``slider_travel``, how far the slider
  moved in the hops, before the final stance [m] (a VS schedule whose slider never
  moves there hops as a constant mode);
* boom only: ``cleared`` (passed the obstacle without touching it).

Episodes are appended to ``<out>/episodes.jsonl`` as they end, so an
interrupted run keeps what it did (``--resume`` continues it).  ``<out>/bench_run.json``
records the env keyword arguments the episodes ran with; a resume with other ones is
refused, so one folder never mixes two models.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from vllsa_gym.plotting import pyplot, save_figure

from vllsa_gym.phases import Phase

PHASE_GROUPS = {"jump": Phase.EXTENSION, "retraction": Phase.RETRACTION, "landing": Phase.LANDING,
                "stance": Phase.STANCE}
"""The four moments of the paper's power figures (Fig. 6i, 7d) and the phase each is measured in."""

MOTORS = ("hip", "knee", "slider")
QUICK_EPISODES = 2  # episodes per (env, policy) with --quick
DEFAULT_EPISODES = 5
MAX_STEPS = 10_000  # safety bound on policy steps per episode
RUN_FILE = "bench_run.json"
"""The file of ``<out>`` that records the env keyword arguments of its episodes."""


@dataclass
class EpisodeResult:
    """What one episode of one policy gave."""

    env_id: str
    policy: str
    seed: int
    lift: float
    hop_lifts: list[float]
    peak_power: dict[str, dict[str, float]]
    energy: dict[str, float]
    slider_share: float
    cleared: bool | None
    terminated: bool
    truncated: bool
    steps: int
    sim_error: str = ""
    hip_rise: float = math.nan
    collided: bool | None = None
    """Boom: the episode ended on the obstacle (None in place)."""
    arc_reached: float = math.nan
    """Boom: the hip's farthest arc from the start [m] (NaN in place)."""
    slider_travel: float = math.nan
    """How far the slider moved in the hops, max x − min x over the ticks before the final STANCE [m] (0: it
    never left its setting there)."""
    static_power: dict[str, float] = field(default_factory=lambda: {"hip": math.nan, "knee": math.nan})
    """Hip and knee power of the held final stance [W] (:func:`static_stance_power`; NaN without one)."""

    def key(self) -> tuple[str, str, int]:
        """Identity of the episode for resuming."""
        return (self.env_id, self.policy, self.seed)


@dataclass
class PolicySpec:
    """A policy to bench: a name, how to make it for an env, env kwargs and reset options."""

    name: str
    make_policy: object
    env_kwargs: dict = field(default_factory=dict)
    reset_options: dict = field(default_factory=dict)
    env_ids: tuple[str, ...] | None = None
    """Envs the policy is for (None: every env)."""


def episode_metrics(trace: dict[str, np.ndarray]) -> tuple[dict, dict]:
    """(peak power per phase group and motor [W], energy per motor [J]) from a per-tick trace."""
    phase = trace["phase"]
    peaks = {}
    for group, ph in PHASE_GROUPS.items():
        mask = phase == int(ph)
        peaks[group] = {m: float(trace[f"power_{m}"][mask].max()) if mask.any() else 0.0 for m in ("hip", "knee")}
    energy = {m: float(trace[f"energy_{m}"][-1]) for m in MOTORS}
    return peaks, energy


STATIC_WINDOW = 1.0
"""The longest span a stance's static power averages [s], its end: about one and a half swings of the settling
hip (docs/model.md, "How static the held stance is"), so a held stance longer than it is read settled."""


def static_stance_power(trace: dict[str, np.ndarray], tolerance: float,
                        window: float = STATIC_WINDOW) -> dict[str, float]:
    """The paper's static power in stance (Fig. 6i purple, Fig. 7d yellow bars) per joint motor [W]: the mean
    electrical power over the stance's last ticks with the slider at its commanded setting (|x − x_cmd| ≤
    ``tolerance`` [m]) in a row, i.e. after the stance's last stiffness change, so a VS leg's stance is read
    once its switch is over, and of those the last ``window`` [s] at most (the trace's ``t``), so a long hold
    is read once settled; NaN without a stance or with the slider still moving at its end."""
    stance = np.flatnonzero(trace["phase"] == int(Phase.STANCE))
    held = np.abs(trace["slider_x"][stance] - trace["slider_target"][stance]) <= tolerance
    if not held.size or not held[-1]:
        return {"hip": math.nan, "knee": math.nan}
    moving = np.flatnonzero(~held)
    ticks = stance[moving[-1] + 1 if moving.size else 0:]
    t = trace["t"][ticks]
    ticks = ticks[t > t[-1] - window - 1e-9]  # the last `window` s, both ends' ticks counted as in a 1 s hold
    return {m: float(trace[f"power_{m}"][ticks].mean()) for m in ("hip", "knee")}


def slider_travel_in_hops(trace: dict[str, np.ndarray]) -> float:
    """max x − min x of the slider [m] over the ticks before the final STANCE (every tick without one)."""
    stance = np.flatnonzero(trace["phase"] == int(Phase.STANCE))
    x = trace["slider_x"][:stance[0]] if stance.size else trace["slider_x"]
    return float(x.max() - x.min()) if x.size else 0.0


def run_episode(env, policy, env_id: str, name: str, seed: int, reset_options: dict) -> EpisodeResult:
    """Run one episode of ``policy`` in ``env`` (made with ``record_ticks=True``)."""
    obs, info = env.reset(seed=seed, options=reset_options or None)
    policy.reset()
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated) and steps < MAX_STEPS:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        steps += 1
    trace = env.unwrapped.rollout()
    peaks, energy = episode_metrics(trace)
    jumped = np.flatnonzero(trace["phase"] != int(Phase.INITIAL))
    start = int(jumped[0]) if jumped.size else len(trace["phase"]) - 1
    hip_rise = float(trace["hip_height"][start:].max() - trace["hip_height"][start])
    lifts = [float(v) for v in info["hop_lifts"]]
    total = sum(energy.values())
    boom = "obstacle_cleared" in info
    return EpisodeResult(
        env_id=env_id, policy=name, seed=seed, lift=lifts[-1] if lifts else 0.0, hop_lifts=lifts,
        peak_power=peaks, energy=energy, slider_share=energy["slider"] / total if total > 0 else 0.0,
        cleared=info.get("obstacle_cleared"), terminated=bool(terminated), truncated=bool(truncated), steps=steps,
        sim_error=info.get("sim_error", ""), hip_rise=hip_rise,
        collided=bool(info["collided"]) if boom else None,
        arc_reached=float(trace["arc"].max()) if boom else math.nan,
        slider_travel=slider_travel_in_hops(trace),
        static_power=static_stance_power(trace, env.unwrapped.loop.tolerance),
    )


def run_bench(env_ids, specs: list[PolicySpec], episodes: int, out_dir: Path, resume: bool = False,
              progress: bool = True, env_kwargs: dict | None = None, record_dir: Path | None = None,
              rerun_path: Path | None = None) -> list[EpisodeResult]:
    """Run every (env, policy, seed) not yet in ``out_dir/episodes.jsonl``; return all results.

    ``record_dir``: also write each episode's rollout record there (:func:`_keep_episode`);
    ``rerun_path``: also log each episode to this ``.rrd`` (one tab per episode).
    """
    import gymnasium as gym
    from tqdm import tqdm

    out_dir.mkdir(parents=True, exist_ok=True)
    log = out_dir / "episodes.jsonl"
    settings = _run_settings(env_kwargs or {})
    done = load_results(log) if resume and log.exists() else []
    if done:
        _check_same_settings(out_dir, settings)
    else:
        log.write_text("")
        (out_dir / RUN_FILE).write_text(json.dumps(settings, indent=1, sort_keys=True) + "\n")
    have = {r.key() for r in done}
    jobs = [(e, s, seed) for e in env_ids for s in specs if s.env_ids is None or e in s.env_ids
            for seed in range(episodes) if (e, s.name, seed) not in have]
    results = list(done)
    keep = record_dir is not None or rerun_path is not None
    viewer = _Viewer(rerun_path) if keep else None
    with log.open("a") as sink, tqdm(total=len(jobs), disable=not progress, desc="bench", unit="episode") as bar:
        for (env_id, spec), group in itertools.groupby(jobs, key=lambda job: job[:2]):
            kwargs = {**(env_kwargs or {}), **spec.env_kwargs}  # the policy's own kwargs win
            env = gym.make(env_id, record_ticks=True, **kwargs)
            if keep:
                from vllsa_gym.envs.rollout_record import enable_pose_trace

                enable_pose_trace(env)
            policy = spec.make_policy(env)
            for _, _, seed in group:
                result = run_episode(env, policy, env_id, spec.name, seed, spec.reset_options)
                if keep:
                    _keep_episode(env, env_id, spec, seed, kwargs, record_dir, viewer)
                sink.write(json.dumps(asdict(result)) + "\n")
                sink.flush()
                results.append(result)
                bar.set_postfix_str(f"{env_id.split('/')[-1]} {spec.name} lift={result.lift:.3f} m")
                bar.update()
            env.close()
    if viewer is not None:
        viewer.close()
    return results


def _run_settings(env_kwargs: dict) -> dict:
    """What :data:`RUN_FILE` records: the env keyword arguments (as JSON) and, for ``plant_params=``, the fit
    the plant runs (its values, and a file's SHA-256: a refitted file is another model)."""
    from vllsa_gym.envs.plant_params import plant_params_record

    settings = {"env_kwargs": json.loads(json.dumps(env_kwargs, sort_keys=True, default=repr))}
    if env_kwargs.get("plant_params") is not None:
        settings["plant_params"] = plant_params_record(env_kwargs["plant_params"])
    return settings


def _check_same_settings(out_dir: Path, settings: dict) -> None:
    """ValueError unless ``out_dir``'s episodes ran with ``settings`` (its :data:`RUN_FILE`)."""
    path = out_dir / RUN_FILE
    if not path.exists():
        raise ValueError(f"{out_dir} has episodes but no {RUN_FILE} naming the env keyword arguments they ran with; "
                         "valid: --resume of a folder this version of vllsa bench wrote, or a fresh --out")
    try:
        recorded = json.loads(path.read_text())
        kwargs = recorded["env_kwargs"]
    except (json.JSONDecodeError, KeyError, TypeError):
        raise ValueError(f"{path} is not a bench run record; valid: the file vllsa bench wrote, or a fresh --out") from None
    if kwargs != settings["env_kwargs"]:
        raise ValueError(f"--resume of {out_dir}: its episodes ran with env keyword arguments {kwargs}, this run "
                         f"asks for {settings['env_kwargs']}; valid: the same --env-kwarg values, or a fresh --out")
    if recorded.get("plant_params") != settings.get("plant_params"):
        raise ValueError(f"--resume of {out_dir}: the plant_params fit has changed since its episodes ran (SHA-256 "
                         f"{(recorded.get('plant_params') or {}).get('sha256')} then, "
                         f"{(settings.get('plant_params') or {}).get('sha256')} now); valid: the same fit, or a fresh --out")


class _Viewer:
    """The ``--rerun`` file of a bench run (None path: nothing is logged)."""

    def __init__(self, path: Path | None):
        from vllsa_gym.envs import rerun_log

        self._log, self.logged = rerun_log, []
        self.stream = rerun_log.open_stream(save=path) if path is not None else None

    def add(self, record) -> None:
        """Log one episode's record under ``<env>/<policy>/seed<k>``."""
        if self.stream is not None:
            self.logged.append(self._log.log_record(self.stream, record, self._log.record_root(record)))

    def close(self) -> None:
        """Write the blueprint and flush the file."""
        if self.stream is not None:
            self._log.finish(self.stream, self.logged)
            self.stream.disconnect()


def _keep_episode(env, env_id: str, spec: PolicySpec, seed: int, env_kwargs: dict, record_dir: Path | None,
                  viewer: _Viewer) -> None:
    """Save the episode's rollout record as ``<record_dir>/<env>_<policy>_seed<k>.npz`` and log it."""
    from vllsa_gym.envs.rollout_record import record_from_env

    record = record_from_env(env, env_id=env_id, policy=spec.name, seed=seed, env_kwargs=env_kwargs,
                             reset_options=spec.reset_options)
    stem = env_id.split("/")[-1]
    if record_dir is not None:
        record.save(Path(record_dir) / f"{stem}_{spec.name}_seed{seed}")
    viewer.add(record)


def load_results(path: Path) -> list[EpisodeResult]:
    """Read an ``episodes.jsonl``; ValueError naming the line if it is corrupt."""
    results = []
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            results.append(EpisodeResult(**json.loads(line)))
        except (json.JSONDecodeError, TypeError) as err:
            raise ValueError(f"{path}:{n} is not a bench episode record ({err}); delete the file or drop --resume") from None
    return results


def summarize(results: list[EpisodeResult]) -> dict:
    """Mean (and sd of the lift) per env and policy, in the order the policies first appear."""
    table: dict[str, dict[str, dict]] = {}
    for env_id in dict.fromkeys(r.env_id for r in results):
        table[env_id] = {}
        for name in dict.fromkeys(r.policy for r in results if r.env_id == env_id):
            rs = [r for r in results if r.env_id == env_id and r.policy == name]
            lifts = np.array([r.lift for r in rs])
            row = {
                "episodes": len(rs),
                "lift_mean": float(lifts.mean()),
                "lift_sd": float(lifts.std(ddof=1)) if len(rs) > 1 else 0.0,
                "hip_rise_mean": float(np.mean([r.hip_rise for r in rs])),
                "peak_power": {g: {m: float(np.mean([r.peak_power[g][m] for r in rs])) for m in ("hip", "knee")}
                               for g in PHASE_GROUPS},
                "energy": {m: float(np.mean([r.energy[m] for r in rs])) for m in MOTORS},
                "slider_share": float(np.mean([r.slider_share for r in rs])),
                "slider_travel_mean": float(np.mean([r.slider_travel for r in rs])),
                "static_power": {m: float(np.mean([r.static_power[m] for r in rs])) for m in ("hip", "knee")},
                "sim_errors": sum(bool(r.sim_error) for r in rs),
            }
            if rs[0].cleared is not None:
                row["cleared"] = float(np.mean([bool(r.cleared) for r in rs]))
                row["collided"] = float(np.mean([bool(r.collided) for r in rs]))
                row["arc_reached_mean"] = float(np.mean([r.arc_reached for r in rs]))
                row["hops_mean"] = float(np.mean([len(r.hop_lifts) for r in rs]))
            table[env_id][name] = row
    return table


def markdown(summary: dict) -> str:
    """The summary as one Markdown table per env."""
    parts = []
    for env_id, rows in summary.items():
        boom = any("cleared" in r for r in rows.values())
        head = ["policy", "lift [m]", "hip rise [m]", *(f"knee peak {g} [W]" for g in PHASE_GROUPS),
                "knee static stance [W]", "hip peak jump [W]", "E hip [J]", "E knee [J]", "E slider [J]",
                "slider share"] + (["cleared"] if boom else [])
        lines = [f"### {env_id}", "", "| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
        for name, r in rows.items():
            cells = [name, f"{r['lift_mean']:.3f} ± {r['lift_sd']:.3f}", f"{r['hip_rise_mean']:.3f}",
                     *(f"{r['peak_power'][g]['knee']:.0f}" for g in PHASE_GROUPS),
                     f"{r['static_power']['knee']:.2f}", f"{r['peak_power']['jump']['hip']:.0f}",
                     *(f"{r['energy'][m]:.1f}" for m in MOTORS), f"{100 * r['slider_share']:.1f} %"]
            if boom:
                cells.append(f"{100 * r.get('cleared', 0.0):.0f} %")
            lines.append("| " + " | ".join(cells) + " |")
        parts.append("\n".join(lines))
    return "\n\n".join(parts)


def write_plots(summary: dict, out_dir: Path) -> list[Path]:
    """Fig. 6i-j / 7d-e style bars per env: knee peak power per phase, and energy per motor with the lift."""
    plt = pyplot()

    paths = []
    for env_id, rows in summary.items():
        names = list(rows)
        x = np.arange(len(names))
        stem = env_id.split("/")[-1]
        fig, ax = plt.subplots(figsize=(6, 3.5))
        width = 0.8 / len(PHASE_GROUPS)
        for k, group in enumerate(PHASE_GROUPS):
            ax.bar(x + (k - 1.5) * width, [rows[n]["peak_power"][group]["knee"] for n in names], width, label=group)
        ax.set(xticks=x, xticklabels=names, ylabel="knee motor peak power [W]", title=f"{stem}: peak knee power")
        ax.legend(fontsize=8)
        paths.append(save_figure(fig, out_dir / f"{stem}_peak_power.png"))

        fig, ax = plt.subplots(figsize=(6, 3.5))
        bottom = np.zeros(len(names))
        for m in MOTORS:
            values = np.array([rows[n]["energy"][m] for n in names])
            ax.bar(x, values, 0.6, bottom=bottom, label=f"{m} motor")
            bottom += values
        ax.set(xticks=x, xticklabels=names, ylabel="electrical energy [J]", title=f"{stem}: energy and lift")
        ax.legend(fontsize=8, loc="upper left")
        twin = ax.twinx()
        twin.plot(x, [rows[n]["lift_mean"] for n in names], "ko-", label="foot lift")
        twin.set_ylabel("foot lift [m]")
        paths.append(save_figure(fig, out_dir / f"{stem}_energy.png"))
    return paths


REFERENCE = "VS"
"""The paper's bang-bang schedule: an agent beats it only above and left of its point on the Pareto plot."""
BASELINE_NAMES = ("dMD", "cLS", "cHS", "VS", "random")
"""The baselines of the Pareto plot, each a point of its own (every other bench row is an agent)."""
_BASELINE_MARKERS = {"dMD": "s", "cLS": "v", "cHS": "^", "VS": "*", "random": "P"}
_SEED_SUFFIX = re.compile(r"-s\d+$")


def total_energy(row: dict) -> float:
    """Hip + knee + slider electrical energy of a summary row [J]."""
    return float(sum(row["energy"].values()))


def agent_groups(rows: dict) -> dict[str, list[str]]:
    """The agents among a summary's rows, grouped by name without the ``-s<seed>`` suffix (the seeds of one
    agent), in the order they first appear; the baselines (:data:`BASELINE_NAMES`) are left out."""
    groups: dict[str, list[str]] = {}
    for name in rows:
        if name not in BASELINE_NAMES:
            groups.setdefault(_SEED_SUFFIX.sub("", name), []).append(name)
    return groups


def pareto_verdicts(summary: dict) -> dict[str, dict[str, dict]]:
    """Per env and agent group: the mean over its seeds of the foot lift [m] and total energy [J], VS's, and
    whether the mean is above and left of VS (more lift for less energy).  Envs without VS are left out."""
    out: dict[str, dict[str, dict]] = {}
    for env_id, rows in summary.items():
        if REFERENCE not in rows:
            continue
        ref_lift, ref_energy = rows[REFERENCE]["lift_mean"], total_energy(rows[REFERENCE])
        out[env_id] = {}
        for group, names in agent_groups(rows).items():
            lift = float(np.mean([rows[n]["lift_mean"] for n in names]))
            energy = float(np.mean([total_energy(rows[n]) for n in names]))
            out[env_id][group] = {"seeds": len(names), "lift": lift, "energy": energy, "vs_lift": ref_lift,
                                  "vs_energy": ref_energy, "above_left_of_vs": lift > ref_lift and energy < ref_energy}
    return out


def pareto_markdown(verdicts: dict) -> str:
    """One line per env and agent: above and left of VS or not, with the numbers."""
    lines = []
    for env_id, groups in verdicts.items():
        for group, v in groups.items():
            where = "above and left of VS" if v["above_left_of_vs"] else "not above and left of VS"
            lines.append(f"- {env_id.split('/')[-1]}, {group} ({v['seeds']} seed{'s' if v['seeds'] != 1 else ''}): "
                         f"{where}: lift {v['lift']:.3f} m ({percent_change(v['lift'], v['vs_lift']):+.0f} %), "
                         f"energy {v['energy']:.1f} J ({percent_change(v['energy'], v['vs_energy']):+.0f} %) "
                         f"against VS's {v['vs_lift']:.3f} m, {v['vs_energy']:.1f} J")
    return "\n".join(lines)


@dataclass
class ParetoPoint:
    """One point of the Pareto plot."""

    label: str
    kind: str
    """``baseline``, ``seed`` (one seed of an agent) or ``mean`` (an agent's mean over its seeds)."""
    group: str
    """The baseline's name, or the agent's (without ``-s<seed>``)."""
    energy: float
    """Total electrical energy [J]."""
    lift: float
    """Foot lift [m] (on the boom: of the last hop)."""


def pareto_points(rows: dict) -> list[ParetoPoint]:
    """The points of one env's Pareto plot: each baseline, each agent seed, each agent's mean over its seeds."""
    points = [ParetoPoint(n, "baseline", n, total_energy(rows[n]), rows[n]["lift_mean"])
              for n in BASELINE_NAMES if n in rows]
    for group, names in agent_groups(rows).items():
        seeds = [ParetoPoint(n, "seed", group, total_energy(rows[n]), rows[n]["lift_mean"]) for n in names]
        points += seeds + [ParetoPoint(f"{group} ({len(names)} seed{'s' if len(names) != 1 else ''})", "mean",
                                       group, float(np.mean([p.energy for p in seeds])),
                                       float(np.mean([p.lift for p in seeds])))]
    return points


def write_pareto(summary: dict, out_dir: Path) -> list[Path]:
    """Per env ``<env>_pareto.png``: foot lift against total energy (:func:`pareto_points`): a point per
    baseline and per agent seed (the seeds of one agent in one colour, their mean as a large cross), and
    dashed lines through VS (an agent beats VS only in the upper-left quadrant).

    On the boom the lift is that of the last hop, the one meant to go over the obstacle: the bench's boom
    episodes have one obstacle height, so "highest obstacle cleared" would be that height or nothing for
    each point; an agent clearing it in some episodes has its cleared share in the legend.
    """
    plt = pyplot()
    paths = []
    for env_id, rows in summary.items():
        stem = env_id.split("/")[-1]
        fig, ax = plt.subplots(figsize=(6.4, 4.6))
        colors = {g: f"C{k % 10}" for k, g in enumerate(agent_groups(rows))}
        for p in pareto_points(rows):
            if p.kind == "baseline":
                ref = p.label == REFERENCE
                ax.plot(p.energy, p.lift, _BASELINE_MARKERS[p.label], color="black" if ref else "0.45",
                        ms=12 if ref else 8, label=p.label, ls="none")
                ax.annotate(p.label, (p.energy, p.lift), textcoords="offset points", xytext=(6, 4), fontsize=8)
                if ref:
                    ax.axvline(p.energy, color="black", lw=0.6, ls="--")
                    ax.axhline(p.lift, color="black", lw=0.6, ls="--")
            elif p.kind == "seed":
                ax.plot(p.energy, p.lift, "o", color=colors[p.group], ms=6, alpha=0.7, ls="none")
            else:
                names = agent_groups(rows)[p.group]
                cleared = float(np.mean([rows[n].get("cleared", 0.0) for n in names]))
                ax.plot(p.energy, p.lift, "X", color=colors[p.group], ms=13, mec="black", mew=0.8, ls="none",
                        label=p.label + (f", cleared {100 * cleared:.0f} %" if cleared else ""))
        boom = any("cleared" in r for r in rows.values())
        ax.set(xlabel="total electrical energy, hip + knee + slider [J]",
               ylabel="foot lift of the last hop [m]" if boom else "foot lift [m]",
               title=f"{stem}: lift against energy (better: up and left of VS)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        paths.append(save_figure(fig, out_dir / f"{stem}_pareto.png"))
    return paths


def percent_change(new: float, reference: float) -> float:
    """100·(new/reference − 1), NaN when the reference is 0."""
    return 100.0 * (new / reference - 1.0) if reference else math.nan
