"""Controller ``damped-pinv``: the paper's control law (Sec. III-D, III-E).

Path law on e = x* - x (PID plus feedforward, anti-windup clamp c)::

    v = Kp e + Ki clip(∫ e dt, ±c) + Kd (e - e_prev) / dt + xdot*

Damped right pseudo-inverse with a posture term through its approximate nullspace::

    J+ = J^T (J J^T + eps I_m)^-1,    N = I_N - J+ J
    dq = (J+ v + k_pb N (q0 - q)) dt

The damping follows J's scale as the loop measured it over the excitation (m/rad: the rms
tip motion per rad of joint motion and axis, :class:`jacctl.Timing` ``scale``): ``eps =
eps_rel N scale^2`` (``eps_rel`` 0.01, N joints), which is ``eps_rel trace(J J^T) / m`` for
the true J, fixed for the run. So it damps the same share of a hand's weakest direction
whatever the hand's size, and it does not shrink with the learned J: damping relative to
the J being inverted (the fallback when nothing measured the scale, e.g. a caller that
never calls ``set_timing``) is as small as J at the start of tracking, when the learned J
still underestimates its weakest direction (Wuji in xyz: singular values 25, 6, 1 mm/rad
against a measured scale of 23 mm/rad per entry), and the first commands through that
direction lost the pen behind a 15 Hz camera (2 of 3 seeds). The measured rule gives
6e-5 (m/rad)^2 on Wuji, 5e-5 on fingers-only Shadow, 3.4e-4 on orca-sim, where each hand
used to set 1e-4 by hand (Wuji and orca-sim still do: with their estimator steps the
derived value did not hold, docs/hands.md). ``eps >= 0`` fixes it.

then a per-joint rate clip |dq_i| <= max_rate dt, the low-pass
dq_cmd = (1 - a) dq + a dq_cmd_prev (a = ``smoothing``, 0.2 in the paper), and
integration into the absolute command (the joint range is the loop's limit).

Gains and delay: a measurement shows a command's effect one loop delay
T = period + age + the joints' lag after it was sent (all measured by the loop:
:class:`jacctl.Timing`). The path law runs with::

    Kp' = min(Kp, kp_delay / T),   Ki' = min(Ki, ki_phase Kp'^2)

(Kd and the feedforward are not scaled). An integrating plant behind a pure delay T acted
on directly keeps a phase margin of 90 deg - Kp T rad, which would allow Kp T of about
0.4 rad; but the loop acts on the tip it *predicts* now from the measurement and the
commands sent since (``run.predict``, a Smith predictor through the learned J and the
measured plant), so the delay costs margin only through the prediction's error, and
``kp_delay`` is 1.6 rad, measured (issue 19): 0.4, the no-prediction margin, left a soft
orca-sim (``hand.actuator=asset``, joints lagging 0.31 s) at 1.15 mm mean xy and the
XC330 profile at 0.97 mm, where 1.2-1.6 give 0.21-0.34 and 0.22-0.34; the stiff hands
behind a 15 Hz camera one and two frames late were the same or better (Shadow 0.147 ->
0.124 mm two frames late at 100 um, Wuji 0.126 -> 0.13 one frame late). With the
defaults (Kp 10, Ki 4) a 50 Hz loop with no latency on stiff servos keeps Kp 10; a 15 Hz
loop a frame late (T = 133 ms) runs at Kp 10 too; joints lagging 0.31 s behind a 50 Hz
loop (T = 0.33 s), at Kp 4.8, Ki 4. With ``run.predict=false`` these gains are beyond the
unpredicted loop's margin: set ``kp_delay`` 0.4 there.

``q`` in the posture term is the last *command* by default (everything lives in
command space, and soft servos under grip load sit away from their targets);
``posture = "measured"`` uses the measured joints as written in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jacctl import Controller, HandInfo, Plugin, Timing, hookimpl, param


def damped_pinv(J: np.ndarray, eps: float) -> np.ndarray:
    """J^T (J J^T + eps I)^-1, the Tikhonov-damped right pseudo-inverse."""
    m = J.shape[0]
    return np.linalg.solve(J @ J.T + eps * np.eye(m), J).T


class DampedPinvController(Controller):
    """PID+feedforward path law, damped J+ with nullspace posture, rate clip and low-pass."""

    @dataclass(frozen=True)
    class Config:
        kp: float = param(10.0, "proportional gain Kp (1/s)", "[0, inf)")
        ki: float = param(4.0, "integral gain Ki (1/s^2)", "[0, inf)")
        kd: float = param(0.0, "derivative gain Kd (-)", "[0, inf)")
        i_clip: float = param(0.02, "anti-windup clamp c on the error integral (m s)", "[0, inf)")
        eps: float = param(-1.0, "pseudo-inverse damping eps ((m/rad)^2); -1 = eps_rel x "
                           "N x J's scale^2 as the loop measured it in the excitation (or "
                           "x trace(J J^T) / m of the J it inverts, unmeasured)", "[-1, inf)")
        eps_rel: float = param(0.01, "damping relative to J's mean squared singular value "
                               "(when eps is -1)", "[0, inf)")
        k_pb: float = param(0.5, "posture pullback gain k_pb (1/s)", "[0, inf)")
        max_rate: float = param(0.5, "per-joint rate clip (rad/s)", "(0, inf)")
        smoothing: float = param(0.2, "low-pass weight of the previous increment", "[0, 1)")
        posture: str = param("command", "joint vector q in the posture term",
                             choices=("command", "measured"))
        kp_delay: float = param(1.6, "largest Kp x loop delay (rad): beyond it Kp falls as "
                                "1/delay (1.6 for the predicted loop; 0.4 without "
                                "run.predict); 0 = never scale", "[0, 3]")
        ki_phase: float = param(0.45, "largest Ki / Kp^2 once Kp is scaled (tan of the "
                                "integral's phase lag at crossover)", "(0, inf)")

    def __init__(self, config: Config = Config()):
        self.config = config
        self.delay = 0.0  # loop delay T (s), told by the loop; 0 = unknown, no scaling
        self.scale = 0.0  # J's measured scale (m/rad), told by the loop; 0 = unknown
        self.eps = config.eps  # in effect: < 0 = relative to the J inverted at each step
        self.kp, self.ki = config.kp, config.ki  # in effect, after the delay rule

    def set_timing(self, timing: Timing) -> None:
        self.delay = timing.delay
        self.scale = timing.scale

    def reset(self, info: HandInfo, q0: np.ndarray) -> None:
        self.info, self.q0 = info, np.asarray(q0, float).copy()
        self.integral = np.zeros(len(info.axes))
        self.e_prev: np.ndarray | None = None
        self.dq_prev = np.zeros(info.n)
        c = self.config
        self.kp, self.ki = c.kp, c.ki
        self.eps = c.eps if c.eps >= 0 or self.scale <= 0 else c.eps_rel * info.n * self.scale**2
        if c.kp_delay and self.delay > 0 and c.kp * self.delay > c.kp_delay:
            self.kp = c.kp_delay / self.delay
            self.ki = min(c.ki, c.ki_phase * self.kp**2)

    def step(self, J, x, x_ref, xdot_ref, q_cmd, q, dt):
        c = self.config
        e = x_ref - x
        self.integral = np.clip(self.integral + e * dt, -c.i_clip, c.i_clip)
        de = np.zeros_like(e) if self.e_prev is None else (e - self.e_prev) / dt
        self.e_prev = e
        v = self.kp * e + self.ki * self.integral + c.kd * de + xdot_ref

        eps = self.eps if self.eps >= 0 else c.eps_rel * float(np.sum(J * J)) / len(J) + 1e-12
        Jp = damped_pinv(J, eps)
        d = self.q0 - (q_cmd if c.posture == "command" else q)
        posture = d - Jp @ (J @ d)  # N d with N = I - J+ J, without forming N
        dq = (Jp @ v + c.k_pb * posture) * dt
        lim = c.max_rate * dt
        dq = np.minimum(np.maximum(dq, -lim), lim)
        dq = (1.0 - c.smoothing) * dq + c.smoothing * self.dq_prev
        self.dq_prev = dq
        return q_cmd + dq  # the joint range is the loop's limit (jacctl.limits)


@hookimpl
def jacctl_plugins():
    return [Plugin("controller", "damped-pinv", DampedPinvController)]
