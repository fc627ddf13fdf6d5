"""The hand's mount as an arm in MuJoCo: three slide joints under the hand's root body.

:func:`add_mount_joints` gives each root body of the hand (a child of the world with no
joint of its own whose subtree has joints: not the free pen, the desk, the paper or the
markers) three slide joints along the world's x, y, z, with a large armature ``ARMATURE``.
:class:`Mount` then *prescribes* them: before every physics step of a move it sets their
position and velocity to the move's profile, so the fingers' contacts see the hand's real
velocity and friction carries the pen along (a kinematically teleported mocap body has
zero velocity, and the pen would slip out of the grip along its axis). The armature makes
the joints stiff against what the fingers push back with (an acceleration of ~1e-6 of the
contact force per step, reset at every control step), so a still mount is the fixed mount
of before. The profile is a raised cosine from the start offset a to the target b over
``T`` s::

    o(t) = a + (b - a) (1 - cos(pi s)) / 2,   o'(t) = (b - a) pi sin(pi s) / (2 T),  s = t / T

at rest at both ends, peak speed ``pi |b - a| / (2 T)``.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

ARMATURE = 1e6  # kg: the slide joints barely answer the contact forces (see the module doc)
AXES = "xyz"
PREFIX = "arm_mount_"


def hand_roots(model: mujoco.MjModel) -> list[int]:
    """Bodies under the world with no joint of their own whose subtree has joints."""
    roots = []
    for b in range(1, model.nbody):
        if model.body_parentid[b] != 0 or model.body_jntnum[b] or model.body_mocapid[b] >= 0:
            continue
        sub = np.flatnonzero(model.body_rootid == b)
        if model.body_jntnum[sub].sum() > 0:
            roots.append(b)
    return roots


def _joint_values(model: mujoco.MjModel, qpos: np.ndarray) -> dict[str, np.ndarray]:
    sizes = {int(mujoco.mjtJoint.mjJNT_FREE): 7, int(mujoco.mjtJoint.mjJNT_BALL): 4}
    out = {}
    for j in range(model.njnt):
        n = sizes.get(int(model.jnt_type[j]), 1)
        a = int(model.jnt_qposadr[j])
        out[mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)] = qpos[a:a + n].copy()
    return out


def add_mount_joints(spec: mujoco.MjSpec) -> None:
    """Slide joints x, y, z (world axes) under each hand root of ``spec``; the keyframes
    keep every other joint's value and start the slides at 0."""
    raw = spec.compile()
    keys = []
    for k in list(spec.keys):
        keys.append((k.name, _joint_values(raw, np.asarray(k.qpos, float)),
                     np.asarray(k.ctrl, float).copy(), float(k.time)))
        spec.delete(k)
    for i, b in enumerate(hand_roots(raw)):
        body = spec.body(raw.body(b).name)
        d = mujoco.MjData(raw)
        mujoco.mj_kinematics(raw, d)
        R = d.xmat[b].reshape(3, 3)
        for a, e in zip(AXES, np.eye(3)):
            j = body.add_joint(name=f"{PREFIX}{a}{i or ''}", type=mujoco.mjtJoint.mjJNT_SLIDE,
                               axis=R.T @ e, armature=ARMATURE, damping=0.0)
            j.limited = mujoco.mjtLimited.mjLIMITED_FALSE  # not a model default class's
            j.range = [-1.0, 1.0]
            j.frictionloss, j.springref = 0.0, 0.0
    new = spec.compile()
    for name, values, ctrl, t in keys:
        qpos = new.qpos0.copy()
        for jname, v in _joint_values(new, qpos).items():
            if jname in values:
                j = mujoco.mj_name2id(new, mujoco.mjtObj.mjOBJ_JOINT, jname)
                a = int(new.jnt_qposadr[j])
                qpos[a:a + len(v)] = values[jname]
            elif jname.startswith(PREFIX):
                j = mujoco.mj_name2id(new, mujoco.mjtObj.mjOBJ_JOINT, jname)
                qpos[int(new.jnt_qposadr[j])] = 0.0
        spec.add_key(name=name, qpos=list(qpos), ctrl=list(ctrl), time=t)


