"""``vllsa train``: an SB3 agent on a leg env, with checkpoints, evaluations, TensorBoard and a card.

The hyper-parameters come from ``agents/hyperparams/<algo>.yml``
(:mod:`vllsa_gym.agents.config`); the run's files are described in
:mod:`vllsa_gym.agents.runs`.  ``resume=True`` continues an interrupted run
from its newest checkpoint (model, VecNormalize statistics and, for DQN/SAC,
the replay buffer), counting the timesteps already done.
"""

from __future__ import annotations

import datetime
import functools
import json
import os
import platform
import signal
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from vllsa_gym.agents import runs as rf
from vllsa_gym.agents.config import (
    DEFAULT_MODE,
    HYPERPARAMS_DIR,
    AgentConfigError,
    algo_class,
    check_algo,
    check_env,
    check_pairing,
    load_hyperparams,
)

DEFAULT_EVAL_EPISODES = 5
EVALS_PER_RUN = 20
"""Default evaluation frequency: this many evaluations over the run."""
CHECKPOINTS_PER_RUN = 10
"""Default checkpoint frequency: this many checkpoints over the run."""
TORCH_THREADS = 1
"""Small MLPs on a shared machine: one thread trains fastest and leaves the other cores to the envs."""
OFF_POLICY = ("dqn", "sac")
"""Algorithms with a replay buffer (checkpointed too)."""
DEFAULT_DEVICE = "cpu"
DEFAULT_GAMMA = 0.99
"""SB3's discount when the hyper-parameters name none (VecNormalize's reward normalisation uses it)."""
CURVE_FILE = "learning_curve.png"
"""The run's learning curve (from eval_log.jsonl), written at the end."""


@dataclass
class TrainRequest:
    """What ``vllsa train`` was asked; None means: from the hyper-parameter file (or the resumed run)."""

    env_id: str
    algo: str
    action_mode: str | None = None
    timesteps: int | None = None
    n_envs: int | None = None
    seed: int = 0
    name: str | None = None
    resume: bool = False
    env_kwargs: dict = field(default_factory=dict)
    eval_freq: int | None = None
    eval_episodes: int = DEFAULT_EVAL_EPISODES
    checkpoint_freq: int | None = None
    runs_dir: Path = rf.RUNS_DIR
    hyperparams_dir: Path = HYPERPARAMS_DIR
    progress: bool = True
    vec_env: str = "auto"
    """``auto``, ``native``, ``dummy`` or ``subproc`` (:func:`vec_env_kind`)."""
    hyperparams: dict = field(default_factory=dict)
    """Hyper-parameters that replace the file's (a point of a sweep), e.g. ``{"learning_rate": 1e-3}``."""
    export: bool = False
    """After training: ``vllsa export`` the run (npz + json + ONNX) and check it on the robot path
    (:mod:`vllsa_gym.agents.robot_check`), both recorded in the card."""


def make_env(env_id: str, env_kwargs: dict):
    """``gym.make(env_id, **env_kwargs)`` (picklable for SubprocVecEnv; importing vllsa_gym registered the ids)."""
    import gymnasium as gym

    return gym.make(env_id, **env_kwargs)


def default_n_envs(env_id: str, hp_n_envs: int) -> int:
    """Envs when ``--n-envs`` is not given: one per core on a leg env (its native vector env steps them on
    every core in one C call), the hyper-parameter file's ``n_envs`` on the others."""
    from vllsa_gym.agents.native_vec_env import has_native_vector_env

    return max(os.cpu_count() or 1, 1) if has_native_vector_env(env_id) else int(hp_n_envs)


def default_name(env_id: str, algo: str, action_mode: str, seed: int) -> str:
    """``<algo>-<env>-<mode>-s<seed>``, e.g. ``ppo-InPlaceHop-v0-binary-s0``."""
    return f"{algo}-{env_id.split('/')[-1]}-{action_mode.replace('+', '_')}-s{seed}"


