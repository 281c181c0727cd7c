"""How often ``vllsa sysid``'s 95 % intervals hold the hidden values of simulated legs (docs/sysid.md).

For each seed: a leg with hidden values drawn at random (each default parameter of the fit times a factor
in :data:`FACTOR_RANGE`, the joints' dry friction, whose default is 0, in :data:`DRY_FRICTION_RANGE`), one
run of the VS policy on it logged as ``vllsa deploy`` logs it, the fit of that log; then a Markdown table
of every parameter (fitted, ± 95 %, hidden, |error| / ±) and the count of hidden values inside.

    python scripts/sysid_coverage.py --seeds 1 2 3 [--time 8] [--out runs/sysid-coverage]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

FACTOR_RANGE = (0.65, 1.5)
"""Hidden value over default, drawn uniformly [-]."""
DRY_FRICTION_RANGE = (0.02, 0.3)
"""Hidden dry friction of a joint where the default is 0, drawn uniformly [N·m]."""
SESSION_ID = 7
"""Controller session of the logged runs."""
ANGLE_MARGIN_DEG = 5.0
"""The runtime's joint-angle safety margin of the logged runs [deg]."""
MAX_HOPS = 8
"""Hops after which a run ends (its length ends it first)."""


def hidden_values(seed: int) -> dict[str, float]:
    """The hidden leg of ``seed``: the fit's default parameters, those with a default in the order of the
    fit's list, then those whose default is 0."""
    from vllsa_gym.envs.plant import LegPlant
    from vllsa_gym.envs.plant_params import default_value
    from vllsa_gym.params import RobotParams
    from vllsa_gym.sysid.fit import DEFAULT_PARAMETERS

    rng = np.random.default_rng(seed)
    model = LegPlant("inplace").model
    defaults = {n: default_value(n, RobotParams(), model) for n in DEFAULT_PARAMETERS}
    hidden = {n: d * float(rng.uniform(*FACTOR_RANGE)) for n, d in defaults.items() if d != 0.0}
    hidden.update({n: float(rng.uniform(*DRY_FRICTION_RANGE)) for n, d in defaults.items() if d == 0.0})
    return hidden


def log_run(folder: Path, hidden_file: Path, length: float) -> Path:
    """The VS policy's run of ``length`` [s] on the leg of ``hidden_file``, logged to ``folder``."""
    from vllsa_gym.deploy.policies import load_policy
    from vllsa_gym.deploy.runtime import RuntimeConfig
    from vllsa_gym.deploy.safety import SafetyLimits
    from vllsa_gym.deploy.sim_run import run_on_sim_leg

    config = RuntimeConfig(n_hops=MAX_HOPS, max_time=length, listen_time=0.0, session_id=SESSION_ID,
                           limits=SafetyLimits(angle_margin=math.radians(ANGLE_MARGIN_DEG)))
    run_on_sim_leg(load_policy("vs"), config, folder, str(hidden_file))
    return folder


def main() -> int:
    from vllsa_gym.sysid.fit import DEFAULT_PARAMETERS, fit
    from vllsa_gym.sysid.predict import load_run

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--time", type=float, default=8.0, help="length of each run [s] (default: %(default)s)")
    parser.add_argument("--out", default="runs/sysid-coverage", help="folder for the legs, logs and fits")
    args = parser.parse_args()
    print("| seed | parameter | fitted | ± 95 % | hidden | \\|error\\| / ± |\n| ---: | --- | ---: | ---: | ---: | ---: |")
    inside = determined = 0
    for seed in args.seeds:
        folder = Path(args.out) / f"seed{seed}"
        folder.mkdir(parents=True, exist_ok=True)
        hidden = hidden_values(seed)
        (folder / "hidden.json").write_text(json.dumps({"parameters": hidden}, indent=2) + "\n")
        result = fit([load_run(log_run(folder / "log", folder / "hidden.json", args.time))], DEFAULT_PARAMETERS,
                     progress=False)
        for name, value, half in zip(result.names, result.value, result.interval):
            ratio = abs(value - hidden[name]) / half
            determined += math.isfinite(half)
            inside += math.isfinite(half) and ratio <= 1.0
            shown = (f"{half:.2g}", f"{ratio:.2f}") if math.isfinite(half) else ("∞ (not determined)", "-")
            print(f"| {seed} | `{name}` | {value:.6g} | {shown[0]} | {hidden[name]:.6g} | {shown[1]} |")
    print(f"\n{inside} of {determined} determined parameters hold their hidden value inside the interval")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
