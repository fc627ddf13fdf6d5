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

Where the joints answer a command late (soft servos), :class:`PlantMeter` measures how
during the excitation: a first-order lag ``tau`` behind a dead time ``d``. ``q_eff(t)`` is
then the *response* to the commands, what the joints have done by t
(:meth:`CommandHistory.response`), in pairing, prediction and the outlier gate alike, and
the loop delay from which the gains derive includes ``d + tau``.
"""

from __future__ import annotations

from bisect import bisect_left
from collections import deque
from dataclasses import dataclass

import numpy as np

from .interfaces import Timing


@dataclass(frozen=True)
class PlantResponse:
    """How the joints answer a step of the command: after a dead time ``dead`` they close
    the gap as a first-order lag of time constant ``lag`` (s), and reach ``reached`` of the
    commanded motion (median over the joints that moved; reported, not used: J absorbs it).
    ``fit``: share of the joints' measured motion the model explains (R^2). Zeros: the joints
    are where they were told to be (a readback of the commands)."""

    lag: float = 0.0
    dead: float = 0.0
    reached: float = 1.0
    fit: float = 1.0

    @property
    def delay(self) -> float:
        """Time the joints take to make 63 % of a step (s): ``dead + lag``."""
        return self.dead + self.lag

    @property
    def memory(self) -> float:
        """How far back a command still matters (its remainder below e^-8): ``d + 8 tau``."""
        return self.dead + 8.0 * self.lag


NO_LAG = PlantResponse()


class CommandHistory:
    """Timestamped absolute commands, oldest first; ``at(t)`` is the one in effect at t.

    ``plant`` (a :class:`PlantResponse`, set once measured) turns the command in effect into
    the joints' response to the commands: with command changes ``dc_i`` sent at ``t_i``,
    ``y(t) = q_eff(t - d) - sum_{t_i < t - d} dc_i exp(-(t - d - t_i) / tau)``
    (superposed first-order step responses), so every motion :meth:`moved` gives is the
    motion the joints made, ``y(t1) - y(t0)``; up to now it is ``q_cmd - y(t0)``, the motion
    the commands sent will have made once the joints settle."""

    def __init__(self, t: float, q: np.ndarray):
        self._t: deque[float] = deque([-np.inf])  # the first command holds since forever
        self._q: deque[np.ndarray] = deque([np.asarray(q, float).copy()])
        self.plant = NO_LAG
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

    @property
    def last_t(self) -> float:
        """When the last command was sent."""
        return self._t[-1]

    def response(self, t: float) -> np.ndarray:
        """Where the joints are at ``t`` by the plant's response to the commands (the command
        in effect at ``t`` when the plant has no lag)."""
        p = self.plant
        u = t - p.dead
        now = self.at(u)
        if p.lag <= 0.0:
            return now
        i = bisect_left(self._t, u)  # changes 1 .. i-1 happened before u
        if i < 2:
            return now
        ts = np.fromiter((self._t[k] for k in range(1, i)), float, i - 1)
        qs = np.array([self._q[k] for k in range(0, i)])
        return now - np.exp(-(u - ts) / p.lag) @ np.diff(qs, axis=0)

    def moved(self, t0: float, t1: float | None = None) -> np.ndarray:
        """Motion executed between ``t0`` and ``t1`` (default: up to now, the last command
        sent): ``q_eff(t1) - q_eff(t0)``, the joints' response with a measured plant."""
        return (self.last if t1 is None else self.response(t1)) - self.response(t0)

    def forget_before(self, t: float) -> None:
        """Drop commands superseded before ``t`` (keeps the one in effect at ``t``, and those
        the plant's response at ``t`` still remembers)."""
        t = t - self.plant.memory
        while len(self._t) > 1 and self._t[1] < t:
            self._t.popleft()
            self._q.popleft()


