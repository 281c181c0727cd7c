"""How the held stance after the hops settles (docs/model.md, "the stance after the hops"); changes nothing.

For each baseline mode (seed 0) it runs one episode per env with the stance after the hops held for ``--hold``
seconds and prints a Markdown table: the knee motor's mean electrical power P_knee [W] over each second of the
held stance, the knee torque τ_K [N·m] and the hip's height range [mm] over its last second, and what the
bench reads as the stance's static power with the default 1 s hold.  It shows how long the stance takes to
become static, i.e. what a 1 s hold's "static" power still carries of the landing.

    python scripts/stance_settling.py [--hold 5] [--modes dMD cLS cHS VS]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import vllsa_gym.envs  # noqa: F401  (registers the ids)
from vllsa_gym.baselines.bench import static_stance_power
from vllsa_gym.baselines.modes import BASELINES
from vllsa_gym.phases import Phase

ENVS = ("vllsa_gym/InPlaceHop-v0", "vllsa_gym/BoomHop-v0")
SEED = 0


def held_stance(env_id: str, mode: str, hold: float) -> dict | None:
    """The trace's ticks of one episode's final stance held ``hold`` s (None: the episode had no stance)."""
    b = BASELINES[mode]
    env = gym.make(env_id, record_ticks=True, **{**b.env_kwargs, "phase_detector": {"stance_hold": hold}})
    policy = b.make_policy(env)
    obs, _ = env.reset(seed=SEED, options=b.reset_options)
    term = trunc = False
    while not (term or trunc):
        obs, _, term, trunc, _ = env.step(policy.act(obs))
    trace = env.unwrapped.rollout()
    stance = trace["phase"] == int(Phase.STANCE)
    if not stance.any():
        return None
    return {"trace": trace, "stance": stance, "tolerance": env.unwrapped.loop.tolerance}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hold", type=float, default=5.0, help="stance hold [s] (default: %(default)s)")
    parser.add_argument("--modes", nargs="+", default=["dMD", "cLS", "cHS", "VS"], choices=sorted(BASELINES))
    args = parser.parse_args(argv)
    if not (np.isfinite(args.hold) and args.hold >= 1.0):
        parser.error(f"--hold {args.hold!r} is invalid; valid: a finite time >= 1 s")
    seconds = int(args.hold)
    print("| env | mode | " + " | ".join(f"P_knee {s}-{s + 1} s [W]" for s in range(seconds))
          + " | τ_K at the end [N·m] | hip range, last 1 s [mm] | bench static, 1 s hold [W] |")
    print("| --- | --- |" + " ---: |" * (seconds + 3))
    for env_id in ENVS:
        for mode in args.modes:
            run, short = held_stance(env_id, mode, args.hold), held_stance(env_id, mode, 1.0)
            name = env_id.split("/")[1]
            if run is None:
                print(f"| {name} | {mode} | " + " | ".join("no stance" for _ in range(seconds + 3)) + " |")
                continue
            tr, ticks = run["trace"], np.flatnonzero(run["stance"])
            power = tr["power_knee"][ticks]
            per_second = [power[1000 * s:1000 * (s + 1)].mean() for s in range(seconds)]
            static = static_stance_power(short["trace"], short["tolerance"])["knee"]
            print(f"| {name} | {mode} | " + " | ".join(f"{p:.2f}" for p in per_second)
                  + f" | {tr['tau_knee'][ticks[-1]]:.2f} | {1000 * np.ptp(tr['hip_height'][ticks[-1000:]]):.1f}"
                  f" | {static:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
