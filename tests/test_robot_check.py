"""The robot-path check of an exported agent (agents/robot_check.py): verdicts, and the card's ``robot_path``.

The parity itself (VS, cHS, a zoo agent: env against the bus) is
``tests/test_deploy_runtime.py::test_runtime_hops_as_the_env_at_decimation_20``, which calls
:func:`check_robot_path`.
"""

import json
from types import SimpleNamespace

import pytest
import yaml

from vllsa_gym.agents import runs as rf
from vllsa_gym.agents.robot_check import LIFT_RTOL, check_robot_path, compare_hops
from vllsa_gym.agents.train import TrainRequest, train
from vllsa_gym.deploy.policies import ConstantPolicy, LoadedPolicy
from vllsa_gym.deploy.runtime import Outcome

HOP = [(0, "EXTENSION"), (120, "RETRACTION"), (200, "EXTEND_BACK"), (420, "LANDING"), (470, "STANCE")]
DONE = SimpleNamespace(outcome=Outcome.COMPLETED, faults=[], detail="completed")


def test_same_hop_within_a_tick_and_1_percent_passes():
    bus = [(t + (1 if p == "LANDING" else 0), p) for t, p in HOP]
    report = compare_hops("x", HOP, 0.40, bus, 0.40 * (1 + LIFT_RTOL / 2), DONE)
    assert report.passed and report.reason == "" and report.max_tick_error == 1


@pytest.mark.parametrize("bus, lift, result, reason", [
    ([(t + (2 if p == "LANDING" else 0), p) for t, p in HOP], 0.40, DONE,
     "LANDING entered 422 ticks after the jump on the bus, 420 in the env (allowed: ±1)"),
    (HOP[:3] + HOP[4:], 0.40, DONE, "phases on the bus ['EXTENSION', 'RETRACTION', 'EXTEND_BACK', 'STANCE']"),
    (HOP, 0.41, DONE, "foot lift 0.4100 m on the bus, 0.4000 m in the env (2.50 %, allowed 1 %)"),
    (HOP, 0.40, SimpleNamespace(outcome=Outcome.FAULT, faults=["x"], detail="knee out of range"),
     "the runtime ended FAULT: knee out of range"),
])
def test_each_difference_fails_and_is_named(bus, lift, result, reason):
    report = compare_hops("x", HOP, 0.40, bus, lift, result)
    assert report.passed is False and reason in report.reason


def test_a_boom_policy_has_no_robot_path():
    report = check_robot_path(LoadedPolicy("b", ConstantPolicy(1), "binary", decimation=20, gains="boom"))
    assert not report.supported and report.passed is None and "no boom on the robot side" in report.reason


@pytest.mark.slow
def test_train_export_records_the_robot_path_in_the_card(tmp_path):
    pytest.importorskip("mujoco")
    hp = {"vllsa_gym/InPlaceHop-v0": {"n_envs": 1, "n_timesteps": 64, "policy": "MlpPolicy", "normalize": True,
                                      "n_steps": 32, "batch_size": 32, "n_epochs": 1,
                                      "policy_kwargs": "dict(net_arch=dict(pi=[8], vf=[8]))"}}
    (tmp_path / "ppo.yml").write_text(yaml.safe_dump(hp))
    run = train(TrainRequest(env_id="vllsa_gym/InPlaceHop-v0", algo="ppo", timesteps=64, n_envs=2, eval_episodes=1,
                             progress=False, runs_dir=tmp_path / "runs", hyperparams_dir=tmp_path, name="r",
                             export=True))
    card = json.loads((run / rf.CARD).read_text())
    verdict = card["robot_path"]
    assert verdict["supported"] and verdict["outcome"] == "COMPLETED", verdict
    assert [p for _, p in verdict["env_changes"]][0] == "EXTENSION" and verdict["env_lift"] > 0.01
    assert verdict["passed"] == (verdict["max_tick_error"] <= 1 and verdict["lift_rel_error"] <= LIFT_RTOL)
    assert (run / "policy.json").is_file() and (run / "policy.onnx").is_file()
