"""Pen grasps for any MuJoCo hand: scene, tripod search, settle, grip poses, validation.

A hand is described by a :class:`HandDescription` (a small TOML file for the ``mjcf``
hand, a constant for ``wuji`` and ``orca-sim``). From it this module

1. builds the writing scene (:func:`~.scene.build_spec`): the hand's model mounted at a pose,
   stiffened position servos, a free capsule pen with sites ``pen_tip``/``pen_top``,
   a desk with a ``paper`` site, contact settings that hold a tripod grip, and the
   keyframe ``grasp``;
2. finds a tripod on the pen (:func:`~.tripod.tripod_ik`): the thumb pad on one side, the
   other fingers' pads on the other, pads facing the pen axis, the thumb axially
   between the fingers, the pen clear of every other hand geom (least squares);
3. mounts the hand so the pen hangs vertically, tip down above the desk
   (:func:`~.settle.mount_for`), squeezes (commands = IK angles + K^-1 J_c^T f) while the pen
   is held kinematically, releases it and lets everything settle (:func:`~.settle.settle`),
   with the ``stiff`` servos; for another actuator profile (scene ``actuator``) the settled
   grip's static servo torques are then given to that profile's servos (commands =
   length + torque / K of the profile) and it settles again (:func:`resettle`), so the
   squeeze is the same force whatever the servo;
4. measures the settled command-space Jacobian (finite differences of the settled
   tip under +-delta commands) and makes six small grasp-preserving grip poses
   q0 + J^T (J J^T)^-1 dx (:mod:`.poses`);
5. validates in simulation (:mod:`.validate`): hold with little drift, gravity
   tilted by 30 degrees, the excitation sweep from several seeded starts, small
   pushes on the pen;
6. writes the grasp file (JSON: ``qpos``, ``ctrl``, ``controlled``, ``grip_poses``,
   ``q0``, ``scene``, ``validation``) that :class:`jacctl_hands.api.DescribedHand`
   loads.

Only this offline step uses the model (as a person posing a real hand does once);
the online estimator and controller never do. ``jacctl grasp --hand H --out FILE``
runs it (:mod:`.command`), through the hand's classmethod ``make_grasp``.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import mujoco
import numpy as np

from ..mujoco.actuators import profile_of, transfer_commands
from ..mujoco.scene import DEFAULT_SCENE
from ..rotations import mat_from_quat, mul_quat, quat_about_z
from .description import HandDescription, search_params
from .poses import command_jacobian, grip_poses
from .scene import Scene
from .settle import mount_for, settle, transform_qpos
from .tripod import tripod_ik
from .validate import validate


def yaw_grasp(desc: HandDescription, dj: dict, yaw_deg: float) -> dict:
    """The same settled grasp turned by ``yaw_deg`` about the vertical through the origin.

    Gravity is vertical, so the grasp is unchanged; only the direction the task's path
    runs relative to the hand changes (orca-sim writes only when its circle runs along
    the fingers' easy directions). Mount, pen pose and the stored Jacobian turn together.
    """
    if not yaw_deg:
        return dj
    dj = json.loads(json.dumps(dj))
    qz = quat_about_z(yaw_deg)
    Rz = mat_from_quat(qz)
    sc = dj["scene"]
    sc["mount_pos"] = (Rz @ np.asarray(sc["mount_pos"], float)).tolist()
    sc["mount_quat"] = mul_quat(qz, sc["mount_quat"]).tolist()
    q, i = np.asarray(dj["qpos"], float), Scene(desc, sc).pen_qadr
    q[i:i + 3] = Rz @ q[i:i + 3]
    q[i + 3:i + 7] = mul_quat(qz, q[i + 3:i + 7])
    dj["qpos"] = q.tolist()
    dj["command_jacobian_mm_per_rad"] = (Rz @ np.asarray(dj["command_jacobian_mm_per_rad"])
                                         ).round(3).tolist()
    sc["yaw_deg"] = float(yaw_deg)
    return dj


def _candidate(desc: HandDescription, S: Scene, d, ctrl, squeeze: float, p: dict):
    """The grasp file's content for a settled candidate (without its validation), and the
    singular values of its Jacobian on the task axes (m/rad)."""
    J = command_jacobian(S, d.qpos.copy(), ctrl, float(p["delta"]))
    rows = ["xyz".index(a) for a in desc.axes]
    sv = np.linalg.svd(J[rows], compute_uv=False)
    poses = grip_poses(J, ctrl[S.ids], float(p["amplitude"]), axes=desc.axes,
                       max_dq=float(p["max_dq"]))
    dj = dict(qpos=d.qpos.tolist(), ctrl=ctrl.tolist(), controlled=list(desc.controlled),
              axes=desc.axes, grip_poses=poses.tolist(), q0=ctrl[S.ids].tolist(),
              command_jacobian_mm_per_rad=(1e3 * J).round(3).tolist(),
              sweep=dict(duration_s=15.0, settle_s=3.0, spline="catmull-rom uniform",
                         points="q0, pose1..pose6, q0"),
              scene=dict(S.sc, desk_top=0.0, squeeze_N=float(squeeze)))
    return dj, sv


def resettle(S_from, S_to, d, ctrl, settle_s: float = 3.0):
    """A settled grasp moved onto another scene's servos with the same static torques
    (:func:`~jacctl_hands.mujoco.actuators.transfer_commands`), settled there for
    ``settle_s``. -> (scene, data, ctrl)."""
    ctrl, _ = transfer_commands(S_from.m, S_to.m, d.qpos.copy(), ctrl, S_to.ids)
    d2 = S_to.data(d.qpos.copy(), ctrl)
    mujoco.mj_step(S_to.m, d2, nstep=int(settle_s / S_to.m.opt.timestep))
    return S_to, d2, ctrl


#: how long another pen than the description's settles with its contacts' torsional and
#: rolling friction off (search ``relax_s``, :func:`~.settle.settle`), tried in turn: Wuji's
#: 5 mm / 15 g pen at 2 N came back from the sweep 4.3-4.7 mm off without, 1.5-1.7 mm with.
#: The relaxed settle is tried only after the plain one (0) has failed at every pad place:
#: the plain settle first keeps the grasps it made and that completed (the example hand's
#: 6 cm tip: relaxed first, its grasp diverged at 43.5 s where the plain one completed at
#: 0.045 mm)
PEN_RELAX_S = (0.0, 1.0)
#: where another pen's search puts the pads, tried in turn (search ``pad_frac``): the
#: description's place (0.6 of the way from the distal joint to the tip), then nearer the
#: joint and nearer the tip. Which one holds changes with the pen and is not smooth in it
#: (Wuji, 2 N, the sweep's return: 5 mm / 15 g 1.7 / 0.5 / 8.7 mm, 6 mm / 30 g 0.7 (4 N) /
#: 2.0 / 0.1 mm at 0.6 / 0.45 / 0.75), so the search tries them rather than a rule; the
#: first place with a candidate that passes is kept (keeping the nearest return of all
#: places instead took the 30 g pen's 0.75 grasp, which completed 3/3 where the 0.6 one
#: lost the pen once, but an 8 mm / friction 1.0 grasp that lost the pen at 79 s where the
#: 0.6 one completed 6 of 7 seeds)
PEN_PAD_FRACS = (0.6, 0.45, 0.75)


def squeezes_for_pen(own: HandDescription, pen: HandDescription) -> tuple:
    """The squeezes the search tries for a pen other than the description's own: the
    description's (chosen for its own pen) times mu_own / mu_pen, the friction each contact
    meets (:func:`_friction`), so the grip's friction reserve mu f_n is the one the
    shipped grasp has; then 1.5 and 2 times the largest of them, for what friction alone
    does not give (docs/results.md, Pens: an 8 mm pen of friction 1.0 on Wuji held at 4 N,
    not at 3 N, and failed the model-based circle at 6 N).
    The description's own pen gets exactly the description's squeezes (its shipped grasp)."""
    p = search_params(own.search)
    k = _friction(own) / _friction(pen)
    out = [round(float(s) * k, 6) for s in p["squeeze"]]
    return (*out, round(1.5 * max(out), 6), round(2 * max(out), 6))


def _friction(desc: HandDescription) -> float:
    """The sliding friction a description's pen meets at the pads: the pen's own, by its
    geom priority (:data:`~jacctl_hands.mujoco.scene.PEN_PRIORITY`)."""
    return float({**DEFAULT_SCENE, **desc.scene}["friction"][0])


def make_grasp(desc: HandDescription, log=print, **search) -> dict:
    """Search, settle, grip poses, validate: the grasp file's content (best candidate).

    When no candidate holds the pen after settling, the last one is returned with
    ``validation.passed`` False (so ``jacctl grasp`` can write and picture it)."""
    p = search_params(desc.search, search)
    t0 = time.time()
    profile = profile_of(desc.scene)
    # squeeze and settle with the stiff servos; another profile then gets the same
    # static torques through its own servos (transfer_commands) and settles again
    stiff = desc if profile == "stiff" else dataclasses.replace(
        desc, scene={k: v for k, v in desc.scene.items() if k != "actuator"})
    S0 = Scene(desc)
    tip_offset = float(S0.sc["tip_offset"])
    best = dropped = None
    fits = []   # (settle, fit) tried: the settle (search relax_s), the pads' place on the
    #             fingertips (search pad_frac), then the fit's seed, each in turn
    iks = {}    # (pads' place, seed) -> the tripod fit, which does not depend on the settle
    for relax, frac, ik_seed in [(float(r), float(f), s) for r in p["relax_s"]
                                 for f in p["pad_frac"] for s in p["ik_seeds"]]:
        if best is not None and best[1]["validation"]["passed"]:
            break   # the first candidate that passes (settles and pads' places in turn)
        if (frac, ik_seed) not in iks:
            iks[frac, ik_seed] = tripod_ik(desc, seed=ik_seed, n_starts=int(p["ik_starts"]),
                                           pad_frac=frac)
        ik = iks[frac, ik_seed]
        same = any(r == relax and np.allclose(ik["qpos"], q, rtol=0, atol=1e-6)
                   for r, q in fits)
        log(f"  tripod (seed {ik_seed}{'' if frac == 0.6 else f', pads at {frac:g}'}"
            f"{f', grip relaxed {relax:g} s' if relax else ''}): residual {ik['cost']:.3g}"
            + (" (fitted again: the first fit crossed the fingers)" if ik["ordered"] else "")
            + ("; the fit of an earlier seed: skipped" if same else ""))
        if same:   # the same candidates again (the best of the starts was the same fit)
            continue
        fits.append((relax, ik["qpos"]))
        pos, quat = mount_for(ik, tip_offset, float(p["tip_gap"]), float(p["tilt_deg"]))
        sc = dict(mount_pos=pos.tolist(), mount_quat=quat.tolist())
        S = Scene(stiff, sc)
        qpos = transform_qpos(S, ik["qpos"], ik, pos, quat, tip_offset)
        base = S.default_ctrl()
        for a in S.ids:
            base[a] = qpos[S.m.jnt_qposadr[S.m.actuator_trnid[a, 0]]]
        for squeeze in p["squeeze"]:
            d, ctrl = settle(S, qpos, base, float(squeeze), relax_s=relax, pad_frac=frac)
            Sq = S
            if profile != "stiff" and S.held(d):
                Sq, d, ctrl = resettle(S, Scene(desc, sc), d, ctrl)
            if not Sq.held(d):
                log(f"    squeeze {squeeze} N: pen not held after settling "
                    f"(fingertips touching: {S.touching(d)})")
                dropped = (Sq, d, ctrl, squeeze)
                continue
            dj, sv = _candidate(desc, Sq, d, ctrl, squeeze, p)
            Sk = Scene(desc, dj["scene"])
            rep = validate(Sk, dj)
            lost = sum(s["steps_without_full_grip"] for s in rep["sweep"])
            score = len(rep["failed"]) + lost / 1e3
            log(f"    squeeze {squeeze} N: J singular values {np.round(sv, 4).tolist()} m/rad, "
                f"failed {rep['failed'] or 'nothing'}")
            dj["validation"] = rep
            dj["singular_values_m_per_rad"] = sv.round(5).tolist()
            if best is None or score < best[0]:
                best = (score, dj)
            if rep["passed"]:
                break
    if best is None:
        S, d, ctrl, squeeze = dropped
        dj, sv = _candidate(desc, S, d, ctrl, squeeze, p)
        dj["validation"] = dict(passed=False, failed=["pen not held after settling"],
                                touching=S.touching(d))
        dj["singular_values_m_per_rad"] = sv.round(5).tolist()
        best = (np.inf, dj)
    out = yaw_grasp(desc, best[1], float(p["yaw_deg"]))
    out["search_wall_s"] = round(time.time() - t0, 1)
    return out


def revalidate(desc: HandDescription, path: str | Path, quick: bool = True) -> dict:
    """Re-run the validation of a grasp file (``quick``: hold + one sweep)."""
    dj = json.loads(Path(path).read_text())
    S = Scene(desc, dj.get("scene", {}))
    return validate(S, dj, quick=quick)


def write_grasp(dj: dict, path: str | Path) -> None:
    from ..mujoco.pens import plain_json

    Path(path).write_text(json.dumps(dj, indent=1, default=plain_json))
