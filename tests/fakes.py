"""Small in-process parts for fast runs of the real loop, api and run folder (no MuJoCo).

``LinearHand``: a simulated hand whose pen tip is A q (q follows the command at once);
like MuJoCo's ``site_xpos`` its ``true_tip()`` returns one live buffer that the next
step overwrites. ``TruthlessSensor`` reads that tip and, like a camera, sets no truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jacctl import (
    HandInfo, JacctlError, Measurement, Plugin, PluginManager, Sensor, SimulatedHand, Task,
    hookimpl, param,
)

N = 4
A = np.array([[0.10, 0.02, 0.00, 0.03], [0.01, 0.08, 0.04, 0.00], [0.0, 0.0, 0.01, 0.02]])


class LinearHand(SimulatedHand):
    """Tip = A q, q = the last command (a test hand)."""

    @dataclass(frozen=True)
    class Config:
        fail_open: bool = param(False, "raise a JacctlError in open()")

    def __init__(self, config=Config()):
        self.config, self.A = config, A
        self._t, self.q = 0.0, np.zeros(N)
        self._tip = np.zeros(3)  # one live buffer, as MuJoCo's site_xpos
        self.commands: list[np.ndarray] = []
        self.holds = 0

    def open(self, rng):
        if self.config.fail_open:
            raise JacctlError("no hand attached")
        poses = 0.05 * np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
        self.info = HandInfo(
            joints=tuple(f"j{i}" for i in range(N)), lower=-np.ones(N), upper=np.ones(N),
            max_rate=np.full(N, 0.5), q_grip=np.zeros(N), grip_poses=poses, task_axes="xy")
        self._tip[:] = self.A @ self.q
        return self.info

    @property
    def time(self):
        return self._t

    def advance(self, t):
        self._t = max(self._t, t)  # time never runs backwards (as MuJoCo's)
        self._tip[:] = self.A @ self.q  # overwritten in place

    def read(self):
        return self.q.copy(), np.full(N, 1.0)

    def command(self, q):
        self.q = np.array(q, float)
        self.commands.append(self.q.copy())

    def hold(self):
        self.holds += 1

    def true_tip(self):
        return self._tip


class TruthlessSensor(Sensor):
    """The hand's tip every 20 ms, with no ``truth`` (as a camera)."""

    @dataclass(frozen=True)
    class Config:
        rate: float = param(50.0, "Hz", "(0, 10000]")

    def __init__(self, config=Config()):
        self.config, self.k = config, 0

    @property
    def period(self):
        return 1.0 / self.config.rate

    def open(self, hand, rng):
        self.hand, self.k = hand, 0

    def read(self):
        self.k += 1
        t = self.k * self.period
        self.hand.advance(t)
        return Measurement(t=t, x=self.hand.true_tip().copy())


class LineTask(Task):
    """A straight line in +x; ``refuse`` raises at reset (after the excitation), ``bug_at``
    raises a RuntimeError that many seconds into tracking."""

    @dataclass(frozen=True)
    class Config:
        duration: float = param(2.0, "s", "(0, 28800]")
        refuse: bool = param(False, "raise a JacctlError in reset()")
        bug_at: float = param(-1.0, "raise a RuntimeError at this tracking time (s)")

    def __init__(self, config=Config()):
        self.config, self.x0 = config, np.zeros(3)

    def reset(self, x0, reach=None):
        if self.config.refuse:
            raise JacctlError("line: does not fit the writable region measured during the "
                              "excitation")
        self.x0 = np.array(x0, float)

    def reference(self, t):
        if 0 <= self.config.bug_at <= t:
            raise RuntimeError("a bug in the task")
        v = np.array([1e-3, 0.0, 0.0])
        return self.x0 + v * t, v

    @property
    def duration(self):
        return self.config.duration

    def summary(self, t, x_ref, x):
        return {"line_rows": len(t)}


class NanController:
    """A controller that proposes NaN from its third step on."""

    @dataclass(frozen=True)
    class Config:
        pass

    def __init__(self, config=Config()):
        self.k = 0

    def reset(self, info, q0):
        pass

    def step(self, J, x, x_ref, xdot_ref, q_cmd, q, dt):
        self.k += 1
        return q_cmd + (np.nan if self.k >= 3 else 1e-4)


class _Plugins:
    @hookimpl
    def jacctl_plugins(self):
        return [Plugin("hand", "linear", LinearHand), Plugin("sensor", "truthless",
                                                              TruthlessSensor),
                Plugin("task", "line", LineTask), Plugin("controller", "nan", NanController)]


FAST = {"run": {"settle_s": 0.1, "sweep_s": 0.6, "excite_settle_s": 0.1}}


def manager() -> PluginManager:
    pm = PluginManager()
    pm.register(_Plugins())
    return pm


def sets(**extra) -> dict:
    out = {k: dict(v) for k, v in FAST.items()}
    for key, value in extra.items():
        kind, _, field = key.partition("__")
        out.setdefault(kind, {})[field] = value
    return out
