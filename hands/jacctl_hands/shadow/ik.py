"""The Shadow Hand's own tripod fit and writing mount (the generic fit in
:mod:`jacctl_hands.grasping.tripod` does not know its coupled J0/J1 joints).

:func:`ik_grip`: a kinematic tripod on a 7 mm pen in the palm frame: the index and
middle distal pads press the pen from one side, the thumb pad from the other, the thumb
axially between them (least squares with joint-limit margins; J0 = COUPLE * J1 through
the model's tendons). :func:`mount_from_grip`: the hand-mount pose that puts the pen axis
vertical (tip down), the fingers horizontal along world +x, the tip above the desk origin.
"""

from __future__ import annotations

import copy
import functools

import mujoco
import numpy as np

from ..grasping.settle import writing_rotation
from ..rotations import quat_from_mat
from .scene import CONTROLLED, build_spec

FINGERS = {  # body, contact point (local), pad normal (local), capsule radius
    "ff": ("robot0:ffdistal", (0, 0, 0.015), (0, -1, 0), 0.00705),
    "mf": ("robot0:mfdistal", (0, 0, 0.015), (0, -1, 0), 0.00705),
    "th": ("robot0:thdistal", (0, 0, 0.016), (-1, 0, 0), 0.00918),
}
IK_JOINTS = ["FFJ3", "FFJ2", "FFJ1", "MFJ3", "MFJ2", "MFJ1",
             "THJ4", "THJ3", "THJ2", "THJ1", "THJ0"]
COUPLE = 0.00805 / 0.00705      # J0 = COUPLE * J1 (tendons T_*J1c)


def joint(m, n):
    """The model joint ``robot0:<n>``."""
    return m.joint("robot0:" + n)


def ik_grip(pen_radius=0.007, seed=0, n_starts=6):
    """The tripod fit (see the module doc) as a fresh dict; the fit is deterministic, so a
    process fits each (pen radius, seed, starts) once: the fingers-only search makes the
    grasp of three squeezes from the same fit."""
    return copy.deepcopy(_ik_grip(float(pen_radius), seed, n_starts))


