"""Estimator ``rls``: the paper's diagonal-covariance recursive least squares (Sec. III-B).

With P = diag(p), p initialised to p_init * 1 and J to zero, each gated step::

    p <- p / lambda                                         (forgetting)
    h  = p^T (qdot ⊙ qdot)
    s  = max(h + r, h / step_max)                           (ONE scalar; step_max below)
    J <- J + (xdot - J qdot) (p ⊙ qdot)^T / s
    p <- p ⊙ (1 - p ⊙ qdot ⊙ qdot / s)
    p <- clip(p, p_floor, p_init)
    s_i <- s_i + (1 - lambda) max(s_ref_i - s_i, 0)   (``anchor`` gains, the default:
                                             J = U diag(s) V^T, s_ref the excitation J's)

qdot is the command motion executed between the two captures / their interval; the
update runs only when the measured joint velocity max_i |qdot_meas_i| exceeds ``gate``.
The denominator is a single scalar shared by all joints: dividing per joint (as the
public reference code does) overshoots whenever several joints move at once.

Units, and the noise the step follows: p is the variance of one entry of J ((m/rad)^2)
and r the variance of one axis of the observed velocity xdot ((m/s)^2), so the step
p qdot / s weighs what J may still be wrong by against what the measurement may be wrong
by. ``r = 0`` (the default) takes r from the sensor as the loop measures it
(:class:`jacctl.Timing`: tip noise s per axis, capture interval T, pair span S): a
velocity differenced from two positions S apart with independent noise has variance
``2 s^2 / S^2``, and the S / T overlapping pairs that share each capture count it once,
so ``r = 2 s^2 / (S T)``. A noisier sensor thus gets a smaller step per update, without
retuning: 2e-6 (m/s)^2 at 50 Hz and 20 um (S = T), 1.5e-6 at 15 Hz two frames late with
100 um (S = 3 T). The loop
tells it when the excitation starts (measured over the settle) and refines it when
tracking starts. Below ``noise_floor`` the sensor counts as that noisy (a noise-free
simulated sensor would otherwise make every step jump to the newest sample).

**J adapts slower than the loop it feeds.** The step takes ``h / s`` of the innovation
(``h = p^T (qdot ⊙ qdot)``); a sure J and a quiet sensor would let it take nearly all of it
every update, so that J follows, within a loop delay, whatever the plant does that no J
explains (a servo's lag, a grip's give) and the controller, acting through that J, feeds it
back: at 15 Hz, one frame late, with 20 um noise (r 9e-8) orca-sim took 1/4-1/2 of each
innovation and diverged 50-85 s into tracking on 3 seeds of 3. So one step takes at most
``step_max = T / (adapt_delays D)`` of it (T the capture interval, D the loop delay period +
age, from the same :class:`jacctl.Timing`): J takes at least ``adapt_delays`` (5) delays to
absorb an innovation, the separation of time scales an adaptive loop needs, and the limit
follows the measured delay as the controller's gains do. ``s = max(h + r, h / step_max)``:
1/5 at 50 Hz with no latency, 1/10 at 15 Hz one frame late, 1/15 two frames late; where r
already keeps the step smaller (the noisier sensors) it changes nothing.

**A gain the excitation measured does not fade (``anchor``).** Forgetting discards old
data at ``1 - lambda`` per update, and without a prior a direction the task stops exciting
drifts to wherever the newest pairs put it. A task direction J loses is one the damped
inverse no longer moves along, so it is never learned again: orca-sim's J lost its weaker
direction (34 -> 0.4 mm/rad over 20 s, in the air, seeds 1403 and 1405, no gains) and with
it the pen or the accuracy. At the start of tracking (the loop's last ``set_timing``) the
estimator keeps the excitation's J as ``J_ref`` and its singular values ``s_ref``:

* ``gains`` (the default): after each update, a singular value of J below the excitation's
  relaxes toward it at the forgetting's own rate (``1 - lambda`` of the shortfall; no new
  rate). Only the gains are held, not the directions: where the true J turns with the
  posture J follows it as without a prior, and a gain lost while the tip stuck on the sheet
  or the pen slipped comes back. Measured (docs/results.md, "J keeps the gains the
  excitation measured", circle, judged seeds): orca-sim with no gains at all 20/20 on
  stiff, asset and xc330 servos (stiff, ideal sensor: worst 0.117 mm against the tuned
  gains' 0.286 without it); Shadow and Wuji unchanged (means within 2 %).
* ``j``: what forgetting removes relaxes toward the whole ``J_ref`` (exponential forgetting
  with a prior). It also saves those seeds, but holds J back where the true J turns with
  the posture: 4-20 % mean xy on Shadow and Wuji, one Wuji seed lost behind the camera.
* ``off``: forgetting toward nothing (the paper's estimator).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jacctl import ConfigError, Estimator, Plugin, Timing, hookimpl, param


class RLSEstimator(Estimator):
    """Diagonal-covariance RLS with forgetting and covariance clip (the paper's estimator)."""

    @dataclass(frozen=True)
    class Config:
        r: float = param(0.0, "variance of the observed tip velocity per axis ((m/s)^2); "
                         "0 = from the sensor's measured noise and rate", "[0, inf)")
        p_init: float = param(0.0, "initial (and maximum) variance of an entry of J "
                              "((m/rad)^2); 0 = p_share x J's scale^2 as the loop measures it "
                              "in the excitation", "[0, inf)")
        p_floor: float = param(0.0, "variance floor of an entry of J ((m/rad)^2); 0 = p_init "
                               "(a constant diagonal gain)", "[0, inf)")
        p_share: float = param(0.1, "p_init as a share of J's measured scale^2 (when p_init "
                               "is 0)", "(0, inf)")
        noise_floor: float = param(1e-6, "least tip noise assumed when r is measured (m)",
                                   "(0, inf)")
        forgetting: float = param(0.999, "forgetting factor lambda", "(0, 1]")
        gate: float = param(1e-3, "min of max|qdot_meas| for an update (rad/s)", "[0, inf)")
        anchor: str = param("gains", "what J keeps of the excitation's (told at the start of "
                            "tracking): gains = a singular value below the excitation's "
                            "relaxes back at the forgetting rate; j = J relaxes toward the "
                            "excitation's J; off = neither", choices=("gains", "j", "off"))
        adapt_delays: float = param(5.0, "loop delays (period + age) J takes at least to absorb "
                                    "an innovation, so that it adapts slower than the control "
                                    "loop it feeds; 0 = no limit", "[0, inf)")

    #: p_init before the loop has measured J's scale (and for a caller that never tells it)
    P_UNMEASURED = 2e-5

    def __init__(self, config: Config = Config()):
        if config.p_init and config.p_floor > config.p_init:
            raise ConfigError(
                f"estimator.p_floor={config.p_floor} must not exceed p_init={config.p_init}"
            )
        self.config = config
        self._J = np.zeros((0, 0))
        self.J_ref = None
        self.p = np.zeros(0)
        self.p_init = config.p_init or self.P_UNMEASURED
        self.p_floor = config.p_floor or self.p_init
        # before the loop has measured the sensor: the noise floor at a 50 Hz sensor, no latency
        self.r = config.r or 2.0 * (config.noise_floor * 50.0) ** 2
        self.step_max = self._step_max(period=1.0, delay=1.0)

    def set_timing(self, timing: Timing) -> None:
        """r from the measured tip noise and capture interval (unless ``r`` is set); p's
        bounds from J's measured scale (unless ``p_init`` is set), p rescaled with them."""
        c = self.config
        if not c.p_init and timing.scale > 0:
            p_init = c.p_share * timing.scale**2
            self.p = self.p * (p_init / self.p_init)
            self.p_init = p_init
            self.p_floor = c.p_floor or p_init
        if not c.r:
            s = max(timing.noise, c.noise_floor)
            self.r = 2.0 * s * s / ((timing.span or timing.period) * timing.period)
        self.step_max = self._step_max(timing.period, timing.delay)
        if c.anchor != "off" and self._J.size and np.any(self._J):
            self.J_ref = self._J.copy()  # what the excitation taught
            self.s_ref = np.linalg.svd(self.J_ref, compute_uv=False)

    def _step_max(self, period: float, delay: float) -> float:
        """The largest share of an innovation one step takes: T / (adapt_delays D)."""
        a = self.config.adapt_delays
        return min(1.0, period / (a * delay)) if a else 1.0

    def reset(self, m: int, n: int) -> None:
        self._J = np.zeros((m, n))
        self.J_ref: np.ndarray | None = None
        self.p = np.full(n, self.p_init)

    def update(self, qdot, xdot, qdot_meas) -> bool:
        c = self.config
        if not np.any(np.abs(qdot_meas) > c.gate):
            return False
        p = self.p / c.forgetting
        pq = p * qdot
        h = pq @ qdot  # J's own uncertainty along qdot, per axis
        s = max(h + self.r, h / self.step_max)  # the step takes at most step_max of e
        self._J += np.outer(xdot - self._J @ qdot, pq) / s
        if self.J_ref is not None:
            self._hold(1.0 - c.forgetting)
        self.p = np.minimum(np.maximum(p * (1.0 - pq * qdot / s), self.p_floor), self.p_init)
        return True

    def _hold(self, rate: float) -> None:
        """Relax what the forgetting took (``anchor``) back by ``rate``."""
        if self.config.anchor == "j":
            self._J -= rate * (self._J - self.J_ref)
            return
        U, s, Vt = np.linalg.svd(self._J, full_matrices=False)
        short = np.maximum(self.s_ref - s, 0.0)  # a gain below the excitation's
        if np.any(short):
            self._J = (U * (s + rate * short)) @ Vt

    @property
    def J(self) -> np.ndarray:
        return self._J


@hookimpl
def jacctl_plugins():
    return [Plugin("estimator", "rls", RLSEstimator)]
