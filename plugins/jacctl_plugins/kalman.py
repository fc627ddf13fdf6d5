"""Estimator ``kalman``: a full-covariance Kalman filter on vec(J) (after Qian and Su, 2002).

State theta = vec(J) (row-major, m*N), random walk theta_k = theta_{k-1} + w,
w ~ N(0, q I); observation xdot = H theta + v, H = I_m ⊗ qdot^T, v ~ N(0, r I_m)::

    P <- P + q I
    S  = H P H^T + r I_m
    K  = P H^T S^-1
    theta <- theta + K (xdot - H theta)
    P <- (I - K H) P      (symmetrised)

Same interface and gate as ``rls``: the regressor is the commanded increment /
dt and the update runs only while a measured joint velocity exceeds ``gate``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jacctl import Estimator, Plugin, hookimpl, param


class KalmanEstimator(Estimator):
    """Full-covariance Kalman filter on vec(J) with random-walk process noise."""

    @dataclass(frozen=True)
    class Config:
        # the values every built-in hand used to set (the same on all): SI units
        r: float = param(0.001, "observation-noise variance r", "(0, inf)")
        p_init: float = param(0.003, "initial covariance of each entry of J", "(0, inf)")
        q: float = param(1e-8, "process-noise variance per step of each entry", "[0, inf)")
        gate: float = param(1e-3, "min of max|qdot_meas| for an update (rad/s)", "[0, inf)")

    def __init__(self, config: Config = Config()):
        self.config = config
        self.m = self.n = 0

    def reset(self, m: int, n: int) -> None:
        self.m, self.n = m, n
        self.theta = np.zeros(m * n)
        self.P = np.eye(m * n) * self.config.p_init

    def update(self, qdot, xdot, qdot_meas) -> bool:
        c = self.config
        if not np.any(np.abs(qdot_meas) > c.gate):
            return False
        H = np.kron(np.eye(self.m), qdot[None, :])
        P = self.P + c.q * np.eye(self.m * self.n)
        PHt = P @ H.T
        S = H @ PHt + c.r * np.eye(self.m)
        K = np.linalg.solve(S, PHt.T).T
        self.theta = self.theta + K @ (xdot - H @ self.theta)
        P = P - K @ PHt.T
        self.P = 0.5 * (P + P.T)
        return True

    @property
    def J(self) -> np.ndarray:
        return self.theta.reshape(self.m, self.n)


@hookimpl
def jacctl_plugins():
    return [Plugin("estimator", "kalman", KalmanEstimator)]
