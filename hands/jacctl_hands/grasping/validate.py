"""Does a grasp survive what writing asks of it? Checked in simulation, offline.

:func:`validate` runs, from the grasp keyframe:

* a hold (10 s; 3 s with ``quick``): tip drift under 1 mm, every fingertip on the pen;
* gravity tilted by 30 degrees toward four azimuths (3 s each): drift under 5 mm;
* the excitation sweep (15 s Catmull-Rom through the grip poses + 3 s) from seeded
  starts perturbed by +-``start_noise`` rad: back within ``sweep_end_mm`` (1 mm) on the
  task axes, the
  full grip lost for fewer than 45 of 900 control steps;
* pushes of 0.05 N on the tip along +-x, y, z for 0.3 s: back within 3 mm, held;
* :func:`circle_test`: a 5 mm circle at 0.2 rad/s traced with the settled Jacobian and
  the true tip (model-based): error under 2 mm, held.

The report has the numbers (mm, counts), ``failed`` (what did not pass) and ``passed``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from jacctl import CatmullRomSweep

from .scene import GraspScene


def hold(S, d, seconds, check_every=0.1):
    tip0 = S.tip(d)
    ok = True
    n = max(1, int(check_every / S.m.opt.timestep))
    for _ in range(int(seconds / check_every)):
        mujoco.mj_step(S.m, d, nstep=n)
        ok &= S.held(d)
    return 1e3 * float(np.linalg.norm(S.tip(d) - tip0)), bool(ok)


def validate(S: GraspScene, dj: dict, seeds=(0, 1, 2), start_noise=0.002, quick=False,
             circle_s: float = 60.0, sweep_end_mm: float = 1.0) -> dict:
    """Hold, tilted gravity, the sweep from seeded starts, pushes. Returns a report with
    ``passed`` and the measured numbers (mm, counts)."""
    m = S.m
    qpos, ctrl = np.asarray(dj["qpos"], float), np.asarray(dj["ctrl"], float)
    q0 = ctrl[S.ids].copy()
    poses = np.asarray(dj["grip_poses"], float)
    lo, hi = m.actuator_ctrlrange[S.ids].T
    rep: dict = {}
    drift, ok = hold(S, S.data(qpos, ctrl), 3.0 if quick else 10.0)
    rep["hold"] = dict(drift_mm=round(drift, 3), held=ok)
    fails = [] if ok and drift < 1.0 else ["hold"]
    if not quick:
        g0 = m.opt.gravity.copy()
        tilts = []
        for az in (0, 90, 180, 270):
            a, b = np.radians(30), np.radians(az)
            m.opt.gravity[:] = 9.81 * np.array([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b),
                                                -np.cos(a)])
            dr, okt = hold(S, S.data(qpos, ctrl), 3.0)
            tilts.append(dict(azimuth=az, drift_mm=round(dr, 3), held=okt))
            if not okt or dr > 5.0:
                fails.append(f"gravity tilt az {az}")
        m.opt.gravity[:] = g0
        rep["gravity_30deg"] = tilts
    sweeps = []
    for seed in (seeds[:1] if quick else seeds):
        rng = np.random.default_rng(seed)
        qs = np.clip(q0 + rng.uniform(-start_noise, start_noise, q0.size), lo, hi)
        d = S.data(qpos, ctrl)
        d.ctrl[S.ids] = qs
        mujoco.mj_step(m, d, nstep=int(1.0 / m.opt.timestep))
        tip0 = S.tip(d)
        sweep = CatmullRomSweep(qs, np.clip(poses, lo, hi), 15.0)
        lost, reach = 0, []
        n = int(0.02 / m.opt.timestep)
        for k in range(int(18.0 / 0.02)):
            d.ctrl[S.ids] = sweep(k * 0.02)
            mujoco.mj_step(m, d, nstep=n)
            lost += not S.held(d)
            reach.append(S.tip(d))
        reach = 1e3 * np.ptp(np.array(reach), axis=0)
        axes = ["xyz".index(a) for a in S.axes]      # where the tip comes back to
        end = 1e3 * float(np.linalg.norm((S.tip(d) - tip0)[axes]))
        okw = S.held(d) and end < sweep_end_mm and lost < 45
        sweeps.append(dict(seed=seed, steps_without_full_grip=lost, end_offset_mm=round(end, 3),
                           reach_mm=reach.round(2).tolist(), held=S.held(d)))
        if not okw:
            fails.append(f"sweep seed {seed}")
    rep["sweep"] = sweeps
    if not quick:
        pushes = []
        for ax in range(3):
            for sgn in (1, -1):
                d = S.data(qpos, ctrl)
                tip0 = S.tip(d)
                f = np.zeros(3)
                f[ax] = sgn * 0.05          # N, half the pen's weight
                tip = d.site_xpos[S.tip_site]
                for _ in range(int(0.3 / m.opt.timestep)):
                    mujoco.mj_applyFT(m, d, f, np.zeros(3), tip, S.pen_body, d.qfrc_applied)
                    mujoco.mj_step(m, d)
                    d.qfrc_applied[:] = 0
                mujoco.mj_step(m, d, nstep=int(1.0 / m.opt.timestep))
                off = 1e3 * float(np.linalg.norm(S.tip(d) - tip0))
                pushes.append(dict(axis="xyz"[ax], sign=sgn, offset_mm=round(off, 3),
                                   held=S.held(d)))
                if not S.held(d) or off > 3.0:
                    fails.append(f"push {'+-'[sgn < 0]}{'xyz'[ax]}")
        rep["push_0.05N"] = pushes
    if circle_s:
        rep["circle"] = circle_test(S, dj, duration=circle_s)
        if not rep["circle"]["held"] or rep["circle"]["max_err_mm"] > 2.0:
            fails.append("circle")
    rep["failed"] = fails
    rep["passed"] = not fails
    return rep


def circle_test(S: GraspScene, dj: dict, radius=0.005, omega=0.2, duration=60.0, gain=0.3) -> dict:
    """Trace a circle on the task axes with the settled command Jacobian and the true tip
    (model-based, offline): does the grasp survive the finger motion writing needs?"""
    m = S.m
    qpos, ctrl = np.asarray(dj["qpos"], float), np.asarray(dj["ctrl"], float)
    J = np.asarray(dj["command_jacobian_mm_per_rad"], float) / 1e3
    axes = ["xyz".index(a) for a in S.axes]
    Ja = J[axes]
    Jp = Ja.T @ np.linalg.inv(Ja @ Ja.T + 1e-6 * np.eye(len(axes)))
    d = S.data(qpos, ctrl)
    x0 = S.tip(d)
    lo, hi = m.actuator_ctrlrange[S.ids].T
    n, dt = int(0.02 / m.opt.timestep), 0.02
    q = ctrl[S.ids].copy()
    errs, lost = [], 0
    for k in range(int(duration / dt)):
        t = k * dt
        ref = x0 + radius * np.array([np.cos(omega * t) - 1, np.sin(omega * t), 0.0])
        vref = radius * omega * np.array([-np.sin(omega * t), np.cos(omega * t), 0.0])
        e = (ref - S.tip(d))[axes]
        q = np.clip(q + Jp @ (vref[axes] * dt + gain * e), lo, hi)
        d.ctrl[S.ids] = q
        mujoco.mj_step(m, d, nstep=n)
        errs.append(1e3 * np.linalg.norm(e))
        lost += not S.held(d)
    errs = np.array(errs[int(5 / dt):])
    return dict(held=S.held(d) and lost < 25, steps_without_full_grip=lost,
                mean_err_mm=round(float(errs.mean()), 3), max_err_mm=round(float(errs.max()), 3),
                max_dq=round(float(np.abs(q - ctrl[S.ids]).max()), 3),
                z_drift_mm=round(1e3 * float(S.tip(d)[2] - x0[2]), 3))
