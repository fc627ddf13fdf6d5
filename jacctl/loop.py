"""The perceive-estimate-act loop: one control step per sensor measurement.

Each step (paper Fig. 2, Sec. III; timing in docs/architecture.md "Timing")::

    m = sensor.read()                          # blocks; m.t is the capture time
    x_e = m.raw if given else m.x              # J and the noise are learned from x_e
    age = now() - m.t                          # how old the measurement is
    if estimating and |x_e - x_prev - J dq| > 10 recent medians:  # an outlier (never 2 in a row)
        x_e, x = x_prev + J dq                 # not data; control on the prediction
    if estimating and x_e is NaN:              # no raw frame (the sensor extrapolates)
        x = x_prev + J dq                      # control on the commands' prediction
    q, qdot = hand.read()
    t_a, x_a = the capture ~run.pair_s before m.t # the pair's start (at least the previous)
    dq = q_eff(m.t) - q_eff(t_a)               # commands executed between the captures
    estimator.update(dq / span, (x_e - x_a) / span, qdot)  # excitation and tracking
    x_now = x + J (q_cmd - q_eff(m.t))         # predicted tip now (run.predict) ...
    (during the excitation: plant.observe(now(), q, x_e, history): the joints' response)
    q_next = sweep(t) | controller.step(J, x_now, x*(now), xdot*(now), q_cmd, dt)
    q_next = limits(q_next)                    # finite, rate, range, grip box: always
    hand.command(q_next); history.add(now(), q_next)

``q_eff(t)`` is the command in effect at t: the last one sent strictly before t; once the
excitation has measured how the joints answer (:class:`~jacctl.timing.PlantMeter`, a lag
behind a dead time, ``run.plant``), the joints' response to the commands by t. A pair
spans ``span = m.t - t_a`` ~ ``run.pair_s``, by default the loop's measured delay
(period + age, 1 capture with no latency): the tip's motion over the span grows with it
while the noise of a difference of two positions does not (a 15 Hz camera two frames late
with 100 um noise pairs over 3 frames: 200 um of motion at 1 mm/s in 140 um of noise,
instead of 67 um), and the controller, whose bandwidth the same delay limits, cannot use
what J does faster than that.
``now()`` is one clock for captures and commands: the simulation's time on a
:class:`~jacctl.interfaces.SimulatedHand`, else the sensor's clock (``Sensor.now``,
monotonic by default, the clock a webcam source stamps its frames with).

Phases, timed from measurement timestamps: ``settle`` (hold the grip) ->
``excite`` (Catmull-Rom sweep through grip poses, then a settle at q0, with the
estimator running) -> ``track`` (task reference, controller) -> done. When tracking
starts the controller is told the loop's measured :class:`~jacctl.interfaces.Timing`
(capture interval, measurement age, tip noise), from which it derives its delay-dependent
gains; the estimator is told it when the excitation starts (measured over the settle)
and again when tracking starts, from which ``rls`` derives its noise variance.

A supervisor ends the run early and leaves the hand holding still when
* the sensor is stale: no valid measurement for ``stale_periods`` periods, or only
  measurements older than ``stale_s`` -> "aborted";
* the tracking error (as measured) is above ``diverge_mm`` for ``diverge_s`` more than it
  has been below it since (time above counts up, time below counts down to zero: a moment's
  dip does not restart the count; an unbroken count let the twin write a letter at 8.6 mm,
  up to 40 mm off, and call the run completed), or the hand reports the pen lost ->
  "diverged";
* a command is not finite (NaN/inf) -> "aborted" (:mod:`jacctl.limits`);
* a plugin's linear algebra fails (a singular matrix) -> "aborted";
* the user interrupts (Ctrl-C) -> "aborted", and the KeyboardInterrupt goes on to the caller
  after the hand is held and closed.

With an arm (:mod:`jacctl.arm`), the loop works in the hand's frame (the tip and the
reference less the base's offset), starts the task's planned moves, and while a move runs
or settles neither learns J nor gates outliers nor counts divergence.

Every step is handed to ``on_step`` (the run folder's log, user callbacks); the loop
itself keeps no rows, so its memory does not grow with the run's length.
"""

