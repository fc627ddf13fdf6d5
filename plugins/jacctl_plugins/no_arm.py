"""Arm ``none``: the hand's base stands still (a hand on a fixed mount, today's hardware).

With it a task keeps the pen on the paper between strokes in xy mode (the travel leaves
ink) and, in xyz mode, lifts the pen with the fingers (the reference rises by the task's
``pen_lift``); letters cannot be placed beyond the fingers' reach.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jacctl import Arm, ArmInfo, JacctlError, Plugin, hookimpl


class NoArm(Arm):
    """No arm: the hand's base stands still."""

    plugin_name = "none"

    @dataclass(frozen=True)
    class Config:
        pass

    def __init__(self, config: Config = Config()):
        self.config = config
        self.info = ArmInfo(moves=False, lift=0.0)

    def move(self, offset, duration) -> None:
        if np.any(np.asarray(offset, float) != 0):
            raise JacctlError("arm none cannot move the hand; choose an arm with --arm")

    def where(self) -> np.ndarray:
        return np.zeros(3)


@hookimpl
def jacctl_plugins():
    return [Plugin("arm", NoArm)]
