"""The tripod fit: joint angles, grip point and pen axis of a thumb/fingers tripod.

With the hand at its model pose and the mount at identity, least squares over the
controlled joints of the fingertip chains, the grip point c and the pen axis u (two
angles) asks for

* each pad on the pen surface: |(p - c) - ((p - c).u) u| = R (pen radius), weight 1000;
* each pad's outward normal against the pen axis (pads face the pen);
* the thumb's pad opposite the fingers' pads (thumb side vs. the fingers' mean side);
* the thumb axially between the fingers, the fingers side by side within
  ``finger_gap`` of the thumb and at least ``finger_gap`` from each other (m);
* fingers not crossed: of the starts, the best fit whose fingers' pads lie along the pen
  in the order of their first joints (not the middle finger reaching past the index
  toward the tip) is kept; when every start crosses them, the fit is made again with
  that order required (``order``). A crossed tripod held (the fingers pass through each
  other: they do not collide) but lost the pen in the sweep and the model-based circle:
  the example hand's 9 mm pen and a left Wuji hand;
* the joints near mid-range and at least ``margin`` (fraction of range) from the ends;
* in a second pass, the pen at least ``clearance`` (m) from every other hand geom and
  no two fingertips overlapping.

Several seeded starts; the best fit is returned with the tip direction (the pen end
pointing away from the hand's root, the wrist above the paper).
"""

from __future__ import annotations

import mujoco
import numpy as np

from jacctl import JacctlError

from .description import HandDescription
from .pads import joint_chain, find_pads
from .scene import Scene