from __future__ import annotations

import time

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from .arm import ArmStage
from .config import param
from .errors import JacctlError
from .excitation import CatmullRomSweep
from .interfaces import Controller, Estimator, Hand, HandInfo, Sensor, SimulatedHand, Task
from .limits import UnsafeCommand, apply_limits, default_limits
from .timing import CommandHistory, OutlierGate, PlantMeter, TimingMeter



class Phase(IntEnum):
    """The loop's phases, in order; ``steps.csv`` logs the number (0 settle, 1 excite,
    2 track), ``PHASES`` the names."""

    SETTLE = 0
    EXCITE = 1
    TRACK = 2


PHASES = tuple(p.name.lower() for p in Phase)
MAX_PERIOD_S = 1.0  # a sensor slower than 1 Hz cannot close the loop
MAX_SEED = 2**63 - 1  # TOML integers are signed 64-bit
MAX_TRACKING_S = 8 * 3600.0  # one run's tracking time


@dataclass(frozen=True)
class RunConfig:
    """Settings of the loop itself (``--set run.field=value``)."""

    seed: int = param(0, "seed for everything stochastic (hand start, sensor noise)",
                      f"[0, {MAX_SEED}]")
    settle_s: float = param(1.0, "hold the grip before the excitation (s)", "[0, 3600]")
    sweep_s: float = param(15.0, "excitation sweep through the grip poses (s)", "[0, 3600]")
    excite_settle_s: float = param(3.0, "rest at q0 after the sweep, estimator on (s)",
                                   "[0, 3600]")
    duration: float = param(0.0, "tracking time (s); 0 = the task's own duration",
                            f"[0, {MAX_TRACKING_S:.0f}]")
    diverge_mm: float = param(5.0, "tracking error that counts toward divergence (mm)", "(0, inf)")
    diverge_s: float = param(2.0, "time above diverge_mm, less the time below it since, that "
                             "ends a run as diverged (s)", "(0, inf)")
    stale_periods: int = param(5, "sensor periods without a valid update before abort", "[1, inf)")
    stale_s: float = param(0.5, "oldest measurement the loop acts on (s); older ones count "
                                "as missing", "(0, inf)")
    pairing: str = param("history", "regressor of each estimator update: the command motion "
                         "executed between the two captures, or the last increment (ablation)",
                         choices=("history", "last"))
    pair_s: float = param(-1.0, "time an estimation pair spans: each update pairs the newest "
                          "capture with the one about this much older (at least the previous "
                          "one); -1 = the measured loop delay (period + age), 0 = consecutive "
                          "captures", "[-1, 2]")
    outlier_gate: float = param(10.0, "from the excitation on, a frame further than this many "
                                "recent medians from where the last frame and the commands "
                                "since put it is replaced by that prediction (never two in a row; "
                                "a disagreement that lasts is accepted until frames agree "
                                "again); 0 = off",
                                "[0, inf)")
    predict: bool = param(True, "control on the tip predicted now from the delayed measurement "
                                "and the commands sent since its capture")
    plant: bool = param(True, "measure the joints' response to the commands during the "
                              "excitation and use it: pairs, prediction and the outlier gate "
                              "on the motion the joints made, the loop delay the gains derive "
                              "from includes their lag; false = joints taken to be where they "
                              "were told (ablation; still measured and reported)")
    freeze_after: float = param(
        -1.0, "stop updating J this long into tracking (s); -1 = never (the paper's ablation)",
        "[-1, inf)",
    )

    @property
    def excitation_s(self) -> float:
        return self.sweep_s + self.excite_settle_s


