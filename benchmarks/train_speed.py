"""PPO training speed: InPlaceHop-v0 through ``vllsa train``'s own setup against SB3 on Gymnasium's Hopper-v5.

Usage: ``python benchmarks/train_speed.py [--timesteps 4096] [--n-envs 1 2] [--repeats 1]``

For each K in ``--n-envs`` (default: 1 and ``vllsa train``'s default, one env per
core), in one run, both sides with the hyper-parameters of
``agents/hyperparams/ppo.yml``'s InPlaceHop-v0 entry (n_steps per env, batch,
epochs, network, VecNormalize), torch on one thread, ``--timesteps`` samples:

* ``vllsa (V)``: the model and envs that ``vllsa train --vec-env V`` builds
  (:func:`vllsa_gym.agents.train._plan` and ``_build``: K envs in the native
  vector env or SB3's DummyVecEnv, under VecMonitor / Monitor and VecNormalize),
  action mode binary; the row marked ``default`` is ``--vec-env auto``;
* ``Hopper-v5``: SB3's PPO on ``make_vec_env("Hopper-v5", K)`` (DummyVecEnv of
  Gymnasium's MuJoCo env, Monitor-wrapped) under the same VecNormalize.

Prints samples/s of each side, the ratio vllsa / Hopper-v5, and where the time
goes: ``env`` (the VecEnv's own step and reset: the simulation and, on the
vllsa side, the kernel's batch call), ``wrappers`` (VecMonitor / Monitor and
VecNormalize), ``policy`` (the rest of the rollout: the policy's forward pass,
sampling, the rollout buffer, callbacks) and ``update`` (PPO's gradient epochs).
"""

from __future__ import annotations

import argparse
import functools
import os
import tempfile
import time
from pathlib import Path

IN_PLACE = "vllsa_gym/InPlaceHop-v0"
HOPPER = "Hopper-v5"


def _timed(fn, clock: dict, key: str):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            clock[key] += time.perf_counter() - t0

    return wrapper


def _innermost(venv):
    """The VecEnv under every VecEnvWrapper (VecNormalize, VecMonitor)."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
    return venv


def measure(model, timesteps: int) -> dict:
    """samples/s of ``model.learn(timesteps)`` and its seconds in env, wrappers, policy and update."""
    clock = {"outer": 0.0, "env": 0.0, "update": 0.0}
    outer, inner = model.env, _innermost(model.env)
    for venv, key in ((outer, "outer"), (inner, "env")):
        venv.step_wait = _timed(venv.step_wait, clock, key)
        venv.reset = _timed(venv.reset, clock, key)
    model.train = _timed(model.train, clock, "update")
    t0 = time.perf_counter()
    model.learn(total_timesteps=timesteps)
    wall = time.perf_counter() - t0
    rollout = wall - clock["update"]
    return {"samples": int(model.num_timesteps), "wall": wall, "rate": model.num_timesteps / wall,
            "env": clock["env"], "wrappers": clock["outer"] - clock["env"], "policy": rollout - clock["outer"],
            "update": clock["update"]}


def vllsa_model(n_envs: int, timesteps: int, runs_dir: Path, vec_env: str = "auto"):
    """The PPO model and envs ``vllsa train --env InPlaceHop-v0 --algo ppo --n-envs K --vec-env V`` builds."""
    from vllsa_gym.agents.train import TrainRequest, _build, _plan

    req = TrainRequest(env_id=IN_PLACE, algo="ppo", action_mode="binary", timesteps=timesteps, n_envs=n_envs,
                       name=f"speed-{n_envs}-{vec_env}", runs_dir=runs_dir, progress=False, vec_env=vec_env)
    config = _plan(req)
    model, _ = _build(config, Path(runs_dir) / config["name"], None, Path(req.hyperparams_dir))
    model.tensorboard_log = None
    return model


def hopper_model(n_envs: int):
    """SB3's PPO on Hopper-v5 with the InPlaceHop-v0 entry's hyper-parameters."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from vllsa_gym.agents.config import load_hyperparams
    from vllsa_gym.agents.train import DEFAULT_GAMMA

    hp = load_hyperparams("ppo", IN_PLACE)
    venv = make_vec_env(HOPPER, n_envs=n_envs, seed=0)
    if hp.normalize:
        venv = VecNormalize(venv, gamma=hp.algo_kwargs.get("gamma", DEFAULT_GAMMA), **hp.normalize)
    return PPO(hp.policy, venv, seed=0, policy_kwargs=hp.policy_kwargs, device="cpu", verbose=0, **hp.algo_kwargs)


def main(argv=None) -> None:
    import torch

    import vllsa_gym.envs  # noqa: F401 - registers the ids
    from vllsa_gym.agents.train import TORCH_THREADS, default_n_envs, vec_env_kind

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=4096, help="samples per side and K (default 4096)")
    parser.add_argument("--n-envs", type=int, nargs="+", help="Ks (default: 1 and vllsa train's default)")
    parser.add_argument("--repeats", type=int, default=1, help="alternating repeats per K, best kept (default 1)")
    args = parser.parse_args(argv)
    if args.timesteps < 1 or args.repeats < 1 or any(k < 1 for k in args.n_envs or [1]):
        parser.exit(2, "train_speed.py: --timesteps, --repeats and --n-envs must be integers >= 1\n")
    torch.set_num_threads(TORCH_THREADS)
    ks = args.n_envs or sorted({1, default_n_envs(IN_PLACE, 1)})
    rows = []
    with tempfile.TemporaryDirectory(prefix="vllsa-train-speed-") as tmp:
        for k in ks:
            best: dict[str, dict] = {}
            auto = vec_env_kind(IN_PLACE, k)
            sides = [(f"vllsa ({auto}, default)", auto), *((f"vllsa ({v})", v) for v in ("native", "dummy")
                                                           if v != auto), (HOPPER, None)]
            for r in range(args.repeats):
                for side, vec_env in sides:
                    make = (lambda: hopper_model(k)) if vec_env is None else (
                        lambda: vllsa_model(k, args.timesteps, Path(tmp) / f"r{r}", vec_env))
                    result = measure(make(), args.timesteps)
                    if side not in best or result["rate"] > best[side]["rate"]:
                        best[side] = result
            rows.append((k, best))
    print(f"PPO, hyper-parameters of agents/hyperparams/ppo.yml ({IN_PLACE}), torch {TORCH_THREADS} thread, "
          f"{args.timesteps} samples per run, {os.cpu_count()} CPUs\n")
    print("| K envs | side | samples/s | env [s] | wrappers [s] | policy [s] | update [s] | wall [s] |")
    print("| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for k, best in rows:
        for side, r in best.items():
            print(f"| {k} | {side} | {r['rate']:.0f} | {r['env']:.2f} | {r['wrappers']:.2f} | {r['policy']:.2f} | "
                  f"{r['update']:.2f} | {r['wall']:.2f} |")
    print()
    for k, best in rows:
        ratios = ", ".join(f"{side} {r['rate'] / best[HOPPER]['rate']:.2f}" for side, r in best.items() if side != HOPPER)
        print(f"K = {k}: samples/s / Hopper-v5's: {ratios}")


if __name__ == "__main__":
    main()
