"""Agents: train / save / resume / load, export equivalence, bench integration, and bad input."""

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import vllsa_gym.envs  # noqa: F401
from vllsa_gym.agents import runs as rf
from vllsa_gym.agents.callbacks import TqdmCallback, read_eval_log
from vllsa_gym.agents.config import (
    ALGO_MODES,
    HYPERPARAMS_DIR,
    AgentConfigError,
    check_pairing,
    load_hyperparams,
)
from vllsa_gym.agents.export import MAX_ABS_DIFF, ExportError, export_run, load_exported
from vllsa_gym.agents.train import TrainRequest, train
from vllsa_gym.policy import Policy

IN_PLACE = "vllsa_gym/InPlaceHop-v0"
BOOM = "vllsa_gym/BoomHop-v0"

# tiny hyper-parameters in the zoo's layout, so a run is a few hundred steps
TINY = {
    "ppo": {IN_PLACE: {"n_envs": 1, "n_timesteps": 256, "policy": "MlpPolicy", "normalize": True, "n_steps": 64,
                       "batch_size": 32, "n_epochs": 2, "policy_kwargs": "dict(net_arch=dict(pi=[16], vf=[16]))"}},
    "dqn": {IN_PLACE: {"n_envs": 1, "n_timesteps": 128, "policy": "MlpPolicy",
                       "normalize": "{'norm_obs': True, 'norm_reward': False}", "learning_starts": 32,
                       "buffer_size": 1000, "batch_size": 16, "policy_kwargs": "dict(net_arch=[16])"}},
    "sac": {IN_PLACE: {"n_envs": 1, "n_timesteps": 64, "policy": "MlpPolicy", "learning_starts": 32,
                       "buffer_size": 1000, "batch_size": 16, "policy_kwargs": "dict(net_arch=[16])"}},
}


@pytest.fixture(scope="module")
def hp_dir(tmp_path_factory):
    import yaml

    folder = tmp_path_factory.mktemp("hyperparams")
    for algo, table in TINY.items():
        (folder / f"{algo}.yml").write_text(yaml.safe_dump(table))
    return folder


SHORT = {"max_time": 1.0}  # episodes cut just after the jump's landing: the machinery, not the hop, is under test


def request(hp_dir, runs_dir, **kw):
    base = dict(env_id=IN_PLACE, algo="ppo", seed=3, eval_episodes=1, progress=False, runs_dir=runs_dir,
                hyperparams_dir=hp_dir, env_kwargs=dict(SHORT))
    return TrainRequest(**{**base, **kw})


@pytest.fixture(scope="module")
def ppo_run(hp_dir, tmp_path_factory):
    runs_dir = tmp_path_factory.mktemp("runs")
    return train(request(hp_dir, runs_dir, name="ppo", timesteps=256, eval_freq=128, checkpoint_freq=128))


@pytest.mark.slow
def test_run_writes_model_card_checkpoints_and_curves(ppo_run):
    card = json.loads((ppo_run / rf.CARD).read_text())
    assert card["env_id"] == IN_PLACE and card["algo"] == "ppo" and card["seed"] == 3
    assert card["env_kwargs"] == {"action_mode": "binary", **SHORT}
    # by default one env per core, stepped in the native vector env
    cores = os.cpu_count() or 1
    assert card["n_envs"] == cores and card["vec_env"] == ("native" if cores > 1 else "dummy")
    assert card["timesteps"] == 256 and card["wall_time_s"] > 0 and card["samples_per_s"] > 0
    assert {"return_mean", "lift_mean", "energy_mean"} <= set(card["evaluation"])
    assert "git_commit" in card and card["command"].startswith("vllsa train")
    assert (ppo_run / rf.MODEL).is_file() and (ppo_run / rf.VECNORM).is_file()
    assert rf.latest_checkpoint(ppo_run)[0] == 256
    assert [e["timesteps"] for e in read_eval_log(ppo_run / rf.EVAL_LOG)] == [128, 256]
    assert any((ppo_run / rf.TENSORBOARD).rglob("events.out.tfevents.*"))
    assert (ppo_run / "learning_curve.png").stat().st_size > 0