def git_commit() -> dict:
    """The commit of the source tree and whether it had local changes (None outside git)."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain"], cwd=here, capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return {"git_commit": None, "git_dirty": None}
    return {"git_commit": commit.stdout.strip(), "git_dirty": bool(dirty.stdout.strip())}


def _plan(req: TrainRequest) -> dict:
    """The run's config: checked inputs, merged with the resumed run's config when resuming."""
    check_env(req.env_id)
    check_algo(req.algo)
    env_kwargs = dict(req.env_kwargs)
    if req.action_mode is not None:
        env_kwargs["action_mode"] = req.action_mode
    env_kwargs.setdefault("action_mode", DEFAULT_MODE[req.algo])
    check_pairing(req.algo, env_kwargs["action_mode"])
    hp = load_hyperparams(req.algo, req.env_id, req.hyperparams_dir, req.hyperparams)
    name = req.name or default_name(req.env_id, req.algo, env_kwargs["action_mode"], req.seed)
    run = Path(req.runs_dir) / name
    if req.resume:
        if not (run / rf.CONFIG).is_file():
            raise AgentConfigError(f"--resume: run {run} has no {rf.CONFIG}; start it without --resume")
        config = rf.read_json(run / rf.CONFIG)
        config.setdefault("hyperparam_overrides", {})  # runs from before sweeps
        config.pop("run_dir", None)  # runs from before the config named no folder: the folder resumed is `run`
        asks = (("env_id", req.env_id), ("algo", req.algo), ("env_kwargs", env_kwargs),
                ("hyperparam_overrides", dict(req.hyperparams)), ("hyperparams", hp.raw),
                ("plant_params", _plant_params_entry(env_kwargs).get("plant_params")))  # the fit file unchanged
        for key, asked in asks:
            if config.get(key) != asked:
                raise AgentConfigError(f"--resume: run {run} has {key}={config.get(key)!r}, this command asks "
                                       f"{asked!r}; valid: the same values, or a new --name")
        if req.timesteps is not None:
            config["timesteps"] = int(req.timesteps)
        return config
    if (run / rf.CONFIG).exists():
        raise AgentConfigError(f"run {run} exists already; valid: --resume to continue it, or another --name")
    if req.export:  # said before the training, not after it
        from vllsa_gym.agents.export import unexportable_reason

        reason = unexportable_reason(req.algo, bool(hp.algo_kwargs.get("use_sde")),
                                     bool(hp.policy_kwargs.get("squash_output")))
        if reason:
            raise AgentConfigError(f"--export: {reason}; or train without --export")
    timesteps = int(req.timesteps if req.timesteps is not None else hp.n_timesteps)
    n_envs = int(req.n_envs if req.n_envs is not None else default_n_envs(req.env_id, hp.n_envs))
    for label, value in (("--timesteps", timesteps), ("--n-envs", n_envs)):
        if value < 1:
            raise AgentConfigError(f"{label} {value} is not valid; valid: an integer >= 1")
    return {
        "name": name, "env_id": req.env_id, "env_kwargs": env_kwargs, "algo": req.algo,
        "seed": int(req.seed), "timesteps": timesteps, "n_envs": n_envs, "hyperparams": hp.raw,
        "hyperparam_overrides": dict(req.hyperparams),
        "vec_env": vec_env_kind(req.env_id, n_envs, req.vec_env),
        "hyperparams_file": hyperparams_label(Path(req.hyperparams_dir) / f"{req.algo}.yml"),
        "eval_freq": int(req.eval_freq or max(timesteps // EVALS_PER_RUN, 1)),
        "eval_episodes": int(req.eval_episodes),
        "checkpoint_freq": int(req.checkpoint_freq or max(timesteps // CHECKPOINTS_PER_RUN, 1)),
        "segments": [],
        **_plant_params_entry(env_kwargs),
    }


def _plant_params_entry(env_kwargs: dict) -> dict:
    """``{"plant_params": ...}``, the fit the env's plant runs (its values, file and SHA-256 when it is a
    file: :func:`~vllsa_gym.envs.plant_params.plant_params_record`) as it was when the run started, or {}
    for the default plant."""
    from vllsa_gym.envs.plant_params import plant_params_record

    record = plant_params_record(env_kwargs.get("plant_params"))
    return {} if record is None else {"plant_params": record}


VEC_ENVS = ("auto", "native", "dummy", "subproc")
"""``--vec-env`` choices; ``auto`` is :func:`vec_env_kind`'s choice."""


def vec_env_kind(env_id: str, n_envs: int, asked: str = "auto") -> str:
    """The VecEnv the training envs run in: ``asked``, or for ``auto`` the native vector env for several leg
    envs, SB3's DummyVecEnv for one env (a single env's own C tick is faster than a vector env of one,
    docs/performance.md), SubprocVecEnv for several envs of another kind."""
    from vllsa_gym.agents.native_vec_env import has_native_vector_env

    if asked not in VEC_ENVS:
        raise AgentConfigError(f"--vec-env {asked!r} is not valid; valid: {list(VEC_ENVS)}")
    if asked == "native" and not has_native_vector_env(env_id):
        raise AgentConfigError(f"--vec-env native: {env_id} has no native vector env; valid: dummy, subproc, auto")
    if asked != "auto":
        return asked
    if n_envs == 1:
        return "dummy"
    return "native" if has_native_vector_env(env_id) else "subproc"


