"""Confidence intervals of a least-squares fit that do not assume the residual is white noise.

At the optimum x̂ of Σ r_i(x)² with Jacobian J (rows J_i = ∂r_i/∂x), the intervals here are

* over the *informative, distinct* rows only: a row whose sensitivity J_i is 0 says nothing about x, and
  rows that repeat another exactly (the same residual and the same J_i: a drive held at its torque limit
  for 300 ticks logs one rounded current 300 times) share one rounding error, so they count once
  (:func:`distinct_rows`; the fit is polished on these rows before the intervals are taken);
* from the cluster-robust ("sandwich") covariance over groups g of rows whose errors may be correlated (a
  flight window restarted from one quantised state), in its jackknife form CR3:

      Σ_x = (G − 1)/G · H⁻¹ (Σ_g s_g s_gᵀ) H⁻¹,  H = JᵀJ,  s_g = J_gᵀ (I − H_gg)⁺ r_g,
      H_gg = J_g H⁻¹ J_gᵀ

  (G groups; (I − H_gg)⁺ r_g is group g's residual as the fit without it would leave it), and the
  half-width t_{G−1}(1 − α/2)·√Σ_x,jj. It holds whatever the residual's variance and correlation within a
  group, so a model error that shows in the residual widens the interval instead of being taken for
  sensor noise (σ² = SSR/(N − P) with H⁻¹ would assume white noise); CR3 rather than CR1 because CR1 is
  too narrow with few groups (a run's few slider moves). Columns that move the rows of one group only (a
  window's nuisance value) are profiled out of that group's rows first (Frisch-Waugh-Lovell), so that
  the fit without a group is defined; they get no interval (inf).

A parameter the rows do not determine (a direction of H with a numerically zero eigenvalue that moves it,
``mujoco.sysid.calculate_intervals``' test) gets an infinite interval: it is reported as not determined.
So do all when there are no more groups than columns shared between groups, or one group (at the optimum
the scores sum to zero, so G groups estimate at most G − 1 directions: three slider moves cannot bound
three friction parameters), or no more rows than columns; a column that moves the rows of one group only
(a per-window nuisance value) does not count.
"""

from __future__ import annotations

from dataclasses import dataclass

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


@dataclass(frozen=True)
class Intervals:
    """The intervals of a fit's columns."""

    half: np.ndarray
    """Half-width of each column's interval [its unit], shape (P,); inf where not determined."""
    correlation: np.ndarray
    """Correlation of the columns' estimates [-], shape (P, P); NaN where either is not determined."""


def robust_intervals(r: np.ndarray, jac: np.ndarray, groups: np.ndarray, confidence: float) -> Intervals:
    """The ``confidence`` intervals of the module docstring; not determined: a column the rows do not
    determine and one that moves the rows of a single group.

    Args:
        r: residual at the optimum, shape (N,).
        jac: its Jacobian, shape (N, P).
        groups: group label of each row, shape (N,).
        confidence: level, e.g. 0.95 [-].
    """
    from mujoco import sysid
    from scipy import special

    alpha = 1.0 - confidence
    n_cols = jac.shape[1]
    out = Intervals(np.full(n_cols, np.inf), np.full((n_cols, n_cols), np.nan))
    _, white = sysid.calculate_intervals([r], jac, alpha=alpha)
    determined = np.isfinite(np.asarray(white, dtype=float))
    if not determined.any():
        return out
    labels, group = np.unique(groups, return_inverse=True)
    n_groups = len(labels)
    shared = determined & np.array([len(np.unique(group[column != 0.0])) > 1 for column in jac.T])
    if n_groups <= max(np.count_nonzero(shared), 1) or len(r) <= np.count_nonzero(shared):
        return out
    j = _without_local_columns(jac, shared, group, n_groups)
    bread = np.linalg.pinv(j.T @ j)
    scores = _jackknife_scores(r, j, bread, group, n_groups)
    covariance = (n_groups - 1) / n_groups * bread @ (scores.T @ scores) @ bread
    sd = np.sqrt(np.diag(covariance))
    out.half[shared] = sd * special.stdtrit(n_groups - 1, 1.0 - alpha / 2.0)
    out.correlation[np.ix_(shared, shared)] = covariance / np.outer(sd, sd)
    return out


def _without_local_columns(jac: np.ndarray, shared: np.ndarray, group: np.ndarray, n_groups: int) -> np.ndarray:
    """The ``shared`` columns of ``jac`` with, in each group, their part along that group's local columns
    (those that move its rows only: a window's nuisance value) taken out (Frisch-Waugh-Lovell: the shared
    parameters' covariance with the local ones profiled out)."""
    local = ~shared & np.any(jac != 0.0, axis=0)
    j = jac[:, shared].copy()
    if local.any():
        for g in range(n_groups):
            rows = group == g
            lg = jac[np.ix_(rows, local)]
            lg = lg[:, np.any(lg != 0.0, axis=0)]
            if lg.size:
                j[rows] -= lg @ np.linalg.lstsq(lg, j[rows], rcond=None)[0]
    return j


def _jackknife_scores(r: np.ndarray, j: np.ndarray, bread: np.ndarray, group: np.ndarray, n_groups: int):
    """Each group's score J_gᵀ (I − H_gg)⁺ r_g, H_gg = J_g (JᵀJ)⁻¹ J_gᵀ its leverage: its residual as the
    fit without the group would leave it (CR3), shape (G, P)."""
    scores = np.zeros((n_groups, j.shape[1]))
    singles = np.bincount(group, minlength=n_groups) == 1
    one = singles[group]  # rows alone in their group: a scalar leverage each
    leverage = np.einsum("ij,jk,ik->i", j[one], bread, j[one])
    scores[group[one]] = j[one] * (r[one] / np.maximum(1.0 - leverage, np.finfo(float).eps))[:, None]
    for g in np.flatnonzero(~singles):
        rows = group == g
        jg = j[rows]
        inflated = np.linalg.pinv(np.eye(len(jg)) - jg @ bread @ jg.T) @ r[rows]
        scores[g] = jg.T @ inflated
    return scores
