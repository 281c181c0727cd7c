"""The report of a fit: a Markdown table with the intervals, the residual before and after, PNG plots.

The plot of a log puts each logged signal beside the default model's and the fitted model's predictions
(:func:`~vllsa_gym.sysid.predict.predict`: the currents and the slider over the whole run, the joints over
the flight windows).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from vllsa_gym.envs.plant_params import PARAMETERS
from vllsa_gym.sysid.deploy_log import SIGNALS
from vllsa_gym.sysid.fit import CONFIDENCE, FitResult
from vllsa_gym.sysid.predict import RunData, predict

UNITS = {"theta_H": "rad", "theta_K": "rad", "dtheta_H": "rad/s", "dtheta_K": "rad/s", "slider_x": "m",
         "current_hip": "A", "current_knee": "A", "current_slider": "A"}
"""Each signal's unit."""


def _number(value: float) -> str:
    return "∞ (not determined: the default kept)" if not math.isfinite(value) else f"{value:.4g}"


def markdown(result: FitResult) -> str:
    """The parameter table (default, fitted, ± the 95 % half-interval), the correlations of the estimates
    fitted together, strongest first, and the residual table."""
    level = f"{CONFIDENCE:.0%}"
    lines = [f"| parameter | unit | default | fitted | ± {level} |", "| --- | --- | ---: | ---: | ---: |"]
    for n, d, v, i in zip(result.names, result.default, result.value, result.interval):
        lines.append(f"| `{n}` | {PARAMETERS[n].unit} | {d:.4g} | {v:.6g} | {_number(i)} |")
    if result.correlation:
        lines += ["", "| parameters fitted together | correlation of their estimates |", "| --- | ---: |"]
        for (a, b), value in sorted(result.correlation.items(), key=lambda item: -abs(item[1])):
            lines.append(f"| `{a}`, `{b}` | {value:+.3f} |")
    lines += ["", "| signal | unit | RMS residual before [steps] | after [steps] |", "| --- | --- | ---: | ---: |"]
    for name in SIGNALS:
        lines.append(f"| {name} | {UNITS[name]} | {result.rms_before[name]:.3g} | {result.rms_after[name]:.3g} |")
    return "\n".join(lines) + "\n"


def plot_run(data: RunData, result: FitResult, path: str | Path) -> Path:
    """PNG of ``data``'s logged signals against the default and the fitted model's predictions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    default, fitted = predict(data, None), predict(data, result.plant_params())
    t = data.run.tick_time
    fig, axes = plt.subplots(len(SIGNALS), 1, figsize=(10, 2.0 * len(SIGNALS)), sharex=True)
    for k, (ax, name) in enumerate(zip(axes, SIGNALS)):
        ax.plot(t, data.run.signals[:, k], color="black", lw=1.0, label="logged")
        ax.plot(t, default[:, k], color="tab:red", lw=0.8, ls="--", label="default model")
        ax.plot(t, fitted[:, k], color="tab:blue", lw=0.8, label="fitted model")
        ax.set_ylabel(f"{name} [{UNITS[name]}]")
    axes[0].legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(Path(data.run.path).parent.name or data.run.path)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def rms_steps(data: RunData, result: FitResult | None) -> float:
    """RMS of every predicted signal of ``data`` less the logged one, in quantisation steps (a held-out
    log's figure of merit; ``result`` None: the default model)."""
    from vllsa_gym.sysid.fit import errors

    e = errors(data, None if result is None else result.plant_params())
    return float(np.sqrt(np.nanmean(e ** 2)))
