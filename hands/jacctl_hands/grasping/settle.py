"""Mount the hand in the writing pose, squeeze the pen, let the grasp settle.

1. :func:`mount_for`: the mount rotation R that takes the fitted pen's tip direction t
   to world -z and the hand's finger direction f (made orthogonal to t) to world +x
   (:func:`writing_rotation`), then tilts it by ``tilt_deg`` about y; the position puts
   the tip ``tip_gap`` above the desk origin.
2. :func:`settle`: commands = the fitted angles + K^-1 J_c^T f, where f pushes each pad
   toward the pen axis with ``squeeze`` newtons (K the servo stiffness); the pen is held
   kinematically for ``hold_s`` while the fingers close (:func:`hold_pen`), then
   released, and everything settles for ``settle_s``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..rotations import mat_from_quat, quat_from_mat, rot_y
from .pads import find_pads
from .scene import Scene


def writing_rotation(tip_dir, finger_dir, tilt_deg: float = 0.0) -> np.ndarray:
    """World <- hand rotation taking ``tip_dir`` to -z and ``finger_dir`` (its part
    orthogonal to ``tip_dir``) to +x, tilted by ``tilt_deg`` about y afterwards."""
    t = np.asarray(tip_dir, float)
    f = np.asarray(finger_dir, float) - (np.asarray(finger_dir, float) @ t) * t
    f /= np.linalg.norm(f)
    A = np.stack([t, f, np.cross(t, f)], 1)
    B = np.stack([[0, 0, -1.0], [1.0, 0, 0], np.cross([0, 0, -1.0], [1.0, 0, 0])], 1)
    return rot_y(tilt_deg) @ B @ A.T if tilt_deg else B @ A.T


def mount_for(ik: dict, tip_offset: float, tip_gap: float, tilt_deg: float = 0.0):
    """Mount rotation/position: pen tip straight down (tilted by ``tilt_deg`` about y),
    the hand's finger direction along +x, the tip ``tip_gap`` above the desk origin."""
    t = ik["tip_dir"] / np.linalg.norm(ik["tip_dir"])
    Rm = writing_rotation(t, ik["finger_dir"], tilt_deg)
    tip0 = ik["grip"] + t * tip_offset
    pos = np.array([0, 0, tip_gap]) - Rm @ tip0
    return pos, quat_from_mat(Rm)


def transform_qpos(S: Scene, qpos_hand, ik, pos, quat, tip_offset):
    """Hand joints from the fit; the pen placed in the mounted frame."""
    L = float(S.sc["pen_length"])
    Rm = mat_from_quat(quat)
    qpos = np.asarray(qpos_hand, float).copy()
    t = Rm @ ik["tip_dir"]
    grip = pos + Rm @ ik["grip"]
    center = grip + t * (tip_offset - L / 2)
    qpos[S.pen_qadr:S.pen_qadr + 7] = S.pen_qpos(center, t)
    return qpos


def hold_pen(m, d, pen_qadr: int, pen_dofadr: int, seconds: float, before_step=None):
    """Step for ``seconds`` with the pen's free joint held at its current pose (the
    fingers close on a pen that cannot move); ``before_step(d)`` runs before each step."""
    pen_q = d.qpos[pen_qadr:pen_qadr + 7].copy()
    for _ in range(int(seconds / m.opt.timestep)):
        if before_step is not None:
            before_step(d)
        mujoco.mj_step(m, d)
        d.qpos[pen_qadr:pen_qadr + 7] = pen_q
        d.qvel[pen_dofadr:pen_dofadr + 6] = 0


#: torsional and rolling friction of the pen's contacts while the grip relaxes (m)
RELAXED_ROLLING = 1e-4


def settle(S: Scene, qpos, ctrl_base, squeeze: float, hold_s=1.0, settle_s=3.0,
           relax_s: float = 0.0, pad_frac: float = 0.6):
    """Squeeze the kinematically held pen, release it, let it settle. -> (data, ctrl).

    ``relax_s``: for that long after the release the pen's contacts (pen and fingertip
    geoms) have almost no torsional and rolling friction (:data:`RELAXED_ROLLING`), so the
    pen turns in the grip to where the squeeze holds it instead of keeping the twist the
    fingers closed with; then the scene's friction comes back for ``settle_s``.
    ``pad_frac``: where the pads the squeeze pushes from sit (:func:`~.pads.find_pads`)."""
    m = S.m
    d = S.data(qpos, ctrl_base)
    pads = find_pads(S, pad_frac)
    c = d.xpos[S.pen_body]
    u = d.xmat[S.pen_body].reshape(3, 3)[:, 2]
    tau = np.zeros(m.nv)
    for p in pads:
        Rb = d.xmat[p.body].reshape(3, 3)
        pw = d.xpos[p.body] + Rb @ p.point
        w = pw - c
        w -= (w @ u) * u
        jp = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jp, None, pw, p.body)
        tau += jp.T @ (-squeeze * w / np.linalg.norm(w))
    ctrl = np.asarray(ctrl_base, float).copy()
    for a in S.ids:
        dof = m.jnt_dofadr[m.actuator_trnid[a, 0]]
        ctrl[a] += tau[dof] / m.actuator_gainprm[a, 0]
    ctrl = np.clip(ctrl, m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1])
    d.ctrl[:] = ctrl
    hold_pen(m, d, S.pen_qadr, m.jnt_dofadr[m.joint("pen_free").id], hold_s)
    if relax_s > 0:
        geoms = [S.pen_geom, *np.concatenate(S.finger_geoms).tolist()]
        saved = m.geom_friction[geoms].copy()
        m.geom_friction[geoms, 1:] = np.minimum(saved[:, 1:], RELAXED_ROLLING)
        try:
            mujoco.mj_step(m, d, nstep=int(relax_s / m.opt.timestep))
        finally:
            m.geom_friction[geoms] = saved
    mujoco.mj_step(m, d, nstep=int(settle_s / m.opt.timestep))
    return d, ctrl
