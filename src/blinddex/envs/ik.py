"""Damped-least-squares steps for the pose solves on the model (numpy; no torch): the suitcase's plate reach
(`tasks/suitcase/reach.py`) and the skateboard's split stance (`tasks/skateboard/stance.py`)."""

from __future__ import annotations

import numpy as np


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix of `v` (3,): skew(v) @ w = v x w."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def axis_rows(axis: np.ndarray, jac_rot: np.ndarray, weight: float = 0.1) -> np.ndarray:
    """Jacobian rows of a body-fixed unit `axis` (3,) under joint motion (`jac_rot`, the rotational Jacobian's
    columns): d(axis) = -skew(axis) J_rot dq, weighted (0.1 m per unit: 1 cm weighs as ~6 deg)."""
    return -weight * skew(axis) @ jac_rot


def dls_step(J: np.ndarray, e: np.ndarray, damping: float, max_step: float = 0.1) -> np.ndarray:
    """The joint step J^T (J J^T + damping^2 I)^-1 e, scaled so that no joint moves more than `max_step` rad."""
    dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(len(e)), e)
    return dq * min(1.0, max_step / max(np.abs(dq).max(), 1e-12))
