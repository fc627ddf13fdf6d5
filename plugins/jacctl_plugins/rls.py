"""Estimator ``rls``: the paper's diagonal-covariance recursive least squares (Sec. III-B).

With P = diag(p), p initialised to p_init * 1 and J to zero, each gated step::

    p <- p / lambda                                         (forgetting)
    s  = p^T (qdot ⊙ qdot) + r                              (ONE scalar)
    J <- J + (xdot - J qdot) (p ⊙ qdot)^T / s
    p <- p ⊙ (1 - p ⊙ qdot ⊙ qdot / s)
    p <- clip(p, p_floor, p_init)

qdot is the previous commanded increment / dt; the update runs only when the
measured joint velocity max_i |qdot_meas_i| exceeds ``gate``. The denominator is
a single scalar shared by all joints: dividing per joint (as the public reference
code does) overshoots whenever several joints move at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jacctl import ConfigError, Estimator, Plugin, hookimpl, param


class RLSEstimator(Estimator):
    """Diagonal-covariance RLS with forgetting and covariance clip (the paper's estimator)."""

    @dataclass(frozen=True)
    class Config:
        r: float = param(0.01, "observation-noise variance r", "(0, inf)")
        p_init: float = param(0.1, "initial (and maximum) covariance p_init", "(0, inf)")
        p_floor: float = param(0.01, "covariance floor p_floor", "(0, inf)")
        forgetting: float = param(0.999, "forgetting factor lambda", "(0, 1]")
        gate: float = param(1e-3, "min of max|qdot_meas| for an update (rad/s)", "[0, inf)")

    def __init__(self, config: Config = Config()):
        if config.p_floor > config.p_init:
            raise ConfigError(
                f"estimator.p_floor={config.p_floor} must not exceed p_init={config.p_init}"
            )
        self.config = config
        self._J = np.zeros((0, 0))
        self.p = np.zeros(0)

    def reset(self, m: int, n: int) -> None:
        self._J = np.zeros((m, n))
        self.p = np.full(n, self.config.p_init)

    def update(self, qdot, xdot, qdot_meas) -> bool:
        c = self.config
        if not np.any(np.abs(qdot_meas) > c.gate):
            return False
        p = self.p / c.forgetting
        pq = p * qdot
        s = pq @ qdot + c.r
        self._J += np.outer(xdot - self._J @ qdot, pq) / s
        self.p = np.minimum(np.maximum(p * (1.0 - pq * qdot / s), c.p_floor), c.p_init)
        return True

    @property
    def J(self) -> np.ndarray:
        return self._J


@hookimpl
def jacctl_plugins():
    return [Plugin("estimator", "rls", RLSEstimator)]