def _vec_env(config: dict, seed: int):
    """The training envs (:func:`vec_env_kind`): the native vector env
    (:class:`~vllsa_gym.agents.native_vec_env.NativeVecEnv`, one process, the ticks of all envs in one C
    call on every core), SB3's DummyVecEnv or SubprocVecEnv.  Env i is seeded ``seed + i`` in each."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    from vllsa_gym.agents.native_vec_env import NativeVecEnv

    kind = config.get("vec_env", vec_env_kind(config["env_id"], config["n_envs"]))
    if kind == "native":
        venv = VecMonitor(NativeVecEnv(config["env_id"], config["n_envs"], config["env_kwargs"]))
        venv.seed(seed)
        return venv
    factory = functools.partial(make_env, config["env_id"], config["env_kwargs"])
    cls = SubprocVecEnv if kind == "subproc" else DummyVecEnv
    return make_vec_env(factory, n_envs=config["n_envs"], seed=seed, vec_env_cls=cls)


def hyperparams_label(path: Path) -> str:
    """How a run's config names its hyper-parameter file: the shipped files as ``agents/hyperparams/<algo>.yml``
    (the same on every machine and install), another file by the path it was given."""
    try:
        return (Path("agents") / HYPERPARAMS_DIR.name / path.resolve().relative_to(HYPERPARAMS_DIR.resolve())).as_posix()
    except ValueError:
        return str(path)


def _build(config: dict, run: Path, point: rf.ResumePoint | None, hyperparams_dir: Path):
    """(model, venv) new, or restored from a saved state."""
    from stable_baselines3.common.vec_env import VecNormalize

    hp = load_hyperparams(config["algo"], config["env_id"], hyperparams_dir, config.get("hyperparam_overrides"))
    venv = _vec_env(config, config["seed"] + (point.steps if point else 0))
    tb = str(run / rf.TENSORBOARD)
    if point is None:
        if hp.normalize:
            venv = VecNormalize(venv, gamma=hp.algo_kwargs.get("gamma", DEFAULT_GAMMA), **hp.normalize)
        model = algo_class(config["algo"])(hp.policy, venv, seed=config["seed"], tensorboard_log=tb,
                                           policy_kwargs=hp.policy_kwargs, device=DEFAULT_DEVICE, verbose=0,
                                           **hp.algo_kwargs)
        return model, venv
    if hp.normalize:
        if not point.vecnormalize.is_file():
            raise rf.AgentFileError(f"--resume: {point.vecnormalize} is missing next to {point.model}")
        venv = VecNormalize.load(str(point.vecnormalize), venv)
    model = rf.load_model(config["algo"], point.model, env=venv, device=DEFAULT_DEVICE)
    model.tensorboard_log = tb
    if config["algo"] in OFF_POLICY and point.replay_buffer.is_file():
        model.load_replay_buffer(str(point.replay_buffer))
    return model, venv


def _trim_eval_log(path: Path, steps: int) -> int:
    """Drop evaluations newer than the resumed checkpoint; return the timesteps of the last one kept."""
    from vllsa_gym.agents.callbacks import read_eval_log

    kept = [e for e in read_eval_log(path) if e["timesteps"] <= steps]
    path.write_text("".join(json.dumps(e) + "\n" for e in kept))
    return kept[-1]["timesteps"] if kept else 0


def train(req: TrainRequest) -> Path:
    """Train (or resume) the run ``req`` asks for; return its folder.  Ctrl-C saves a checkpoint first."""
    import torch
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback

    from vllsa_gym.agents.callbacks import EvalLogCallback, TqdmCallback, read_eval_log

    config = _plan(req)
    run = Path(req.runs_dir) / config["name"]
    resume_from = rf.resume_point(run) if req.resume else None
    done = resume_from.steps if resume_from else 0
    torch.set_num_threads(TORCH_THREADS)
    # the run folder is written only once the envs and the model exist: a bad option leaves nothing behind
    model, venv = _build(config, run, resume_from, Path(req.hyperparams_dir))
    (run / rf.CHECKPOINTS).mkdir(parents=True, exist_ok=True)
    log = run / rf.EVAL_LOG
    if resume_from is None:
        log.write_text("")
    last_eval = _trim_eval_log(log, done) if resume_from else 0
    _write_json(run / rf.CONFIG, config)
    remaining = config["timesteps"] - done
    n_envs = config["n_envs"]
    evaluator = EvalLogCallback(functools.partial(make_env, config["env_id"], config["env_kwargs"]), log,
                                config["eval_freq"], config["eval_episodes"], last_eval)
    logged = read_eval_log(log)
    if logged and logged[-1]["timesteps"] == done:
        evaluator.last_result = logged[-1]
    callbacks = [CheckpointCallback(max(config["checkpoint_freq"] // n_envs, 1), str(run / rf.CHECKPOINTS),
                                    rf.CHECKPOINT_PREFIX, save_replay_buffer=config["algo"] in OFF_POLICY,
                                    save_vecnormalize=True),
                 evaluator]
    if req.progress:
        callbacks.append(TqdmCallback(config["timesteps"], done, desc=config["name"]))
    t0 = time.perf_counter()
    interrupted = False
    previous = _sigterm_as_interrupt()
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=CallbackList(callbacks), tb_log_name="run",
                        reset_num_timesteps=resume_from is None)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    wall = time.perf_counter() - t0
    steps_now = int(model.num_timesteps)
    config["segments"].append({"from": done, "to": steps_now, "wall_s": wall})
    _write_json(run / rf.CONFIG, config)
    if interrupted:
        _save_state(model, config["algo"], run / rf.CHECKPOINTS / f"{rf.CHECKPOINT_PREFIX}_{steps_now}_steps.zip",
                    rf.checkpoint_file(run, "vecnormalize", steps_now), rf.checkpoint_file(run, "replay_buffer", steps_now))
        venv.close()
        raise KeyboardInterrupt(f"interrupted at {steps_now} timesteps; continue with --resume")
    _save_state(model, config["algo"], run / rf.MODEL, run / rf.VECNORM, run / rf.REPLAY_BUFFER)
    evaluator.model = model
    if evaluator.last_result is None or evaluator.last_result["timesteps"] != steps_now:
        evaluator.evaluate()
    evaluator.close()
    venv.close()
    _write_json(run / rf.CARD, _card(config, steps_now, evaluator.last_result))
    from vllsa_gym.agents.curves import plot_runs

    plot_runs([run], run / CURVE_FILE)
    if req.export:
        from vllsa_gym.agents.export import export_and_check

        export_and_check(run)
    return run


def _save_state(model, algo: str, model_path: Path, stats_path: Path, buffer_path: Path) -> None:
    """The model, its VecNormalize statistics (if any) and, off-policy, its replay buffer.

    The model's file leaves out its TensorBoard folder (a path of this machine; a resume sets its own)."""
    model.save(str(model_path), exclude=["tensorboard_log"])
    if model.get_vec_normalize_env() is not None:
        model.get_vec_normalize_env().save(str(stats_path))
    if algo in OFF_POLICY:
        model.save_replay_buffer(str(buffer_path))


