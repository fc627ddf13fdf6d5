"""The writing scene of a described hand, and the compiled scene the pipeline simulates.

:func:`build_spec` loads the description's model (MJCF or URDF), applies its edits
(``remove``, ``rename``, then the package's ``edit(spec)`` hook), mounts it, and adds the
shared scene parts of :mod:`jacctl_hands.mujoco.scene`: the position servos of the
scene's actuator profile (:mod:`jacctl_hands.mujoco.actuators`; ``stiff``: stiffened), a free
capsule pen, a desk, contact settings and the keyframe ``grasp``.

:class:`GraspScene` is a compiled scene with the ids validation and the Jacobian need
(any hand: the Shadow Hand builds one from its own scene); :class:`Scene` is that of a
described hand, with what the tripod fit and the settle need besides.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from jacctl import JacctlError

from ..mujoco.actuators import apply_profile, profile_of
from ..mujoco.scene import (DEFAULT_SCENE, PEN_PRIORITY, SCENE_NAMES, add_desk, add_keyframe,
                            add_pen_sites, pen_free_qpos, set_contact_options, stiffen_servos)
from ..rotations import mat_from_quat, mul_quat
from .description import HandDescription

#: element kinds ``rename`` and the clash check look at
_KINDS = ("bodies", "geoms", "sites", "joints", "actuators", "cameras", "lights", "tendons")


def _mimic_joints(path: Path) -> list[tuple[str, str, float, float]]:
    """(joint, leader, multiplier, offset) of a URDF's mimic joints (yourdfpy)."""
    import yourdfpy

    urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=False)
    return [(j.name, j.mimic.joint, float(j.mimic.multiplier or 1.0), float(j.mimic.offset or 0.0))
            for j in urdf.robot.joints if j.mimic is not None]


def edit_model(desc: HandDescription, spec: mujoco.MjSpec) -> None:
    """The description's model edits: ``remove`` bodies (or world geoms), ``rename``
    elements, the ``edit(spec)`` hook; then no name may clash with the scene's own."""
    for name in desc.remove:
        el = spec.body(name) or spec.geom(name)
        if el is None:
            raise JacctlError(f"hand {desc.name!r}: remove = [{name!r}]: the model has no "
                              "body or geom of that name")
        spec.delete(el)
    for old, new in desc.rename.items():   # every element of that name (a body, its geom)
        named = [e for kind in _KINDS for e in getattr(spec, kind) if e.name == old]
        if not named:
            raise JacctlError(f"hand {desc.name!r}: rename {old!r}: the model has no "
                              "element of that name")
        for e in named:
            e.name = new
    if desc.edit is not None:
        desc.edit(spec)
    for k in list(spec.keys):  # a scene file's keyframes do not fit the new scene
        spec.delete(k)
    names = {e.name for kind in _KINDS for e in getattr(spec, kind)}
    clash = sorted(names & set(SCENE_NAMES))
    if clash:
        raise JacctlError(f"hand {desc.name!r}: the model already has {clash}, names the "
                          f"writing scene adds: remove = {clash} (its own pen or desk) or "
                          f"[rename] {clash[0]} = \"{clash[0]}_model\" in the description")