def test_the_card_of_an_agent_trained_on_a_fit_records_the_fit(hp_dir, tmp_path):
    fit = tmp_path / "fit.json"  # as vllsa sysid writes it
    fit.write_text(json.dumps({"parameters": {"knee_motor.k_t": {"value": 3.64, "interval": 4e-4},
                                              "knee.frictionloss": {"value": 0.08, "interval": 6e-4}}}))
    kwargs = dict(name="fitted", timesteps=64, n_envs=2, eval_freq=64, checkpoint_freq=64,
                  env_kwargs={**SHORT, "plant_params": str(fit)})
    run = train(request(hp_dir, tmp_path, **kwargs))
    card = json.loads((run / rf.CARD).read_text())
    assert card["env_kwargs"]["plant_params"] == str(fit)
    assert card["plant_params"] == {"parameters": {"knee_motor.k_t": 3.64, "knee.frictionloss": 0.08},
                                    "file": str(fit), "sha256": hashlib.sha256(fit.read_bytes()).hexdigest()}
    fit.write_text(json.dumps({"parameters": {"knee_motor.k_t": 3.0}}))  # another fit under the same name
    with pytest.raises(AgentConfigError, match="plant_params"):
        train(request(hp_dir, tmp_path, resume=True, **kwargs))


@pytest.mark.slow
def test_several_envs_train_on_the_native_vector_env(hp_dir, tmp_path, monkeypatch):
    from vllsa_gym.agents import native_vec_env

    made = []
    original = native_vec_env.NativeVecEnv.__init__

    def spy(self, env_id, num_envs, env_kwargs=None):
        made.append(num_envs)
        original(self, env_id, num_envs, env_kwargs)

    monkeypatch.setattr(native_vec_env.NativeVecEnv, "__init__", spy)
    run = train(request(hp_dir, tmp_path, name="ppo2", timesteps=256, n_envs=2, eval_freq=256, checkpoint_freq=256))
    card = json.loads((run / rf.CARD).read_text())
    assert made == [2] and card["n_envs"] == 2 and card["timesteps"] == 256 and (run / rf.MODEL).is_file()


@pytest.mark.slow
def test_loaded_agent_is_a_policy_and_acts_in_its_env(ppo_run):
    env = gym.make(IN_PLACE, action_mode="binary", **SHORT)
    agent = rf.AgentPolicy(ppo_run, env)
    assert isinstance(agent, Policy)
    obs, _ = env.reset(seed=0)
    agent.reset()
    action = agent.act(obs)
    assert env.action_space.contains(action)


@pytest.mark.slow
def test_resume_after_an_interruption_continues_the_count(hp_dir, tmp_path, monkeypatch):
    stop_at = 128

    def interrupting_step(self):
        if self.num_timesteps >= stop_at:
            raise KeyboardInterrupt
        return True

    monkeypatch.setattr(TqdmCallback, "_on_step", interrupting_step)
    # one env: a rollout of n_steps = 64 samples, so 320 is a whole number of rollouts
    req = request(hp_dir, tmp_path, name="cut", timesteps=256, eval_freq=64, checkpoint_freq=1000, progress=True,
                  n_envs=1)
    with pytest.raises(KeyboardInterrupt, match="--resume"):
        train(req)
    monkeypatch.undo()
    steps, _ = rf.latest_checkpoint(tmp_path / "cut")
    assert steps == stop_at
    assert rf.checkpoint_file(tmp_path / "cut", "vecnormalize", steps).is_file()
    # nothing left to learn: the resume only writes the final model and card
    run = train(request(hp_dir, tmp_path, name="cut", timesteps=stop_at, eval_freq=64, resume=True))
    assert json.loads((run / rf.CARD).read_text())["timesteps"] == stop_at
    run = train(request(hp_dir, tmp_path, name="cut", timesteps=256, eval_freq=64, checkpoint_freq=1000, resume=True))
    card = json.loads((run / rf.CARD).read_text())
    assert card["timesteps"] == 256
    assert [(s["from"], s["to"]) for s in card["segments"]] == [(0, stop_at), (stop_at, stop_at), (stop_at, 256)]
    steps_logged = [e["timesteps"] for e in read_eval_log(run / rf.EVAL_LOG)]
    assert steps_logged == sorted(steps_logged) and steps_logged[-1] == 256
    # resuming a finished run with more timesteps continues from the final model
    run = train(request(hp_dir, tmp_path, name="cut", timesteps=320, eval_freq=64, resume=True, n_envs=1))
    assert json.loads((run / rf.CARD).read_text())["timesteps"] == 320


