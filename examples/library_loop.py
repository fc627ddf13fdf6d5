"""jacctl's estimator and controller in a loop of your own, on a plant that is not a hand.

A 3-link planar arm in numpy (links 0.30, 0.25, 0.15 m; position servos that follow their
commands with a 30 ms lag) whose tip a camera sees at 50 Hz with 20 um of noise per axis.
The loop below is the whole integration (docs/library.md): the arm's own loop calls
``RLSEstimator.update`` and ``DampedPinvController.step`` once per camera frame. Nothing
here knows the arm's kinematics except the plant itself and the final check.

    python examples/library_loop.py            # seed 0
    python examples/library_loop.py --seed 3
"""

from __future__ import annotations

import argparse

import numpy as np
from jacctl_plugins import DampedPinvController, RLSEstimator

import jacctl

LINKS = np.array([0.30, 0.25, 0.15])  # m
Q0 = np.array([0.3, 1.2, 0.9])  # rad: elbow bent, the tip ~0.35 m out


class PlanarArm:
    """The plant: joint servos with a first-order lag, the tip seen by a noisy camera."""

    def __init__(self, q0, lag_s=0.03, noise=2e-5, rng=None):
        self.q = np.array(q0, float)
        self.qdot = np.zeros_like(self.q)
        self.lag_s, self.noise = lag_s, noise
        self.rng = rng or np.random.default_rng(0)

    def tip(self, q=None) -> np.ndarray:
        """Forward kinematics: x = sum_i l_i (cos, sin)(q_1 + ... + q_i)."""
        a = np.cumsum(self.q if q is None else q)
        return np.array([LINKS @ np.cos(a), LINKS @ np.sin(a)])

    def jacobian(self, q=None) -> np.ndarray:
        """The true J = dx/dq (2 x 3), only for checking the estimate."""
        a = np.cumsum(self.q if q is None else q)
        sx, cx = -LINKS * np.sin(a), LINKS * np.cos(a)
        return np.array([np.cumsum(sx[::-1])[::-1], np.cumsum(cx[::-1])[::-1]])

    def run_for(self, q_cmd, seconds, dt=0.001) -> None:
        """The servos move toward the command: qdot = (q_cmd - q) / lag."""
        for _ in range(int(round(seconds / dt))):
            self.qdot = (q_cmd - self.q) / self.lag_s
            self.q = self.q + self.qdot * dt

    def camera(self) -> np.ndarray:
        return self.tip() + self.rng.normal(0.0, self.noise, 2)


def circle(t, center, radius=0.025, period=10.0):
    """A 5 cm (diameter) circle from the start point, at constant speed."""
    w = 2 * np.pi / period
    x = center + radius * np.array([np.cos(w * t) - 1.0, np.sin(w * t)])
    return x, radius * w * np.array([-np.sin(w * t), np.cos(w * t)])


def run(seed: int = 0, excite_s: float = 8.0, track_s: float = 20.0, T: float = 0.02,
        noise: float = 2e-5, regressor: str = "measured") -> dict:
    """Excite, then track the circle; the errors and J's accuracy after the excitation.
    ``regressor``: what J maps to the tip's motion, the joints' measured motion or the
    command motion (what jacctl's own loop pairs)."""
    rng = np.random.default_rng(seed)
    arm = PlanarArm(Q0, noise=noise, rng=rng)

    # 1. build the parts from their configs; tell them the plant and the sensor's timing
    info = jacctl.HandInfo.for_plant(3, "xy", q0=Q0)  # what the controller needs
    est = RLSEstimator(RLSEstimator.Config(p_init=0.05, p_floor=2e-3))  # J ~ 0.3 m/rad
    ctrl = DampedPinvController(DampedPinvController.Config(eps=1e-4, max_rate=1.0))
    timing = jacctl.Timing(period=T, age=0.0, age_p95=0.0, noise=noise)
    est.reset(2, 3)  # J = 0: no model of the arm
    est.set_timing(timing)  # its step follows the sensor's noise and rate
    ctrl.set_timing(timing)  # its gains follow the loop's delay (before reset)
    limits = [jacctl.RateLimit(np.full(3, 1.0)), jacctl.RangeLimit(Q0 - 1.0, Q0 + 1.0)]

    # 2. the excitation: a smooth sweep through poses near Q0, the estimator learning
    poses = Q0 + rng.uniform(-0.05, 0.05, (12, 3))
    sweep = jacctl.CatmullRomSweep(Q0, poses, excite_s - 1.0)  # then 1 s at rest
    q_cmd = Q0.copy()
    x_prev, q_prev, dq_cmd = arm.camera(), arm.q.copy(), np.zeros(3)
    errors, J_err = [], None
    for k in range(1, int(round((excite_s + track_s) / T)) + 1):
        t = k * T
        arm.run_for(q_cmd, T)  # the world moves for one frame
        x, q, qdot = arm.camera(), arm.q.copy(), arm.qdot.copy()
        # the pair: the joints' motion between the two frames and the tip's. The servos
        # lag their commands by 30 ms, so the measured joints are the regressor here; the
        # commands sent (jacctl's own loop) would leave J 20-40 % off (docs/library.md)
        dq = q - q_prev if regressor == "measured" else dq_cmd  # the command that acted
        est.update(dq / T, (x - x_prev) / T, qdot)
        if t < excite_s:
            q_next = sweep(t)
        else:
            if J_err is None:  # the excitation is over: how good is J, and start tracking
                J_true = arm.jacobian()
                J_err = float(np.linalg.norm(est.J - J_true) / np.linalg.norm(J_true))
                est.set_timing(timing)  # tracking starts: rls keeps the gains J has now
                ctrl.reset(info, q_cmd)
                center = x.copy()
            x_ref, xdot_ref = circle(t - excite_s, center)
            q_next = ctrl.step(est.J, x, x_ref, xdot_ref, q_cmd, q, T)
            errors.append(np.linalg.norm(arm.tip() - x_ref))
        for limit in limits:
            q_next = limit.apply(q_next, q_cmd, T)
        dq_cmd, q_cmd, x_prev, q_prev = q_next - q_cmd, q_next, x, q
    e = 1e3 * np.array(errors)
    J_true = arm.jacobian()
    return {"J_error_after_excitation": J_err,
            "J_error_at_end": float(np.linalg.norm(est.J - J_true) / np.linalg.norm(J_true)),
            "mean_mm": float(e.mean()), "max_mm": float(e.max()),
            "mean_after_1s_mm": float(e[int(1.0 / T):].mean())}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--regressor", choices=("measured", "command"), default="measured")
    a = p.parse_args()
    r = run(a.seed, regressor=a.regressor)
    print(f"J after the excitation: {100 * r['J_error_after_excitation']:.1f} % off the true "
          f"one; at the end: {100 * r['J_error_at_end']:.1f} %")
    print(f"tracking error: mean {r['mean_mm']:.3f} mm, max {r['max_mm']:.3f} mm")


if __name__ == "__main__":
    main()
