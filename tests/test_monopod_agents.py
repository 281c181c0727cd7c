"""The RL-against-the-optimum report (agents/monopod_agents.py): its numbers come from the committed grid,
the env and the committed agents (docs/monopod.md, "RL against the optimum")."""

import math

import gymnasium as gym
import numpy as np
import pytest

import vllsa_gym.envs  # noqa: F401  (registers the ids)
from vllsa_gym.agents.callbacks import EVAL_SEED_OFFSET, run_eval_episode
from vllsa_gym.agents.config import AgentConfigError, check_pairing
from vllsa_gym.agents import monopod_agents as M
from vllsa_gym.baselines import trajopt_data as D
from vllsa_gym.baselines.trajopt_grid import KIND_FAMILY_C
from vllsa_gym.monopod.params import K_L_MAX, K_L_MIN


def test_optimum_is_the_committed_grid_at_that_speed():
    """𝒜 = the lowest-CoT solved grid point of the speed, 𝒞 = the family-𝒞 solve at k_𝒞, read straight from the summary."""
    import json

    meta = json.loads((D.DATA_DIR / D.META).read_text())
    store = D.load_summary(D.DATA_DIR / D.SUMMARY, D.grid_config(meta))
    families = D.committed_families()
    for v in M.SPEEDS:
        row = [(r.cot, k) for (k, vv), r in store.solved_points().items() if math.isclose(vv, v)]
        cot_a, k_star = min(row)
        o = M.optimum(v)
        assert (o["k_star"], o["cot_a"]) == (pytest.approx(k_star), pytest.approx(cot_a))
        assert o["k_c"] == pytest.approx(families.k_c)
        assert o["cot_c"] == pytest.approx(store.get(KIND_FAMILY_C, families.k_c, v).cot)
        assert o["cot_c"] >= o["cot_a"]


def test_a_speed_off_the_grid_names_the_grid_speeds():
    with pytest.raises(ValueError, match=r"speed 0.42 is not a speed of the committed grid; valid: \[0.15"):
        M.optimum(0.42)


def test_constant_stiffness_episode_records_what_the_controller_ran():
    (e,) = M.constant_stiffness(0.5, 7.0, episodes=1, max_time=1.5)
    assert e.time == pytest.approx(1.5) and not e.fall
    assert np.all(e.k_l == 7.0) and e.k_stance == e.k_flight == 7.0
    assert e.stance.any() and (~e.stance).any()
    assert math.isfinite(e.cot) and e.cot > 0 and 0 < e.speed < 1


@pytest.mark.parametrize("speed", M.SPEEDS)
def test_committed_agents_hop_with_a_finite_cot_inside_the_action_bounds(speed):
    runs = M.zoo_runs(speed)
    assert len(runs) >= 2, f"agents of v* = {speed}: {runs}"
    (e,) = M.agent_episodes(runs[0], episodes=1, max_time=2.0)
    assert not e.fall and e.time == pytest.approx(2.0)
    assert math.isfinite(e.cot) and e.cot > 0
    assert np.all((e.k_l >= K_L_MIN) & (e.k_l <= K_L_MAX))


def test_committed_agents_have_cards_and_small_files():
    """The report's agents ship their card and SB3 files (no checkpoints, no TensorBoard logs), each small."""
    import json

    runs = [run for v in M.SPEEDS for run in M.zoo_runs(v)]
    assert runs
    for run in runs:
        card = json.loads((run / "card.json").read_text())
        assert card["env_id"] == M.ENV_ID and card["env_kwargs"]["action_mode"] == "stiffness"
        assert (run / "model.zip").is_file() and (run / "vecnormalize.pkl").is_file()
        assert not (run / "checkpoints").exists() and not (run / "tb").exists()
        assert all(p.stat().st_size < 1_000_000 for p in run.rglob("*") if p.is_file())


def test_best_constant_skips_stiffnesses_that_fall():
    def ep(cot, fall=""):
        return M.Episode(cot, 0.5, 1.0, fall, np.zeros(1), np.zeros(1), np.zeros(1, bool), {})

    r = M.SpeedResult(0.5, {}, {3.0: [ep(1.0, "hip too low")], 4.0: [ep(3.0)], 5.0: [ep(2.0), ep(2.5)]}, {})
    assert r.best_constant() == 5.0


def test_replace_block_needs_the_markers(tmp_path):
    doc = tmp_path / "x.md"
    text = f"a\n{M.BEGIN}\nold\n{M.END}\nb\n"
    assert M.replace_block(text, f"{M.BEGIN}\nnew\n{M.END}", doc) == f"a\n{M.BEGIN}\nnew\n{M.END}\nb\n"
    with pytest.raises(ValueError, match="has no generated block"):
        M.replace_block("a\n", "x", doc)


@pytest.mark.parametrize("argv, message", [
    (["--speeds", "0.42"], "speed 0.42 is not a speed of the committed grid; valid:"),
    (["--speeds", "0.6", "--zoo", "."], "no agent ppo-monopod-v0.6-s<seed> in ."),
    (["--zoo", "no/such/folder"], "no agent ppo-monopod-v0.4-s<seed> in no/such/folder"),
    (["--episodes", "0"], "--episodes 0 is not valid; valid: an integer >= 1"),
    (["--doc", "missing.md"], "--doc 'missing.md' is not a file"),
])
def test_cli_rejects_bad_input_in_one_line(argv, message):
    with pytest.raises(SystemExit) as err:
        M.main([*argv, "--no-progress"])
    assert message in str(err.value) and "\n" not in str(err.value)


def test_the_trainer_pairs_the_stiffness_action():
    check_pairing("ppo", "stiffness")
    check_pairing("sac", "stiffness")
    with pytest.raises(AgentConfigError, match="cannot learn"):
        check_pairing("dqn", "stiffness")


def test_eval_episode_reports_the_monopods_energy_and_cot():
    """The training's evaluations read the monopod's thermal losses (it has no per-motor energy) and CoT."""

    class Constant:
        def predict(self, obs, deterministic=True):
            return np.array([7.0], np.float32), None

    env = gym.make("vllsa_gym/MonopodHop-v0", target_speed=0.5, max_time=1.0)
    episode = run_eval_episode(Constant(), None, env, seed=EVAL_SEED_OFFSET)
    thermal = env.unwrapped.physics.thermal_energy
    (ref,) = M.constant_stiffness(0.5, 7.0, episodes=1, max_time=1.0)
    assert episode["steps"] == 50
    assert episode["energy"] == thermal > 0
    assert episode["cot"] == pytest.approx(ref.cot)
