"""Trained agents in the bench: a :class:`~vllsa_gym.baselines.bench.PolicySpec` per run, and ``vllsa eval``.

An agent runs through SB3 (:class:`~vllsa_gym.agents.runs.AgentPolicy`) when
stable-baselines3 is installed, else through its exported ``policy.npz/json``
(numpy only), so the shipped zoo benches on a machine without torch too.
"""

from __future__ import annotations

from pathlib import Path

from vllsa_gym.agents import runs as rf

EVAL_OUT = Path("out/eval")
"""Default folder of ``vllsa eval``'s episodes (one sub-folder per run)."""


def _sb3_available() -> bool:
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        return False
    return True


def agent_name(run: Path, info: dict) -> str:
    """The agent's name in bench tables (the card's name, else the folder's)."""
    return str(info.get("name") or run.name)


def agent_spec(run: str | Path):
    """A bench PolicySpec that runs the agent of ``run`` on the env (and env kwargs) it was trained for."""
    from vllsa_gym.baselines.bench import PolicySpec

    path = rf.resolve_run(run)
    info = rf.run_info(path)
    stem = path / rf.EXPORT_STEM
    if _sb3_available():
        if not (path / rf.MODEL).is_file():
            raise rf.AgentFileError(f"agent {path} has no {rf.MODEL}; finish (or --resume) its training first")

        def make(env, _path=path):
            return rf.AgentPolicy(_path, env)
    elif stem.with_suffix(".npz").is_file():
        def make(env, _stem=stem):
            from vllsa_gym.agents.export import load_exported

            return load_exported(_stem)
    else:
        raise rf.AgentFileError(f"agent {path}: stable-baselines3 is not installed and there is no exported "
                                f"{stem}.npz; valid: install vllsa-gym[train] or run `vllsa export {path}`")
    return PolicySpec(agent_name(path, info), make, env_kwargs=dict(info["env_kwargs"]), env_ids=(info["env_id"],))


def zoo_specs(folder: Path = rf.ZOO_DIR) -> list:
    """A PolicySpec for every shipped agent in ``folder``."""
    return [agent_spec(run) for run in rf.zoo_runs(folder)]


ACTION_KWARGS = ("action_mode", "n_levels", "vmc_residual")
"""Env keyword arguments that shape an agent's actions; ``vllsa eval``'s baselines keep their own."""


def eval_run(run: str | Path, episodes: int, baselines: list[str], out: Path | None = None,
             progress: bool = True) -> dict:
    """The bench's summary (:func:`~vllsa_gym.baselines.bench.summarize`) of one run, next to ``baselines``."""
    from vllsa_gym.baselines.bench import PolicySpec, run_bench, summarize
    from vllsa_gym.baselines.modes import get_baseline

    spec = agent_spec(run)
    specs = [spec] + [PolicySpec(b.name, b.make_policy, b.env_kwargs, b.reset_options)
                      for b in map(get_baseline, baselines)]
    out = out or EVAL_OUT / spec.name
    # the baselines run in the env the agent was trained in (its knee range, weights, ...), with their own actions
    shared = {k: v for k, v in spec.env_kwargs.items() if k not in ACTION_KWARGS}
    results = run_bench(spec.env_ids, specs, episodes, out, progress=progress, env_kwargs=shared)
    return summarize(results)
