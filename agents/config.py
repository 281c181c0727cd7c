"""Which algorithm fits which action mode, and the hyper-parameter files (rl-baselines3-zoo layout).

``agents/hyperparams/<algo>.yml`` maps env ids to the zoo's keys: ``n_envs``,
``n_timesteps``, ``policy``, ``normalize`` (bool or a dict as a string),
``policy_kwargs`` (a Python expression as a string, ``nn`` in scope), schedules
as ``lin_<value>``; every other key goes to the algorithm's constructor, as in
``rl_zoo3.exp_manager.ExperimentManager``.

| algo | action modes |
| --- | --- |
| ``ppo`` | binary, levels, continuous, stiffness+vmc, stiffness |
| ``dqn`` | binary, levels |
| ``sac`` | continuous, stiffness+vmc, stiffness |

``stiffness`` is the monopod's (``vllsa_gym/MonopodHop-v0``): the policy sets k_l, the Raibert
controller hops; it is a Box mode (with the env's ``stiffness_levels`` it is Discrete, for PPO).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path

HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
"""Folder of the ``<algo>.yml`` files."""
DISCRETE_MODES = ("binary", "levels")
BOX_MODES = ("continuous", "stiffness+vmc", "stiffness")
ALGO_MODES = {"ppo": DISCRETE_MODES + BOX_MODES, "dqn": DISCRETE_MODES, "sac": BOX_MODES}
"""Action modes each algorithm can learn."""
DEFAULT_MODE = {"ppo": "binary", "dqn": "binary", "sac": "continuous"}
"""Action mode when ``--action-mode`` is not given."""
ZOO_ONLY_KEYS = ("n_envs", "n_timesteps", "normalize", "policy", "policy_kwargs")
"""Keys of a zoo entry that are not constructor arguments of the algorithm."""
UNSUPPORTED_ZOO_KEYS = ("env_wrapper", "frame_stack", "callback", "vec_env_wrapper", "noise_type", "noise_std")
"""Zoo keys this trainer does not implement (an error rather than a silent difference)."""
_LINEAR_PREFIX = "lin_"


class AgentConfigError(ValueError):
    """A bad algorithm, env, action mode or hyper-parameter file (the message says what is valid)."""


@dataclass
class Hyperparams:
    """One zoo entry, split into what the trainer and what the algorithm takes."""

    n_envs: int
    n_timesteps: int
    policy: str
    normalize: dict
    """VecNormalize keyword arguments; empty when ``normalize`` is false."""
    policy_kwargs: dict
    algo_kwargs: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict)
    """The entry as written in the file (for the card)."""


def algo_class(algo: str):
    """The SB3 class of ``algo``; AgentConfigError listing the valid names otherwise."""
    check_algo(algo)
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "dqn": sb3.DQN, "sac": sb3.SAC}[algo]


def check_algo(algo: str) -> None:
    """AgentConfigError unless ``algo`` is one of :data:`ALGO_MODES`."""
    if algo not in ALGO_MODES:
        raise AgentConfigError(f"algorithm {algo!r} is not known; valid: {sorted(ALGO_MODES)}")


def check_env(env_id: str) -> None:
    """AgentConfigError unless ``env_id`` is a registered leg env."""
    from vllsa_gym.envs import ENV_IDS

    if env_id not in ENV_IDS:
        raise AgentConfigError(f"env id {env_id!r} is not known; valid: {list(ENV_IDS)}")


def check_pairing(algo: str, action_mode: str) -> None:
    """AgentConfigError unless ``algo`` can learn ``action_mode`` (naming the algorithms that can)."""
    check_algo(algo)
    all_modes = DISCRETE_MODES + BOX_MODES
    if action_mode not in all_modes:
        raise AgentConfigError(f"action mode {action_mode!r} is not known; valid: {list(all_modes)}")
    if action_mode not in ALGO_MODES[algo]:
        fits = [a for a, modes in ALGO_MODES.items() if action_mode in modes]
        kind = "discrete" if action_mode in DISCRETE_MODES else "continuous (Box)"
        raise AgentConfigError(f"algorithm {algo!r} cannot learn the {kind} action mode {action_mode!r}; "
                               f"valid: the algorithms {fits} for {action_mode!r}, or with {algo!r} the "
                               f"action modes {list(ALGO_MODES[algo])}")


def load_hyperparams(algo: str, env_id: str, folder: Path = HYPERPARAMS_DIR, overrides: dict | None = None) -> Hyperparams:
    """The zoo entry of ``env_id`` in ``folder/<algo>.yml``, pre-processed like rl-zoo3 does.

    ``overrides`` (a sweep point, e.g. ``{"learning_rate": 1e-3}``) replace or add keys of the entry
    before it is processed; each must be a zoo key or an argument of the algorithm's constructor.
    """
    import yaml

    check_algo(algo)
    path = folder / f"{algo}.yml"
    try:
        table = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise AgentConfigError(f"hyper-parameter file {path} is not readable YAML ({err})") from None
    if not isinstance(table, dict) or env_id not in table:
        keys = sorted(table) if isinstance(table, dict) else []
        raise AgentConfigError(f"{path} has no entry for env {env_id!r}; it has {keys}")
    raw = {**table[env_id], **check_overrides(algo, overrides or {})}
    bad = [k for k in raw if k in UNSUPPORTED_ZOO_KEYS]
    if bad:
        raise AgentConfigError(f"{path}:{env_id} uses zoo key(s) {bad} that vllsa train does not implement; "
                               f"supported: {list(ZOO_ONLY_KEYS)} and the {algo.upper()} constructor's arguments")
    kwargs = {k: _schedule(v) for k, v in raw.items() if k not in ZOO_ONLY_KEYS}
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    return Hyperparams(n_envs=int(raw.get("n_envs", 1)), n_timesteps=int(float(raw["n_timesteps"])),
                       policy=str(raw.get("policy", "MlpPolicy")), normalize=_normalize(raw.get("normalize", False), path),
                       policy_kwargs=_policy_kwargs(raw.get("policy_kwargs", {}), path), algo_kwargs=kwargs, raw=raw)


def hyperparameter_names(algo: str) -> list[str]:
    """The keys a sweep may set for ``algo``: ``normalize``, ``policy_kwargs`` and the constructor's arguments
    (``n_envs`` and ``n_timesteps`` have their own options, ``--n-envs`` and ``--timesteps``)."""
    import inspect

    skip = {"self", "policy", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model"}
    params = inspect.signature(algo_class(algo).__init__).parameters
    return sorted(set(ZOO_ONLY_KEYS) - {"policy", "n_envs", "n_timesteps"} | {k for k in params if k not in skip})


def check_overrides(algo: str, overrides: dict) -> dict:
    """``overrides`` if every key is a hyper-parameter of ``algo``; AgentConfigError naming the bad key."""
    valid = hyperparameter_names(algo)
    for key in overrides:
        if key not in valid:
            raise AgentConfigError(f"hyper-parameter {key!r} is not one of {algo.upper()}'s; valid: {valid}")
    return dict(overrides)


def _normalize(value, path: Path) -> dict:
    """VecNormalize kwargs from the zoo's ``normalize`` (bool, dict, or a dict as a string)."""
    if isinstance(value, str):
        value = _literal(value, "normalize", path)
    if value is True:
        return {"norm_obs": True, "norm_reward": True}
    if value is False or value is None:
        return {}
    if isinstance(value, dict):
        return dict(value)
    raise AgentConfigError(f"{path}: normalize = {value!r}; valid: true, false or a dict of VecNormalize arguments")


