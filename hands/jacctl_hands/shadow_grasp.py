"""Offline grasp, grip-pose search and validation for the Shadow writing scene.

    PYTHONPATH=hands python -m jacctl_hands.shadow_grasp --out hands/jacctl_hands/data/shadow.json

Steps (all deterministic, model-based; only this offline setup uses the model,
the online estimator/controller must not):

1. ``ik_grip``: kinematic tripod on a 7 mm pen in the palm frame: the index and
   middle distal pads press the pen from one side, the thumb pad from the other,
   the thumb axially between them (least squares with joint-limit margins).
2. ``mount_from_grip``: the hand-mount pose that puts the pen axis vertical
   (tip down) with the fingers pointing horizontally along world +x, the tip
   above the desk origin.
3. ``settle_grasp``: holds the pen kinematically while the finger servos are
   commanded a squeeze (ctrl = q + K^-1 J_c^T f, 3 N per contact), then releases
   it and lets everything settle -> keyframe ``grasp`` (qpos, ctrl).
   The servos are then stiffened (fingers kp x20, wrist x4) with the same
   commands, which raises the squeeze accordingly.
4. ``remount_tip_below_wrist``: hand and pen rotated rigidly about the tip so the
   tip hangs straight below the wrist; the wrist then moves the tip horizontally
   and the fingers only correct height. Settled again under gravity -> keyframe.
5. ``grip_poses_from_jacobian``: the settled command-space Jacobian (finite
   differences of the settled tip under +-0.01 rad commands) maps six 3 mm tip
   displacements to commands by a wrist-weighted pseudo-inverse: small poses that
   move the pen with the grasp and span x, y and z.
6. ``validate``: 20 s hold drift, contacts, per-pose tip displacement, the 15 s
   Catmull-Rom sweep q0 -> p1..p6 -> q0 + 3 s settle.
"""
from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np
from scipy.optimize import least_squares

from jacctl_hands.grasp import _quat  # matrix -> quaternion, shared helper
from jacctl_hands.shadow_scene import (CONTROLLED, DEFAULT_SCENE, build_spec,
                                       controlled_ids)

FINGERS = {  # body, contact point (local), pad normal (local), capsule radius
    "ff": ("robot0:ffdistal", (0, 0, 0.015), (0, -1, 0), 0.00705),
    "mf": ("robot0:mfdistal", (0, 0, 0.015), (0, -1, 0), 0.00705),
    "th": ("robot0:thdistal", (0, 0, 0.016), (-1, 0, 0), 0.00918),
}
IK_JOINTS = ["FFJ3", "FFJ2", "FFJ1", "MFJ3", "MFJ2", "MFJ1",
             "THJ4", "THJ3", "THJ2", "THJ1", "THJ0"]
COUPLE = 0.00805 / 0.00705      # J0 = COUPLE * J1 (tendons T_*J1c)
HOLD_OTHER = {"robot0:A_RFJ3": 0.0, "robot0:A_RFJ2": 0.0, "robot0:A_RFJ1": 0.0,
              "robot0:A_LFJ4": 0.0, "robot0:A_LFJ3": 0.0, "robot0:A_LFJ2": 0.0,
              "robot0:A_LFJ1": 0.0}
PEN_CONTACT_GEOMS = ("robot0:C_ffdistal", "robot0:C_mfdistal", "robot0:C_thdistal")


def _jid(m, n):
    return m.joint("robot0:" + n)


