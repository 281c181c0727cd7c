"""``vllsa export``: a trained SB3 MLP as the robot's ``vllsa-mlp`` files (npz + json), checked against SB3.

The file format and its numpy loader are :mod:`vllsa_gym.deploy.policies`
(:func:`~vllsa_gym.deploy.policies.save_mlp`, :func:`~vllsa_gym.deploy.policies.load_policy`).
Unlike SB3's ONNX recipe, the export carries the VecNormalize observation
statistics (``obs_mean``, ``obs_std`` = sqrt(var + eps), ``obs_clip``) and the
action mapping (mode, levels, VMC residual, decimation, gain set), so the robot
needs neither pickle, torch nor SB3.

| algo | network exported | action |
| --- | --- | --- |
| PPO | ``mlp_extractor.policy_net`` + ``action_net`` | argmax of the logits / the Gaussian mean clipped to [-1, 1] |
| DQN | ``q_net.q_net`` | argmax of the Q-values |
| SAC | not exportable in vllsa-mlp v1 (its tanh output squashing has no field in the format) | - |

After writing, the export is checked: observations recorded from episodes of
the SB3 policy are fed to both; discrete actions must be identical and box
actions agree to :data:`MAX_ABS_DIFF`.

``onnx=True`` also writes ``STEM.onnx`` (raw observation in, the normalisation
inside the graph, the network output out) whose ``metadata_props`` carry what a
runtime needs besides the graph (:func:`onnx_metadata`): how the output becomes
an action, the action mapping, the decimation, the gain set, the env, and where
the normaliser's statistics came from. It is checked like the npz export, with
onnxruntime where installed, else onnx's reference evaluator (:func:`run_onnx`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vllsa_gym.agents import runs as rf
from vllsa_gym.agents.evaluate import agent_name

MAX_ABS_DIFF = 1e-5
"""Largest allowed difference between exported and SB3 box actions."""
ONNX_OPSET = 17
ONNX_FORMAT = "vllsa-mlp-onnx"
"""``metadata_props["vllsa.format"]`` of an exported ONNX policy; ``vllsa.version`` is :data:`ONNX_VERSION`."""
ONNX_VERSION = 1
_ACTIVATION_NAMES = {"Tanh": "tanh", "ReLU": "relu"}
"""torch activation modules and their vllsa-mlp names."""
CHECK_FILE = "policy_check.json"


class ExportError(ValueError):
    """The model cannot be written as vllsa-mlp, or the written file does not act like the model."""


def _sequential_layers(modules) -> tuple[list[tuple[np.ndarray, np.ndarray]], str]:
    """(w, b) pairs (w as (in, out)) and the one activation of a stack of Linear / activation modules."""
    from torch import nn

    layers, activations = [], set()
    for m in modules:
        if isinstance(m, nn.Linear):
            layers.append((m.weight.detach().cpu().double().numpy().T.copy(), m.bias.detach().cpu().double().numpy().copy()))
        elif type(m).__name__ in _ACTIVATION_NAMES:
            activations.add(_ACTIVATION_NAMES[type(m).__name__])
        elif isinstance(m, (nn.Flatten, nn.Identity)):
            continue
        else:
            raise ExportError(f"layer {type(m).__name__} has no vllsa-mlp equivalent; valid: Linear, "
                              f"{sorted(_ACTIVATION_NAMES)}")
    if len(activations) > 1:
        raise ExportError(f"the network mixes activations {sorted(activations)}; vllsa-mlp has one")
    return layers, activations.pop() if activations else "identity"


def unexportable_reason(algo: str, use_sde: bool = False, squash_output: bool = False) -> str | None:
    """Why an agent of ``algo`` (with PPO's ``use_sde`` / ``squash_output``) has no vllsa-mlp export, or None.

    The one rule :func:`network_layers` applies to a trained model and ``vllsa train --export`` to the
    hyper-parameters before it trains."""
    if algo == "sac":
        return ("SAC cannot be exported as vllsa-mlp v1: its actions are tanh(network output) and the format has "
                "no output activation; valid: a PPO (any action mode) or DQN agent")
    if algo == "ppo" and (use_sde or squash_output):
        return "a PPO policy with gSDE / squashed output cannot be exported; train without use_sde"
    return None


def network_layers(model) -> tuple[list[tuple[np.ndarray, np.ndarray]], str]:
    """The deterministic action network of an SB3 PPO or DQN MLP as (layers, activation)."""
    from stable_baselines3 import DQN, PPO, SAC
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if isinstance(model, SAC):
        raise ExportError(unexportable_reason("sac"))
    if isinstance(model, PPO):
        policy = model.policy
        reason = unexportable_reason("ppo", getattr(policy, "use_sde", False), getattr(policy, "squash_output", False))
        if reason:
            raise ExportError(reason)
        extractor, modules = policy.pi_features_extractor, [*policy.mlp_extractor.policy_net, policy.action_net]
    elif isinstance(model, DQN):
        extractor, modules = model.q_net.features_extractor, list(model.q_net.q_net)
    else:
        raise ExportError(f"{type(model).__name__} cannot be exported; valid: PPO or DQN")
    if not isinstance(extractor, FlattenExtractor):
        raise ExportError(f"features extractor {type(extractor).__name__} cannot be exported; valid: FlattenExtractor "
                          "(policy 'MlpPolicy')")
    return _sequential_layers(modules)


def obs_normalisation(obs_stats, size: int) -> tuple[np.ndarray, np.ndarray, float | None]:
    """(mean, std, clip) applying VecNormalize's ``clip((obs - mean) / sqrt(var + eps), ±clip_obs)``."""
    if obs_stats is None or not obs_stats.norm_obs:
        return np.zeros(size), np.ones(size), None
    rms = obs_stats.obs_rms
    return (np.asarray(rms.mean, dtype=float), np.sqrt(np.asarray(rms.var, dtype=float) + obs_stats.epsilon),
            float(obs_stats.clip_obs))


def record_observations(agent, env, episodes: int) -> np.ndarray:
    """Observations of ``episodes`` episodes of ``agent`` in ``env`` (seeds 0, 1, ...), stacked."""
    from vllsa_gym.agents.callbacks import MAX_EVAL_STEPS

    rows = []
    for seed in range(episodes):
        obs, _ = env.reset(seed=seed)
        agent.reset()
        for _ in range(MAX_EVAL_STEPS):
            rows.append(np.array(obs, dtype=np.float32))
            obs, _, terminated, truncated, _ = env.step(agent.act(obs))
            if terminated or truncated:
                break
    return np.stack(rows)


def sb3_raw_output(agent, observations: np.ndarray) -> np.ndarray:
    """The SB3 network's output before the action is chosen: logits (PPO discrete), the Gaussian mean
    (PPO box) or the Q-values (DQN), for a batch of raw observations."""
    import torch
    from stable_baselines3 import DQN

    x = torch.as_tensor(np.stack([agent.normalize(o) for o in observations]))
    with torch.no_grad():
        if isinstance(agent.model, DQN):
            return agent.model.q_net(x).numpy()
        policy = agent.model.policy  # not get_distribution(): torch's Categorical renormalises the logits
        features = policy.extract_features(x, policy.pi_features_extractor)
        return policy.action_net(policy.mlp_extractor.forward_actor(features)).numpy()


def compare(agent, exported, observations: np.ndarray) -> dict:
    """How the exported policy's actions (and raw outputs) differ from the SB3 agent's on ``observations``."""
    ours = [exported.act(o) for o in observations]
    theirs = [agent.act(o) for o in observations]
    raw = np.abs(np.stack([exported.forward(o) for o in observations]) - sb3_raw_output(agent, observations))
    report = {"discrete": agent.discrete, "n_obs": len(observations), "max_abs_diff_raw": float(raw.max())}
    if agent.discrete:
        mismatches = int(sum(int(a) != int(b) for a, b in zip(ours, theirs)))
        return {**report, "mismatches": mismatches, "max_abs_diff": float(mismatches)}
    diff = np.abs(np.asarray(ours, dtype=float) - np.asarray(theirs, dtype=float))
    return {**report, "mismatches": int((diff > MAX_ABS_DIFF).any(axis=1).sum()), "max_abs_diff": float(diff.max())}


def export_run(run: str | Path, stem: Path | None = None, onnx: bool = False, check_episodes: int = 3) -> dict:
    """Write ``stem.npz`` + ``stem.json`` for ``run``, check them against SB3, return a report.

    Raises:
        ExportError: the model cannot be written as vllsa-mlp, or the check fails.
    """
    import gymnasium as gym

    from vllsa_gym.deploy.policies import load_policy, save_mlp

    agent = rf.AgentPolicy(run)
    layers, activation = network_layers(agent.model)
    env = gym.make(agent.info["env_id"], **agent.info["env_kwargs"])
    rf.check_env_matches(agent.info, agent.model, env, agent.run)
    base = env.unwrapped
    mean, std, clip = obs_normalisation(agent.obs_stats, env.observation_space.shape[0])
    stem = Path(stem) if stem is not None else agent.run / rf.EXPORT_STEM
    files = list(save_mlp(stem, layers, mean, std, base.action_mode, decimation=int(base.decimation),
                          activation=activation, obs_clip=clip, n_levels=_n_levels(base.actions),
                          vmc_residual=float(base.actions.vmc_residual), gains=base.gains_name))
    exported = load_policy(stem).policy
    observations = record_observations(agent, env, check_episodes)
    env.close()
    check = compare(agent, exported, observations)
    report = {"run": str(agent.run), "stem": str(stem), "check": check, "files": [str(p) for p in files]}
    if onnx:
        metadata = onnx_metadata(agent, json.loads(stem.with_suffix(".json").read_text()))
        report["files"].append(str(write_onnx(layers, activation, mean, std, clip, stem, observations, metadata)))
    check_path = stem.parent / CHECK_FILE
    # the file travels with the folder (the zoo ships it): names, not the paths of the machine that exported it
    portable = {"run": agent_name(agent.run, agent.info), "stem": stem.name, "check": check,
                "files": [Path(f).name for f in report["files"]]}
    check_path.write_text(json.dumps(portable, indent=2) + "\n")
    report["files"].append(str(check_path))
    if check["mismatches"]:
        raise ExportError(f"exported policy {stem} differs from the SB3 model on {check['mismatches']} of "
                          f"{check['n_obs']} observations (max |Δ| {check['max_abs_diff']:.3g}; allowed "
                          f"{MAX_ABS_DIFF:g}, discrete: none)")
    return report


ROBOT_PATH_KEY = "robot_path"
"""The card's entry of the robot-path check (:func:`export_and_check`)."""


def export_and_check(run: str | Path, stem: Path | None = None, onnx: bool = True, check_episodes: int = 3) -> dict:
    """Export ``run`` (:func:`export_run`), check the export on the robot path
    (:func:`~vllsa_gym.agents.robot_check.check_robot_path`) and record the verdict in its card
    (``robot_path``); return the export report with ``robot_path`` added."""
    from vllsa_gym.agents.robot_check import check_robot_path

    report = export_run(run, stem, onnx=onnx, check_episodes=check_episodes)
    verdict = check_robot_path(Path(report["stem"]).with_suffix(".json")).to_card()
    path = rf.resolve_run(run) / rf.CARD
    if path.is_file():
        card = rf.read_json(path)
        card[ROBOT_PATH_KEY] = verdict
        path.write_text(json.dumps(card, indent=2, default=str) + "\n")
    return {**report, ROBOT_PATH_KEY: verdict}


def _n_levels(actions) -> int:
    """Slider positions of ``levels`` mode of an env's action adapter (old adapters keep only the array)."""
    n = getattr(actions, "n_levels", None)
    return int(n) if n is not None else len(actions.levels)


def load_exported(stem: str | Path):
    """The numpy runner of an exported policy (a :class:`~vllsa_gym.policy.Policy`; no torch, no SB3)."""
    from vllsa_gym.deploy.policies import load_policy

    return load_policy(stem).policy


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def onnx_metadata(agent, mlp: dict) -> dict[str, str]:
    """The ``metadata_props`` of the ONNX export: every value a string (JSON where it is structured).

    ``mlp`` is the vllsa-mlp JSON just written (the one source of the action mapping,
    decimation and gain set). Keys:

    =========================  =====================================================================
    ``vllsa.format/version``   :data:`ONNX_FORMAT`, :data:`ONNX_VERSION`
    ``vllsa.output``           ``logits`` (PPO, discrete), ``q_values`` (DQN) or ``action_mean`` (PPO, box)
    ``vllsa.action_rule``      ``argmax`` (the action index) or ``clip(-1, 1)`` (the box action)
    ``vllsa.action``           JSON ``{"mode", "n_levels", "vmc_residual"}``: the env's action mapping
    ``vllsa.decimation``       controller ticks (1 kHz) per policy step
    ``vllsa.gains``            the VMC gain set the policy was trained under
    ``vllsa.normaliser``       JSON: ``in_graph`` (true: feed raw observations), ``source`` (the run's
                               VecNormalize file or ``none``), its ``sha256``, ``count`` (samples its
                               statistics saw), ``epsilon``, ``clip``
    ``vllsa.env_id/env_kwargs``  the env (and keyword arguments, JSON) the agent was trained in
    ``vllsa.run``, ``vllsa.algo``, ``vllsa.vllsa_gym_version``  provenance
    =========================  =====================================================================
    """
    import vllsa_gym

    stats = agent.obs_stats
    normalises = stats is not None and stats.norm_obs
    normaliser = {"in_graph": True, "source": rf.VECNORM if normalises else "none",
                  "sha256": _sha256(agent.run / rf.VECNORM) if normalises else None,
                  "count": float(stats.obs_rms.count) if normalises else None,
                  "epsilon": float(stats.epsilon) if normalises else None, "clip": mlp["obs_clip"]}
    output = "q_values" if agent.algo == "dqn" else "logits" if agent.discrete else "action_mean"
    return {
        "vllsa.format": ONNX_FORMAT, "vllsa.version": str(ONNX_VERSION),
        "vllsa.output": output, "vllsa.action_rule": "argmax" if agent.discrete else "clip(-1, 1)",
        "vllsa.action": json.dumps(mlp["action"]), "vllsa.decimation": str(mlp["decimation"]),
        "vllsa.gains": mlp["gains"], "vllsa.normaliser": json.dumps(normaliser),
        "vllsa.env_id": agent.info["env_id"], "vllsa.env_kwargs": json.dumps(agent.info["env_kwargs"]),
        "vllsa.run": agent_name(agent.run, agent.info), "vllsa.algo": agent.algo,
        "vllsa.vllsa_gym_version": vllsa_gym.__version__,
    }


def run_onnx(path: str | Path, observations: np.ndarray) -> np.ndarray:
    """The ONNX policy's output for a batch of raw observations: onnxruntime where installed, else onnx's
    reference evaluator (pure Python, slow, for checks)."""
    batch = np.asarray(observations, dtype=np.float32)
    try:
        import onnxruntime
    except ImportError:
        from onnx.reference import ReferenceEvaluator

        return ReferenceEvaluator(str(path)).run(None, {"obs": batch})[0]
    return onnxruntime.InferenceSession(str(path)).run(None, {"obs": batch})[0]


def write_onnx(layers, activation: str, mean, std, clip, stem: Path, observations: np.ndarray,
               metadata: dict[str, str]) -> Path:
    """``stem.onnx``: raw observation in, network output (logits / Q-values / action mean) out, the
    normalisation inside the graph, ``metadata`` (:func:`onnx_metadata`) as ``metadata_props``; checked
    against the network on ``observations``."""
    import onnx
    import torch
    from torch import nn

    act = {"tanh": nn.Tanh, "relu": nn.ReLU, "identity": nn.Identity}[activation]
    modules = []
    for k, (w, b) in enumerate(layers):
        lin = nn.Linear(*w.shape)
        lin.weight.data = torch.tensor(w.T, dtype=torch.float32)
        lin.bias.data = torch.tensor(b, dtype=torch.float32)
        modules += [lin] + ([act()] if k < len(layers) - 1 else [])

    class _Net(nn.Module):
        def __init__(self):
            super().__init__()
            self.register_buffer("mean", torch.tensor(mean, dtype=torch.float32))
            self.register_buffer("std", torch.tensor(std, dtype=torch.float32))
            self.body = nn.Sequential(*modules)

        def forward(self, obs):
            x = (obs - self.mean) / self.std
            if clip is not None:
                x = torch.clamp(x, -clip, clip)
            return self.body(x)

    path = stem.with_suffix(".onnx")
    net = _Net().eval()
    try:
        torch.onnx.export(net, (torch.zeros(1, len(mean)),), str(path), input_names=["obs"], output_names=["output"],
                          dynamic_axes={"obs": {0: "batch"}, "output": {0: "batch"}}, opset_version=ONNX_OPSET,
                          dynamo=False)
    except Exception as err:  # noqa: BLE001 - report any exporter failure
        raise ExportError(f"ONNX export to {path} failed ({type(err).__name__}: {err}); the npz + json export "
                          "is written and valid") from None
    model = onnx.load(str(path))
    onnx.helper.set_model_props(model, metadata)
    model.doc_string = (f"{metadata['vllsa.run']}: raw observation in, {metadata['vllsa.output']} out; "
                        f"action = {metadata['vllsa.action_rule']} (see metadata_props)")
    onnx.save(model, str(path))
    out = run_onnx(path, observations)
    with torch.no_grad():
        ref = net(torch.tensor(observations, dtype=torch.float32)).numpy()
    if not np.allclose(out, ref, atol=MAX_ABS_DIFF):
        raise ExportError(f"{path} differs from the network by {np.abs(out - ref).max():.3g}")
    return path