def test_a_run_folder_moved_elsewhere_resumes_where_it_now_is(hp_dir, tmp_path):
    """The config names no folder: a copied run (a cloned zoo, another machine) continues in its new place."""
    import shutil

    first = train(request(hp_dir, tmp_path / "a", name="moving", timesteps=64, eval_freq=64, checkpoint_freq=64,
                          n_envs=1))
    config = json.loads((first / rf.CONFIG).read_text())
    assert "run_dir" not in config and str(tmp_path) not in json.dumps(config)
    import zipfile

    with zipfile.ZipFile(first / rf.MODEL) as saved:
        assert str(tmp_path) not in saved.read("data").decode()  # SB3's tensorboard_log left out
    shutil.move(str(first), str(tmp_path / "b" / "moving"))
    run = train(request(hp_dir, tmp_path / "b", name="moving", timesteps=128, eval_freq=64, resume=True, n_envs=1))
    assert run == tmp_path / "b" / "moving" and not (tmp_path / "a" / "moving").exists()
    assert json.loads((run / rf.CARD).read_text())["timesteps"] == 128


def test_resume_refuses_a_changed_hyperparameter_file(hp_dir, tmp_path):
    import yaml

    run = train(request(hp_dir, tmp_path, name="hp", timesteps=64, eval_freq=64, n_envs=1))
    changed = tmp_path / "changed"
    changed.mkdir()
    table = {"ppo": {IN_PLACE: {**TINY["ppo"][IN_PLACE], "n_epochs": 3}}}
    (changed / "ppo.yml").write_text(yaml.safe_dump(table["ppo"]))
    with pytest.raises(AgentConfigError, match="--resume: run .* has hyperparams="):
        train(request(changed, run.parent, name="hp", timesteps=128, resume=True, n_envs=1))


def test_the_config_names_the_shipped_hyperparameters_by_their_place_in_the_package():
    from vllsa_gym.agents.config import HYPERPARAMS_DIR
    from vllsa_gym.agents.train import hyperparams_label

    assert hyperparams_label(HYPERPARAMS_DIR / "ppo.yml") == "agents/hyperparams/ppo.yml"
    assert hyperparams_label(Path("my/ppo.yml")) == str(Path("my/ppo.yml"))


@pytest.mark.parametrize("algo, env_id, mode, hyperparams", [
    ("sac", IN_PLACE, "continuous", "tiny"),
    ("ppo", "vllsa_gym/MonopodHop-v0", "stiffness", "shipped"),  # gSDE, squashed output
])
def test_export_of_an_unexportable_policy_is_refused_before_training(hp_dir, tmp_path, algo, env_id, mode,
                                                                     hyperparams):
    from vllsa_gym.agents.config import HYPERPARAMS_DIR

    folder = hp_dir if hyperparams == "tiny" else HYPERPARAMS_DIR
    req = request(folder, tmp_path, env_id=env_id, algo=algo, action_mode=mode, name="x", export=True,
                  env_kwargs={})
    with pytest.raises(AgentConfigError, match="--export: .* cannot be exported.*or train without --export"):
        train(req)
    assert not (tmp_path / "x").exists()


def _check(report):
    return report["check"]


@pytest.mark.slow
def test_export_discrete_gives_identical_actions(ppo_run, tmp_path):
    report = export_run(ppo_run, tmp_path / "ppo_binary", check_episodes=2)
    assert _check(report)["discrete"] and _check(report)["mismatches"] == 0 and _check(report)["n_obs"] > 40
    assert _check(report)["max_abs_diff_raw"] <= MAX_ABS_DIFF
    meta = json.loads((tmp_path / "ppo_binary.json").read_text())
    assert meta["format"] == "vllsa-mlp" and meta["action"]["mode"] == "binary" and meta["obs_clip"] == 10.0
    assert meta["decimation"] == 20 and meta["gains"] == "in_place"
    npz = np.load(tmp_path / "ppo_binary.npz", allow_pickle=False)
    assert all(npz[k].dtype == np.float64 for k in npz.files)
    policy = load_exported(tmp_path / "ppo_binary")
    assert isinstance(policy, Policy)


