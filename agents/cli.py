"""The ``vllsa train``, ``vllsa eval`` and ``vllsa export`` subcommands (argument parsing only at import)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vllsa_gym.extras import missing_extra_message


def add_parsers(subparsers) -> None:
    """Register ``train``, ``eval`` and ``export`` on the ``vllsa`` parser."""
    p = subparsers.add_parser("train", help="train an SB3 agent (PPO, DQN, SAC) on a leg env",
                              description="Hyper-parameters from agents/hyperparams/ALGO.yml (rl-baselines3-zoo "
                                          "layout); writes RUNS/RUN/ (checkpoints, eval_log.jsonl, tb/, model, card).")
    p.add_argument("--env", required=True, metavar="ID", help="env id, e.g. vllsa_gym/InPlaceHop-v0")
    p.add_argument("--algo", required=True, metavar="ALGO", help="ppo, dqn (discrete modes) or sac (box modes)")
    p.add_argument("--action-mode", metavar="M", help="binary, levels, continuous, stiffness+vmc, "
                                                      "stiffness (the monopod) "
                                                      "(default: binary for ppo/dqn, continuous for sac)")
    p.add_argument("--timesteps", type=int, metavar="N", help="total timesteps (default: the file's n_timesteps)")
    p.add_argument("--n-envs", type=int, metavar="K",
                   help="parallel envs (default: one per core on the leg envs, the file's n_envs on the monopod)")
    p.add_argument("--vec-env", default="auto", choices=("auto", "native", "dummy", "subproc"),
                   help="how the envs are stepped: auto (default): K > 1 leg envs in one NativeVecEnv (the C "
                        "kernel's batch call on every core), one env in a DummyVecEnv, other envs in a "
                        "SubprocVecEnv")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the model and the envs (default: 0)")
    p.add_argument("--name", metavar="RUN", help="run name (default: ALGO-ENV-MODE-sSEED)")
    p.add_argument("--resume", action="store_true", help="continue RUN from its newest checkpoint")
    p.add_argument("--env-kwarg", action="append", metavar="NAME=VALUE",
                   help="extra gym.make keyword argument, e.g. energy_weight=0.005 (repeatable)")
    p.add_argument("--eval-freq", type=int, metavar="N", help="timesteps between evaluations (default: 1/20 of the run)")
    p.add_argument("--eval-episodes", type=int, default=5, metavar="N", help="episodes per evaluation (default: 5)")
    p.add_argument("--checkpoint-freq", type=int, metavar="N", help="timesteps between checkpoints (default: 1/10)")
    p.add_argument("--runs-dir", default="runs", metavar="DIR", help="folder of the runs (default: %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--export", action="store_true",
                   help="after training, export the run (policy.npz/json/onnx) and check it on the robot path; "
                        "both recorded in the card")
    group = p.add_argument_group("seeds, sweeps and Ray", "one run per (sweep point, seed), named "
                                 "RUN[-POINT]-sSEED (RUN: --name, else ALGO-ENV-MODE); a rerun skips finished "
                                 "runs and resumes interrupted ones; RUNS/RUN-seeds/ gets the summary "
                                 "(mean ± sd over seeds) and the learning curves with their spread")
    group.add_argument("--seeds", type=int, nargs="+", metavar="S", help="seeds, e.g. --seeds 0 1 2")
    group.add_argument("--sweep", action="append", metavar="NAME=V1,V2",
                       help="hyper-parameter values to try, e.g. learning_rate=3e-4,1e-3 (repeatable: every "
                            "combination); one value: a plain override")
    group.add_argument("--ray", metavar="ADDRESS",
                       help="run the trainings as Ray tasks in parallel: 'local' starts a Ray here with --workers "
                            "CPUs; 'auto', HOST:PORT or ray://HOST:PORT joins a running one (its nodes must see "
                            "--runs-dir); without it the runs go one after another")
    group.add_argument("--workers", type=int, metavar="W", help="CPUs of --ray local (default: every core)")
    p.set_defaults(func=_cmd_train)

    p = subparsers.add_parser("eval", help="the bench's metrics (lift, peak power, energy) for one trained run")
    p.add_argument("run", metavar="RUN", help="a run folder, a name under runs/, or a zoo agent's name")
    p.add_argument("--episodes", type=int, default=5, help="episodes (seeds 0..N-1, as the bench; default: 5)")
    p.add_argument("--baseline", action="append", metavar="NAME", help="also these baselines (repeatable, e.g. VS)")
    p.add_argument("--out", metavar="DIR", help="folder for episodes.jsonl (default: RUN/eval)")
    p.add_argument("--json", metavar="PATH", help="also write the summary as JSON")
    p.add_argument("--pickles", action="store_true",
                   help="run the agent from model.zip + vecnormalize.pkl with SB3 (pickles: only files you trust) "
                        "instead of its pickle-free export (`vllsa export RUN`, the default)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_eval)

    p = subparsers.add_parser("export", help="export a run's policy as vllsa-mlp (npz + json, numpy-only runner)")
    p.add_argument("run", metavar="RUN", help="a run folder, a name under runs/, or a zoo agent's name")
    p.add_argument("--out", metavar="STEM", help="output stem (default: RUN/policy -> policy.npz + policy.json)")
    p.add_argument("--onnx", action="store_true", help="also write STEM.onnx (normalisation inside the graph)")
    p.add_argument("--check-episodes", type=int, default=3,
                   help="episodes whose observations check exported == SB3 actions (default: 3)")
    p.add_argument("--no-robot-check", action="store_true",
                   help="skip the robot-path check (the export run over CAN against the sim-leg, compared with "
                        "the env; recorded in the card as robot_path)")
    p.add_argument("--rl-zoo", metavar="FOLDER",
                   help="instead, copy the SB3 model into rl-zoo3's layout under FOLDER (for rl_zoo3.enjoy -f FOLDER)")
    p.set_defaults(func=_cmd_export)


def _fail(command: str, err: Exception) -> SystemExit:
    """The one-line exit of ``vllsa COMMAND`` for ``err``; a missing optional dependency names its extra."""
    hint = missing_extra_message(err) if isinstance(err, ModuleNotFoundError) else None
    return SystemExit(f"vllsa {command}: {hint or err}")


def _cmd_train(args: argparse.Namespace) -> int:
    from vllsa_gym.agents.config import AgentConfigError
    from vllsa_gym.agents.runs import AgentFileError
    from vllsa_gym.agents.seeds import parse_sweep
    from vllsa_gym.agents.train import TrainRequest, train
    from vllsa_gym.cli_kwargs import env_kwargs_for

    grouped = args.seeds is not None or args.ray is not None or (args.sweep and any("," in s for s in args.sweep))
    try:
        sweep = parse_sweep(args.sweep)
        overrides = {k: v[0] for k, v in sweep.items() if len(v) == 1}
        req = TrainRequest(env_id=args.env, algo=args.algo.lower(), action_mode=args.action_mode,
                           timesteps=args.timesteps, n_envs=args.n_envs, seed=args.seed, name=args.name,
                           resume=args.resume, env_kwargs=env_kwargs_for([args.env], args.env_kwarg),
                           eval_freq=args.eval_freq,
                           eval_episodes=args.eval_episodes, checkpoint_freq=args.checkpoint_freq,
                           runs_dir=Path(args.runs_dir), progress=not args.no_progress, hyperparams=overrides,
                           vec_env=args.vec_env,
                           export=args.export)
        if grouped:
            return _train_group(args, req, {k: v for k, v in sweep.items() if len(v) > 1})
        run = train(req)
    except (AgentConfigError, AgentFileError, ValueError, ImportError, ConnectionError) as err:
        raise _fail("train", err) from None
    except KeyboardInterrupt as err:
        print(f"\nvllsa train: {err}")
        return 130
    _print_card(run)
    return 0


def _print_card(run: Path) -> None:
    card = json.loads((run / "card.json").read_text())
    ev = card["evaluation"]
    print(f"{card['name']}: {card['timesteps']} timesteps in {card['wall_time_s']:.0f} s "
          f"({card['samples_per_s']:.0f} samples/s, {card['n_envs']} envs); eval return {ev['return_mean']:.4f} "
          f"± {ev['return_sd']:.4f}, lift {ev['lift_mean']:.3f} m, energy {ev['energy_mean']:.1f} J"
          + (f", CoT {ev['cot_mean']:.3f}" if "cot_mean" in ev else ""))
    if "robot_path" in card:
        print(robot_path_line(card["robot_path"]))
    print(f"wrote {run}")


def _train_group(args: argparse.Namespace, req, sweep: dict) -> int:
    """``--seeds`` / ``--sweep`` / ``--ray``: the group's runs (on Ray or one after another), then its summary."""
    from vllsa_gym.agents import seeds as sd

    if args.resume:
        raise ValueError("--resume is not needed with --seeds/--sweep/--ray: a rerun of the same command "
                         "skips finished runs and resumes interrupted ones")
    if args.workers is not None and args.ray is None:
        raise ValueError(f"--workers {args.workers} needs --ray local")
    requests = sd.plan_runs(req, args.seeds if args.seeds is not None else [args.seed], sweep)
    mapper, close = map, None
    if args.ray:
        from vllsa_gym.scale_out import ray_mapper

        mapper = ray_mapper(args.ray, args.workers)
        close = mapper.shutdown
    try:
        runs = sd.train_group(requests, mapper, progress=not args.no_progress)
    finally:
        if close is not None:
            close()
    for run in runs:
        _print_card(run)
    files = sd.write_group_summary(runs, sd.summary_dir(req))
    print(files[0].read_text())
    for path in files:
        print(f"wrote {path}")
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from vllsa_gym.agents.evaluate import eval_run
    from vllsa_gym.agents.runs import AgentFileError
    from vllsa_gym.baselines.bench import markdown

    if args.episodes < 1:
        raise SystemExit(f"vllsa eval: --episodes {args.episodes} is not valid; valid: an integer >= 1")
    try:
        summary = eval_run(args.run, args.episodes, args.baseline or [], Path(args.out) if args.out else None,
                           progress=not args.no_progress, pickles=args.pickles)
    except (AgentFileError, ValueError) as err:
        raise _fail("eval", err) from None
    print(markdown(summary))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(summary, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from vllsa_gym.agents.export import ExportError, export_and_check, export_run
    from vllsa_gym.agents.runs import AgentFileError

    if args.rl_zoo:
        from vllsa_gym.agents.rl_zoo import write_rl_zoo_layout

        try:
            target, command = write_rl_zoo_layout(args.run, args.rl_zoo)
        except AgentFileError as err:
            raise _fail("export", err) from None
        print(f"wrote {target}\nreplay it with: {command}")
        return 0
    export = export_run if args.no_robot_check else export_and_check
    try:
        report = export(args.run, Path(args.out) if args.out else None, onnx=args.onnx,
                        check_episodes=args.check_episodes)
    except (AgentFileError, ExportError) as err:
        raise _fail("export", err) from None
    for path in report["files"]:
        print(f"wrote {path}")
    check = report["check"]
    print(f"exported vs SB3 on {check['n_obs']} recorded observations: "
          + (f"{check['mismatches']} different actions" if check["discrete"]
             else f"max |Δaction| = {check['max_abs_diff']:.2e}")
          + f", max |Δ network output| = {check['max_abs_diff_raw']:.2e}")
    if "robot_path" in report:
        print(robot_path_line(report["robot_path"]))
    return 0


def robot_path_line(verdict: dict) -> str:
    """One line on the robot-path check (the card's ``robot_path`` entry)."""
    if not verdict["supported"]:
        return f"robot path: not checked ({verdict['reason']})"
    if verdict["passed"]:
        return (f"robot path: passed (same phases, ticks within {verdict['max_tick_error']}, lift "
                f"{verdict['bus_lift']:.4f} m on the bus against {verdict['env_lift']:.4f} m in the env)")
    return f"robot path: FAILED ({verdict['reason']})"