# ----------------------------------------------------------------------------
# 1. kinematic grip
# ----------------------------------------------------------------------------
def ik_grip(pen_radius=0.007, seed=0, n_starts=6):
    spec = build_spec(data_json={}, scene=dict(mount_pos=[0, 0, 0],
                                                mount_quat=[1, 0, 0, 0]))
    m = spec.compile()
    d = mujoco.MjData(m)
    lo = np.array([_jid(m, n).range[0] for n in IK_JOINTS])
    hi = np.array([_jid(m, n).range[1] for n in IK_JOINTS])
    hi[2] = hi[5] = 1.37                      # J0 = 1.14 J1 must stay < 1.571
    pb = m.body("robot0:palm").id
    qmid = (lo + hi) / 2

    def setq(q):
        d.qpos[:] = 0
        for n, v in zip(IK_JOINTS, q):
            d.qpos[_jid(m, n).qposadr[0]] = v
        d.qpos[_jid(m, "FFJ0").qposadr[0]] = q[2] * COUPLE
        d.qpos[_jid(m, "MFJ0").qposadr[0]] = q[5] * COUPLE
        d.qpos[-7:] = [0, 0, 0.5, 1, 0, 0, 0]
        mujoco.mj_kinematics(m, d)

    def fk(q):
        setq(q)
        Rp, pp = d.xmat[pb].reshape(3, 3), d.xpos[pb]
        out = {}
        for k, (b, pl, pad, r) in FINGERS.items():
            bi = m.body(b).id
            Rb = d.xmat[bi].reshape(3, 3)
            out[k] = (Rp.T @ (d.xpos[bi] + Rb @ np.array(pl) - pp),
                      Rp.T @ Rb @ np.array(pad), r)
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


# ----------------------------------------------------------------------------
# 2. mount
# ----------------------------------------------------------------------------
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
    fz = np.array([0, 0, 1.0]) - t[2] * t              # finger direction ⟂ pen
    fz /= np.linalg.norm(fz)
    # palm-frame basis (t, fz, t x fz) -> world (-z, +x, ...)
    A = np.stack([t, fz, np.cross(t, fz)], 1)
    B = np.stack([[0, 0, -1.0], [1.0, 0, 0], np.cross([0, 0, -1.0], [1.0, 0, 0])], 1)
    Rw = B @ A.T                                       # world <- palm
    if tilt_deg:
        a = np.radians(tilt_deg)                       # tilt pen top toward -x
        Ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        Rw = Ry @ Rw
    Rm = Rw @ Rp0.T                                    # mount rotation
    grip_w0 = Rm @ (pp0 + Rp0 @ np.asarray(grip))      # with mount at origin
    tip_w0 = grip_w0 + Rw @ t * tip_offset
    pos = np.asarray(tip_world) - tip_w0
    return pos, _quat(Rm), Rw @ t


# ----------------------------------------------------------------------------
# simulation helpers
# ----------------------------------------------------------------------------
def pen_state(m, d):
    return d.site("pen_tip").xpos.copy(), d.site("pen_top").xpos.copy()


def pen_contacts(m, d):
    """Set of hand geoms touching the pen."""
    pen = m.geom("object").id
    out = set()
    for i in range(d.ncon):
        c = d.contact[i]
        if c.geom1 == pen:
            out.add(m.geom(c.geom2).name)
        elif c.geom2 == pen:
            out.add(m.geom(c.geom1).name)
    return out


def held(m, d):
    c = pen_contacts(m, d)
    return all(g in c for g in PEN_CONTACT_GEOMS)


def act_jac(m, d, site="pen_tip"):
    """3 x 13 Jacobian of a site w.r.t. the controlled actuators (J0 coupled)."""
    jp = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jp, None, m.site(site).id)
    return jp @ actuator_map(m)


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


