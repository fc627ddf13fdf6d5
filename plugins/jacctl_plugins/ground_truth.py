"""Sensor ``ground-truth``: the simulated pen tip, sampled like a camera.

A simulated camera captures the true tip of a :class:`jacctl.SimulatedHand` every
``1/camera_rate`` s of simulated time (``camera_rate`` 0: at the loop's ``rate``). Frame
i arrives ``latency`` s after its capture plus a random extra delay, uniform in
``[0, jitter]``, never before the frame before it; the loop reads at most ``rate``
times a second and takes the newest frame that has arrived, waiting for one if none is
new (:class:`jacctl_plugins.frames.FrameClock`, the same timing as the rendered
``aruco`` sensor). Each measurement carries its frame's capture time, stamped with the
simulation's own time of the captured state. Zero-mean Gaussian noise of ``noise`` m is
added per axis. For fault tests it can drop a fraction of updates (``dropouts``:
delivered as invalid) and add gross errors to a fraction (``outliers``, uniform
+-``outlier_size`` per axis). Reading it advances the simulation: the sensor is the clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jacctl import ConfigError, JacctlError, Measurement, Plugin, Sensor, SimulatedHand
from jacctl import hookimpl, param

from .frames import FrameClock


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
    def max_latency(self) -> float:
        return self.config.latency + self.config.jitter

    def check(self, hand) -> None:
        if not isinstance(hand, SimulatedHand):
            raise JacctlError(
                "the ground-truth sensor needs a simulated hand; use a camera sensor on hardware"
            )

    def open(self, hand, rng) -> None:
        self.check(hand)
        c = self.config
        self.hand, self.rng = hand, rng
        self.clock = FrameClock(hand.time, c.rate, c.camera_rate, c.latency, c.jitter, rng)
        self.next_capture = 0  # index of the next frame to snapshot
        self.frames: dict[int, tuple[float, np.ndarray]] = {}  # index -> (stamp, tip)

    def _capture_until(self, t: float) -> None:
        """Snapshot the true tip of every frame captured at or before ``t``."""
        while self.clock.capture(self.next_capture) <= t + 1e-12:
            self.hand.advance(self.clock.capture(self.next_capture))
            # stamped with the simulation's own time of the captured state (within half a
            # physics step of the nominal capture): the loop stamps commands on that clock
            self.frames[self.next_capture] = (self.hand.time, self.hand.true_tip().copy())
            self.next_capture += 1

    def read(self) -> Measurement:
        c = self.config
        i, _, deliver = self.clock.next()
        self._capture_until(deliver)
        self.hand.advance(deliver)
        t, truth = self.frames[i]
        for k in [k for k in self.frames if k <= i]:
            del self.frames[k]
        x = truth + self.rng.normal(0.0, c.noise, 3) if c.noise else truth
        if c.outliers and self.rng.random() < c.outliers:
            x = x + self.rng.uniform(-c.outlier_size, c.outlier_size, 3)
        valid = not (c.dropouts and self.rng.random() < c.dropouts)
        return Measurement(t=t, x=x, valid=valid, truth=truth)


@hookimpl
def jacctl_plugins():
    return [Plugin("sensor", "ground-truth", GroundTruthSensor)]