@dataclass
class Step:
    """One logged control step. Vectors are full 3-D tips and N-joint commands; each Step
    owns its arrays (copies), so a callback may keep it."""

    t: float
    phase: int  # a Phase
    valid: bool
    x_ref: np.ndarray
    x: np.ndarray
    x_true: np.ndarray
    q: np.ndarray
    q_cmd: np.ndarray
    J: np.ndarray
    updated: bool
    contact: float = float("nan")  # 1 the tip touches the paper, 0 not, NaN unknown
    arm: np.ndarray = field(default_factory=lambda: np.zeros(3))  # base offset (m)
    pen: float = 1.0  # the plan's pen: 1 down (writing), 0 up


@dataclass
class Outcome:
    """How a run ended. ``info`` is set once the hand is open (the run has started)."""

    status: str = "completed"
    reason: str = ""
    steps: int = 0
    tracking_s: float = 0.0
    info: HandInfo | None = None
    timing: dict = field(default_factory=dict)


def guard(q_next: np.ndarray, q_cmd: np.ndarray, info: HandInfo, dt: float,
          period: float | None = None) -> np.ndarray:
    """The loop's safety limits for ``info`` applied to one command (see
    :mod:`jacctl.limits`): finite, rate (over ``min(dt, period)``), range, grip box."""
    return apply_limits(default_limits(info, period), q_next, q_cmd, dt)


def base_of(chain, t: float, pair_s: float) -> tuple[float, np.ndarray]:
    """The start of the estimation pair ending at ``t``: of the earlier captures in ``chain``
    (oldest first, the previous one last), the one whose age is closest to ``pair_s``."""
    return min(chain, key=lambda c: abs(t - c[0] - pair_s))


def tell_timing(part, meter: TimingMeter) -> None:
    """Give an estimator or controller the measured :class:`Timing` (duck-typed parts may
    lack ``set_timing``)."""
    if hasattr(part, "set_timing"):
        part.set_timing(meter.timing())


