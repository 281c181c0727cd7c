"""Confidence intervals of a least-squares fit that do not assume the residual is white noise.

At the optimum x̂ of Σ r_i(x)² with Jacobian J (rows J_i = ∂r_i/∂x), the intervals here are

* over the *informative, distinct* rows only: a row whose sensitivity J_i is 0 says nothing about x, and
  rows that repeat another exactly (the same residual and the same J_i: a drive held at its torque limit
  for 300 ticks logs one rounded current 300 times) share one rounding error, so they count once
  (:func:`distinct_rows`; the fit is polished on these rows before the intervals are taken);
* from the cluster-robust ("sandwich") covariance over groups g of rows whose errors may be correlated (a
  flight window restarted from one quantised state), with CR1's small-sample factor c:

      Σ_x = c · H⁻¹ (Σ_g s_g s_gᵀ) H⁻¹,  H = JᵀJ,  s_g = Σ_{i∈g} J_iᵀ r_i,
      c = G/(G − 1) · (N − 1)/(N − P)

  (G groups, N rows, P columns), and the half-width t_{G−1}(1 − α/2)·√Σ_x,jj. It holds whatever the
  residual's variance and correlation within a group, so a model error that shows in the residual widens
  the interval instead of being taken for sensor noise (σ² = SSR/(N − P) with H⁻¹ would assume white noise).

A parameter the rows do not determine (a direction of H with a numerically zero eigenvalue that moves it,
``mujoco.sysid.calculate_intervals``' test) gets an infinite interval: it is reported as not determined.
So do all when there are no more groups than columns shared between groups, or one group (at the optimum
the scores sum to zero, so G groups estimate at most G − 1 directions: three slider moves cannot bound
three friction parameters), or no more rows than columns; a column that moves the rows of one group only
(a per-window nuisance value) does not count.
"""

from __future__ import annotations

import numpy as np


def distinct_rows(r: np.ndarray, jac: np.ndarray) -> np.ndarray:
    """Bool mask of the rows of residual ``r`` (N,) and Jacobian ``jac`` (N, P) that carry information:
    J_i ≠ 0, and the first of each set of rows equal in both r_i and J_i."""
    informative = np.any(jac != 0.0, axis=1)
    rows = np.column_stack([r, jac])
    _, first = np.unique(rows, axis=0, return_index=True)
    keep = np.zeros(len(r), dtype=bool)
    keep[first] = True
    return keep & informative


def half_intervals(r: np.ndarray, jac: np.ndarray, groups: np.ndarray, confidence: float) -> np.ndarray:
    """Half-widths [the columns' units] of the ``confidence`` intervals of the module docstring; inf for a
    column the rows do not determine.

    Args:
        r: residual at the optimum, shape (N,).
        jac: its Jacobian, shape (N, P).
        groups: group label of each row, shape (N,).
        confidence: level, e.g. 0.95 [-].
    """
    from mujoco import sysid
    from scipy import special

    alpha = 1.0 - confidence
    _, white = sysid.calculate_intervals([r], jac, alpha=alpha)
    determined = np.isfinite(np.asarray(white, dtype=float))
    half = np.full(jac.shape[1], np.inf)
    if not determined.any():
        return half
    j = jac[:, determined]
    n_rows, n_cols = j.shape
    labels, group = np.unique(groups, return_inverse=True)
    scores = np.zeros((len(labels), n_cols))
    np.add.at(scores, group, j * r[:, None])
    n_groups = len(labels)
    shared = np.count_nonzero([len(np.unique(group[column != 0.0])) > 1 for column in j.T])
    if n_groups <= max(shared, 1) or n_rows <= n_cols:
        return half
    factor = n_groups / (n_groups - 1) * (n_rows - 1) / (n_rows - n_cols)
    bread = np.linalg.pinv(j.T @ j)
    covariance = factor * bread @ (scores.T @ scores) @ bread
    half[determined] = np.sqrt(np.diag(covariance)) * special.stdtrit(n_groups - 1, 1.0 - alpha / 2.0)
    return half
