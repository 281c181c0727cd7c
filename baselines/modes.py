"""The paper's four actuation modes (Sec. V-A) and a random floor, as :class:`~vllsa_gym.policy.Policy` objects.

| name | the VLLSA | stiffness command |
| --- | --- | --- |
| ``dMD`` | disconnected from the knee (``vllsa_connected=False``) | - |
| ``cLS`` | connected | held at low stiffness, from the start |
| ``cHS`` | connected | held at high stiffness |
| ``VS`` | connected | bang-bang: low during leg retraction, high otherwise (Sec. IV-B) |
| ``random`` | connected | a uniformly random action every step (a floor) |

Every mode runs the same VMC gains and the same initial state; only the
stiffness differs (the paper's fair comparison).  A :class:`Baseline` bundles
what the bench needs to run a mode: the env keyword arguments, the reset
options and a factory for the policy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from vllsa_gym.observation import phase_of
from vllsa_gym.phases import vs_schedule


class ConstantStiffness:
    """Holds low or high stiffness whatever the observation."""

    def __init__(self, env, high: bool):
        self._action = env.unwrapped.actions.for_stiffness(high)

    def reset(self) -> None:
        """Nothing to clear."""

    def act(self, obs):
        """The constant action."""
        return self._action


class BangBangVS:
    """The paper's VS schedule (:func:`~vllsa_gym.phases.vs_schedule`, for the env's gain set) from the observed
    phase: low in RETRACTION, high otherwise, the final stance as the gain set says."""

    def __init__(self, env):
        adapter = env.unwrapped.actions
        self._action = tuple(adapter.for_stiffness(high) for high in vs_schedule(env.unwrapped.controller.gains))

    def reset(self) -> None:
        """Nothing to clear."""

    def act(self, obs):
        """The schedule's action for the observed phase."""
        return self._action[phase_of(obs)]


class RandomPolicy:
    """Uniform random actions from the env's action space (seeded by :meth:`reset`)."""

    def __init__(self, env, seed: int = 0):
        self._space = env.action_space
        self._seed = seed
        self._space.seed(seed)

    def reset(self) -> None:
        """Restart the random stream, so that every episode of a bench run is reproducible."""
        self._space.seed(self._seed)

    def act(self, obs):
        """A random action."""
        return self._space.sample()


@dataclass(frozen=True)
class Baseline:
    """One actuation mode: how to make its env and its policy."""

    name: str
    """Short name as in the paper (dMD, cLS, cHS, VS) or ``random``."""
    description: str
    """One line for tables."""
    make_policy: Callable
    """``make_policy(env) -> Policy``."""
    env_kwargs: dict = field(default_factory=dict)
    """Extra keyword arguments of ``gym.make``."""
    reset_options: dict = field(default_factory=dict)
    """Options of ``env.reset``."""


BASELINES: dict[str, Baseline] = {
    b.name: b
    for b in (
        Baseline("dMD", "direct motor drive, VLLSA disconnected", lambda env: ConstantStiffness(env, True),
                 env_kwargs={"vllsa_connected": False}),
        Baseline("cLS", "constant low stiffness", lambda env: ConstantStiffness(env, False),
                 reset_options={"stiffness": "low"}),
        Baseline("cHS", "constant high stiffness", lambda env: ConstantStiffness(env, True)),
        Baseline("VS", "variable stiffness, the paper's bang-bang schedule", BangBangVS),
        Baseline("random", "random stiffness actions (floor)", RandomPolicy),
    )
}
"""Every baseline by name, in the paper's order."""


def get_baseline(name: str) -> Baseline:
    """The baseline called ``name``; ValueError listing the valid names otherwise."""
    try:
        return BASELINES[name]
    except KeyError:
        raise ValueError(f"baseline {name!r} is not known; valid: {list(BASELINES)}") from None