# ----------------------------------------------------------------------------
# 3. settle grasp
# ----------------------------------------------------------------------------
def settle_grasp(scene, ik, squeeze=1.5, hold_s=2.0, settle_s=4.0, wrist_gain=0.005):
    spec = build_spec(data_json={}, scene=scene)
    m = spec.compile()
    d = mujoco.MjData(m)
    ids = controlled_ids(m)
    # hand joints from IK
    for n, v in ik["q"].items():
        d.qpos[_jid(m, n).qposadr[0]] = v
    d.qpos[_jid(m, "FFJ0").qposadr[0]] = ik["q"]["FFJ1"] * COUPLE
    d.qpos[_jid(m, "MFJ0").qposadr[0]] = ik["q"]["MFJ1"] * COUPLE
    mujoco.mj_kinematics(m, d)
    pb = m.body("robot0:palm").id
    Rp, pp = d.xmat[pb].reshape(3, 3), d.xpos[pb]
    u = Rp @ ik["axis"]
    grip = pp + Rp @ ik["grip"]
    L, toff = scene["pen_length"], scene["tip_offset"]
    tipdir = scene["tip_sign"] * u
    z = -tipdir                                     # pen local +z: tip -> top
    x = np.cross([0, 1.0, 0], z)
    x /= np.linalg.norm(x)
    Rpen = np.stack([x, np.cross(z, x), z], 1)
    center = grip + tipdir * (toff - L / 2)
    pen_q = np.concatenate([center, _quat(Rpen)])
    d.qpos[-7:] = pen_q
    # ctrl: joint targets + squeeze torque / kp along contact normals
    ctrl = np.zeros(m.nu)
    for a in range(m.nu):
        ctrl[a] = d.qpos[m.jnt_qposadr[m.actuator_trnid[a, 0]]]
    for n, v in HOLD_OTHER.items():
        ctrl[m.actuator(n).id] = v
    mujoco.mj_forward(m, d)
    S = actuator_map(m)
    tau = np.zeros(len(CONTROLLED))
    for k, (b, pl, pad, r) in FINGERS.items():
        p, jp = body_point_jac(m, d, b, pl)
        w = p - grip
        w -= (w @ u) * u
        n_in = -w / np.linalg.norm(w)               # push toward the pen axis
        tau += (jp @ S).T @ (squeeze * n_in)
    kp = m.actuator_gainprm[ids, 0]
    ctrl[ids] += tau / kp
    # gravity compensation of the hand (static): add qfrc_bias / kp on wrist
    ctrl = np.clip(ctrl, m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1])
    d.ctrl[:] = ctrl
    # wrist gravity compensation: integrate the wrist targets so the wrist
    # joints sit at the IK angles (0) despite the soft servos (kp 5)
    wr = [m.actuator(n).id for n in ("robot0:A_WRJ1", "robot0:A_WRJ0")]
    nh = int(hold_s / m.opt.timestep)
    for i in range(nh):                              # pen held kinematically
        d.ctrl[wr] += wrist_gain * (0.0 - d.actuator_length[wr])
        mujoco.mj_step(m, d)
        d.qpos[-7:] = pen_q
        d.qvel[-6:] = 0
    for i in range(int(settle_s / m.opt.timestep)):
        if i < int(settle_s / m.opt.timestep) // 2:
            d.ctrl[wr] += wrist_gain * (0.0 - d.actuator_length[wr])
        mujoco.mj_step(m, d)
    return m, d, d.ctrl.copy()


def hold_test(m, d, seconds):
    """Tip drift (m) over ``seconds`` and whether thumb, index and middle kept touching."""
    tip0 = d.site("pen_tip").xpos.copy()
    ok = True
    for i in range(int(seconds / m.opt.timestep)):
        mujoco.mj_step(m, d)
        if i % 250 == 0 and not held(m, d):
            ok = False
    return float(np.linalg.norm(d.site("pen_tip").xpos - tip0)), ok and held(m, d)


