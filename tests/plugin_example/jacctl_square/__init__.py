"""A third-party jacctl task: a square of side ``side`` traced at constant speed.

It starts at the tip and runs counter-clockwise: +x, +y, -x, -y. The package also
implements the per-step hook ``jacctl_step``: during a square run it counts the steps it
sees, and the task reports the count in summary.json (``steps_seen``).
"""

from dataclasses import dataclass

import numpy as np

from jacctl import Plugin, Task, hookimpl, param

_DIRS = np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0], [0, -1.0, 0]])


class SquareTask(Task):
    """A square at constant speed (example plugin package)."""

    @dataclass(frozen=True)
    class Config:
        side: float = param(0.006, "side length (m)", "(0, 0.1]")
        speed: float = param(0.001, "speed along the path (m/s)", "(0, 0.1]")
        duration: float = param(24.0, "tracking time (s)", "(0, inf)")

    def __init__(self, config=Config()):
        self.config = config
        self.steps_seen = 0

    def reset(self, x0, reach=None):
        self.x0 = np.asarray(x0, float).copy()

    def reference(self, t):
        side, v = self.config.side, self.config.speed
        s = (v * t) % (4 * side)
        k = int(s // side)
        corners = self.x0 + side * np.cumsum(np.vstack([np.zeros(3), _DIRS[:3]]), axis=0)
        return corners[k] + (s - k * side) * _DIRS[k], v * _DIRS[k]

    @property
    def duration(self):
        return self.config.duration

    def summary(self, t, x_ref, x):
        return {"steps_seen": self.steps_seen}


@hookimpl
def jacctl_plugins():
    return [Plugin("task", "square", SquareTask)]


@hookimpl
def jacctl_step(step, parts):
    """Called by jacctl after every logged step of every run."""
    if isinstance(parts["task"], SquareTask):
        parts["task"].steps_seen += 1
