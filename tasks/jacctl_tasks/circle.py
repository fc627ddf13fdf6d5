"""Task ``circle``: a circle in the paper plane at constant tangential speed.

Anchored so that it starts at the tip: centre c = x0 - (R, 0, 0) and, with
omega = v / R,

    x*(t) = c + R (cos omega t, sin omega t, 0),    xdot*(t) = v (-sin omega t, cos omega t, 0).

Defaults follow the public reference code's setting (5 mm radius, 1 mm/s, 90 s),
so results compare with its numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jacctl import Plugin, Task, hookimpl, param


class CircleTask(Task):
    """A circle of set radius, traced at constant tangential speed."""

    @dataclass(frozen=True)
    class Config:
        radius: float = param(0.005, "radius (m)", "(0, 0.1]")
        speed: float = param(0.001, "tangential speed (m/s)", "(0, 0.1]")
        duration: float = param(90.0, "tracking time (s)", "(0, 28800]")
        direction: str = param("ccw", "direction seen from above", choices=("ccw", "cw"))

    def __init__(self, config: Config = Config()):
        self.config = config
        self.center = np.zeros(3)

    def reset(self, x0: np.ndarray, reach=None) -> None:
        self.center = np.asarray(x0, float) - np.array([self.config.radius, 0.0, 0.0])

    def reference(self, t: float):
        r, v = self.config.radius, self.config.speed
        w = (v / r) * (1.0 if self.config.direction == "ccw" else -1.0)
        a = w * t
        x = self.center + r * np.array([np.cos(a), np.sin(a), 0.0])
        xdot = r * w * np.array([-np.sin(a), np.cos(a), 0.0])
        return x, xdot

    @property
    def duration(self) -> float:
        return self.config.duration

    def summary(self, t, x_ref, x) -> dict:
        """The size written (``summary.json`` ``circle``)."""
        r = self.config.radius
        return {"circle": {"radius_mm": round(1e3 * r, 4), "diameter_mm": round(2e3 * r, 4),
                           "speed_mm_s": round(1e3 * self.config.speed, 4)}}


@hookimpl
def jacctl_plugins():
    return [Plugin("task", "circle", CircleTask)]
