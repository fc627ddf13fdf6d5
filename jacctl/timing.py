"""Time in the loop: which command was in effect when, and how old each measurement is.

Every measurement carries its capture time ``t`` and every command the loop sends is
stamped with the same clock when it is sent (the simulation's time, or ``sensor.now()``
on hardware). Two things follow
(docs/architecture.md, "Timing"):

* **pairing**: the motion measured between captures t_{k-1} and t_k was caused by the
  command motion executed over that interval, ``q_eff(t_k) - q_eff(t_{k-1})``, where
  ``q_eff(t)`` is the last command sent strictly before ``t`` (a command sent at the
  instant of a capture acts after it);
* **prediction**: the tip now is the delayed measurement moved by the commands sent since
  its capture, ``x_now = x_k + J (q_cmd - q_eff(t_k))``, through the learned J.
"""

from __future__ import annotations

from bisect import bisect_left
from collections import deque

import numpy as np

from .interfaces import Timing


class CommandHistory:
    """Timestamped absolute commands, oldest first; ``at(t)`` is the one in effect at t."""

    def __init__(self, t: float, q: np.ndarray):
        self._t: deque[float] = deque([-np.inf])  # the first command holds since forever
        self._q: deque[np.ndarray] = deque([np.asarray(q, float).copy()])
        self.add(t, q)

    def add(self, t: float, q: np.ndarray) -> None:
        if t < self._t[-1]:
            raise ValueError(f"command time {t} runs backwards (last {self._t[-1]})")
        self._t.append(t)
        self._q.append(np.asarray(q, float).copy())

    def at(self, t: float) -> np.ndarray:
        """The last command sent strictly before ``t``."""
        i = bisect_left(self._t, t) - 1
        return self._q[max(i, 0)]

    @property
    def last(self) -> np.ndarray:
        return self._q[-1]

    def moved(self, t0: float, t1: float | None = None) -> np.ndarray:
        """Command motion executed between ``t0`` and ``t1`` (default: up to now, the last
        command sent): ``q_eff(t1) - q_eff(t0)``."""
        return (self.last if t1 is None else self.at(t1)) - self.at(t0)

    def forget_before(self, t: float) -> None:
        """Drop commands superseded before ``t`` (keeps the one in effect at ``t``)."""
        while len(self._t) > 1 and self._t[1] < t:
            self._t.popleft()
            self._q.popleft()


