"""Training envs: policy steps per second of SB3's VecEnvs of K leg envs, measured in one run.

Usage: ``python benchmarks/sb3_vec_env.py [--env vllsa_gym/InPlaceHop-v0] [--k 8] [--seconds 5]``

Rows, each stepping K envs with random binary actions (resets included, as SB3 does them):

* ``DummyVecEnv`` of K single envs, one process (``vllsa train --n-envs 1`` uses it for one env);
* ``SubprocVecEnv`` of K single envs, one process each (what ``--n-envs K`` used before);
* :class:`~vllsa_gym.agents.native_vec_env.NativeVecEnv`, the native vector env, one process on
  every core (what ``--n-envs K`` uses now for the leg envs).

Prints a Markdown table of steps/s and the ratio to ``DummyVecEnv``.
"""

from __future__ import annotations

import argparse
import functools
import time

import numpy as np
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

from vllsa_gym.agents.native_vec_env import NativeVecEnv
from vllsa_gym.agents.train import make_env


def steps_per_second(venv, k: int, seconds: float, steps_per_call: int = 20) -> float:
    """Policy steps (all K envs) per second of ``venv``."""
    rng = np.random.default_rng(0)
    venv.reset()
    venv.step(rng.integers(0, 2, k))  # warm up (first reset, caches)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(steps_per_call):
            venv.step(rng.integers(0, 2, k))
        steps += steps_per_call * k
    rate = steps / (time.perf_counter() - start)
    venv.close()
    return rate


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="vllsa_gym/InPlaceHop-v0", help="leg env id (default InPlaceHop-v0)")
    parser.add_argument("--k", type=int, default=8, help="envs (default 8)")
    parser.add_argument("--seconds", type=float, default=5.0, help="timing per row [s] (default 5)")
    args = parser.parse_args(argv)
    factory = functools.partial(make_env, args.env, {})
    rows = {
        f"DummyVecEnv, {args.k} single envs": make_vec_env(factory, n_envs=args.k, seed=0, vec_env_cls=DummyVecEnv),
        f"SubprocVecEnv, {args.k} single envs": make_vec_env(factory, n_envs=args.k, seed=0,
                                                             vec_env_cls=SubprocVecEnv),
        f"NativeVecEnv, {args.k} envs": VecMonitor(NativeVecEnv(args.env, args.k)),
    }
    rates = {name: steps_per_second(venv, args.k, args.seconds) for name, venv in rows.items()}
    base = rates[f"DummyVecEnv, {args.k} single envs"]
    print(f"{args.env}, K = {args.k}, random binary actions, 20 ms policy steps\n")
    print("| VecEnv | policy steps / s | × DummyVecEnv |")
    print("| --- | ---: | ---: |")
    for name, rate in rates.items():
        print(f"| {name} | {rate:,.0f} | {rate / base:.2f} |")


if __name__ == "__main__":
    main()
