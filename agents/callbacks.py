"""Training callbacks: a tqdm progress bar and a periodic evaluation that logs lift and energy.

SB3's own ``ProgressBarCallback`` needs ``rich`` (not a dependency here) and
its ``EvalCallback`` reports only the return and keeps its history in memory,
so a resumed run would overwrite it; :class:`EvalLogCallback` appends every
evaluation to ``eval_log.jsonl`` instead, with the bench's quantities.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

EVAL_SEED_OFFSET = 10_000
"""Evaluation episodes use seeds EVAL_SEED_OFFSET + 0, 1, ... (never the training seeds)."""
MAX_EVAL_STEPS = 10_000
"""Safety bound on policy steps of one evaluation episode."""


class TqdmCallback(BaseCallback):
    """A tqdm bar over the timesteps still to train (a resumed run starts where it stopped)."""

    def __init__(self, total: int, start: int = 0, desc: str = "train"):
        super().__init__()
        self._total, self._start, self._desc = total, start, desc
        self._bar = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=self._total, initial=self._start, desc=self._desc, unit="step", smoothing=0.05)

    def _on_step(self) -> bool:
        self._bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self._bar.close()


def run_eval_episode(model, obs_stats, env, seed: int) -> dict:
    """One deterministic episode; the return, lift of the last hop, total energy and (boom) clearance."""
    obs, info = env.reset(seed=seed)
    total, steps, done = 0.0, 0, False
    while not done and steps < MAX_EVAL_STEPS:
        x = np.asarray(obs, dtype=np.float32)
        if obs_stats is not None:
            x = obs_stats.normalize_obs(x).astype(np.float32)
        action, _ = model.predict(x, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action if action.ndim else int(action))
        total += float(reward)
        steps += 1
        done = terminated or truncated
    lifts = info.get("hop_lifts", [])
    episode = {"return": total, "lift": float(lifts[-1]) if lifts else 0.0, "steps": steps,
               "energy": episode_energy(info), "cleared": info.get("obstacle_cleared")}
    if "cot" in info:
        episode["cot"] = float(info["cot"])
    return episode


def episode_energy(info: dict) -> float:
    """The episode's energy [J] from the last step's ``info``: the leg's three motors (``energy_hip`` +
    ``energy_knee`` + ``energy_slider``), or the monopod's thermal losses (``thermal_energy``)."""
    if "thermal_energy" in info:
        return float(info["thermal_energy"])
    return float(info["energy_hip"] + info["energy_knee"] + info["energy_slider"])


def summarize_episodes(episodes: list[dict]) -> dict:
    """Means (and the return's sd) over evaluation episodes."""
    out = {"n_episodes": len(episodes)}
    for key in ("return", "lift", "energy", "steps"):
        out[f"{key}_mean"] = float(np.mean([e[key] for e in episodes]))
    out["return_sd"] = float(np.std([e["return"] for e in episodes]))
    if episodes and "cot" in episodes[0]:
        out["cot_mean"] = float(np.mean([e["cot"] for e in episodes]))
    if episodes and episodes[0]["cleared"] is not None:
        out["cleared"] = float(np.mean([bool(e["cleared"]) for e in episodes]))
    return out


class EvalLogCallback(BaseCallback):
    """Every ``eval_freq`` timesteps: ``n_episodes`` deterministic episodes, appended to ``log_path``.

    The training VecNormalize's current observation statistics are used (as SB3's
    EvalCallback syncs them); the values also go to TensorBoard under ``eval/``.
    """

    def __init__(self, make_env, log_path: Path, eval_freq: int, n_episodes: int, last_eval: int = 0):
        super().__init__()
        self._make_env, self.log_path = make_env, Path(log_path)
        self.eval_freq, self.n_episodes = int(eval_freq), int(n_episodes)
        self._last = int(last_eval)
        self._env = None
        self.last_result: dict | None = None

    def _on_training_start(self) -> None:
        self._env = self._make_env()

    def _on_step(self) -> bool:
        if self.num_timesteps - self._last >= self.eval_freq:
            self.evaluate()
        return True

    def evaluate(self) -> dict:
        """Run the evaluation now (also usable after training: set ``model`` first), log it, return its summary."""
        if self._env is None:
            self._env = self._make_env()
        self._last = int(self.model.num_timesteps)  # not self.num_timesteps: set only once a step ran
        stats = self.model.get_vec_normalize_env()
        t0 = time.perf_counter()
        episodes = [run_eval_episode(self.model, stats, self._env, EVAL_SEED_OFFSET + k) for k in range(self.n_episodes)]
        result = {"timesteps": self._last, **summarize_episodes(episodes),
                  "eval_seconds": time.perf_counter() - t0}
        with self.log_path.open("a") as sink:
            sink.write(json.dumps(result) + "\n")
        if getattr(self.model, "_logger", None) is not None:  # no logger when nothing was left to learn
            for key in ("return_mean", "lift_mean", "energy_mean", "cot_mean", "cleared"):
                if key in result:
                    self.logger.record(f"eval/{key}", result[key])
        self.last_result = result
        return result

    def close(self) -> None:
        """Close the evaluation env (made again on the next evaluation)."""
        if self._env is not None:
            self._env.close()
            self._env = None


def read_eval_log(path: Path) -> list[dict]:
    """The evaluations in ``eval_log.jsonl`` (an empty list if there is none)."""
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
