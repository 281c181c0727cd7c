#!/usr/bin/env bash
# Retrain the shipped zoo (agents/zoo/) on the current model, then redraw its learning curves and rerun the bench.
#
#   scripts/retrain_zoo.sh                 # the whole zoo: ~25 min on 2 cores (see docs/agents.md)
#   TIMESTEPS=512 EVAL_EPISODES=1 EPISODES=1 ZOO=/tmp/zoo BENCH_OUT=/tmp/bench scripts/retrain_zoo.sh  # smoke run
#
# In place and on the boom, one PPO agent per action family (binary, continuous, stiffness+vmc), seeds 0-2,
# each with `vllsa train --seeds 0 1 2 --ray local --export`: the three seeds of one agent train at once as
# Ray tasks, each exported (policy.npz/json/onnx) and checked on the robot path (in place), all in its card.
# In place, one more binary agent with energy_weight 0.005 (the point of the energy-weight sweep that is above
# and left of VS, docs/agents.md). A rerun resumes: finished agents are skipped, interrupted ones continue
# from their newest checkpoint.
set -euo pipefail
cd "$(dirname "$0")/.."

TIMESTEPS=${TIMESTEPS:-64000}  # per seed; ~350 samples/s per run with 3 runs on 2 cores (docs/agents.md)
WORKERS=${WORKERS:-3}          # Ray CPUs: the 3 seeds at once (2 cores: the kernel's C calls and torch interleave)
ZOO=${ZOO:-agents/zoo}
BENCH_OUT=${BENCH_OUT:-out/bench}
EPISODES=${EPISODES:-5}         # bench episodes per env and policy
EVAL_EPISODES=${EVAL_EPISODES:-5}  # episodes of each of the 20 evaluations during training
PYTHON=${PYTHON:-python}
export MUJOCO_GL=${MUJOCO_GL:-egl} RAY_USAGE_STATS_ENABLED=0

vllsa() { "$PYTHON" -m vllsa_gym.cli "$@"; }

start=$(date +%s)
for env in ${ENVS:-inplace boom}; do
    case $env in
        inplace) env_id=vllsa_gym/InPlaceHop-v0 ;;
        boom) env_id=vllsa_gym/BoomHop-v0 ;;
    esac
    agents=(binary continuous stiffness+vmc)
    [ "$env" = inplace ] && agents+=(binary:energy_weight=0.005)
    for agent in "${agents[@]}"; do
        mode=${agent%%:*}
        name="ppo-$env-${mode/+/_}"   # e.g. ppo-inplace-stiffness_vmc -> runs ppo-inplace-stiffness_vmc-s0..2
        kwargs=()
        if [ "$agent" != "$mode" ]; then   # mode:NAME=VALUE: an env kwarg, named in the agent's name
            kwargs=(--env-kwarg "${agent#*:}")
            name="$name-w${agent#*=}"   # ppo-inplace-binary-w0.005
        fi
        echo "== $name ($env_id, $mode ${kwargs[*]}, $TIMESTEPS timesteps x 3 seeds) after $(( $(date +%s) - start )) s"
        vllsa train --env "$env_id" --algo ppo --action-mode "$mode" --timesteps "$TIMESTEPS" --seeds 0 1 2 "${kwargs[@]}" \
            --ray local --workers "$WORKERS" --runs-dir "$ZOO" --name "$name" --eval-episodes "$EVAL_EPISODES" --export --no-progress
    done
done
echo "== trained in $(( $(date +%s) - start )) s"

# what ships: the card, model, statistics, export and eval log; not the checkpoints and TensorBoard logs
rm -rf "$ZOO"/*/checkpoints "$ZOO"/*/tb

"$PYTHON" -m vllsa_gym.agents.curves "$ZOO"/ppo-inplace-*-s[0-9]* --seeds --out "$ZOO/learning_curves_inplace.png"
"$PYTHON" -m vllsa_gym.agents.curves "$ZOO"/ppo-boom-*-s[0-9]* --seeds --out "$ZOO/learning_curves_boom.png"

# baselines and every zoo agent on the same seeds: tables, the Pareto plots (lift against energy) and
# whether each agent is above and left of VS ($BENCH_OUT/pareto.md)
agents=()
for card in "$ZOO"/*/card.json; do agents+=(--agent "$(dirname "$card")"); done
mkdir -p "$BENCH_OUT"
vllsa bench --episodes "$EPISODES" --out "$BENCH_OUT" --json "$BENCH_OUT/bench.json" --no-progress --no-zoo \
    "${agents[@]}" | tee "$BENCH_OUT.md"
echo "== done in $(( $(date +%s) - start )) s; bench tables in $BENCH_OUT.md, Pareto verdicts in $BENCH_OUT/pareto.md"
