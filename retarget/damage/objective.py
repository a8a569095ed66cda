"""The paper's objective (Eq. 6) over per-joint impulses."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ObjectiveParams:
    """The paper's objective (Eq. 6): alpha per load (axial, radial, rotational, radial torque), beta per
    joint (from robot.json, default 1), mu the weight of the worst joint, gamma its exponent."""

    alpha: tuple[float, float, float, float] = (0.25, 0.25, 1.0, 1.0)
    mu: float = 1.0
    gamma: float = 1.5


PAPER = ObjectiveParams()  # the paper's values


def objective(J: np.ndarray, beta: np.ndarray | None = None, params: ObjectiveParams = PAPER) -> float:
    """f = Σ_j [ (1/n) Σ_i α_j β_i J_ij + μ (α_j max_i J_ij)^γ ] for impulses J (n, 4)."""
    J = np.asarray(J, dtype=float)
    n = J.shape[0]
    beta = np.ones(n) if beta is None else np.asarray(beta, dtype=float)
    a = np.asarray(params.alpha)
    return float(sum(a[j] * (beta @ J[:, j]) / n + params.mu * (a[j] * J[:, j].max()) ** params.gamma
                     for j in range(4)))