@pytest.mark.slow
def test_onnx_export_carries_what_a_runtime_needs(ppo_run, tmp_path):
    onnx = pytest.importorskip("onnx")
    from vllsa_gym.agents.export import ONNX_FORMAT, run_onnx

    report = export_run(ppo_run, tmp_path / "p", onnx=True, check_episodes=1)
    assert str(tmp_path / "p.onnx") in report["files"]
    props = {p.key: p.value for p in onnx.load(str(tmp_path / "p.onnx")).metadata_props}
    mlp = json.loads((tmp_path / "p.json").read_text())
    assert props["vllsa.format"] == ONNX_FORMAT and props["vllsa.version"] == "1"
    assert props["vllsa.output"] == "logits" and props["vllsa.action_rule"] == "argmax"
    assert json.loads(props["vllsa.action"]) == mlp["action"] == {"mode": "binary", "n_levels": 5,
                                                                  "vmc_residual": 0.05}
    assert int(props["vllsa.decimation"]) == mlp["decimation"] == 20 and props["vllsa.gains"] == "in_place"
    normaliser = json.loads(props["vllsa.normaliser"])
    assert normaliser["in_graph"] and normaliser["source"] == rf.VECNORM and normaliser["clip"] == 10.0
    assert normaliser["sha256"] == hashlib.sha256((ppo_run / rf.VECNORM).read_bytes()).hexdigest()
    assert normaliser["count"] > 256  # the statistics saw the run's samples
    assert props["vllsa.env_id"] == IN_PLACE and json.loads(props["vllsa.env_kwargs"])["max_time"] == SHORT["max_time"]
    # as docs/agents.md runs it: raw observations in, the metadata's rule on the output
    env = gym.make(IN_PLACE, **SHORT)
    obs, _ = env.reset(seed=4)
    batch = [obs]
    for _ in range(20):
        obs, *_ = env.step(env.action_space.sample())
        batch.append(obs)
    actions = np.argmax(run_onnx(tmp_path / "p.onnx", np.stack(batch)), axis=1)
    exported = load_exported(tmp_path / "p")
    assert [int(a) for a in actions] == [exported.act(o) for o in batch]
    check = json.loads((tmp_path / "policy_check.json").read_text())
    assert check["run"] == "ppo" and check["files"] == ["p.npz", "p.json", "p.onnx"]  # names, not this machine's paths


@pytest.mark.slow
def test_export_continuous_ppo_and_dqn_match_sb3(hp_dir, tmp_path):
    run = train(request(hp_dir, tmp_path, name="cont", action_mode="continuous", timesteps=128))
    report = export_run(run, check_episodes=1)
    assert _check(report)["max_abs_diff"] <= MAX_ABS_DIFF and not _check(report)["discrete"]
    assert _check(report)["max_abs_diff_raw"] <= MAX_ABS_DIFF
    run = train(request(hp_dir, tmp_path, name="dqn", algo="dqn", timesteps=128))
    report = export_run(run, check_episodes=1)
    assert _check(report)["mismatches"] == 0
    meta = json.loads((run / "policy.json").read_text())
    assert meta["activation"] == "relu"


@pytest.mark.slow
def test_exported_runner_matches_sb3_on_perturbed_observations(ppo_run, tmp_path):
    """Beyond the recorded episodes: random observations around them give the same actions."""
    export_run(ppo_run, tmp_path / "p", check_episodes=1)
    agent, exported = rf.AgentPolicy(ppo_run), load_exported(tmp_path / "p")
    rng = np.random.default_rng(0)
    env = gym.make(IN_PLACE)
    obs, _ = env.reset(seed=1)
    for _ in range(100):
        o = (obs + rng.normal(0, 0.05, obs.shape)).astype(np.float32)
        assert agent.act(o) == exported.act(o)


@pytest.mark.slow
def test_agent_in_the_bench(ppo_run, tmp_path):
    from vllsa_gym.agents.evaluate import agent_spec
    from vllsa_gym.baselines.bench import run_bench, summarize

    spec = agent_spec(ppo_run, pickles=True)
    assert spec.env_ids == (IN_PLACE,)
    results = run_bench([IN_PLACE, BOOM], [spec], 1, tmp_path, progress=False)
    summary = summarize(results)
    assert list(summary) == [IN_PLACE] and summary[IN_PLACE][spec.name]["lift_mean"] > 0