def build_spec(desc: HandDescription, scene: dict | None = None,
               keyframe: tuple | None = None) -> mujoco.MjSpec:
    """The writing scene of ``desc`` (see the module doc); ``keyframe`` = (qpos, ctrl)."""
    sc = {**DEFAULT_SCENE, **desc.scene, **(scene or {})}
    path = desc.resolve(desc.model)
    spec = mujoco.MjSpec.from_file(str(path))
    spec.modelname = f"{desc.name}_writing"
    if path.suffix.lower() == ".urdf":
        for name, leader, mult, off in _mimic_joints(path):
            e = spec.add_equality(name=f"mimic_{name}", type=mujoco.mjtEq.mjEQ_JOINT,
                                  name1=name, name2=leader)
            e.data[:5] = [off, mult, 0, 0, 0]
    edit_model(desc, spec)
    # root bodies as compiled (any orientation spec), then the mount on top
    raw = spec.compile()
    Rm, pm = mat_from_quat(sc["mount_quat"]), np.asarray(sc["mount_pos"], float)
    for b in list(spec.worldbody.bodies):
        i = raw.body(b.name).id
        b.pos = pm + Rm @ raw.body_pos[i]
        b.quat = mul_quat(sc["mount_quat"], raw.body_quat[i])
        b.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    for g in list(spec.worldbody.geoms):       # floors and the like
        spec.delete(g)
    set_contact_options(spec, sc)
    spec.option.gravity = np.array([0.0, 0.0, -9.81])

    names = {a.name for a in spec.actuators}
    for n in desc.controlled:
        if n not in names:
            j = spec.joint(n)
            if j is None:
                raise JacctlError(f"hand {desc.name!r}: {n!r} is neither an actuator nor a joint")
            a = spec.add_actuator(name=n, target=n, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            a.set_to_position(kp=float(desc.kp), kv=0.1 * float(desc.kp) ** 0.5)
            a.ctrlrange = np.array(j.range, float)
            a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    apply_profile(spec, profile_of(sc),
                  lambda sp: stiffen_servos(sp, lambda a: float(sc["kp_scale"])),
                  desc.actuators, desc.name)

    if not sc["self_collision"]:
        for g in spec.geoms:
            if g.contype or g.conaffinity:
                g.contype, g.conaffinity = 2, 0
    R, L = float(sc["pen_radius"]), float(sc["pen_length"])
    pen = spec.worldbody.add_body(name="pen", pos=[0, 0, 1.0])
    pen.add_freejoint(name="pen_free")
    pen.add_geom(name="pen", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[R, L / 2 - R, 0],
                 condim=int(sc["condim"]), friction=np.asarray(sc["friction"], float),
                 mass=float(sc["pen_mass"]), rgba=[0.1, 0.2, 0.8, 1],
                 contype=1, conaffinity=3, priority=PEN_PRIORITY)
    add_pen_sites(pen, L)
    add_desk(spec, float(sc["desk_top"]))
    add_keyframe(spec, keyframe)
    return spec


class GraspScene:
    """A compiled writing scene: its model, the controlled actuators, the pen and the
    fingertip bodies whose contact with the pen makes the grip."""

    def __init__(self, m: mujoco.MjModel, controlled, fingertips, axes: str, pen: str = "pen"):
        self.m, self.axes = m, axes
        self.ids = np.array([m.actuator(n).id for n in controlled])
        self.pen_body = m.body(pen).id
        self.pen_geom = m.geom(pen).id
        self.tip_site = m.site("pen_tip").id
        self.finger_bodies = [m.body(b).id for b in fingertips]
        coll = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        weld = m.body_weldid[m.geom_bodyid]   # a fingertip's jointless children count too
        self.finger_geoms = [np.flatnonzero(coll & (weld == b)) for b in self.finger_bodies]
        # geom -> which fingers it belongs to (ngeom x fingers), for touching()
        self._finger_of = np.zeros((m.ngeom, len(self.finger_geoms)), bool)
        for k, g in enumerate(self.finger_geoms):
            self._finger_of[g, k] = True

    def data(self, qpos=None, ctrl=None) -> mujoco.MjData:
        d = mujoco.MjData(self.m)
        if qpos is not None:
            d.qpos[:] = qpos
        if ctrl is not None:
            d.ctrl[:] = ctrl
        mujoco.mj_forward(self.m, d)
        return d

    def tip(self, d) -> np.ndarray:
        return d.site_xpos[self.tip_site].copy()

    def touching(self, d) -> list[bool]:
        """For the thumb and each finger: does one of its geoms touch the pen?"""
        g = d.contact.geom[: d.ncon]          # (ncon, 2), read as arrays: the validation
        other = np.concatenate([g[g[:, 0] == self.pen_geom, 1],   # asks this every 20 ms
                                g[g[:, 1] == self.pen_geom, 0]])
        return self._finger_of[other].any(axis=0).tolist()

    def held(self, d) -> bool:
        return all(self.touching(d))


class Scene(GraspScene):
    """The compiled scene of a described hand, with the ids the tripod fit needs."""

    def __init__(self, desc: HandDescription, scene: dict | None = None, keyframe=None):
        self.desc = desc
        self.sc = {**DEFAULT_SCENE, **desc.scene, **(scene or {})}
        m = build_spec(desc, self.sc, keyframe).compile()
        super().__init__(m, desc.controlled, [desc.thumb, *desc.fingers], desc.axes)
        self.pen_qadr = int(m.jnt_qposadr[m.joint("pen_free").id])
        self.desk_geom = m.geom("desk").id
        coll = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        hand = coll & (m.geom_bodyid != self.pen_body) & (m.geom_bodyid != 0) \
            & (m.geom_bodyid != m.body("desk").id)
        fg = set(np.concatenate(self.finger_geoms).tolist())
        self.other_geoms = [g for g in np.flatnonzero(hand) if g not in fg]
        for b, g in zip([desc.thumb, *desc.fingers], self.finger_geoms):
            if len(g) == 0:
                raise JacctlError(f"hand {desc.name!r}: body {b!r} has no collision geom")

    def default_ctrl(self) -> np.ndarray:
        m = self.m
        ctrl = np.zeros(m.nu)
        for a in range(m.nu):
            if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
                ctrl[a] = m.qpos0[m.jnt_qposadr[m.actuator_trnid[a, 0]]]
        for n, v in self.desc.held.items():
            ctrl[m.actuator(n).id] = v
        return np.clip(ctrl, m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1])

    def pen_qpos(self, center, axis_tip):
        """Free-joint qpos of a pen whose local -z (tip direction) is ``axis_tip``."""
        return pen_free_qpos(center, axis_tip)