class PlantMeter:
    """Measures how the hand's joints answer its commands, from the excitation's sweep.

    Each :meth:`observe` records the joints as read at ``t`` and the command in effect (with
    the time it was sent). The command is a staircase u(t); its response through a unit
    first-order lag behind a dead time, ``tau y' = u(t - d) - y``, is computed on a 2 ms grid
    (exact for the staircase: ``y_k = a y_{k-1} + (1 - a) u_k``, ``a = exp(-h / tau)``) and
    read at the reading times. Per joint j, ``q_j = g_j y_j + b_j`` by least squares (the
    grip's load holds soft joints off their commands: ``b``; a loaded joint makes ``g < 1``
    of the commanded motion); (tau, d) on a grid (tau 0 and 2 ms - 1 s in 7 % steps, d 0 -
    0.2 s in 5 ms) minimise the residual pooled over the joints that moved. A hand whose
    readings are its commands gives (0, 0). Fitted after ``first_s`` (0.5 s) of data (and
    10 readings) and refitted at 1, 2, 4, 8 and 16 s (each fit ~0.1 s of computing); until
    the first fit the
    loop makes no estimation pairs (:attr:`ready`): a pair on the command motion would teach
    J the wrong thing. ``use`` (``run.plant``) decides whether the response reaches the
    history and the timing, not whether it is measured (the summary reports it either way).
    """

    LAGS = np.concatenate([[0.0], np.geomspace(0.002, 1.0, 92)])
    DEADS = np.arange(0.0, 0.2001, 0.005)

    def __init__(self, use: bool = True, first_s: float = 0.5, h: float = 0.002):
        self.use, self.h = use, h
        self.t: list[float] = []
        self.q: list[np.ndarray] = []
        self.t_cmd: list[float] = []
        self.cmd: list[np.ndarray] = []
        self._x: list[np.ndarray] = []  # tips and the commands in effect, for the scale
        self._c: list[np.ndarray] = []
        self.response = NO_LAG
        self.fits, self._next = 0, first_s  # fits after first_s of data, then at 2x, 4x ...

    @property
    def scale(self) -> float:
        """J's scale, ``sqrt(sum |x - mean x|^2 / (m sum |u - mean u|^2))`` over the
        excitation (tips x, m axes; commands u): for a J whose entries have spread sigma,
        ``E |J du|^2 = m sigma^2 |du|^2``, so this is the rms entry along the excited
        motion (m/rad). Positions about their means, not differences, so that the sensor's
        noise hardly enters (a sweep of mm against um of noise). 0 before any motion."""
        if len(self._x) < 10:
            return 0.0
        x, u = np.asarray(self._x), np.asarray(self._c)
        den = x.shape[1] * float(((u - u.mean(axis=0)) ** 2).sum())
        return float(np.sqrt(((x - x.mean(axis=0)) ** 2).sum() / den)) if den > 0 else 0.0

    def observe(self, t: float, q: np.ndarray, x: np.ndarray, history: CommandHistory) -> bool:
        """Record the joints ``q`` read at ``t``, the tip ``x`` (task axes) and the command in
        effect; refit and hand the history the response when one is due. True when it
        refitted (the timing has changed)."""
        if not self.t_cmd or history.last_t != self.t_cmd[-1]:
            self.t_cmd.append(history.last_t)
            self.cmd.append(history.last.copy())
        self.t.append(t)
        self.q.append(np.asarray(q, float).copy())
        if np.all(np.isfinite(x)):
            self._x.append(np.asarray(x, float).copy())
            self._c.append(history.last.copy())
        if t - self.t[0] >= self._next and len(self.t) >= 10:
            self._next *= 2.0
            self.response, self.fits = self.fit(), self.fits + 1
            if self.use:
                history.plant = self.response
            return True
        return False

    @property
    def ready(self) -> bool:
        """Whether the excitation's pairs may be made: the response is measured (or not to
        be used). Tracking makes pairs either way (an excitation too short to fit has none)."""
        return self.fits > 0 or not self.use

    def fit(self) -> PlantResponse:
        """The (tau, d) that explain the recorded joint motion best, and each joint's g."""
        t, q = np.asarray(self.t), np.asarray(self.q)
        tc, c = np.asarray(self.t_cmd), np.asarray(self.cmd)
        moving = np.ptp(q, axis=0) > 1e-6
        if len(t) < 10 or not moving.any():
            return self.response
        q, c = q[:, moving], c[:, moving]
        grid = np.arange(max(tc[0], t[0] - self.DEADS[-1] - 0.1), t[-1] + self.h, self.h)
        u = c[np.clip(np.searchsorted(tc, grid, side="left") - 1, 0, None)]  # strictly before
        at = np.clip(np.searchsorted(grid, t[None, :] - self.DEADS[:, None], side="left") - 1,
                     0, None)  # (deads, readings): the grid step in effect at t - d
        qc = q - q.mean(axis=0)
        sst = float((qc * qc).sum())
        from scipy.signal import lfilter  # here: importing scipy.signal costs every CLI 1.7 s

        def score(lag: float):
            a = np.exp(-self.h / lag) if lag > 0.0 else 0.0
            y = lfilter([1.0 - a], [1.0, -a], u - u[0], axis=0) if a else u - u[0]
            yt = y[at]  # (deads, readings, joints)
            cross = np.einsum("dkj,kj->dj", yt, qc)  # qc has zero mean: yt needs none
            den = np.einsum("dkj,dkj->dj", yt, yt) - yt.sum(axis=1) ** 2 / len(t)
            g = cross / np.where(den > 0, den, 1.0)
            sse = sst - (g * cross).sum(axis=1)  # residual of the LS fit, per dead time
            return [(float(e), lag, float(d), gd) for e, d, gd in zip(sse, self.DEADS, g)]

        tried = [r for lag in self.LAGS[::3] for r in score(lag)]
        lag0 = min(tried, key=lambda r: r[0])[1]
        tried += [r for lag in self.LAGS if lag0 / 1.25 <= lag <= lag0 * 1.25 and lag > 0.0
                  and lag not in self.LAGS[::3] for r in score(lag)]
        # the quickest response among those that fit as well as the best: readings a period
        # apart cannot tell dead times shorter than the period apart
        least = min(r[0] for r in tried)
        sse, lag, dead, g = min((r for r in tried if r[0] <= least * 1.001 + 1e-9 * sst),
                                key=lambda r: (r[1] + r[2], r[1]))
        return PlantResponse(lag=float(lag), dead=dead, reached=float(np.median(g)),
                             fit=max(0.0, 1.0 - sse / sst) if sst > 0 else 1.0)

    def summary(self) -> dict:
        r = self.response
        return {"plant_lag_s": round(r.lag, 6), "plant_dead_s": round(r.dead, 6),
                "plant_reached": round(r.reached, 4), "plant_fit": round(r.fit, 4),
                "plant_used": bool(self.use), "j_scale_m_per_rad": float(f"{self.scale:.4g}")}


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
    ``s = 1.4826 median(|res| / sqrt(1 + a^2 + b^2))`` over the axes given (robust to
    outliers). The loop gives the task axes, the ones J maps to and ``rls``'s r is for: a
    camera is often quieter in depth than across (orca-sim's desk camera: 72 and 51 um in x
    and y, 25 um in z), and all three axes put its noise at 44 um where the xy task's was
    ~62 um.
    """

    def __init__(self, period: float, keep: int = 2000, jump_periods: float = 10.0,
                 plant: PlantMeter | None = None):
        self.nominal, self.jump = period, jump_periods * period
        self.plant = plant if plant is not None else PlantMeter()  # the joints' response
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
                      else max(1, round(self.pair_s / period)) * period,  # the pairs to come
                      plant=self.plant.response.delay if self.plant.use else 0.0,
                      scale=self.plant.scale)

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
            **self.plant.summary(),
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