# ----------------------------------------------------------------------------
# 4. remount: the tip straight below the wrist
# ----------------------------------------------------------------------------
def remount_tip_below_wrist(m, d, scene, settle_s=3.0):
    """Rotate hand and pen rigidly about the tip so the wrist -> tip line is vertical.

    The two wrist joints then move the tip horizontally (a x r with r vertical), so a
    planar path is mostly a rigid motion of the whole grasp and the fingers are left
    to the small height corrections. With the pen vertical instead, the wrist moved
    the tip along a tilted plane and the fingers had to cancel several mm of height,
    which broke the grip. Returns (scene, model, data) settled in the new pose.
    """
    tip = d.site("pen_tip").xpos.copy()
    anchors = [d.xanchor[m.joint(n).id] for n in ("robot0:WRJ1", "robot0:WRJ0")]
    r = tip - np.mean(anchors, axis=0)
    a, b = r / np.linalg.norm(r), np.array([0.0, 0.0, -1.0])
    v, c = np.cross(a, b), float(a @ b)
    V = _skew(v)
    R = np.eye(3) + V + V @ V * ((1 - c) / (v @ v))
    qR = _quat(R)

    def rot(q):
        out = np.zeros(4)
        mujoco.mju_mulQuat(out, qR, np.asarray(q, float))
        return out

    sc = dict(scene)
    sc["mount_pos"] = (tip + R @ (np.asarray(sc["mount_pos"]) - tip)).tolist()
    sc["mount_quat"] = rot(sc["mount_quat"]).tolist()
    qpos, ctrl = d.qpos.copy(), d.ctrl.copy()
    qpos[-7:-4] = tip + R @ (qpos[-7:-4] - tip)
    qpos[-4:] = rot(qpos[-4:])
    m2 = build_spec(data_json={}, scene=sc).compile()
    d2 = _new_data(m2, qpos, ctrl)
    mujoco.mj_step(m2, d2, nstep=int(settle_s / m2.opt.timestep))
    return sc, m2, d2


def _skew(r):
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


def _new_data(m, qpos, ctrl):
    d = mujoco.MjData(m)
    d.qpos[:], d.ctrl[:] = qpos, ctrl
    mujoco.mj_forward(m, d)
    return d


# ----------------------------------------------------------------------------
# 5. grip poses from the settled command-space Jacobian
# ----------------------------------------------------------------------------
def command_jacobian(m, qpos, ctrl, ids, delta=0.01, settle_s=0.5):
    """3 x N finite-difference map from actuator command to settled tip position."""
    base = _new_data(m, qpos, ctrl)
    J = np.zeros((3, len(ids)))
    for k, a in enumerate(ids):
        tips = []
        for sgn in (1.0, -1.0):
            d = _new_data(m, base.qpos, base.ctrl)
            d.ctrl[a] += sgn * delta
            mujoco.mj_step(m, d, nstep=int(settle_s / m.opt.timestep))
            tips.append(d.site("pen_tip").xpos.copy())
        J[:, k] = (tips[0] - tips[1]) / (2 * delta)
    return J


#: tip displacement directions of the six poses (unit vectors scaled by ``amplitude``);
#: consecutive poses differ so the sweep's velocities span all three axes
POSE_DIRECTIONS = np.array([[1, 0, 1], [0, 1, -1], [-1, 0, 1], [0, -1, -1], [1, 1, 0],
                            [-1, -1, 0]], float) / np.sqrt(2)


def grip_poses_from_jacobian(J, q0, amplitude=0.003, finger_weight=0.3):
    """q0 + W J^T (J W J^T)^-1 dx for each direction: small, wrist-weighted moves."""
    W = np.diag([1.0, 1.0] + [finger_weight] * (J.shape[1] - 2))
    Jw = W @ J.T @ np.linalg.inv(J @ W @ J.T)
    return np.array([q0 + Jw @ (amplitude * dx) for dx in POSE_DIRECTIONS])