class Mount:
    """The slide joints of :func:`add_mount_joints`, moved along raised-cosine profiles."""

    def __init__(self, model: mujoco.MjModel):
        self.qadr, self.dadr = [], []  # per root: 3 qpos and 3 dof addresses
        roots: dict[str, list[int]] = {}
        for j in range(model.njnt):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or ""
            if name.startswith(PREFIX):
                roots.setdefault(name[len(PREFIX) + 1:], []).append(j)
        if not roots:
            raise ValueError("the model has no mount joints (add_mount_joints)")
        for js in roots.values():
            self.qadr.append([int(model.jnt_qposadr[j]) for j in js])
            self.dadr.append([int(model.jnt_dofadr[j]) for j in js])
        self.a = self.b = np.zeros(3)
        self.t0, self.T = 0.0, 1e-6  # at rest at the start
        self.follow = None  # (height error of data, time constant, largest speed) or None

    def hold_height(self, error, tau: float, vmax: float) -> None:
        """Between moves, servo the mount's height so that ``error(data)`` (m, the pen's
        height above where it should be) decays with time constant ``tau`` at no more than
        ``vmax`` m/s; the next :meth:`move` (a lift) ends it."""
        self.follow = (error, float(tau), float(vmax))

    def steps_between_updates(self, dt: float, n: int) -> int:
        """Physics steps between two height-servo updates: a fifth of its time constant
        (all ``n`` with the servo off)."""
        return n if self.follow is None else max(1, int(round(0.2 * self.follow[1] / dt)))

    def move(self, t: float, target, duration: float) -> None:
        """Start a move at time ``t`` from where the mount is to ``target`` over
        ``duration`` s (at least one physics step: pass a positive duration)."""
        self.a = self.offset(t)
        self.b = np.asarray(target, float).copy()
        self.t0, self.T = float(t), max(float(duration), 1e-6)
        self.follow = None

    def _s(self, t: float) -> float:
        return min(max((t - self.t0) / self.T, 0.0), 1.0)

    def offset(self, t: float) -> np.ndarray:
        s = self._s(t)
        return self.a + (self.b - self.a) * (1 - math.cos(math.pi * s)) / 2

    def velocity(self, t: float) -> np.ndarray:
        s = self._s(t)
        if s <= 0.0 or s >= 1.0:
            return np.zeros(3)
        return (self.b - self.a) * math.pi * math.sin(math.pi * s) / (2 * self.T)

    def moving(self, t0: float, t1: float | None = None) -> bool:
        """Whether a move is under way at ``t0`` (or anywhere in [t0, t1])."""
        t1 = t0 if t1 is None else t1
        return t1 >= self.t0 and t0 < self.t0 + self.T

    def apply(self, data: mujoco.MjData) -> None:
        """Set the slides to the profile at ``data.time`` (position and velocity). With the
        height servo on and no move under way: held where they are in x and y, and in z
        given the servo's velocity, which the slide (its armature) keeps until the next
        call: every :meth:`steps_between_updates` physics steps where the hand steps the
        physics in one piece, once per ``advance`` where it steps one by one (a servo path
        such as ``xc330``, a push), i.e. once per control period."""
        if self.follow is not None and not self.moving(data.time):
            error, tau, vmax = self.follow
            z = float(data.qpos[self.qadr[0][2]])  # where the last interval's velocity took it
            self.a = self.b = np.array([self.b[0], self.b[1], z])
            o = self.b
            v = np.array([0.0, 0.0, float(np.clip(-error(data) / tau, -vmax, vmax))])
        else:
            o, v = self.offset(data.time), self.velocity(data.time)
        for q, d in zip(self.qadr, self.dadr):
            data.qpos[q] = o
            data.qvel[d] = v
