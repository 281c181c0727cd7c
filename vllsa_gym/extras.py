"""Which ``vllsa-gym[EXTRA]`` installs which optional import, for the one-line hint of a missing one.

The ``vllsa`` command turns a :class:`ModuleNotFoundError` of an optional
dependency into ``... needs torch, which is not installed; install it with: pip
install "vllsa-gym[train]"`` (:func:`missing_extra_message`).
``tests/test_packaging.py`` checks this table against ``pyproject.toml``'s
``[project.optional-dependencies]``.
"""

from __future__ import annotations

EXTRA_OF_MODULE = {
    # import name: (distribution, the smallest extra that installs it)
    "mujoco": ("mujoco", "sim"),
    "gymnasium": ("gymnasium", "sim"),
    "matplotlib": ("matplotlib", "plots"),
    "scipy": ("scipy", "plots"),
    "tqdm": ("tqdm", "plots"),
    "torch": ("torch", "train"),
    "stable_baselines3": ("stable-baselines3", "train"),
    "tensorboard": ("tensorboard", "train"),
    "yaml": ("pyyaml", "train"),
    "onnx": ("onnx", "train"),
    "can": ("python-can", "deploy"),
    "serial": ("python-can", "deploy"),  # pyserial, through python-can[serial]
    "cantools": ("cantools", "deploy"),
    "rerun": ("rerun-sdk", "viz"),
    "casadi": ("casadi", "optimal"),
    "ray": ("ray", "ray"),
    "mujoco_sysid": ("mujoco", "sysid"),  # mujoco.sysid without its optional dependencies (mujoco[sysid]; fit.py)
}
"""Top-level import name -> (the distribution that provides it, the extra of ``pyproject.toml`` that lists it)."""


def missing_extra_message(err: ModuleNotFoundError) -> str | None:
    """The install hint for ``err`` when it names an optional dependency, else None (a real bug: re-raise)."""
    top = (err.name or "").split(".")[0]
    if top not in EXTRA_OF_MODULE:
        return None
    _, extra = EXTRA_OF_MODULE[top]
    return f'needs {top}, which is not installed; install it with: pip install "vllsa-gym[{extra}]"'
