"""Fingers only: a grasp for the joint set without the wrist (issue 11, pure in-hand writing).

A hand with a wrist (``shadow``; a described hand whose description names ``wrist``
actuators) can leave the wrist out of the controlled joints (``hand.fingers_only``): the
wrist actuators then hold their grip command and every tip motion comes from the fingers.
:func:`fingers_only` turns a settled grasp of the full joint set into that of the finger
set: the finger columns of the settled command-space Jacobian J_f (3 x N_f; a column is
measured by moving that one command, so it is the same with the wrist held), grip poses
q0 + J_f^T (J_f J_f^T)^-1 dx, and what the fingers can reach:

* ``singular_values_mm_per_rad`` of J_f on the task axes (conditioning: s_min / s_max);
* ``reach_box_mm``: how far the fingers alone carry the tip along +-x and +-y from the
  grip (:func:`reach`, the settled J_f and the true tip, offline), and the box x by y;
* ``circle_radius_mm``: the largest circle the ``circle`` task can draw in that reach: it
  starts at the tip and runs around c = x0 - (r, 0, 0), so it needs 2r along -x and r
  along +-y.

:func:`size_poses` then sizes the grip poses of the excitation from that reach box (a
fraction of the reach on each side, the largest whose sweep keeps the grip under the
validation), so that the excitation covers the area the fingers write in: the path
tasks centre and size their drawing in the box the tip covered during the excitation.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from .poses import command_jacobian, grip_poses, reach_poses
from .scene import GraspScene


def finger_names(controlled, wrist) -> list[str]:
    """``controlled`` without the ``wrist`` actuators, in order."""
    wrist = set(wrist)
    return [n for n in controlled if n not in wrist]


#: fractions of the way to the reach box's best start that :func:`fingers_only` tries
SHIFTS = (1.0, 0.75, 0.5, 0.25)


def with_controlled(S: GraspScene, names) -> GraspScene:
    """The same compiled scene with another controlled set (the others hold their ctrl)."""
    S2 = copy.copy(S)
    S2.ids = np.array([S.m.actuator(n).id for n in names])
    return S2


def reach(S: GraspScene, qpos, ctrl, J, speed=0.002, max_mm=12.0, tol_mm=0.3,
          gain=0.3) -> dict:
    """How far the settled J (on the task axes) and the true tip move the tip from the grip
    along +-x and +-y (mm): a target carried outward at ``speed`` until the tip falls
    ``tol_mm`` behind it, the grip is lost, or ``max_mm``; the other task axes held."""
    m = S.m
    axes = ["xyz".index(a) for a in S.axes]
    Ja = J[axes]
    Jp = Ja.T @ np.linalg.inv(Ja @ Ja.T + 1e-6 * np.eye(len(axes)))
    lo, hi = m.actuator_ctrlrange[S.ids].T
    n, dt = int(0.02 / m.opt.timestep), 0.02
    out = {}
    for name, u in (("+x", (1, 0, 0)), ("-x", (-1, 0, 0)), ("+y", (0, 1, 0)),
                    ("-y", (0, -1, 0))):
        d = S.data(qpos, ctrl)
        x0, q = S.tip(d), ctrl[S.ids].copy()
        best = 0.0
        for k in range(int(1e-3 * max_mm / speed / dt)):
            s = (k + 1) * speed * dt
            ref = x0 + s * np.asarray(u, float)
            e = (ref - S.tip(d))[axes]
            q = np.clip(q + Jp @ (speed * dt * np.asarray(u, float)[axes] + gain * e), lo, hi)
            d.ctrl[S.ids] = q
            mujoco.mj_step(m, d, nstep=n)
            err = 1e3 * float(np.linalg.norm((ref - S.tip(d))[axes]))
            if not S.held(d) or err > tol_mm and k > 50:
                break
            if err <= tol_mm:
                best = 1e3 * s
        out[name] = round(best, 2)
    return out


def circle_radius(box: dict) -> float:
    """The largest radius (mm) of the ``circle`` task, which starts at the tip and runs
    around c = x0 - (r, 0, 0): 2r along -x and r along +-y."""
    return min(box["-x"] / 2, box["+y"], box["-y"])


def recentre(Sf: GraspScene, qpos, ctrl, J, box: dict, fraction=1.0, speed=0.002, gain=0.3,
             settle_s=2.0):
    """Move the grip so the largest circle of the fingers' reach box starts at the tip: the
    tip carried (settled J, true tip, as :func:`reach`) ``fraction`` of the way to the
    box's +x side, centred in y, then settled there. Returns (qpos, ctrl, data)."""
    r = min(box["+x"] + box["-x"], box["+y"] + box["-y"]) / 2
    dx = 1e-3 * fraction * np.array([box["+x"] - (box["+x"] + box["-x"]) / 2 + r - 0.5,
                                     (box["+y"] - box["-y"]) / 2, 0.0])
    m, rows = Sf.m, ["xyz".index(a) for a in Sf.axes]
    Ja = J[rows]
    Jp = Ja.T @ np.linalg.inv(Ja @ Ja.T + 1e-6 * np.eye(len(rows)))
    lo, hi = m.actuator_ctrlrange[Sf.ids].T
    d = Sf.data(qpos, ctrl)
    x0, q = Sf.tip(d), np.asarray(ctrl, float)[Sf.ids].copy()
    n, dt = int(0.02 / m.opt.timestep), 0.02
    steps = max(1, int(np.linalg.norm(dx) / speed / dt))
    for k in range(steps + int(1.0 / dt)):
        ref = x0 + dx * min(1.0, (k + 1) / steps)
        v = dx / (steps * dt) if k < steps else np.zeros(3)
        q = np.clip(q + Jp @ (v[rows] * dt + gain * (ref - Sf.tip(d))[rows]), lo, hi)
        d.ctrl[Sf.ids] = q
        mujoco.mj_step(m, d, nstep=n)
    mujoco.mj_step(m, d, nstep=int(settle_s / m.opt.timestep))
    return d.qpos.copy(), d.ctrl.copy(), d


