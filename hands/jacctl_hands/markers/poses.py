"""The writing scene posed over the grip and the excitation, for choosing the view
(:func:`grip_configurations`), and where the fingers hold the pen (:func:`grip_span`)."""

from __future__ import annotations

import mujoco
import numpy as np

from ..rotations import quat_from_mat


def _actuated_qpos(m, d, qpos, ids, command, iters: int = 6) -> np.ndarray:
    """Joint positions at which the actuators ``ids`` have the lengths ``command`` (position
    servos at rest on their targets), from ``qpos``: Gauss-Newton on the actuator moments,
    minimum-norm over the hand's joints (the pen's free joint stays)."""
    pen_dofs = np.zeros(m.nv, bool)
    for j in range(m.njnt):
        if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE):
            pen_dofs[m.jnt_dofadr[j]: m.jnt_dofadr[j] + 6] = True
    d.qpos[:] = qpos
    moment = np.zeros((m.nu, m.nv))
    for _ in range(iters):
        mujoco.mj_fwdPosition(m, d)
        err = np.asarray(command, float) - d.actuator_length[ids]
        if np.abs(err).max() < 1e-7:
            break
        mujoco.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr,
                                d.moment_colind)
        M = moment[ids][:, ~pen_dofs]
        v = np.zeros(m.nv)
        v[~pen_dofs] = np.linalg.lstsq(M, err, rcond=None)[0]
        mujoco.mj_integratePos(m, d.qpos, v, 1.0)
    return d.qpos.copy()


def _kabsch(P, Q):
    """Rotation R and translation t with Q ~ R P + t (rows are points)."""
    cp, cq = P.mean(0), Q.mean(0)
    U, _, Vt = np.linalg.svd((P - cp).T @ (Q - cq))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, cq - R @ cp


def grip_configurations(m, qpos, ctrl, ids, poses, pen_body: int | None = None
                        ) -> list[np.ndarray]:
    """The scene's configurations over the excitation: the keyframe ``qpos``, then for the
    grip commands ``ctrl[ids]`` and each of ``poses`` (and the midpoints of the sweep
    between them) the hand at rest on those commands, with the pen carried rigidly by the
    points where it touches the hand in the keyframe (a least-squares rigid motion of
    those contact points; with fewer than three, the pen stays where it is). ``pen_body``:
    the pen's body (its free joint); None: the body of the model's first free joint."""
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    d.ctrl[:] = ctrl
    mujoco.mj_forward(m, d)
    pen_jnt = [j for j in range(m.njnt) if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)
               and (pen_body is None or int(m.jnt_bodyid[j]) == pen_body)]
    contacts = []  # (hand body, point in that body's frame)
    if pen_jnt:
        pen = int(m.jnt_bodyid[pen_jnt[0]])
        adr = int(m.jnt_qposadr[pen_jnt[0]])
        for c in d.contact[: d.ncon]:
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            if (b1 == pen) != (b2 == pen):
                b = b2 if b1 == pen else b1
                R = d.xmat[b].reshape(3, 3)
                contacts.append((b, R.T @ (c.pos - d.xpos[b])))
    P = np.array([d.xpos[b] + d.xmat[b].reshape(3, 3) @ p for b, p in contacts]).reshape(-1, 3)
    pen_pos = d.xpos[pen].copy() if pen_jnt else None
    pen_R = d.xmat[pen].reshape(3, 3).copy() if pen_jnt else None
    grip = np.asarray(ctrl, float)[ids]
    sweep = [grip, *np.asarray(poses, float), grip]
    commands = [grip]
    for a, b in zip(sweep[:-1], sweep[1:]):
        commands += [(a + b) / 2, b]
    out = [np.asarray(qpos, float).copy()]
    for cmd in commands[:-1]:
        q = _actuated_qpos(m, d, qpos, ids, cmd)
        if pen_jnt:
            mujoco.mj_kinematics(m, d)
            Q = np.array([d.xpos[b] + d.xmat[b].reshape(3, 3) @ p for b, p in contacts])
            Q = Q.reshape(-1, 3)
            if len(Q) >= 3 and np.linalg.matrix_rank(P - P.mean(0), tol=1e-4) >= 2:
                R, t = _kabsch(P, Q)
                q[adr:adr + 3] = R @ pen_pos + t
                q[adr + 3:adr + 7] = quat_from_mat(R @ pen_R)
        out.append(q)
    return out


def grip_span(m, qpos, pen_body: int) -> tuple[float, float] | None:
    """The local z range (pen body frame) of the pen's contacts with the hand in ``qpos``."""
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    R, p = d.xmat[pen_body].reshape(3, 3), d.xpos[pen_body]
    z = [float((R.T @ (c.pos - p))[2]) for c in d.contact[: d.ncon]
         if pen_body in (int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2]))
         and int(m.geom_bodyid[c.geom1]) != int(m.geom_bodyid[c.geom2])]
    return (min(z), max(z)) if z else None