@pytest.mark.slow
def test_bench_cli_lists_an_agent_next_to_the_baselines(ppo_run, tmp_path, capsys):
    from vllsa_gym.cli import main

    main(["bench", "--env", IN_PLACE, "--episodes", "1", "--policy", "VS", "--agent", str(ppo_run),
          "--out", str(tmp_path), "--no-progress", "--no-zoo", "--pickles"])
    out = capsys.readouterr().out
    assert "| VS |" in out and f"| {ppo_run.name} |" in out


@pytest.mark.slow
def test_eval_runs_the_baselines_in_the_agents_env(ppo_run, tmp_path):
    from vllsa_gym.agents.evaluate import eval_run
    from vllsa_gym.baselines.bench import load_results

    eval_run(ppo_run, 1, ["VS"], out=tmp_path, progress=False, pickles=True)
    steps = {r.policy: (r.steps, r.truncated) for r in load_results(tmp_path / "episodes.jsonl")}
    # the agent was trained with max_time=1.0 s (the 0.3 s settle, then 35 steps of 20 ms): VS gets the
    # same cut, not the default 3 s
    assert steps["VS"] == steps[ppo_run.name] == (35, True)


@pytest.mark.slow
def test_bench_env_kwargs_next_to_an_agents_own(ppo_run, tmp_path, capsys):
    from vllsa_gym.cli import main

    assert main(["bench", "--env", IN_PLACE, "--episodes", "1", "--policy", "VS", "--agent", str(ppo_run),
                 "--out", str(tmp_path), "--no-progress", "--no-zoo", "--pickles", "--env-kwarg", "max_time=0.6"]) == 0
    out = capsys.readouterr().out
    assert "| VS |" in out and f"| {ppo_run.name} |" in out  # the agent keeps its own max_time, no clash


@pytest.mark.slow
def test_bench_runs_an_agent_from_its_export_unless_pickles_are_asked_for(hp_dir, tmp_path, capsys):
    from vllsa_gym.agents.evaluate import agent_spec
    from vllsa_gym.cli import main

    run = train(request(hp_dir, tmp_path, name="fresh", timesteps=64, eval_freq=64, checkpoint_freq=64))
    with pytest.raises(rf.AgentFileError, match=r"no exported .*policy.npz; valid: `vllsa export .*`.*--pickles"):
        agent_spec(run)
    with pytest.raises(SystemExit, match=r"vllsa bench: agent .* has no exported"):
        main(["bench", "--env", IN_PLACE, "--episodes", "1", "--agent", str(run), "--no-zoo", "--out",
              str(tmp_path / "b0"), "--no-progress", "--policy", "VS"])
    assert isinstance(agent_spec(run, pickles=True).make_policy(gym.make(IN_PLACE, **SHORT)), rf.AgentPolicy)
    export_run(run, check_episodes=1)
    exported = agent_spec(run).make_policy(gym.make(IN_PLACE, **SHORT))
    assert isinstance(exported, Policy) and not isinstance(exported, rf.AgentPolicy)


# -- bad input ---------------------------------------------------------------


def test_unknown_algo_env_and_wrong_pairing_name_what_is_valid(hp_dir, tmp_path):
    with pytest.raises(AgentConfigError, match=r"'a2c'.*valid: \['dqn', 'ppo', 'sac'\]"):
        train(request(hp_dir, tmp_path, algo="a2c"))
    with pytest.raises(AgentConfigError, match=r"'Hopper-v5'.*InPlaceHop-v0"):
        train(request(hp_dir, tmp_path, env_id="Hopper-v5"))
    with pytest.raises(AgentConfigError, match=r"'dqn'.*'continuous'.*\['ppo', 'sac'\]"):
        train(request(hp_dir, tmp_path, algo="dqn", action_mode="continuous"))
    with pytest.raises(AgentConfigError, match=r"'sac'.*'binary'.*\['ppo', 'dqn'\]"):
        check_pairing("sac", "binary")
    with pytest.raises(AgentConfigError, match=r"'fast'.*valid"):
        check_pairing("ppo", "fast")


def test_cli_reports_bad_input_as_a_message(tmp_path):
    from vllsa_gym.cli import main

    with pytest.raises(SystemExit, match=r"vllsa train: algorithm 'td3' is not known; valid"):
        main(["train", "--env", IN_PLACE, "--algo", "td3", "--runs-dir", str(tmp_path)])
    with pytest.raises(SystemExit, match=r"vllsa eval: run 'nope' not found"):
        main(["eval", "nope"])


