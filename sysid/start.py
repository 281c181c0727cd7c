"""Starting values of the slider's friction law, solved linearly from the logged moving ticks.

The slider's residual is a rough function of F_c0 and μ away from their values (a tick's worth of arrival
or breakaway moves a logged current by hundreds of quantisation steps), so the least-squares fit, started
at the defaults, stalls on the way (docs/sysid.md). While the slider moves, though, the model's current is
linear in them (:mod:`vllsa_gym.slider`): I = (P_hold + R_s·v_nl/η)/V with
R_s = F_c0 + μ·|F(q, x)| − s·F(q, x), so every logged tick k at which the position changed gives

    (V·I_k − P_hold)·η/v_nl + s_k·F_k = F_c0 + μ·|F_k|

(q from the knee angle logged the tick before, x the slider's position logged the tick before, s_k the
sign of the target less x). Their least-squares solution is the fit's start; the fit then polishes it
with every signal.
"""

from __future__ import annotations

import numpy as np

from vllsa_gym.actuator import slider_force_unchecked
from vllsa_gym.deploy.sim_leg import SLIDER_SUPPLY_V
from vllsa_gym.sysid.deploy_log import SIGNALS
from vllsa_gym.sysid.predict import RunData

FRICTION_LAW = ("slider.F_c0", "slider.mu")
"""The parameters solved here, in the columns' order."""


def friction_start(runs: list[RunData], plant) -> dict[str, float] | None:
    """F_c0 [N] and μ [-] from the moving ticks of ``runs`` (the module docstring), with ``plant`` (a
    :class:`~vllsa_gym.envs.plant.LegPlant`) for the slider's other constants and the spring; None without
    two moving ticks at different spring pulls (nothing to solve)."""
    params = plant.params
    rows, rhs = [], []
    x_col, i_col, k_col = (SIGNALS.index(n) for n in ("slider_x", "current_slider", "theta_K"))
    for data in runs:
        s, c = data.run.signals, data.run.commands
        moved = np.flatnonzero((np.diff(s[:, x_col]) != 0.0) & (c[1:, 3] > 0)) + 1
        x_before = s[moved - 1, x_col]
        q = np.clip((s[moved - 1, k_col] - plant.theta0) / plant.ratio, 0.0, plant.q_max)
        pull = np.array([slider_force_unchecked(params.spring, float(a), float(b)) for a, b in zip(q, x_before)])
        direction = np.sign(c[moved, 2] - x_before)
        resistance = (SLIDER_SUPPLY_V * s[moved, i_col] - params.slider.P_hold) * params.slider.eta / \
            params.slider.v_nl
        rows.append(np.column_stack([np.ones_like(pull), np.abs(pull)]))
        rhs.append(resistance + direction * pull)
    a, b = np.concatenate(rows), np.concatenate(rhs)
    if len(b) < len(FRICTION_LAW) or np.linalg.matrix_rank(a) < len(FRICTION_LAW):
        return None
    solution = np.linalg.lstsq(a, b, rcond=None)[0]
    return dict(zip(FRICTION_LAW, solution.tolist()))