# ----------------------------------------------------------------------------
# 6. validation
# ----------------------------------------------------------------------------
def validate(model: mujoco.MjModel, data_json) -> dict:
    """Hold drift, per-pose tip displacement, and the excitation sweep, in simulation."""
    from jacctl.excitation import CatmullRomSweep

    dj = data_json if isinstance(data_json, dict) else json.load(open(data_json))
    qpos, ctrl = np.asarray(dj["qpos"]), np.asarray(dj["ctrl"])
    ids = controlled_ids(model)
    q0, poses = ctrl[ids].copy(), np.asarray(dj["grip_poses"])
    drift, ok = hold_test(model, _new_data(model, qpos, ctrl), 20.0)
    rep = {"hold_20s_drift_mm": 1e3 * drift, "hold_contacts_ok": ok, "poses": []}
    for p in poses:
        d = _new_data(model, qpos, ctrl)
        tip0 = d.site("pen_tip").xpos.copy()
        for k in range(100):  # 1 s ramp, then 1 s hold
            d.ctrl[ids] = q0 + (p - q0) * min(1.0, (k + 1) / 50)
            mujoco.mj_step(model, d, nstep=10)
        rep["poses"].append({"tip_mm": (1e3 * (d.site("pen_tip").xpos - tip0)).round(3).tolist(),
                             "held": held(model, d)})
    d = _new_data(model, qpos, ctrl)
    tip0 = d.site("pen_tip").xpos.copy()
    sweep = CatmullRomSweep(q0, poses, 15.0)
    lost = 0
    for k in range(int(18.0 / 0.02)):
        d.ctrl[ids] = sweep(k * 0.02)
        mujoco.mj_step(model, d, nstep=10)
        lost += not held(model, d)
    rep["sweep_steps_without_full_grip"] = lost
    rep["sweep_end_tip_mm"] = float(1e3 * np.linalg.norm(d.site("pen_tip").xpos - tip0))
    rep["sweep_held_at_end"] = held(model, d)
    t0 = time.perf_counter()
    mujoco.mj_step(model, d, nstep=2000)
    rep["mj_step_us"] = (time.perf_counter() - t0) / 2000 * 1e6
    return rep


# ----------------------------------------------------------------------------
# the pipeline
# ----------------------------------------------------------------------------
def make(squeeze=3.0, tip_gap=0.006, finger_kp_scale=20.0, wrist_kp_scale=4.0):
    """Full deterministic pipeline -> shadow.json dict.

    The squeeze is set up with the finger servos at kp x5 (``settle_grasp``); the
    servos are then stiffened to ``finger_kp_scale`` / ``wrist_kp_scale`` with the
    same commands, which raises the grip force accordingly (bounded by the
    actuators' force ranges) and shortens the servo lag the estimator sees.
    """
    ik = ik_grip()
    sc = dict(DEFAULT_SCENE)
    sc["tip_sign"] = 1.0            # tip on the index/thumb side, forearm above
    pos, quat, _ = mount_from_grip(ik["grip"], ik["axis"], sc["tip_sign"],
                                   sc["tip_offset"], tip_world=(0, 0, tip_gap))
    sc.update(mount_pos=pos.tolist(), mount_quat=quat.tolist(), desk_top=0.0)
    m, d, ctrl = settle_grasp(sc, ik, squeeze=squeeze)
    sc.update(finger_kp_scale=finger_kp_scale, wrist_kp_scale=wrist_kp_scale)
    m = build_spec(data_json={}, scene=sc).compile()
    d = _new_data(m, d.qpos.copy(), ctrl)
    sc, m, d = remount_tip_below_wrist(m, d, sc)
    qpos, ctrl = d.qpos.copy(), d.ctrl.copy()
    ids = controlled_ids(m)
    J = command_jacobian(m, qpos, ctrl, ids)
    poses = grip_poses_from_jacobian(J, ctrl[ids])
    return dict(
        qpos=qpos.tolist(), ctrl=ctrl.tolist(), controlled=list(CONTROLLED),
        grip_poses=poses.tolist(), q0=ctrl[ids].tolist(),
        command_jacobian_mm_per_rad=(1e3 * J).round(3).tolist(),
        sweep=dict(duration_s=15.0, settle_s=3.0, spline="catmull-rom uniform",
                   points="q0, pose1..pose6, q0"),
        scene=dict(sc, ik_q=ik["q"], squeeze_N=squeeze),
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=None, help="write the grasp file here")
    ap.add_argument("--squeeze", type=float, default=3.0)
    a = ap.parse_args(argv)
    t0 = time.time()
    dj = make(a.squeeze)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(dj, f, indent=1)
    from jacctl_hands.shadow_scene import build_model
    rep = validate(build_model(data_json=dj), dj)
    rep["wall_s"] = time.time() - t0
    print(json.dumps(rep, indent=1))
    return rep


if __name__ == "__main__":
    main()
