"""Stable-Baselines3's VecEnv over the leg envs' native vector env: K envs in one process, on every core.

``vllsa train --n-envs K`` (K > 1) on a leg env steps its K envs with
:class:`NativeVecEnv` instead of SB3's ``SubprocVecEnv``: one
``gymnasium.make_vec(env_id, num_envs=K)`` (the C kernel's vector env,
:mod:`vllsa_gym.envs.vector_env`) whose step runs all K on the cores
without pickling observations between processes.  It keeps SB3's VecEnv
contract: a sub-environment that ends is reset in the same step, its last
observation in ``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]``
set as SB3's own VecEnvs set it; seeds given through ``seed()`` reach the
sub-environments as ``seed + i``, as ``make_vec_env`` seeds them.  So its
transitions equal a ``DummyVecEnv`` of the same single envs
(``tests/test_native_vec_env.py``); :class:`~stable_baselines3.common.vec_env.VecMonitor`
adds the episode statistics that SB3's ``Monitor`` wrapper adds there.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

import vllsa_gym.envs  # noqa: F401  (registers the ids)
from vllsa_gym.envs import LEG_ENV_IDS
from vllsa_gym.envs.vector_env import LegHopVectorEnv


def has_native_vector_env(env_id: str) -> bool:
    """Whether ``env_id`` has a native vector env (the leg envs)."""
    return env_id in LEG_ENV_IDS


class NativeVecEnv(VecEnv):
    """SB3 VecEnv of ``num_envs`` copies of ``env_id`` (a leg env) with ``env_kwargs``.

    Raises:
        ValueError: ``env_id`` has no native vector env, or a bad keyword argument.
    """

    def __init__(self, env_id: str, num_envs: int, env_kwargs: dict | None = None):
        if not has_native_vector_env(env_id):
            raise ValueError(f"env_id={env_id!r} has no native vector env; valid: {list(LEG_ENV_IDS)}")
        self.venv = gym.make_vec(env_id, num_envs=num_envs, **dict(env_kwargs or {}))
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self.metadata = self.venv.metadata
        self.actions: np.ndarray | None = None

    def reset(self):
        groups: dict[str, list[int]] = {}
        for i, options in enumerate(self._options):  # the vector reset takes one options dict per call
            groups.setdefault(repr(sorted((options or {}).items())), []).append(i)
        obs = np.zeros((self.num_envs, *self.observation_space.shape), dtype=self.observation_space.dtype)
        for rows in groups.values():
            options = dict(self._options[rows[0]] or {})
            if len(rows) < self.num_envs:
                mask = np.zeros(self.num_envs, dtype=bool)
                mask[rows] = True
                options["reset_mask"] = mask
            seeds = [self._seeds[i] if i in rows else None for i in range(self.num_envs)]
            if len(rows) < self.num_envs and not getattr(self.venv, "_started", False):
                # a masked reset needs a first full one: run it, then redo these rows
                self.venv.reset(seed=seeds)
            batch_obs, info = self.venv.reset(seed=seeds, options=options)
            obs[rows] = batch_obs[rows]
            for i, row in zip(rows, _rows(info, self.num_envs, rows)):
                self.reset_infos[i] = row
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self.actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminated, truncated, info = self.venv.step(self.actions)
        dones = terminated | truncated
        infos = _rows(info, self.num_envs)
        for row, cut in zip(infos, (truncated & ~terminated).tolist()):
            row["TimeLimit.truncated"] = cut
        if dones.any():
            ended = np.flatnonzero(dones)
            for i in ended:
                infos[i]["terminal_observation"] = obs[i].copy()
            reset_obs, reset_info = self.venv.reset(options={"reset_mask": dones})
            obs = np.where(dones[:, None], reset_obs, obs)
            for i, row in zip(ended, _rows(reset_info, self.num_envs, ended)):
                self.reset_infos[i] = row
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    # -- the rest of SB3's VecEnv API, on the sub-environments -----------
    def _rows(self, indices: VecEnvIndices):
        venv = self.venv.unwrapped
        rows = getattr(venv, "rows", None)  # the kernel vector env's sub-environments
        if rows is None:  # the SyncVectorEnv of Python envs (native_tick=False)
            rows = [env.unwrapped for env in venv.envs]
        return [rows[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(env, attr_name) for env in self._rows(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        venv = self.venv.unwrapped
        for i in self._get_indices(indices):
            if isinstance(venv, LegHopVectorEnv):  # the kernel re-reads what it keeps of the env
                venv.set_row_attr(i, attr_name, value)
            else:
                setattr(venv.envs[i].unwrapped, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return [getattr(env, method_name)(*method_args, **method_kwargs) for env in self._rows(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]  # the sub-environments are bare envs

    def get_images(self):
        return [None for _ in range(self.num_envs)]  # the vector env has no render mode


def _rows(info: dict, n: int, rows=None) -> list[dict]:
    """Each of sub-environments ``rows`` (indices, default all ``n``) its info from the vector env's dict of
    arrays: the keys whose mask ``_key`` holds in its row (those its single env returned), without the
    masks, the values as Python objects (``tolist``: float, bool, str, the lists), as the single env gives
    them.  Each column is converted once per call; the keys every row has go into the dicts in one
    ``dict(zip(...))`` a row, the others key by key."""
    pick = slice(None) if rows is None else np.asarray(rows, dtype=np.intp)
    count = n if rows is None else len(pick)
    keys, columns, partial = [], [], []
    for key, value in info.items():
        if key.startswith("_"):
            continue
        mask = info.get(f"_{key}")
        mask = None if mask is None else mask[pick].tolist()
        if mask is None or all(mask):
            keys.append(key)
            columns.append(value[pick].tolist())
        elif any(mask):
            partial.append((key, value[pick].tolist(), mask))
    dicts = [dict(zip(keys, values)) for values in zip(*columns)] if columns else [{} for _ in range(count)]
    for key, values, mask in partial:
        for row, value, has in zip(dicts, values, mask):
            if has:
                row[key] = value
    return dicts


__all__ = ["NativeVecEnv", "has_native_vector_env"]