def _policy_kwargs(value, path: Path) -> dict:
    """``policy_kwargs`` as the zoo evaluates it (a string with ``nn`` and ``dict`` in scope)."""
    if isinstance(value, dict):
        return value
    from torch import nn

    try:
        result = eval(compile(ast.parse(value, mode="eval"), str(path), "eval"), {"__builtins__": {}},
                      {"dict": dict, "nn": nn})
    except Exception as err:  # noqa: BLE001 - any error in the expression
        raise AgentConfigError(f"{path}: policy_kwargs {value!r} is not a valid expression ({err}); "
                               "valid: e.g. \"dict(net_arch=[64, 64], activation_fn=nn.Tanh)\"") from None
    if not isinstance(result, dict):
        raise AgentConfigError(f"{path}: policy_kwargs {value!r} gives a {type(result).__name__}; valid: a dict")
    return result


def _literal(text: str, key: str, path: Path):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        raise AgentConfigError(f"{path}: {key} = {text!r} is not a Python literal") from None


def _schedule(value):
    """``lin_<v>`` becomes a linear schedule from v to 0 (the zoo's convention)."""
    if isinstance(value, str) and value.startswith(_LINEAR_PREFIX):
        start = float(value[len(_LINEAR_PREFIX):])
        return lambda progress_remaining: progress_remaining * start
    return value
