"""Benchmarks (print numbers, assert nothing about time).

    python bench/bench.py            # all four
    python bench/bench.py step       # estimator + controller step at N = 13, m = 3

1. microseconds per estimator+controller step (rls and kalman, damped-pinv) at N = 13, m = 3;
2. simulated seconds per wall second of the Shadow circle run (settle + excitation + 90 s);
3. wall time of the default ``jacctl run`` (a subprocess, as a user runs it);
4. ``overhead``: the loop's cost as a ratio to bare MuJoCo stepping of the same model with
   the same commands (the run's logged ``q_cmd`` replayed at its capture times).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from jacctl import HandInfo
from jacctl_plugins.damped_pinv import DampedPinvController
from jacctl_plugins.kalman import KalmanEstimator
from jacctl_plugins.rls import RLSEstimator

M, N = 3, 13


def bench_step(repeats: int = 20000) -> None:
    rng = np.random.default_rng(0)
    info = HandInfo(joints=tuple(map(str, range(N))), lower=-np.ones(N), upper=np.ones(N),
                    max_rate=np.full(N, 0.5), q_grip=np.zeros(N), grip_poses=np.zeros((1, N)))
    qd = rng.normal(0, 0.05, (repeats, N))
    xd = rng.normal(0, 1e-3, (repeats, M))
    for est in (RLSEstimator(), KalmanEstimator()):
        ctl = DampedPinvController()
        est.reset(M, N)
        ctl.reset(info, np.zeros(N))
        q = np.zeros(N)
        times = []
        for k in range(repeats):
            t0 = time.perf_counter_ns()
            est.update(qd[k], xd[k], qd[k])
            q = ctl.step(est.J, np.zeros(M), xd[k], np.zeros(M), q, q, 0.02)
            times.append(time.perf_counter_ns() - t0)
        us = np.array(times[1000:]) / 1e3
        print(f"step  {type(est).__name__:<16} + damped-pinv  N={N} m={M}: "
              f"median {np.median(us):6.1f} us  p95 {np.percentile(us, 95):6.1f} us")


def bench_sim() -> None:
    import jacctl

    with tempfile.TemporaryDirectory() as d:
        res = jacctl.run(hand="shadow", task="circle", seed=0, out=f"{d}/run")
        t = jacctl.load_run(res.path, columns=["t"]).steps["t"]
    s = res.summary
    sim_s = float(t[-1]) if len(t) else 0.0
    print(f"sim   shadow circle: {sim_s:.1f} simulated s in {s['wall_s']:.2f} wall s = "
          f"{sim_s / s['wall_s']:.1f}x real time ({s['status']}, "
          f"rmse_xyz {s['metrics']['rmse_xyz_mm']:.3f} mm)")


def bench_overhead() -> None:
    import jacctl
    from jacctl_hands.shadow import ShadowHand

    with tempfile.TemporaryDirectory() as d:  # a short run first: imports, caches
        jacctl.run(hand="shadow", task="circle", seed=0, duration=2, out=f"{d}/w", figures=False)
        res = jacctl.run(hand="shadow", task="circle", seed=0, out=f"{d}/run", figures=False)
        info = res.outcome.info
        steps = jacctl.load_run(res.path).steps
    q_cmd = np.column_stack([steps[f"q_cmd_{j}"] for j in info.joints])
    hand = ShadowHand()
    hand.open(np.random.default_rng(0))
    t_start = hand.time
    t0 = time.perf_counter()
    for t, q in zip(steps["t"], q_cmd):
        hand.command(q)
        hand.advance(t_start + t)
    bare = time.perf_counter() - t0
    print(f"overhead  loop {res.summary['wall_s']:.2f} s vs bare mj_step with the same "
          f"commands {bare:.2f} s: {res.summary['wall_s'] / bare:.2f}x "
          f"({len(q_cmd)} steps; the loop's wall includes the run folder and summary)")


def bench_cli(repeats: int = 3) -> None:
    walls = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "jacctl.cli", "run", "--quiet", "--out",
                            f"{d}/run"], check=True, capture_output=True)
            walls.append(time.perf_counter() - t0)
    print(f"cli   default `jacctl run`: median {statistics.median(walls):.2f} s wall "
          f"over {repeats} runs (min {min(walls):.2f}, max {max(walls):.2f})")


if __name__ == "__main__":
    which = sys.argv[1:] or ["step", "sim", "cli", "overhead"]
    for name in which:
        {"step": bench_step, "sim": bench_sim, "cli": bench_cli, "overhead": bench_overhead}[name]()
