"""Small in-process parts for fast runs of the real loop, api and run folder (no MuJoCo).

``LinearHand``: a simulated hand whose pen tip is A q (q follows the command at once);
like MuJoCo's ``site_xpos`` its ``true_tip()`` returns one live buffer that the next
step overwrites. ``LaggedHand``: the same plant with soft joints, each a first-order lag
behind a dead time with backlash. ``TruthlessSensor`` reads that tip and, like a camera,
sets no truth.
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


class LaggedHand(LinearHand):
    """The linear plant with soft joints: each joint's drive y follows the command u after a
    dead time ``dead`` as a first-order lag ``lag`` (``lag y' = u(t - dead) - y``, exact for
    the staircase of commands), and the joint q follows y through ``backlash`` (a dead band:
    q moves only once y is ``backlash / 2`` away from it, checked every 2 ms). Tip = J q;
    ``read()`` returns q (the joints, not the commands). Controlled in xy, through six
    random grip poses of up to ``poses`` rad."""

    H = 0.002  # integration step of the backlash (s)

    def __init__(self, J=A, lag=0.0, dead=0.0, backlash=0.0, poses=0.05):
        super().__init__()
        self.A, self.lag, self.dead, self.backlash = np.asarray(J, float), lag, dead, backlash
        self.amplitude = poses
        self.y, self.joints = np.zeros(N), np.zeros(N)
        self.sent: list[tuple[float, np.ndarray]] = [(-np.inf, np.zeros(N))]

    def open(self, rng):
        super().open(rng)
        self.info = HandInfo(
            joints=self.info.joints, lower=-np.ones(N), upper=np.ones(N),
            max_rate=np.full(N, 2.0), q_grip=np.zeros(N),
            grip_poses=rng.uniform(-self.amplitude, self.amplitude, (6, N)), task_axes="xy")
        return self.info

    def command(self, q):
        self.commands.append(np.array(q, float))
        self.sent.append((self._t, np.array(q, float)))

    def _acting(self, t):
        """The command acting on the drive at t (sent strictly before t - dead)."""
        return next(q for ts, q in reversed(self.sent) if ts + self.dead < t)

    def advance(self, t):
        while self._t < t:
            t1 = min(self._t + self.H, t)
            edges = sorted({self._t, t1, *(ts + self.dead for ts, _ in self.sent
                                           if self._t < ts + self.dead < t1)})
            for a, b in zip(edges[:-1], edges[1:]):
                u = self._acting(b)
                self.y += (1.0 - np.exp(-(b - a) / self.lag) if self.lag > 0 else 1.0) * (
                    u - self.y)
            half = self.backlash / 2
            self.joints = np.clip(self.joints, self.y - half, self.y + half)
            self._t = t1
        while len(self.sent) > 2 and self.sent[1][0] + self.dead < self._t - 1.0:
            self.sent.pop(0)  # superseded long ago
        self.q = self.joints.copy()
        self._tip[:] = self.A @ self.q

    def read(self):
        return self.q.copy(), np.full(N, 1.0)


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


class AwayTask(LineTask):
    """A reference ``offset`` m away from the start along +x, back on the start for
    ``dip_s`` from ``dip_at``."""

    @dataclass(frozen=True)
    class Config:
        duration: float = param(3.0, "s", "(0, 28800]")
        offset: float = param(0.01, "m", "[0, 1]")
        dip_at: float = param(1.5, "s", "[0, inf)")
        dip_s: float = param(0.1, "s", "[0, inf)")

    def reset(self, x0, reach=None):
        self.x0 = np.array(x0, float)

    def reference(self, t):
        c = self.config
        away = not (c.dip_at <= t < c.dip_at + c.dip_s)
        return self.x0 + np.array([c.offset if away else 0.0, 0.0, 0.0]), np.zeros(3)


class HoldController:
    """A controller that never moves the hand."""

    @dataclass(frozen=True)
    class Config:
        pass

    def __init__(self, config=Config()):
        pass

    def reset(self, info, q0):
        pass

    def step(self, J, x, x_ref, xdot_ref, q_cmd, q, dt):
        return q_cmd


class NanController(HoldController):
    """A controller that proposes NaN from its third step on."""

    def __init__(self, config=HoldController.Config()):
        self.k = 0

    def step(self, J, x, x_ref, xdot_ref, q_cmd, q, dt):
        self.k += 1
        return q_cmd + (np.nan if self.k >= 3 else 1e-4)


class _Plugins:
    @hookimpl
    def jacctl_plugins(self):
        return [Plugin("hand", "linear", LinearHand), Plugin("sensor", "truthless",
                                                              TruthlessSensor),
                Plugin("task", "line", LineTask), Plugin("controller", "nan", NanController),
                Plugin("task", "away", AwayTask), Plugin("controller", "hold", HoldController)]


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