@pytest.mark.slow
def test_existing_run_without_resume_and_resume_of_nothing_are_refused(ppo_run, hp_dir, tmp_path):
    with pytest.raises(AgentConfigError, match="exists already.*--resume"):
        train(request(hp_dir, ppo_run.parent, name=ppo_run.name))
    with pytest.raises(AgentConfigError, match="has no config.json"):
        train(request(hp_dir, tmp_path, name="never", resume=True))
    with pytest.raises(AgentConfigError, match="action_mode"):
        train(request(hp_dir, ppo_run.parent, name=ppo_run.name, action_mode="levels", resume=True))


@pytest.mark.slow
def test_a_failed_start_leaves_no_run_folder_and_the_rerun_works(hp_dir, tmp_path):
    bad = {**SHORT, "knee_range": (2.0, 1.0)}  # the right type, refused by the env when it is built
    with pytest.raises(ValueError, match=r"knee_range \(2.0, 1.0\) rad is invalid"):
        train(request(hp_dir, tmp_path, name="retry", timesteps=64, env_kwargs=bad))
    assert not (tmp_path / "retry").exists()
    run = train(request(hp_dir, tmp_path, name="retry", timesteps=64, eval_freq=64, checkpoint_freq=64))
    assert (run / rf.CARD).is_file()