def _card(config: dict, steps: int, evaluation: dict) -> dict:
    """The model card of a finished run."""
    import stable_baselines3 as sb3
    import torch

    from vllsa_gym.agents.callbacks import EVAL_SEED_OFFSET

    trained = sum(s["to"] - s["from"] for s in config["segments"])
    wall_total = sum(s["wall_s"] for s in config["segments"])
    card = {k: config[k] for k in ("name", "env_id", "env_kwargs", "algo", "seed", "n_envs", "hyperparams")
            + (("plant_params",) if "plant_params" in config else ())}
    card.update({
        "hyperparam_overrides": config.get("hyperparam_overrides", {}), "vec_env": config.get("vec_env"),
        "timesteps": steps, "wall_time_s": wall_total,
        "samples_per_s": trained / wall_total if wall_total > 0 else None,
        "segments": config["segments"], "evaluation": evaluation, "eval_seed_offset": EVAL_SEED_OFFSET,
        **git_commit(), "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "versions": {"stable_baselines3": sb3.__version__, "torch": torch.__version__,
                     "python": platform.python_version()},
        "command": command_line(config),
    })
    return card


def _sigterm_as_interrupt():
    """Make SIGTERM (``kill PID``) end training like Ctrl-C, with a checkpoint; return the old handler."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def _raise(signum, frame):
        raise KeyboardInterrupt

    return signal.signal(signal.SIGTERM, _raise)


def command_line(config: dict) -> str:
    """The ``vllsa train`` command that reproduces the run."""
    kwargs = " ".join(f"--env-kwarg {k}={v!r}" for k, v in config["env_kwargs"].items() if k != "action_mode")
    return (f"vllsa train --env {config['env_id']} --algo {config['algo']} "
            f"--action-mode {config['env_kwargs']['action_mode']} --timesteps {config['timesteps']} "
            f"--n-envs {config['n_envs']} --vec-env {config.get('vec_env', 'auto')} --seed {config['seed']} "
            f"--name {config['name']}"
            + (f" {kwargs}" if kwargs else "")
            + "".join(f" --sweep {k}={v!r}" for k, v in config.get("hyperparam_overrides", {}).items()))


def _write_json(path: Path, payload: dict) -> None:
    path.write_text(json.dumps(payload, indent=2, default=str) + "\n")