def fingers_only(S: GraspScene, dj: dict, wrist, amplitude=0.003, max_dq=0.05,
                 shift: bool = True):
    """The grasp file of ``dj`` (a settled grasp of the full set) for the fingers alone,
    and the finger scene: finger columns of J, grip poses, singular values, reach box;
    with ``shift`` the grip moved so the largest circle of the reach box starts at the tip
    (:func:`recentre`; J and the reach measured again there). ``S`` is the full scene; the
    wrist actuators hold ``dj``'s ctrl."""
    full = list(dj["controlled"])
    names = finger_names(full, wrist)
    cols = [full.index(n) for n in names]
    J = np.asarray(dj["command_jacobian_mm_per_rad"], float)[:, cols] / 1e3
    Sf = with_controlled(S, names)
    qpos, ctrl = np.asarray(dj["qpos"], float), np.asarray(dj["ctrl"], float)
    box = reach(Sf, qpos, ctrl, J)
    first = dict(reach_mm=box, circle_radius_mm=round(circle_radius(box), 2))
    tried = []
    for fraction in (SHIFTS if shift else ()):
        q2, c2, d = recentre(Sf, qpos, ctrl, J, first["reach_mm"], fraction)
        if not Sf.held(d):
            tried.append(dict(fraction=fraction, held=False))
            continue
        J2 = command_jacobian(Sf, q2, c2)
        box2 = reach(Sf, q2, c2, J2)
        tried.append(dict(fraction=fraction, held=True, reach_mm=box2,
                          circle_radius_mm=round(circle_radius(box2), 2)))
        if circle_radius(box2) > circle_radius(box):
            qpos, ctrl, J, box = q2, c2, J2, box2
    first["recentring"] = tried
    rows = ["xyz".index(a) for a in S.axes]
    sv = 1e3 * np.linalg.svd(J[rows], compute_uv=False)
    wx, wy = box["+x"] + box["-x"], box["+y"] + box["-y"]
    radius = round(circle_radius(box), 2)
    out = dict(dj, qpos=qpos.tolist(), ctrl=ctrl.tolist())
    out.update(
        controlled=names,
        grip_poses=grip_poses(J, ctrl[Sf.ids], amplitude, axes=S.axes, max_dq=max_dq).tolist(),
        q0=ctrl[Sf.ids].tolist(),
        command_jacobian_mm_per_rad=(1e3 * J).round(3).tolist(),
        fingers_only=dict(
            wrist_held={n: float(ctrl[S.m.actuator(n).id]) for n in wrist},
            singular_values_mm_per_rad=sv.round(2).tolist(),
            condition=round(float(sv[-1] / sv[0]), 4),
            reach_mm=box, reach_box_mm=[round(wx, 2), round(wy, 2)],
            circle_radius_mm=radius, before_recentring=first,
        ),
    )
    out.pop("validation", None)
    return out, Sf


