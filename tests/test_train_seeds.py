"""``vllsa train --seeds/--sweep/--ray``: one run per (sweep point, seed), on a real local Ray, resumable, summarised."""

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from vllsa_gym.agents import runs as rf
from vllsa_gym.agents import seeds as sd
from vllsa_gym.agents.config import AgentConfigError
from vllsa_gym.agents.train import TrainRequest

IN_PLACE = "vllsa_gym/InPlaceHop-v0"
TINY_PPO = {IN_PLACE: {"n_envs": 1, "n_timesteps": 128, "policy": "MlpPolicy", "normalize": True, "n_steps": 32,
                       "batch_size": 32, "n_epochs": 1, "policy_kwargs": "dict(net_arch=dict(pi=[8], vf=[8]))"}}
SHORT = {"max_time": 1.0}  # episodes cut after the landing: the machinery is under test, not the hop
RAY_CPUS = 2


@pytest.fixture(scope="module")
def hp_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hyperparams")
    (folder / "ppo.yml").write_text(yaml.safe_dump(TINY_PPO))
    return folder


def _request(hp_dir, runs_dir, **kw):
    base = dict(env_id=IN_PLACE, algo="ppo", timesteps=128, n_envs=2, eval_episodes=1, eval_freq=64,
                checkpoint_freq=64, progress=False, runs_dir=runs_dir, hyperparams_dir=hp_dir,
                env_kwargs=dict(SHORT), name="grp")
    return TrainRequest(**{**base, **kw})


@pytest.mark.slow
def test_two_seeds_train_in_parallel_on_a_local_ray(hp_dir, tmp_path, monkeypatch):
    ray = pytest.importorskip("ray")
    from vllsa_gym.scale_out import RAY_LOCAL, ray_mapper

    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    requests = sd.plan_runs(_request(hp_dir, tmp_path), [0, 1])
    mapper = ray_mapper(RAY_LOCAL, workers=RAY_CPUS)
    try:
        assert ray.cluster_resources()["CPU"] == RAY_CPUS
        runs = sd.train_group(requests, mapper, progress=False, log=lambda _: None)
    finally:
        mapper.shutdown()
    assert [r.name for r in runs] == ["grp-s0", "grp-s1"]
    cards = [json.loads((r / rf.CARD).read_text()) for r in runs]
    assert [c["seed"] for c in cards] == [0, 1] and all(c["n_envs"] == 2 and c["timesteps"] == 128 for c in cards)
    assert all(c["wall_time_s"] > 0 and c["samples_per_s"] > 0 and "git_commit" in c for c in cards)
    assert cards[0]["vec_env"] == "native"
    files = sd.write_group_summary(runs, tmp_path / "grp-seeds")
    summary = json.loads(files[1].read_text())["grp"]
    lifts = [c["evaluation"]["lift_mean"] for c in cards]
    assert summary["seeds"] == [0, 1]
    assert summary["lift_mean"]["mean"] == pytest.approx(np.mean(lifts))
    assert summary["lift_mean"]["sd"] == pytest.approx(np.std(lifts, ddof=1))
    assert "| grp | 0 1 |" in files[0].read_text()
    import matplotlib.image

    image = matplotlib.image.imread(files[2])
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 300 and image.std() > 0


@pytest.mark.slow
def test_a_rerun_skips_finished_seeds_and_resumes_an_interrupted_one(hp_dir, tmp_path):
    requests = sd.plan_runs(_request(hp_dir, tmp_path), [0, 1])
    runs = sd.train_group(requests, progress=False, log=lambda _: None)
    finished = (runs[0] / rf.CARD).read_text()
    # seed 1 "killed" after its 64-step checkpoint: no final model, no card, a config saying it had started
    cut = runs[1]
    for name in (rf.CARD, rf.MODEL, rf.VECNORM):
        (cut / name).unlink()
    for path in (cut / rf.CHECKPOINTS).glob("*128_steps*"):
        path.unlink()
    config = json.loads((cut / rf.CONFIG).read_text())
    config["segments"] = []
    (cut / rf.CONFIG).write_text(json.dumps(config))
    assert [sd.run_state(r) for r in requests] == ["done", "resume"]
    said = []
    sd.train_group(requests, progress=False, log=said.append)
    assert said == ["grp-s0: finished, skipped", "grp-s1: resumed"]
    assert (runs[0] / rf.CARD).read_text() == finished
    card = json.loads((cut / rf.CARD).read_text())
    assert card["timesteps"] == 128 and [(s["from"], s["to"]) for s in card["segments"]] == [(64, 128)]


def test_sweep_points_name_the_runs_and_set_the_hyperparameters(hp_dir, tmp_path):
    sweep = sd.parse_sweep(["learning_rate=3e-4,1e-3", "n_epochs=1,2"])
    assert sweep == {"learning_rate": [3e-4, 1e-3], "n_epochs": [1, 2]}
    nets = sd.parse_sweep(['policy_kwargs="dict(net_arch=[64, 64])","dict(net_arch=[32])"', "clip_range=lin_0.2,0.1"])
    assert nets == {"policy_kwargs": ["dict(net_arch=[64, 64])", "dict(net_arch=[32])"], "clip_range": ["lin_0.2", 0.1]}
    requests = sd.plan_runs(_request(hp_dir, tmp_path, n_envs=None), [5], sweep)
    assert [r.name for r in requests] == ["grp-learning_rate=0.0003-n_epochs=1-s5", "grp-learning_rate=0.0003-n_epochs=2-s5",
                                          "grp-learning_rate=0.001-n_epochs=1-s5", "grp-learning_rate=0.001-n_epochs=2-s5"]
    assert requests[3].hyperparams == {"learning_rate": 1e-3, "n_epochs": 2}
    assert {r.n_envs for r in requests} == {sd_default_envs()}  # fixed in the driver: one env per core
    assert sd.group_key(tmp_path / requests[1].name) == "grp-learning_rate=0.0003-n_epochs=2"


def sd_default_envs() -> int:
    import os

    return os.cpu_count() or 1


@pytest.mark.parametrize("items, message", [
    (["learning_rate"], r"--sweep 'learning_rate' is not valid; valid: NAME=V1,V2"),
    (["lr=1,2"], r"hyper-parameter 'lr' is not one of PPO's; valid: \[.*'learning_rate'"),
    (["n_epochs=1", "n_epochs=2"], r"names 'n_epochs' twice"),
])
def test_bad_sweeps_name_the_value_and_what_is_valid(hp_dir, tmp_path, items, message):
    with pytest.raises(AgentConfigError, match=message):
        sd.plan_runs(_request(hp_dir, tmp_path), [0], sd.parse_sweep(items))


def test_cli_refuses_bad_seeds_and_workers_without_ray(tmp_path):
    for extra, message in ((["--seeds", "0", "0"], "--seeds [0, 0]; valid: distinct integers >= 0"),
                           (["--seeds", "0", "--workers", "2"], "--workers 2 needs --ray local"),
                           (["--seeds", "0", "--ray", "nohost"], "Ray address 'nohost'; valid:")):
        proc = subprocess.run([sys.executable, "-m", "vllsa_gym.cli", "train", "--env", IN_PLACE, "--algo", "ppo",
                               "--runs-dir", str(tmp_path), *extra], capture_output=True, text=True, timeout=120)
        assert proc.returncode != 0 and message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
