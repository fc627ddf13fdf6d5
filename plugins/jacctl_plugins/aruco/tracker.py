"""Constant-velocity Kalman filter on the pen tip, with an innovation gate.

State ``[p, v]`` (paper frame, m and m/s), white-acceleration process noise of spectral
density ``accel**2`` per axis, isotropic measurement noise ``meas`` (m). Each
measurement's squared Mahalanobis distance ``d2 = y^T S^-1 y`` decides:

* ``d2 < gate`` (16 by default, 3 dof): accepted, the filter updates;
* otherwise rejected (a gross outlier: a wrong IPPE branch, a misread corner);
  after ``resync_after`` consecutive rejections that agree with each other within
  ``resync_spread`` m the pen really is elsewhere: the filter restarts there;
* no measurement (marker hidden, dropped frame): prediction only.

The filter starts (and restarts) only where ``init_after`` (2) consecutive measurements
agree within ``resync_spread``, so a gross outlier in the first frame cannot seed it.

``stale`` becomes True once no measurement has been accepted for ``coast_s`` s; the
sensor then reports ``valid=False`` and the loop's watchdog takes over.
"""

from __future__ import annotations

import numpy as np


class TipFilter:
    def __init__(self, meas: float = 3e-4, accel: float = 0.05, gate: float = 16.0,
                 resync_after: int = 3, resync_spread: float = 0.005, coast_s: float = 0.2,
                 v0: float = 0.05, init_after: int = 2):
        self.meas, self.accel, self.gate = meas, accel, gate
        self.resync_after, self.resync_spread, self.coast_s, self.v0 = (
            resync_after, resync_spread, coast_s, v0)
        self.init_after = init_after
        self.reset()

    def reset(self) -> None:
        self.x = None  # state (6,)
        self.P = None
        self.t = None  # time of the state
        self.t_accept = None  # time of the last accepted measurement
        self.rejected: list[np.ndarray] = []
        self.n_accepted = self.n_rejected = self.n_missing = self.n_resync = 0
        self.last_d2 = np.nan

    @property
    def initialised(self) -> bool:
        return self.x is not None

    def _init(self, t: float, z: np.ndarray) -> None:
        self.x = np.concatenate([z, np.zeros(3)])
        self.P = np.diag([self.meas**2] * 3 + [self.v0**2] * 3)
        self.t = self.t_accept = t
        self.rejected = []

    def predict(self, t: float) -> None:
        if self.x is None or t <= self.t:
            return
        dt = t - self.t
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        q = self.accel**2
        Q = np.zeros((6, 6))
        Q[:3, :3] = q * dt**3 / 3 * np.eye(3)
        Q[:3, 3:] = Q[3:, :3] = q * dt**2 / 2 * np.eye(3)
        Q[3:, 3:] = q * dt * np.eye(3)
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q
        self.t = t

    def step(self, t: float, z: np.ndarray | None) -> str:
        """Advance to time ``t`` with measurement ``z`` (or None); returns what happened:
        "pending" (not started yet), "init", "accepted", "rejected", "resync" or "missing"."""
        if z is None:
            self.n_missing += 1
            self.predict(t)
            return "missing"
        z = np.asarray(z, float)
        if self.x is None:  # start where two consecutive measurements agree
            self.rejected.append(z)
            recent = np.array(self.rejected[-self.init_after:])
            if len(recent) >= self.init_after and np.ptp(recent, axis=0).max() < self.resync_spread:
                self._init(t, z)
                self.n_accepted += 1
                return "init"
            return "pending"
        self.predict(t)
        S = self.P[:3, :3] + self.meas**2 * np.eye(3)
        y = z - self.x[:3]
        d2 = float(y @ np.linalg.solve(S, y))
        self.last_d2 = d2
        if d2 >= self.gate:
            self.n_rejected += 1
            self.rejected.append(z)
            recent = np.array(self.rejected[-self.resync_after:])
            if (len(recent) >= self.resync_after
                    and np.ptp(recent, axis=0).max() < self.resync_spread):
                self._init(t, z)
                self.n_resync += 1
                return "resync"
            return "rejected"
        K = self.P[:, :3] @ np.linalg.inv(S)
        self.x = self.x + K @ y
        self.P = (np.eye(6) - K @ np.eye(3, 6)) @ self.P
        self.P = (self.P + self.P.T) / 2
        self.t_accept = t
        self.rejected = []
        self.n_accepted += 1
        return "accepted"

    @property
    def position(self) -> np.ndarray | None:
        return None if self.x is None else self.x[:3].copy()

    def stale(self, t: float) -> bool:
        return self.t_accept is None or t - self.t_accept > self.coast_s + 1e-9
