"""Sensor ``ground-truth``: the simulated pen tip, sampled like a camera.

A simulated camera captures the true tip of a :class:`jacctl.SimulatedHand` every
``1/camera_rate`` s of simulated time (``camera_rate`` 0: at the loop's ``rate``). Frame
i is delivered ``latency`` s after its capture plus a random extra delay, uniform in
``[0, jitter]``, and never before the frame before it. The loop reads at ``rate``: each
read blocks until the next tick (ticks every ``1/rate`` s, the first one ``latency`` s
after the first capture) and returns the newest frame delivered by then, stamped with
its capture time; a tick that finds no new frame is delivered as invalid. With
``camera_rate = rate`` and no jitter every tick gets exactly the frame captured
``latency`` s before it. Zero-mean Gaussian noise of ``noise`` m is added per axis. For
fault tests it can drop a fraction of updates (``dropouts``: delivered as invalid) and
add gross errors to a fraction (``outliers``, uniform +-``outlier_size`` per axis).
Reading it advances the simulation: the sensor is the clock.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from jacctl import ConfigError, JacctlError, Measurement, Plugin, Sensor, SimulatedHand
from jacctl import hookimpl, param


class GroundTruthSensor(Sensor):
    """The true pen tip of a simulated hand at a set rate, latency, jitter and noise."""

    @dataclass(frozen=True)
    class Config:
        rate: float = param(50.0, "loop rate: measurements read per second (Hz)", "(0, 10000]")
        camera_rate: float = param(0.0, "capture rate of the simulated camera (Hz); 0 = rate",
                                   "[0, 10000]")
        latency: float = param(0.0, "delay from capture to delivery (s)", "[0, 10]")
        jitter: float = param(0.0, "random extra delay per frame, uniform in [0, jitter] (s)",
                              "[0, 10]")
        noise: float = param(2e-5, "Gaussian noise per axis, standard deviation (m)", "[0, 0.01]")
        dropouts: float = param(0.0, "fraction of updates delivered as invalid", "[0, 1)")
        outliers: float = param(0.0, "fraction of updates with a gross error added", "[0, 1)")
        outlier_size: float = param(0.01, "size of a gross error, per axis, uniform +- (m)",
                                    "[0, 1]")

    def __init__(self, config: Config = Config()):
        if config.camera_rate and config.camera_rate < config.rate:
            raise ConfigError(
                f"sensor.camera_rate={config.camera_rate:g} Hz is below sensor.rate="
                f"{config.rate:g} Hz: the loop cannot read frames faster than they are captured"
            )
        self.config = config

    @property
    def period(self) -> float:
        return 1.0 / self.config.rate

    @property
    def frame_period(self) -> float:
        return 1.0 / (self.config.camera_rate or self.config.rate)

    @property
    def max_latency(self) -> float:
        return self.config.latency + self.config.jitter

    def check(self, hand) -> None:
        if not isinstance(hand, SimulatedHand):
            raise JacctlError(
                "the ground-truth sensor needs a simulated hand; use a camera sensor on hardware"
            )

    def open(self, hand, rng) -> None:
        self.check(hand)
        self.hand, self.rng = hand, rng
        self.k = 0  # index of the next tick
        self.t0 = hand.time
        self.frames: deque[tuple[float, float, np.ndarray]] = deque()  # (delivery, capture, tip)
        self.next_capture = 0
        self.last_delivery = -np.inf
        self.last_capture = -np.inf  # of the frame the loop got last

    def _capture_until(self, t: float) -> None:
        """Capture every frame whose capture time is at or before ``t``."""
        c = self.config
        while self.t0 + self.next_capture * self.frame_period <= t + 1e-12:
            tc = self.t0 + self.next_capture * self.frame_period
            self.hand.advance(tc)
            extra = self.rng.uniform(0.0, c.jitter) if c.jitter else 0.0
            self.last_delivery = max(tc + c.latency + extra, self.last_delivery)
            # stamped with the simulation's own time of the captured state (within half a
            # physics step of tc): the loop stamps its commands with the same clock
            self.frames.append((self.last_delivery, self.hand.time, self.hand.true_tip().copy()))
            self.next_capture += 1

    def read(self) -> Measurement:
        c = self.config
        tick = self.t0 + c.latency + self.k * self.period
        self.k += 1
        self._capture_until(tick)
        self.hand.advance(tick)
        newest = None
        while self.frames and self.frames[0][0] <= tick + 1e-12:
            newest = self.frames.popleft()
        if newest is None or newest[1] <= self.last_capture:
            t = self.last_capture if newest is None else newest[1]
            return Measurement(t=t, x=np.full(3, np.nan), valid=False)
        _, t, truth = newest
        self.last_capture = t
        x = truth + self.rng.normal(0.0, c.noise, 3) if c.noise else truth
        if c.outliers and self.rng.random() < c.outliers:
            x = x + self.rng.uniform(-c.outlier_size, c.outlier_size, 3)
        valid = not (c.dropouts and self.rng.random() < c.dropouts)
        return Measurement(t=t, x=x, valid=valid, truth=truth)


@hookimpl
def jacctl_plugins():
    return [Plugin("sensor", "ground-truth", GroundTruthSensor)]