@functools.lru_cache(maxsize=8)
def _ik_grip(pen_radius, seed, n_starts):
    from scipy.optimize import least_squares  # here, as in grasping.tripod

    spec = build_spec(data_json={}, scene=dict(mount_pos=[0, 0, 0],
                                                mount_quat=[1, 0, 0, 0]))
    m = spec.compile()
    d = mujoco.MjData(m)
    lo = np.array([joint(m, n).range[0] for n in IK_JOINTS])
    hi = np.array([joint(m, n).range[1] for n in IK_JOINTS])
    hi[2] = hi[5] = 1.37                      # J0 = 1.14 J1 must stay < 1.571
    pb = m.body("robot0:palm").id
    qmid = (lo + hi) / 2

    # the addresses and finger points looked up once (the fit evaluates fk ~3600 times)
    adr = [int(joint(m, n).qposadr[0]) for n in IK_JOINTS]
    ff0, mf0 = int(joint(m, "FFJ0").qposadr[0]), int(joint(m, "MFJ0").qposadr[0])
    tips = [(k, m.body(b).id, np.array(pl), np.array(pad), r)
            for k, (b, pl, pad, r) in FINGERS.items()]

    def setq(q):
        d.qpos[:] = 0
        for a, v in zip(adr, q):
            d.qpos[a] = v
        d.qpos[ff0] = q[2] * COUPLE
        d.qpos[mf0] = q[5] * COUPLE
        d.qpos[-7:] = [0, 0, 0.5, 1, 0, 0, 0]
        mujoco.mj_kinematics(m, d)

    def fk(q):
        setq(q)
        Rp, pp = d.xmat[pb].reshape(3, 3), d.xpos[pb]
        out = {}
        for k, bi, pl, pad, r in tips:
            Rb = d.xmat[bi].reshape(3, 3)
            out[k] = (Rp.T @ (d.xpos[bi] + Rb @ pl - pp), Rp.T @ Rb @ pad, r)
        return out

    def unpack(x):
        a, b = x[14:16]
        return x[:11], x[11:14], np.array([np.cos(a) * np.cos(b),
                                          np.cos(a) * np.sin(b), np.sin(a)])

    def res(x):
        q, c, u = unpack(x)
        f = fk(q)
        r, s, wh = [], {}, {}
        for k, (p, pad, rf) in f.items():
            v = p - c
            s[k] = v @ u
            w = v - s[k] * u
            nw = np.linalg.norm(w) + 1e-9
            wh[k] = w / nw
            r.append([1000 * (nw - (pen_radius + rf))])
            r.append(pad + wh[k])
        r.append(wh["ff"] + wh["th"])
        r.append(wh["mf"] + wh["th"])
        r.append([100 * (s["th"] - (s["ff"] + s["mf"]) / 2)])
        r.append([100 * (c @ u - s["th"])])        # c = grip point (thumb)
        r.append(0.3 * (u - np.array([1.0, 0, 0])))
        r.append(0.05 * (q - qmid))
        a = (q - lo) / (hi - lo)
        marg = 0.12
        r.append(5 * (np.where(a < marg, marg - a, 0) + np.where(a > 1 - marg, a - 1 + marg, 0)))
        return np.concatenate([np.atleast_1d(z) for z in r])

    rng = np.random.default_rng(seed)
    bl = np.concatenate([lo, [-0.1, -0.15, 0.0], [-np.pi / 2, -np.pi]])
    bh = np.concatenate([hi, [0.15, 0.05, 0.25], [np.pi / 2, np.pi]])
    best = None
    for _ in range(n_starts):
        x0 = np.concatenate([lo + (hi - lo) * rng.uniform(0.2, 0.8, 11),
                             [0.02, -0.04, 0.14], [0.0, 0.0]])
        sol = least_squares(res, np.clip(x0, bl + 1e-6, bh - 1e-6), bounds=(bl, bh))
        if best is None or sol.cost < best.cost:
            best = sol
    q, c, u = unpack(best.x)
    return dict(q=dict(zip(IK_JOINTS, q.tolist())), grip=c, axis=u, cost=best.cost)


def mount_from_grip(grip, axis, tip_sign=-1.0, tip_offset=0.08,
                    tip_world=(0.0, 0.0, 0.0), tilt_deg=0.0):
    """Mount pose: pen (tip direction tip_sign*axis, palm frame) points to -z.

    With the mount at identity the palm frame equals the world frame (wrist 0),
    offset only by a translation, which build_spec's geometry gives us here.
    """
    spec = build_spec(data_json={}, scene=dict(mount_pos=[0, 0, 0], mount_quat=[1, 0, 0, 0]))
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    pb = m.body("robot0:palm").id
    Rp0, pp0 = d.xmat[pb].reshape(3, 3), d.xpos[pb].copy()
    t = tip_sign * np.asarray(axis, float)             # tip direction, palm frame
    Rw = writing_rotation(t, [0, 0, 1.0], tilt_deg)    # world <- palm, fingers along +x
    Rm = Rw @ Rp0.T                                    # mount rotation
    grip_w0 = Rm @ (pp0 + Rp0 @ np.asarray(grip))      # with mount at origin
    tip_w0 = grip_w0 + Rw @ t * tip_offset
    pos = np.asarray(tip_world) - tip_w0
    return pos, quat_from_mat(Rm), Rw @ t


def actuator_map(m):
    """nv x 13: joint velocity produced by unit controlled-actuator velocity."""
    S = np.zeros((m.nv, len(CONTROLLED)))
    for k, n in enumerate(CONTROLLED):
        j = m.actuator(n).trnid[0]
        S[m.jnt_dofadr[j], k] = 1.0
        jn = m.joint(j).name
        if jn in ("robot0:FFJ1", "robot0:MFJ1"):
            S[m.jnt_dofadr[m.joint(jn[:-1] + "0").id], k] = COUPLE
    return S


def body_point_jac(m, d, body, local):
    bi = m.body(body).id
    p = d.xpos[bi] + d.xmat[bi].reshape(3, 3) @ np.asarray(local, float)
    jp = np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jp, None, p, bi)
    return p, jp