@pytest.mark.slow
def test_corrupt_model_file_is_a_clear_error(ppo_run, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(ppo_run, broken, ignore=shutil.ignore_patterns("checkpoints", "tb"))
    (broken / rf.MODEL).write_bytes(b"this is not a zip file")
    with pytest.raises(rf.AgentFileError, match=r"model\.zip is not a readable PPO model"):
        rf.AgentPolicy(broken)
    (broken / rf.CARD).write_text("{not json")
    with pytest.raises(rf.AgentFileError, match=r"card\.json is not valid JSON"):
        rf.AgentPolicy(broken)


@pytest.mark.slow
def test_model_for_another_env_is_refused(ppo_run):
    with pytest.raises(rf.AgentFileError, match=r"trained on vllsa_gym/InPlaceHop-v0.*BoomHop-v0"):
        rf.AgentPolicy(ppo_run, gym.make(BOOM))
    with pytest.raises(rf.AgentFileError, match=r"action_mode='binary'.*action_mode='continuous'"):
        rf.AgentPolicy(ppo_run, gym.make(IN_PLACE, action_mode="continuous"))


@pytest.mark.slow
def test_sac_export_names_the_gap(hp_dir, tmp_path):
    run = train(request(hp_dir, tmp_path, name="sac", algo="sac", timesteps=64))
    with pytest.raises(ExportError, match="SAC cannot be exported.*PPO"):
        export_run(run)


# -- the shipped files -------------------------------------------------------


@pytest.mark.parametrize("algo", sorted(ALGO_MODES))
@pytest.mark.parametrize("env_id", [IN_PLACE, BOOM])
def test_shipped_hyperparams_have_the_zoo_layout(algo, env_id):
    hp = load_hyperparams(algo, env_id, HYPERPARAMS_DIR)
    assert hp.n_timesteps > 0 and hp.n_envs >= 1 and hp.policy == "MlpPolicy"
    assert isinstance(hp.policy_kwargs, dict) and hp.normalize.get("norm_obs")


def test_shipped_zoo_agents_have_cards_and_small_files():
    for run in rf.zoo_runs():
        card = json.loads((run / rf.CARD).read_text())
        assert {"env_id", "algo", "seed", "timesteps", "wall_time_s", "samples_per_s", "evaluation"} <= set(card)
        assert all(p.stat().st_size < 1_000_000 for p in run.rglob("*") if p.is_file())
        assert (run / "policy.npz").is_file() and (run / "policy.json").is_file()


@pytest.mark.slow
def test_shipped_exports_name_their_own_files_and_carry_onnx_metadata():
    onnx = pytest.importorskip("onnx")
    from vllsa_gym.agents.export import CHECK_FILE, ONNX_FORMAT

    for run in rf.zoo_runs():
        check = json.loads((run / CHECK_FILE).read_text())
        assert check["run"] == run.name and check["check"]["mismatches"] == 0
        assert all((run / name).is_file() for name in check["files"]), check["files"]
        props = {p.key: p.value for p in onnx.load(str(run / "policy.onnx")).metadata_props}
        assert props["vllsa.format"] == ONNX_FORMAT and props["vllsa.run"] == run.name
        assert json.loads(props["vllsa.action"]) == json.loads((run / "policy.json").read_text())["action"]


# -- rl-zoo3, a client nobody here wrote ------------------------------------------------------------------


def _rl_zoo(module, *args, cwd):
    pytest.importorskip("rl_zoo3")
    env = {**os.environ, "OMP_NUM_THREADS": "1"}  # torch on one thread, as vllsa train: the cores are the envs'
    return subprocess.run([sys.executable, "-m", f"rl_zoo3.{module}", "--gym-packages", "vllsa_gym", *map(str, args)],
                          cwd=cwd, capture_output=True, text=True, timeout=600, env=env)


@pytest.mark.slow
@pytest.mark.parametrize("hyperparams", ["rl-zoo3's defaults", "the suite's"])
def test_rl_zoo3_trains_by_package_name(tmp_path, hyperparams):
    extra = [] if hyperparams == "rl-zoo3's defaults" else [
        "--conf-file", HYPERPARAMS_DIR / "ppo.yml", "--env-kwargs", "action_mode:'binary'", "max_time:0.8"]
    steps = 2048 if not extra else 512
    result = _rl_zoo("train", "--algo", "ppo", "--env", IN_PLACE, "-n", steps, "-f", tmp_path / "logs", *extra,
                     cwd=tmp_path)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert (tmp_path / "logs" / "ppo" / "vllsa_gym-InPlaceHop-v0_1" / "vllsa_gym-InPlaceHop-v0.zip").is_file()


def _exported_agent_returns(run: Path, seeds) -> tuple[list[float], list[int]]:
    """Episode returns and lengths of ``run``'s exported policy (``policy.json``, numpy only) in the env of its
    card, one episode per seed."""
    from vllsa_gym.deploy.policies import load_policy

    card = json.loads((run / rf.CARD).read_text())
    loaded = load_policy(run / "policy.json")
    returns, steps = [], []
    for seed in seeds:
        env = gym.make(card["env_id"], **card["env_kwargs"])
        loaded.policy.reset()
        obs, _ = env.reset(seed=seed)
        total, n, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(loaded.policy.act(obs))
            total, n, done = total + float(reward), n + 1, terminated or truncated
        env.close()
        returns.append(total)
        steps.append(n)
    return returns, steps


def _shipped_inplace_binary() -> str:
    """The name of a shipped in-place binary agent (skips where the zoo has none)."""
    for run in rf.zoo_runs():
        info = rf.run_info(run)
        if info["env_id"] == IN_PLACE and info["env_kwargs"].get("action_mode") == "binary":
            return run.name
    pytest.skip("no in-place binary agent in agents/zoo/")


@pytest.mark.slow
def test_rl_zoo3_enjoys_a_zoo_agent_in_its_layout(tmp_path):
    from vllsa_gym.cli import main

    agent = _shipped_inplace_binary()
    assert main(["export", agent, "--rl-zoo", str(tmp_path / "rl-zoo")]) == 0
    result = _rl_zoo("enjoy", "--algo", "ppo", "--env", IN_PLACE, "-f", tmp_path / "rl-zoo", "--exp-id", 1,
                     "--no-render", "-n", 200, cwd=tmp_path)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    rewards = [float(x) for x in re.findall(r"Episode Reward: (-?[\d.]+)", result.stdout)]
    # the agent in the env of its card as our own pickle-free runner plays it on today's
    # model: rl-zoo3 runs the trained agent, not an untrained one (the card's return is of the model it was
    # trained on)
    returns, steps = _exported_agent_returns(rf.ZOO_DIR / agent, seeds=range(3))
    assert rewards and all(abs(r - np.mean(returns)) < 0.1 for r in rewards), (rewards, returns)
    assert f"Episode Length {steps[0]}" in result.stdout
    again = main(["export", agent, "--rl-zoo", str(tmp_path / "rl-zoo")])
    assert again == 0 and (tmp_path / "rl-zoo" / "ppo" / "vllsa_gym-InPlaceHop-v0_2").is_dir()
