"""The ``vllsa bench`` and ``vllsa reproduce`` subcommands (argument parsing only at import)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

DEFAULT_ENVS = ("vllsa_gym/InPlaceHop-v0", "vllsa_gym/BoomHop-v0")


def add_parsers(subparsers) -> None:
    """Register ``bench`` and ``reproduce`` on the ``vllsa`` parser."""
    p = subparsers.add_parser("bench", help="every baseline (and agent) on the same seeds: tables, JSON, plots")
    _common(p)
    p.add_argument("--policy", action="append", metavar="NAME",
                   help="only these baselines or zoo agents (repeatable; default: dMD, cLS, cHS, VS, random and the zoo)")
    p.add_argument("--quick", action="store_true", help="a smoke run: few episodes (under a minute)")
    p.add_argument("--json", metavar="PATH", help="also write the summary and every episode as JSON")
    p.add_argument("--agent", action="append", metavar="PATH",
                   help="also this trained agent (a run folder or name; repeatable); agents/zoo/*/ are included")
    p.add_argument("--no-zoo", action="store_true", help="leave out the agents shipped in agents/zoo/")
    p.add_argument("--pickles", action="store_true",
                   help="run agents from model.zip + vecnormalize.pkl with SB3 (pickles: only files you trust) "
                        "instead of their pickle-free export (policy.npz + policy.json, the default)")
    p.add_argument("--record", metavar="DIR", help="also write each episode's rollout record (.npz) to DIR")
    p.add_argument("--rerun", metavar="PATH", help="also log every episode to the rerun recording PATH (.rrd)")
    p.set_defaults(func=_cmd_bench)

    p = subparsers.add_parser("reproduce", help="run the bench and write docs/reproduction.md (paper vs simulation)")
    _common(p)
    p.add_argument("--report", metavar="PATH", help="where to write the report (default: OUT/reproduction.md)")
    p.add_argument("--json", metavar="PATH", help="also write the claims, the sensitivity and the summary as JSON")
    p.set_defaults(func=_cmd_reproduce)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", action="append", metavar="ID", help=f"env ids (repeatable; default: {', '.join(DEFAULT_ENVS)})")
    p.add_argument("--episodes", type=int, default=None, help="episodes per env and policy (default: 5, --quick: 2)")
    p.add_argument("--out", default="out/bench", help="folder for episodes.jsonl and the plots (default: %(default)s)")
    p.add_argument("--resume", action="store_true", help="continue the episodes already in OUT/episodes.jsonl")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--env-kwarg", action="append", metavar="NAME=VALUE",
                   help="keyword argument for every env (VALUE a Python literal; repeatable), e.g. "
                        "knee_range=(0.8727,2.4435); --resume refuses values other than the folder's")


def _specs(names, agents=(), zoo=False, pickles=False):
    """Baselines (``names``, default all), then the zoo's agents (when ``zoo``) and the ``agents`` paths.

    A name in ``names`` may also be a zoo agent's; with ``names`` given, only the named zoo agents come.
    Agents run from their export, or through SB3 with ``pickles``.
    """
    from vllsa_gym.agents.evaluate import agent_spec, zoo_specs
    from vllsa_gym.baselines.bench import PolicySpec
    from vllsa_gym.baselines.modes import BASELINES, get_baseline

    shipped = zoo_specs(pickles=pickles) if zoo else []
    shipped_names = {s.name for s in shipped}
    chosen = [get_baseline(n) for n in names if n not in shipped_names] if names else list(BASELINES.values())
    specs = [PolicySpec(b.name, b.make_policy, b.env_kwargs, b.reset_options) for b in chosen]
    specs += [s for s in shipped if not names or s.name in names]
    specs += [agent_spec(a, pickles) for a in agents]
    return specs


def _check_envs(env_ids):
    from vllsa_gym.registration import LEG_ENV_IDS

    unknown = [e for e in env_ids if e not in LEG_ENV_IDS]
    if unknown:
        raise SystemExit(f"vllsa bench: unknown env id(s) {unknown}; valid: {list(LEG_ENV_IDS)}")


def _run(args, episodes_default: int):
    from vllsa_gym.baselines.bench import run_bench, summarize
    from vllsa_gym.cli_kwargs import env_kwargs_for

    env_ids = tuple(args.env or DEFAULT_ENVS)
    _check_envs(env_ids)
    episodes = args.episodes if args.episodes is not None else episodes_default
    if episodes < 1:
        raise SystemExit(f"vllsa: --episodes {episodes} is not valid; valid: an integer >= 1")
    try:
        env_kwargs = env_kwargs_for(env_ids, args.env_kwarg)
        specs = _specs(getattr(args, "policy", None), getattr(args, "agent", None) or (),
                       zoo=hasattr(args, "no_zoo") and not args.no_zoo, pickles=getattr(args, "pickles", False))
    except ValueError as err:
        raise SystemExit(f"vllsa bench: {err}") from None
    out = Path(args.out)
    try:
        results = run_bench(env_ids, specs, episodes, out, resume=args.resume, progress=not args.no_progress,
                            env_kwargs=env_kwargs, record_dir=_path(args, "record"),
                            rerun_path=_path(args, "rerun"))
    except ValueError as err:
        raise SystemExit(f"vllsa: {err}") from None
    return results, summarize(results), out, episodes


def _path(args, name: str) -> Path | None:
    """``args.<name>`` as a Path, None when the flag is absent (or not defined for the subcommand)."""
    value = getattr(args, name, None)
    return Path(value) if value else None


def _cmd_bench(args) -> int:
    from dataclasses import asdict

    from vllsa_gym.baselines.bench import (
        DEFAULT_EPISODES,
        QUICK_EPISODES,
        markdown,
        pareto_markdown,
        pareto_verdicts,
        write_pareto,
        write_plots,
    )

    results, summary, out, _ = _run(args, QUICK_EPISODES if args.quick else DEFAULT_EPISODES)
    print(markdown(summary))
    verdicts = pareto_verdicts(summary)
    lines = pareto_markdown(verdicts)
    if lines:
        print("\nAgents against VS (mean over each agent's seeds; better: more lift for less energy):\n\n" + lines)
    pngs = write_pareto(summary, out)
    pareto = out / "pareto.md"
    pareto.write_text("# Agents against VS\n\n" + (lines or "(no agent, or no VS, in this bench)") + "\n\n"
                      + "".join(f"![{p.stem}]({p.name})\n" for p in pngs))
    for path in write_plots(summary, out) + pngs + [pareto]:
        print(f"wrote {path}")
    if args.json:
        target = Path(args.json)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(json.dumps({"summary": summary, "pareto": verdicts,
                                      "episodes": [asdict(r) for r in results]}, indent=1) + "\n")
        print(f"wrote {target}")
    return 0


def _cmd_reproduce(args) -> int:
    from vllsa_gym.baselines.bench import DEFAULT_EPISODES, markdown, write_plots
    from vllsa_gym.baselines.reproduction import reproduce

    args.policy = ["dMD", "cLS", "cHS", "VS"]
    root, extra, runs = Path(args.out), list(args.env_kwarg or ()), {}

    envs = args.env

    def run(env_kwargs: dict, name: str, env_ids=None) -> dict:  # the default model in OUT, a variant in OUT/<name>
        args.out = str(root if name == "default" else root / name)
        args.env_kwarg = extra + [f"{k}={v!r}" for k, v in env_kwargs.items()]
        args.env = list(env_ids) if env_ids else envs
        runs[name] = _run(args, DEFAULT_EPISODES)
        return runs[name][1]

    command = "vllsa reproduce" + (f" --episodes {args.episodes}" if args.episodes else "")
    command += "".join(f" --env-kwarg '{item}'" for item in extra)
    text, data = reproduce(run, args.episodes or DEFAULT_EPISODES, command)
    text += "\n## Bench tables (default model)\n\n" + markdown(runs["default"][1]) + "\n"
    target = Path(args.report) if args.report else root / "reproduction.md"
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(text)
    write_plots(runs["default"][1], root)
    print(text)
    print(f"wrote {target}")
    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(data, indent=1, default=float) + "\n")
        print(f"wrote {path}")
    return 0