class Loop:
    """Runs one writing session on already-built parts. See the module docstring."""

    def __init__(
        self,
        hand: Hand,
        sensor: Sensor,
        estimator: Estimator,
        controller: Controller,
        task: Task,
        run: RunConfig = RunConfig(),
        on_step: Callable[[Step], None] | None = None,
        progress: Callable[[float, float, str, float], None] | None = None,
        arm=None,
    ):
        self.hand, self.sensor, self.estimator = hand, sensor, estimator
        self.controller, self.task, self.cfg = controller, task, run
        self.on_step, self.progress = on_step, progress
        self.outcome = Outcome()
        self.arm, self.stage = arm, ArmStage(arm)  # the arm's moves (jacctl.arm)
        self.limits: list = []
        self.meter: TimingMeter | None = None  # the run's measured timing, made in _run
        self.gate: OutlierGate | None = None  # the run's outlier gate, made in _run
        self._checked: float | None = None  # the sensor period, once check() passed

    def guard(self, q_next: np.ndarray, q_cmd: np.ndarray, dt: float) -> np.ndarray:
        """This run's limits (built when the hand opens) applied to one command."""
        return apply_limits(self.limits, np.asarray(q_next, float), q_cmd, dt)

    @property
    def total_s(self) -> float:
        return self.cfg.settle_s + self.cfg.excitation_s + self.tracking_s

    @property
    def tracking_s(self) -> float:
        return self.cfg.duration or self.task.duration

    def check(self) -> float:
        """Refuse, before anything opens, what cannot run: a sensor slower than 1 Hz, a
        tracking time outside (0, 8 h], a sensor that cannot serve this hand or that delivers
        later than the stale limit. Returns the sensor's period."""
        period = float(self.sensor.period)
        if not 0 < period <= MAX_PERIOD_S:
            raise JacctlError(f"sensor period {period:g} s: the loop needs at least one "
                              f"update every {MAX_PERIOD_S:g} s (raise sensor.rate)")
        if not 0 < self.tracking_s <= MAX_TRACKING_S:
            raise JacctlError(f"tracking time {self.tracking_s:g} s: allowed (0, "
                              f"{MAX_TRACKING_S:.0f}] s")
        self.sensor.check(self.hand)
        late = getattr(self.sensor, "max_latency", 0.0)  # a duck-typed sensor may lack it
        if late >= self.cfg.stale_s:
            raise JacctlError(
                f"the sensor delivers up to {late:.3g} s after capture "
                f"(latency + jitter), not below the loop's stale limit run.stale_s="
                f"{self.cfg.stale_s:.3g} s; lower the latency or raise run.stale_s"
            )
        self.stage.tell(self.task)  # a text too large for the sheet is refused here
        self._checked = period
        return period

    def run(self) -> Outcome:
        """Run to the end; ``self.outcome`` says how far it got even when this raises.

        Ctrl-C (KeyboardInterrupt) and errors are re-raised after the hand is held and
        closed; a non-finite command or a failed linear solve ends the run "aborted".
        """
        cfg, hand, out = self.cfg, self.hand, self.outcome
        period = self._checked if self._checked is not None else self.check()
        seeds = np.random.SeedSequence(cfg.seed).spawn(2)
        if self.arm is not None and not self.task.needs_arm():
            # nothing for the arm to do (one stroke: no moves, no lifts): the hand stands
            # as it would without one, so a circle runs on the scene it always had
            self.arm, self.stage = None, ArmStage(None)
        if self.arm is not None:
            self.arm.attach(hand)
        info = self.info = hand.open(np.random.default_rng(seeds[0]))
        out.info = info
        try:
            if self.arm is not None:
                self.arm.open(hand)
            own = hand.limits(info) if hasattr(hand, "limits") else []
            self.limits = default_limits(info, period, own)
            self.sensor.open(hand, np.random.default_rng(seeds[1]))
            self._run(info, out)
        except KeyboardInterrupt:
            out.status, out.reason = "aborted", "interrupted by the user"
            raise
        except UnsafeCommand as exc:
            out.status, out.reason = "aborted", f"unsafe command: {exc}"
        except np.linalg.LinAlgError as exc:
            out.status, out.reason = "aborted", (
                f"numerical failure ({exc}) in the estimator or controller; hand held still"
                " (a damping such as controller.eps of 0 leaves J J^T singular)")
        except JacctlError as exc:
            out.status, out.reason = "aborted", str(exc)
            raise
        except BaseException as exc:
            out.status, out.reason = "aborted", f"error: {type(exc).__name__}: {exc}"
            raise
        finally:
            out.timing = self.meter.summary() if self.meter is not None else {}
            if self.gate is not None:
                out.timing["frames_rejected"] = self.gate.rejected
            hand.hold()
            self.sensor.close()
            if self.arm is not None:
                self.arm.close()
            hand.close()
        return out

    def _run(self, info: HandInfo, out: Outcome) -> None:
        cfg, hand, sensor, est, stage = (self.cfg, self.hand, self.sensor, self.estimator,
                                         self.stage)
        axes = info.axes
        est.reset(len(axes), info.n)
        sweep = CatmullRomSweep(info.q_grip, info.grip_poses, cfg.sweep_s)
        t_excite, t_track = cfg.settle_s, cfg.settle_s + cfg.excitation_s
        q_cmd = info.q_grip.astype(float).copy()
        hand.command(q_cmd)
        # one clock for captures and commands: simulated time in simulation, else the sensor's
        clock = ((lambda: hand.time) if isinstance(hand, SimulatedHand)
                 else getattr(sensor, "now", time.monotonic))
        history = CommandHistory(clock(), q_cmd)
        meter = self.meter = TimingMeter(sensor.period, plant=PlantMeter(cfg.plant))
        gate = self.gate = OutlierGate(cfg.outlier_gate)
        dq_prev = np.zeros(info.n)
        t0 = prev_t = prev_e = prev_x = None
        chain: deque[tuple[float, np.ndarray]] = deque()  # recent (t, x) with usable intervals
        pair_s = 0.0  # what a pair spans, set when the excitation starts (run.pair_s)
        x_ref, misses, bad_s = np.full(3, np.nan), 0, 0.0
        tracking, t_start, estimating = False, 0.0, False
        lo = hi = None  # box of tip positions seen during the excitation
        last_phase = -1

        while True:
            m = sensor.read()
            age = clock() - m.t
            pair_ok = m.valid and prev_t is not None and meter.interval_ok(m.t - prev_t)
            if m.valid and prev_t is not None and m.t <= prev_t:
                m = type(m)(t=m.t, x=m.x, valid=False)  # not new: never data
            base = stage.offset()  # the arm's: the fingers move x - base (jacctl.arm)
            x_e = np.asarray(m.x if m.raw is None else m.raw, float) - base  # J learns from
            if m.valid:
                meter.age(age)
                meter.tip(m.t, x_e[axes], consecutive=pair_ok)  # the axes J and r are for
            pair_ok = pair_ok and bool(np.all(np.isfinite(x_e)))
            if not m.valid or age > cfg.stale_s:
                misses += 1
                if misses >= cfg.stale_periods:
                    out.status = "aborted"
                    out.reason = (
                        f"sensor stale: no valid measurement younger than {cfg.stale_s} s "
                        f"for {misses} periods ({misses * sensor.period:.2f} s); hand held still"
                    )
                    return
                hand.hold()
                continue
            misses = 0
            x = np.asarray(m.x, float) - base
            outlier, ghost = False, None
            busy = stage.busy(m.t - t_start if tracking else None)  # the arm is moving
            # no raw frame: the sensor's estimate is its own extrapolation of what it last
            # took in, which may be the frame the gate refused (orca-sim through the camera,
            # seed 3666: a 3 mm pose error refused here, then its filter's drift, 2 mm a
            # frame, followed); the last frame and the commands since say more
            unseen = (prev_t is not None and not np.all(np.isfinite(x_e[axes]))
                      and np.all(np.isfinite(prev_e[axes])))
            if estimating and (unseen or (pair_ok and not busy)):
                # where the last frame and the commands since put the tip
                asked = est.J @ history.moved(prev_t, m.t)
                pred_e, pred_x = prev_e.copy(), prev_x.copy()
                pred_e[axes] += asked
                pred_x[axes] += asked
                if unseen:
                    ghost, x = pred_e, pred_x  # ghost: the next frame's base; never data
                elif not gate.accept(float(np.linalg.norm((x_e - prev_e)[axes] - asked))):
                    outlier, pair_ok = True, False  # not data; control on the prediction
                    x_e, x = pred_e, pred_x
            if t0 is None:
                t0 = prev_t = m.t
                prev_e = x_e
            tau, dt = m.t - t0, m.t - prev_t
            q, qdot = hand.read()
            updated = False
            frozen = tracking and 0 <= cfg.freeze_after <= m.t - t_start
            if not estimating and tau >= t_excite:  # the settle measured period and noise
                estimating = True
                meter.pair_s = pair_s = cfg.pair_s if cfg.pair_s >= 0 else meter.timing().delay
                tell_timing(est, meter)
            if not pair_ok:
                chain.clear()  # a break in the captures: pairs start afresh
            pair_ok = pair_ok and bool(chain)  # chain holds only finite x_e: prev_e among them
            if (pair_ok and tau > t_excite and not frozen and not busy
                    and (tracking or meter.plant.ready)):
                if cfg.pairing == "history":
                    t_a, x_a = base_of(chain, m.t, pair_s)
                    span = m.t - t_a
                    dq_pair = history.moved(t_a, m.t)
                    meter.span(span)
                else:
                    t_a, x_a, span, dq_pair = prev_t, prev_e, dt, dq_prev
                updated = est.update(dq_pair / span, (x_e - x_a)[axes] / span, qdot)

            if tau < t_excite:
                phase, q_next = Phase.SETTLE, info.q_grip
            elif tau < t_track:
                if last_phase != Phase.EXCITE:
                    hand.on_phase(PHASES[Phase.EXCITE])
                phase, q_next = Phase.EXCITE, sweep(tau - t_excite)
                if meter.plant.observe(clock(), q, x_e[axes], history):  # how joints answer
                    tell_timing(est, meter)  # J's scale and the plant's lag, measured
                lo = x.copy() if lo is None else np.minimum(lo, x)
                hi = x.copy() if hi is None else np.maximum(hi, x)
            else:
                phase = Phase.TRACK
                if not tracking:
                    tracking, t_start = True, m.t
                    hand.on_phase(PHASES[Phase.TRACK])
                    stage.tell(self.task)
                    self.task.reset(x.copy(), np.array([lo, hi]) if lo is not None else None)
                    stage.start(self.task)
                    tell_timing(est, meter)  # now measured over the excitation as well
                    tell_timing(self.controller, meter)
                    self.controller.reset(info, q_cmd.copy())
                ts = out.tracking_s = m.t - t_start
                if ts >= self.tracking_s:
                    return
                stage.act(ts, est.J)  # the arm's moves due now
                x_ref, xdot_ref = self.task.reference(ts)  # at capture: what x is compared to
                x_ref, xdot_ref = stage.fingers(ts, x_ref, xdot_ref)  # the fingers' part
                x_now, r_now, v_now = x[axes], x_ref[axes], xdot_ref[axes]
                if cfg.predict:  # act on now: the tip the commands sent since the capture
                    x_now = x_now + est.J @ history.moved(m.t)  # put it at,
                    ahead = ts + age + history.plant.delay  # x* when the joints get there
                    r_now, v_now = stage.fingers(ahead, *self.task.reference(ahead))
                    r_now, v_now = r_now[axes], v_now[axes]  # and x*
                q_next = self.controller.step(est.J, x_now, r_now, v_now, q_cmd, q, max(dt, 1e-9))
            last_phase = phase
            q_new = self.guard(q_next, q_cmd, dt) if dt > 0 else q_cmd
            dq_prev, q_cmd = q_new - q_cmd, q_new
            hand.command(q_cmd)
            history.add(clock(), q_cmd)
            if np.all(np.isfinite(x_e)) and not outlier:
                chain.append((m.t, x_e))
            while len(chain) > 1 and m.t - chain[1][0] >= pair_s:
                chain.popleft()  # keeps the newest capture at least pair_s old
            history.forget_before(chain[0][0] if chain else m.t)

            truth = m.truth if m.truth is not None else hand.true_tip()
            touch = hand.touching() if hasattr(hand, "touching") else None
            step = Step(  # logged in the paper frame
                t=tau, phase=phase, valid=True, x_ref=x_ref + stage.planned(m.t - t_start)
                if tracking else x_ref.copy(), x=x + base,
                x_true=np.full(3, np.nan) if truth is None else np.array(truth, float),
                q=np.array(q, float), q_cmd=q_cmd.copy(), J=est.J.copy(), updated=updated,
                contact=np.nan if touch is None else float(touch), arm=base.copy(),
                pen=float(self.task.pen_down(m.t - t_start)) if tracking and
                hasattr(self.task, "pen_down") else 1.0,
            )
            out.steps += 1
            if self.on_step:
                self.on_step(step)
            tracked = phase == Phase.TRACK
            err_mm = 1e3 * float(np.linalg.norm((x_ref - x)[axes])) if tracked else 0.0
            if self.progress:
                self.progress(tau, self.total_s, PHASES[phase], err_mm)
            prev_t, prev_e, prev_x = m.t, (x_e if ghost is None else ghost), x

            if not hand.pen_held():
                out.status, out.reason = "diverged", f"pen lost at t={tau:.2f} s"
                return
            bad_s = bad_s + dt if err_mm > cfg.diverge_mm and not busy else max(0.0, bad_s - dt)
            if bad_s > cfg.diverge_s:
                out.status = "diverged"
                out.reason = (
                    f"tracking error above {cfg.diverge_mm} mm for {cfg.diverge_s} s "
                    f"at t={tau:.2f} s"
                )
                return