#: fractions of the fingers' reach the grip poses ask for, tried largest first
#: (:func:`size_poses`): Shadow's grip held 0.4 of its reach (the middle finger lost the pen
#: for 25 of 900 sweep steps; 48 at 0.5, the validation allows 44)
REACH_FRACTIONS = (0.5, 0.45, 0.4, 0.35, 0.3, 0.25)
#: height excursion of the reach-sized poses (m); 1 mm cost Shadow's grip at 0.4 of its
#: reach 67 steps without the full grip, 0.5 mm 25
REACH_POSE_Z = 0.0005


def size_poses(Sf: GraspScene, dj: dict, fractions=REACH_FRACTIONS, z=REACH_POSE_Z,
               amplitudes=(0.003, 0.0015), max_dq=0.05, sweep_end_mm=1.0, log=print) -> dict:
    """The grip poses of the fingers-only grasp ``dj`` sized from its reach box
    (:func:`~.poses.reach_poses`, ``fractions`` largest first): each set first swept once
    (the quick validation: a hold and one seeded sweep), then validated whole
    (:func:`~.validate.validate`, ``sweep_end_mm``); the first that passes is kept. If
    none does, the fixed ``amplitudes`` (m) of :func:`~.poses.grip_poses` are tried the
    same way. ``dj["fingers_only"]["poses"]`` records what was tried, and
    ``dj["validation"]`` the report of the set kept (the last tried if none passed)."""
    from .validate import validate

    f = dj["fingers_only"]
    J, q0 = np.asarray(dj["command_jacobian_mm_per_rad"], float) / 1e3, np.asarray(dj["q0"])
    sets = [(dict(fraction=fr, z_mm=round(1e3 * z, 3)), reach_poses(J, q0, f["reach_mm"], fr,
                                                                    z, Sf.axes))
            for fr in fractions]
    sets += [(dict(amplitude_mm=round(1e3 * a, 3)), grip_poses(J, q0, a, axes=Sf.axes,
                                                               max_dq=max_dq))
             for a in amplitudes]
    tried = []
    for entry, poses in sets:
        dj["grip_poses"] = poses.tolist()
        rep = validate(Sf, dj, quick=True, circle_s=0, sweep_end_mm=sweep_end_mm)
        entry["sweep_steps_without_full_grip"] = rep["sweep"][0]["steps_without_full_grip"]
        full = rep["passed"]
        if full:
            rep = validate(Sf, dj, sweep_end_mm=sweep_end_mm)
        entry["passed"] = rep["passed"]
        tried.append(entry)
        what = (f"{entry['fraction']:g} of the reach" if "fraction" in entry
                else f"{entry['amplitude_mm']:g} mm")
        log(f"    grip poses at {what}: the sweep lost the full grip for "
            f"{entry['sweep_steps_without_full_grip']} of 900 steps; "
            + (f"validation failed {rep['failed'] or 'nothing'}" if full else "not validated"))
        if rep["passed"]:
            break
    f["poses"] = dict({k: v for k, v in tried[-1].items()
                       if k in ("fraction", "z_mm", "amplitude_mm")}, tried=tried)
    dj["validation"] = rep
    return dj
