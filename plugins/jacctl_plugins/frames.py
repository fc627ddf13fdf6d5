"""When a simulated camera's frames reach the loop: shared by the ``ground-truth`` and the
rendered ``aruco`` sensors, so that both simulate rate, latency and jitter the same way."""

from __future__ import annotations

import numpy as np


class FrameClock:
    """Which camera frame the loop receives next, and when (one clock, simulated time).

    Frame ``i`` is captured at ``t0 + i / camera_rate`` and arrives ``latency`` plus a
    uniform random ``[0, jitter]`` s later (never before the previous frame: a camera
    delivers in order). The loop reads again ``1 / rate`` after its previous delivery,
    takes the newest frame that has arrived by then, or waits for the next arrival.
    ``next() -> (i, capture time, delivery time)``.
    """

    def __init__(self, t0: float, rate: float, camera_rate: float = 0.0, latency: float = 0.0,
                 jitter: float = 0.0, rng: np.random.Generator | None = None):
        self.t0, self.loop_dt = t0, 1.0 / rate
        self.cam_dt = 1.0 / (camera_rate or rate)
        self.latency, self.jitter = latency, jitter
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.arrivals: dict[int, float] = {}
        self.last_i, self.last_d = -1, -np.inf

    def capture(self, i: int) -> float:
        return self.t0 + i * self.cam_dt

    def arrival(self, i: int) -> float:
        while i not in self.arrivals:
            j = len(self.arrivals) + min(self.arrivals, default=0)
            a = self.capture(j) + self.latency + (
                self.rng.uniform(0.0, self.jitter) if self.jitter else 0.0)
            self.arrivals[j] = max(a, self.arrivals.get(j - 1, -np.inf))
            self.arrivals.pop(j - 64, None)  # keep a short history
        return self.arrivals[i]

    def next(self) -> tuple[int, float, float]:
        j = self.last_i + 1
        d = max(self.last_d + self.loop_dt, self.arrival(j))
        while self.arrival(j + 1) <= d + 1e-9:
            j += 1
        self.last_i, self.last_d = j, d
        return j, self.capture(j), d