def tripod_ik(desc: HandDescription, scene: dict | None = None, seed: int = 0,
              n_starts: int = 6, clearance: float = 0.002, margin: float = 0.1,
              finger_gap: float = 0.018, order: bool = False, pad_frac: float = 0.6):
    """Joint angles, grip point and pen axis of a tripod (see the module doc); ``order``:
    the fingers' pads along the pen in the order of their first joints (no crossing);
    ``pad_frac``: where each pad sits on its fingertip (:func:`~.pads.find_pads`)."""
    from scipy.optimize import least_squares  # here: importing it costs each `jacctl grasp` 0.7 s

    sc = dict(scene or {}, mount_pos=[0, 0, 0], mount_quat=[1, 0, 0, 0])
    S = Scene(desc, sc)
    m = S.m
    d = mujoco.MjData(m)
    pads = find_pads(S, pad_frac)
    jid = [int(m.actuator_trnid[a, 0]) for a in S.ids]
    allowed = set(jid)
    chains = [joint_chain(m, p.body, allowed) for p in pads]
    joints = sorted(set(sum(chains, [])))
    if not joints:
        raise JacctlError(f"hand {desc.name!r}: no controlled joint moves the fingertips")
    qadr = np.array([m.jnt_qposadr[j] for j in joints])
    lo = m.jnt_range[joints, 0].copy()
    hi = m.jnt_range[joints, 1].copy()
    R = float(S.sc["pen_radius"])
    ctrl0 = S.default_ctrl()
    base_q = m.qpos0.copy()
    for a in range(m.nu):  # held joints at their held command
        if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
            base_q[m.jnt_qposadr[m.actuator_trnid[a, 0]]] = ctrl0[a]
    root = int(m.body_rootid[m.body(desc.thumb).id])
    mujoco.mj_kinematics(m, d)
    root_pos = d.xpos[root].copy()
    fingers_pos = np.mean([d.xpos[p.body] for p in pads[1:]], axis=0)
    qmid = (lo + hi) / 2

    def setq(q, c=None, u=None):
        d.qpos[:] = base_q
        d.qpos[qadr] = q
        if c is not None:
            d.qpos[S.pen_qadr:S.pen_qadr + 7] = S.pen_qpos(c, u)
        else:
            d.qpos[S.pen_qadr:S.pen_qadr + 3] = [0, 0, 5.0]
        mujoco.mj_kinematics(m, d)

    def unpack(x):
        a, b = x[-2:]
        return x[:len(joints)], x[len(joints):len(joints) + 3], \
            np.array([np.cos(a) * np.cos(b), np.cos(a) * np.sin(b), np.sin(a)])

    def res(x, collide=True):
        q, c, u = unpack(x)
        setq(q, c, u)
        r, s, wh = [], [], []
        for p in pads:
            Rb = d.xmat[p.body].reshape(3, 3)
            pw = d.xpos[p.body] + Rb @ p.point
            v = pw - c
            s.append(v @ u)
            w = v - s[-1] * u
            nw = np.linalg.norm(w) + 1e-9
            wh.append(w / nw)
            r.append([1000 * (nw - R)])
            r.append(Rb @ p.normal + wh[-1])
        fm = np.mean(wh[1:], axis=0)
        r.append(2 * (wh[0] + fm / (np.linalg.norm(fm) + 1e-9)))
        r.append([100 * (s[0] - np.mean(s[1:]))])
        r.append([100 * s[0]])                               # c = the thumb's grip point
        base = [d.xanchor[ch[0]] @ u for ch in chains] if order else None
        for i in range(1, len(s)):                          # fingers side by side on the axis
            r.append([300 * max(0.0, abs(s[i] - s[0]) - finger_gap)])
            for k in range(i + 1, len(s)):
                gap = abs(s[i] - s[k]) if base is None else \
                    np.sign(base[k] - base[i]) * (s[k] - s[i])
                r.append([300 * max(0.0, finger_gap - gap)])
        r.append(0.05 * (q - qmid))
        a = (q - lo) / (hi - lo)
        r.append(5 * (np.where(a < margin, margin - a, 0)
                      + np.where(a > 1 - margin, a - 1 + margin, 0)))
        if collide:
            pen_pen = []
            for g in S.other_geoms:
                dist = mujoco.mj_geomDistance(m, d, S.pen_geom, g, clearance * 2, None)
                pen_pen.append(max(0.0, clearance - dist))
            r.append(300 * np.array(pen_pen))
            # fingertips must not overlap each other
            fg = [g for gs in S.finger_geoms for g in gs]
            ov = []
            for i, g1 in enumerate(fg):
                for g2 in fg[i + 1:]:
                    if m.body_weldid[m.geom_bodyid[g1]] != m.body_weldid[m.geom_bodyid[g2]]:
                        dist = mujoco.mj_geomDistance(m, d, g1, g2, 0.004, None)
                        ov.append(max(0.0, 0.002 - dist))
            r.append(300 * np.array(ov))
        return np.concatenate([np.atleast_1d(z) for z in r])

    rng = np.random.default_rng(seed)
    span = np.ptp(np.array([root_pos, fingers_pos]), axis=0).max() + 0.1
    bl = np.concatenate([lo, root_pos - span, [-np.pi / 2, -np.pi]])
    bh = np.concatenate([hi, root_pos + span, [np.pi / 2, np.pi]])
    best = None
    fits = []
    for _ in range(n_starts):
        setq(lo + (hi - lo) * rng.uniform(0.25, 0.75, len(joints)))
        tips = [d.xpos[p.body] + d.xmat[p.body].reshape(3, 3) @ p.point for p in pads]
        c0 = (tips[0] + np.mean(tips[1:], axis=0)) / 2
        u0 = np.cross(tips[0] - np.mean(tips[1:], axis=0), rng.normal(size=3))
        u0 /= np.linalg.norm(u0)
        x0 = np.concatenate([d.qpos[qadr], c0,
                             [np.arcsin(np.clip(u0[2], -1, 1)), np.arctan2(u0[1], u0[0])]])
        x0 = np.clip(x0, bl + 1e-6, bh - 1e-6)
        sol = least_squares(lambda x: res(x, False), x0, bounds=(bl, bh), max_nfev=2000)
        sol = least_squares(res, sol.x, bounds=(bl, bh), max_nfev=2000)
        q, c, u = unpack(sol.x)
        setq(q, c, u)
        fits.append((bool(crossed_fingers(m, d, pads, chains, c, u)), sol.cost, len(fits), sol))
    best = min(fits, key=lambda f: f[:3])[3]  # the best fit whose fingers do not cross
    q, c, u = unpack(best.x)
    setq(q, c, u)
    # the tip end: the one pointing away from the hand's root (the wrist above the paper)
    tip_dir = u if (c - root_pos) @ u >= 0 else -u
    qpos = d.qpos.copy()
    crossed = crossed_fingers(m, d, pads, chains, c, u)
    if crossed and not order:
        return tripod_ik(desc, scene, seed, n_starts, clearance, margin, finger_gap,
                         order=True, pad_frac=pad_frac)
    return dict(qpos=qpos, joints=joints, grip=c, tip_dir=tip_dir, cost=float(best.cost),
                fun=best.fun, root=root_pos, finger_dir=fingers_pos - root_pos,
                ordered=order, crossed=crossed)


def crossed_fingers(m, d, pads, chains, c, u) -> list[tuple[int, int]]:
    """Finger pairs (indices into ``pads``, the thumb 0) whose pads lie along the pen axis
    ``u`` in the other order than their chains' first joints: crossed fingers."""
    s = [(d.xpos[p.body] + d.xmat[p.body].reshape(3, 3) @ p.point - c) @ u for p in pads]
    base = [d.xanchor[ch[0]] @ u for ch in chains]
    return [(i, k) for i in range(1, len(pads)) for k in range(i + 1, len(pads))
            if (s[k] - s[i]) * (base[k] - base[i]) < 0]
