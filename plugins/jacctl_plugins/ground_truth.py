"""Sensor ``ground-truth``: the simulated pen tip, sampled like a camera.

Samples the true tip of a :class:`jacctl.SimulatedHand` every ``1/rate`` s of
simulated time, delivers each sample ``latency`` s after its capture (the
measurement keeps its capture time), and adds zero-mean Gaussian noise of
``noise`` m per axis. For fault tests it can drop a fraction of updates
(``dropouts``: delivered as invalid) and add gross errors to a fraction
(``outliers``, uniform +-``outlier_size`` per axis). Reading it advances the
simulation: the sensor is the clock.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from jacctl import JacctlError, Measurement, Plugin, Sensor, SimulatedHand, hookimpl, param


class GroundTruthSensor(Sensor):
    """The true pen tip of a simulated hand at a set rate, latency and noise."""

    @dataclass(frozen=True)
    class Config:
        rate: float = param(50.0, "samples per second (Hz)", "(0, 10000]")
        latency: float = param(0.0, "delay from capture to delivery (s)", "[0, 10]")
        noise: float = param(2e-5, "Gaussian noise per axis, standard deviation (m)", "[0, 0.01]")
        dropouts: float = param(0.0, "fraction of updates delivered as invalid", "[0, 1)")
        outliers: float = param(0.0, "fraction of updates with a gross error added", "[0, 1)")
        outlier_size: float = param(0.01, "size of a gross error, per axis, uniform +- (m)",
                                    "[0, 1]")

    def __init__(self, config: Config = Config()):
        self.config = config

    @property
    def period(self) -> float:
        return 1.0 / self.config.rate

    def check(self, hand) -> None:
        if not isinstance(hand, SimulatedHand):
            raise JacctlError(
                "the ground-truth sensor needs a simulated hand; use a camera sensor on hardware"
            )

    def open(self, hand, rng) -> None:
        self.check(hand)
        self.hand, self.rng = hand, rng
        self.k = 0  # index of the next sample to deliver
        self.t0 = hand.time
        self.pending: deque[tuple[float, np.ndarray]] = deque()
        self.next_capture = 0

    def _capture_until(self, t: float) -> None:
        while self.t0 + self.next_capture * self.period <= t + 1e-12:
            tc = self.t0 + self.next_capture * self.period
            self.hand.advance(tc)
            self.pending.append((tc, self.hand.true_tip().copy()))
            self.next_capture += 1

    def read(self) -> Measurement:
        tc = self.t0 + self.k * self.period
        deliver = tc + self.config.latency
        self._capture_until(deliver)
        self.hand.advance(deliver)
        while self.pending and self.pending[0][0] < tc - 1e-12:
            self.pending.popleft()
        t, truth = self.pending.popleft()
        self.k += 1
        c = self.config
        x = truth + self.rng.normal(0.0, c.noise, 3) if c.noise else truth
        if c.outliers and self.rng.random() < c.outliers:
            x = x + self.rng.uniform(-c.outlier_size, c.outlier_size, 3)
        valid = not (c.dropouts and self.rng.random() < c.dropouts)
        return Measurement(t=t, x=x, valid=valid, truth=truth)


@hookimpl
def jacctl_plugins():
    return [Plugin("sensor", "ground-truth", GroundTruthSensor)]