class TimingMeter:
    """Measured capture intervals, ages and tip noise, and the timestamp faults of a sensor.

    A capture time that does not advance (``dt <= 0``) or that jumps by more than
    ``jump_periods`` nominal periods is counted and never used as data.

    Noise (:meth:`tip`): the middle one of three consecutive measurements x0, x1, x2
    (times t0 < t1 < t2) is compared with the line through the outer two,
    ``res = x1 - (b x0 + a x2)``, ``a = (t1 - t0) / (t2 - t0)``, ``b = 1 - a``. With
    independent noise of standard deviation s per axis, ``res`` has spread
    ``s sqrt(1 + a^2 + b^2)`` (``1.22 s`` at even spacing) plus the path's curvature over two
    frames (a 1 mm/s circle of 2.5 mm radius: 0.01 um at 15 Hz), so
    ``s = 1.4826 median(|res| / sqrt(1 + a^2 + b^2))`` over all axes (robust to outliers).
    """

    def __init__(self, period: float, keep: int = 2000, jump_periods: float = 10.0):
        self.nominal, self.jump = period, jump_periods * period
        self.pair_s = 0.0  # the span pairs aim at, once the loop has chosen it
        self.intervals: deque[float] = deque(maxlen=keep)
        self.ages: deque[float] = deque(maxlen=keep)
        self.residuals: deque[float] = deque(maxlen=3 * keep)
        self.spans: deque[float] = deque(maxlen=keep)
        self._last: list[tuple[float, np.ndarray]] = []  # up to two (t, x) before this one
        self.backwards = self.jumps = 0
        self.age_max = 0.0

    def tip(self, t: float, x: np.ndarray, consecutive: bool = True) -> None:
        """Record one valid measurement; ``consecutive=False`` when the interval from the
        previous one was not usable (the line then starts afresh)."""
        if not consecutive:
            self._last.clear()
        x = np.asarray(x, float)
        if len(self._last) == 2:
            (t0, x0), (t1, x1) = self._last
            a = (t1 - t0) / (t - t0)
            res = (x1 - ((1.0 - a) * x0 + a * x)) / np.sqrt(1.0 + a * a + (1.0 - a) ** 2)
            self.residuals.extend(np.abs(res[np.isfinite(res)]))
            self._last.pop(0)
        self._last.append((t, x.copy()))

    @property
    def noise(self) -> float:
        """Tip measurement noise, standard deviation per axis (m); 0 before three samples."""
        return 1.4826 * float(np.median(self.residuals)) if self.residuals else 0.0

    def interval_ok(self, dt: float) -> bool:
        """Record one capture interval; False when it must not be used as data."""
        if dt <= 0.0:
            self.backwards += 1
            return False
        if dt > self.jump:
            self.jumps += 1
            return False
        self.intervals.append(dt)
        return True

    def span(self, span: float) -> None:
        """Record the time one estimation pair spanned."""
        self.spans.append(span)

    def age(self, age: float) -> None:
        self.ages.append(age)
        self.age_max = max(self.age_max, age)

    def timing(self) -> Timing:
        period = float(np.median(self.intervals)) if self.intervals else self.nominal
        ages = np.asarray(self.ages) if self.ages else np.zeros(1)
        return Timing(period=period, age=float(np.median(ages)),
                      age_p95=float(np.percentile(ages, 95)), noise=self.noise,
                      span=float(np.median(self.spans)) if self.spans
                      else max(1, round(self.pair_s / period)) * period)  # the pairs to come

    def summary(self) -> dict:
        t = self.timing()
        return {
            "loop_period_s": round(t.period, 6),
            "age_median_s": round(t.age, 6),
            "age_p95_s": round(t.age_p95, 6),
            "age_max_s": round(self.age_max, 6),
            "tip_noise_m": float(f"{t.noise:.4g}"),
            "pair_span_s": round(t.span, 6),
            "timestamps_backwards": self.backwards,
            "timestamp_jumps": self.jumps,
        }


class OutlierGate:
    """Tells a frame that disagrees with the commands by far more than recent frames did.

    ``d`` is how far a frame's tip is from where the last accepted frame and the commands
    executed since, through J, put it: ``|x_k - x_a - J (q_eff(t_k) - q_eff(t_a))|``. A frame
    whose ``d`` exceeds ``k`` times the median ``d`` of the last ``keep`` accepted frames (once
    there are ``least`` of them) is an outlier; after ``resync`` of them in a row the next
    frame is accepted whatever it says (the tip did move: a push, a slip), so a real jump
    costs ``resync`` frames. The median follows the noise and the model error the loop lives
    with, so ``k`` needs no value per sensor: the norm of Gaussian noise exceeds 10 of its
    medians with probability 1e-30 (2 axes) to 5e-51 (3 axes).

    A sensor's outlier is one frame; a disagreement that outlasts the resync is the plant
    (J is wrong: a slip, a servo's lag), and rejecting it would starve the estimator just
    when J must adapt (each rejected frame breaks two estimation pairs). So once the frame
    accepted by the resync is far as well, the gate stands aside, accepting every frame,
    until one is within ``k`` medians again. (orca-sim, ideal sensor, seed 61: a real
    disagreement of 10-100 medians 94 s in was rejected every other frame, 46 frames, J
    learned nothing and the run diverged; judged afresh after each resync, it never ended.)
    """

    def __init__(self, k: float, keep: int = 150, least: int = 30, resync: int = 1):
        self.k, self.least, self.resync = k, least, resync
        self.d: deque[float] = deque(maxlen=keep)
        self.in_row = self.rejected = 0
        self.aside = False  # a disagreement outlasted the resync: the plant, not the sensor

    def accept(self, d: float) -> bool:
        if not np.isfinite(d):  # no frame to judge against (a tracker that saw nothing)
            return True
        far = bool(self.k and len(self.d) >= self.least
                   and d > self.k * float(np.median(self.d)))
        if far and not self.aside and self.in_row < self.resync:
            self.in_row += 1
            self.rejected += 1
            return False
        self.aside = far and (self.aside or self.in_row >= self.resync)
        self.in_row = 0
        self.d.append(d)
        return True
