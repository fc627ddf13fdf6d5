"""Pen grasps for any MuJoCo hand: scene, tripod search, settle, grip poses, validation.

A hand is described by a :class:`HandDescription` (a small TOML file for the ``mjcf``
hand, a constant for ``wuji`` and ``orca-sim``). From it this module

1. builds the writing scene (:func:`build_spec`): the hand's model mounted at a pose,
   stiffened position servos, a free capsule pen with sites ``pen_tip``/``pen_top``,
   a desk with a ``paper`` site, contact settings that hold a tripod grip, and the
   keyframe ``grasp``;
2. finds a tripod on the pen (:func:`tripod_ik`): the thumb pad on one side, the
   other fingers' pads on the other, pads facing the pen axis, the thumb axially
   between the fingers, the pen clear of every other hand geom (least squares);
3. mounts the hand so the pen hangs vertically, tip down above the desk
   (:func:`mount_for`), squeezes (commands = IK angles + K^-1 J_c^T f) while the pen
   is held kinematically, releases it and lets everything settle (:func:`settle`);
4. measures the settled command-space Jacobian (finite differences of the settled
   tip under +-delta commands) and makes six small grasp-preserving grip poses
   q0 + J^T (J J^T)^-1 dx (:func:`command_jacobian`, :func:`grip_poses`);
5. validates in simulation (:func:`validate`): hold with little drift, gravity
   tilted by 30 degrees, the excitation sweep from several seeded starts, small
   pushes on the pen;
6. writes the grasp file (JSON: ``qpos``, ``ctrl``, ``controlled``, ``grip_poses``,
   ``q0``, ``scene``, ``validation``) that :class:`jacctl_hands.mjcf_hand.DescribedHand`
   loads.

Only this offline step uses the model (as a person posing a real hand does once);
the online estimator and controller never do. ``jacctl grasp --hand H --out FILE``
runs it (:data:`grasp_command`).
"""

from __future__ import annotations

import importlib.util
import json
import time
import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import mujoco
import numpy as np
from scipy.optimize import least_squares

from jacctl import JacctlError

# ----------------------------------------------------------------------------
# the description
# ----------------------------------------------------------------------------

#: scene parameters and their defaults; a grasp file's ``scene`` overrides them
DEFAULT_SCENE = dict(
    mount_pos=[0.0, 0.0, 0.0],
    mount_quat=[1.0, 0.0, 0.0, 0.0],
    pen_radius=0.006,
    pen_length=0.13,
    pen_mass=0.01,
    tip_offset=0.08,          # tip distance from the grip point along the pen axis
    desk_gap=0.006,           # air between the keyframe tip and the desk top
    desk_top=0.0,
    friction=[1.5, 0.01, 0.01],
    condim=6,
    kp_scale=10.0,            # position servo stiffness x this (kv x sqrt of it)
    impratio=10.0,
    noslip_iterations=5,
    timestep=0.002,
    self_collision=False,     # hand geoms touch the pen only (not each other, not the desk)
)


@dataclass
class HandDescription:
    """Everything the generic pipeline needs to know about a hand.

    model: MJCF or URDF file; ``pkg:MODULE/relative/path`` names a file inside an
        installed package (located without importing it).
    controlled: actuator names in command order; a name that is a joint without an
        actuator (URDF) gets a position actuator (``kp``).
    joints: names the controlled joints are reported under (default: the actuator names).
    thumb, fingers: fingertip bodies; the fingers' pads oppose the thumb's.
    held: ctrl values of the other actuators (default: their qpos0 clipped to range).
    tip_sites: optional fingertip site per body (default: the body's collision vertex
        farthest from its joint).
    flex_sign: +1 if a positive distal-joint angle flexes the finger (per body, default +1).
    task: "xy" or "xyz". grasp: grasp file (relative paths: to the description file).
    scene: overrides of :data:`DEFAULT_SCENE` used by the search (pen size, kp_scale, ...).
    search: overrides of the search parameters (squeeze, tilt_deg, ik_starts, ...).
    gains: what ``recommended()`` returns (``{"controller.damped-pinv": {...}}``).
    grip_box: largest distance of any command from the grip (rad) the online loop allows
        (:attr:`jacctl.HandInfo.grip_box`); 0 = none.
    """

    name: str
    model: str
    controlled: list
    thumb: str
    fingers: list
    joints: list | None = None
    held: dict = field(default_factory=dict)
    tip_sites: dict = field(default_factory=dict)
    flex_sign: dict = field(default_factory=dict)
    kp: float = 5.0
    task: str = "xyz"
    grasp: str = ""
    scene: dict = field(default_factory=dict)
    search: dict = field(default_factory=dict)
    gains: dict = field(default_factory=dict)
    grip_box: float = 0.0      # largest command distance from the grip (rad); 0 = none
    base: str = ""             # folder relative paths are resolved against

    @classmethod
    def from_toml(cls, path: str | Path) -> HandDescription:
        path = Path(path)
        try:
            d = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise JacctlError(f"hand description {path} does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise JacctlError(f"hand description {path} is not valid TOML: {exc}") from None
        return cls.from_dict(d, base=str(path.parent.resolve()))

    @classmethod
    def from_dict(cls, d: dict, base: str = "") -> HandDescription:
        d = dict(d)
        # TOML-friendly nesting: [pen] radius/length/tip_offset/mass, [mount] pos/quat
        scene = dict(d.pop("scene", {}))
        for k, v in d.pop("pen", {}).items():
            scene[f"pen_{k}" if k in ("radius", "length", "mass") else k] = v
        for k, v in d.pop("mount", {}).items():
            scene[f"mount_{k}"] = v
        d["scene"] = scene
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise JacctlError(f"hand description: unknown keys {unknown}; known: {sorted(known)}")
        missing = [k for k in ("name", "model", "controlled", "thumb", "fingers") if k not in d]
        if missing:
            raise JacctlError(f"hand description: missing keys {missing}")
        if base and not d.get("base"):
            d["base"] = base
        return cls(**d)

    def resolve(self, p: str) -> Path:
        if p.startswith("pkg:"):
            mod, _, rel = p[4:].partition("/")
            spec = importlib.util.find_spec(mod)
            if spec is None or not spec.submodule_search_locations:
                extra = {"aiowuji": "wuji", "orca_sim": "orca"}.get(mod)
                how = f"pip install 'jacctl[{extra}]'" if extra else f"pip install {mod}"
                raise JacctlError(f"hand {self.name!r} needs the package {mod!r} "
                                  f"for its model file {rel}: {how}")
            path = Path(list(spec.submodule_search_locations)[0]) / rel
        else:
            path = Path(p)
            if not path.is_absolute() and self.base:
                path = Path(self.base) / path
        if not path.exists():
            raise JacctlError(f"hand {self.name!r}: file {path} does not exist")
        return path

    def grasp_path(self) -> Path | None:
        if not self.grasp:
            return None
        path = Path(self.grasp)
        return path if path.is_absolute() or not self.base else Path(self.base) / path


# ----------------------------------------------------------------------------
# the scene
# ----------------------------------------------------------------------------
def _quat(M):
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(M, float).flatten())
    return q


def _mat(q):
    M = np.zeros(9)
    mujoco.mju_quat2Mat(M, np.asarray(q, float))
    return M.reshape(3, 3)


def _mulq(a, b):
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out


def _mimic_joints(path: Path) -> list[tuple[str, str, float, float]]:
    """(joint, leader, multiplier, offset) of a URDF's mimic joints (yourdfpy)."""
    import yourdfpy

    urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=False)
    return [(j.name, j.mimic.joint, float(j.mimic.multiplier or 1.0), float(j.mimic.offset or 0.0))
            for j in urdf.robot.joints if j.mimic is not None]


def build_spec(desc: HandDescription, scene: dict | None = None,
               keyframe: tuple | None = None) -> mujoco.MjSpec:
    """The writing scene of ``desc`` (see the module doc); ``keyframe`` = (qpos, ctrl)."""
    sc = dict(DEFAULT_SCENE)
    sc.update(desc.scene)
    sc.update(scene or {})
    path = desc.resolve(desc.model)
    spec = mujoco.MjSpec.from_file(str(path))
    spec.modelname = f"{desc.name}_writing"
    if path.suffix.lower() == ".urdf":
        for name, leader, mult, off in _mimic_joints(path):
            e = spec.add_equality(name=f"mimic_{name}", type=mujoco.mjtEq.mjEQ_JOINT,
                                  name1=name, name2=leader)
            e.data[:5] = [off, mult, 0, 0, 0]
    # root bodies as compiled (any orientation spec), then the mount on top
    raw = spec.compile()
    roots = list(spec.worldbody.bodies)
    Rm, pm = _mat(sc["mount_quat"]), np.asarray(sc["mount_pos"], float)
    for b in roots:
        i = raw.body(b.name).id
        b.pos = pm + Rm @ raw.body_pos[i]
        b.quat = _mulq(sc["mount_quat"], raw.body_quat[i])
        b.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    for g in list(spec.worldbody.geoms):       # floors and the like
        spec.delete(g)

    opt = spec.option
    opt.timestep = float(sc["timestep"])
    opt.integrator = int(mujoco.mjtIntegrator.mjINT_EULER)
    opt.cone = int(mujoco.mjtCone.mjCONE_ELLIPTIC)
    opt.impratio = float(sc["impratio"])
    opt.noslip_iterations = int(sc["noslip_iterations"])
    opt.gravity = np.array([0.0, 0.0, -9.81])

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
    k = float(sc["kp_scale"])
    for a in spec.actuators:
        if int(a.biastype) == int(mujoco.mjtBias.mjBIAS_AFFINE) and a.gainprm[0] > 0:
            a.gainprm[0] *= k
            a.biasprm[1] *= k
            a.biasprm[2] *= np.sqrt(k)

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
                 contype=1, conaffinity=3)
    pen.add_site(name="pen_tip", pos=[0, 0, -L / 2], size=[0.002, 0, 0], rgba=[1, 0, 0, 1])
    pen.add_site(name="pen_top", pos=[0, 0, L / 2], size=[0.002, 0, 0], rgba=[0, 1, 0, 1])
    desk = spec.worldbody.add_body(name="desk", pos=[0, 0, float(sc["desk_top"])])
    desk.add_geom(name="desk", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.3, 0.01],
                  pos=[0, 0, -0.01], rgba=[0.55, 0.45, 0.35, 1], condim=3)
    desk.add_site(name="paper", pos=[0, 0, 0], size=[0.001, 0, 0])
    if keyframe is not None:
        spec.add_key(name="grasp", qpos=list(keyframe[0]), ctrl=list(keyframe[1]))
    return spec


# ----------------------------------------------------------------------------
# model helpers
# ----------------------------------------------------------------------------
class Scene:
    """A compiled scene with the ids the pipeline needs."""

    def __init__(self, desc: HandDescription, scene: dict | None = None, keyframe=None):
        self.desc = desc
        self.sc = {**DEFAULT_SCENE, **desc.scene, **(scene or {})}
        self.m = build_spec(desc, self.sc, keyframe).compile()
        m = self.m
        self.ids = np.array([m.actuator(n).id for n in desc.controlled])
        self.pen_body = m.body("pen").id
        self.pen_geom = m.geom("pen").id
        self.pen_qadr = int(m.jnt_qposadr[m.joint("pen_free").id])
        self.tip_site = m.site("pen_tip").id
        self.desk_geom = m.geom("desk").id
        self.finger_bodies = [m.body(b).id for b in [desc.thumb, *desc.fingers]]
        coll = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        weld = m.body_weldid[m.geom_bodyid]   # a fingertip's jointless children count too
        self.finger_geoms = [np.flatnonzero(coll & (weld == b)) for b in self.finger_bodies]
        hand = coll & (m.geom_bodyid != self.pen_body) & (m.geom_bodyid != 0) \
            & (m.geom_bodyid != m.body("desk").id)
        fg = set(np.concatenate(self.finger_geoms).tolist())
        self.other_geoms = [g for g in np.flatnonzero(hand) if g not in fg]
        for b, g in zip([desc.thumb, *desc.fingers], self.finger_geoms):
            if len(g) == 0:
                raise JacctlError(f"hand {desc.name!r}: body {b!r} has no collision geom")

    def data(self, qpos=None, ctrl=None) -> mujoco.MjData:
        d = mujoco.MjData(self.m)
        if qpos is not None:
            d.qpos[:] = qpos
        if ctrl is not None:
            d.ctrl[:] = ctrl
        mujoco.mj_forward(self.m, d)
        return d

    def default_ctrl(self) -> np.ndarray:
        m = self.m
        ctrl = np.zeros(m.nu)
        for a in range(m.nu):
            if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
                ctrl[a] = m.qpos0[m.jnt_qposadr[m.actuator_trnid[a, 0]]]
        for n, v in self.desc.held.items():
            ctrl[m.actuator(n).id] = v
        return np.clip(ctrl, m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1])

    def tip(self, d) -> np.ndarray:
        return d.site_xpos[self.tip_site].copy()

    def touching(self, d) -> list[bool]:
        """For the thumb and each finger: does one of its geoms touch the pen?"""
        touch = set()
        for c in d.contact[: d.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 == self.pen_geom:
                touch.add(g2)
            elif g2 == self.pen_geom:
                touch.add(g1)
        return [bool(touch.intersection(g.tolist())) for g in self.finger_geoms]

    def held(self, d) -> bool:
        return all(self.touching(d))

    def pen_qpos(self, center, axis_tip):
        """Free-joint qpos of a pen whose local -z (tip direction) is ``axis_tip``."""
        z = -np.asarray(axis_tip, float) / np.linalg.norm(axis_tip)
        x = np.cross([0.0, 1.0, 0.0], z)
        if np.linalg.norm(x) < 1e-6:
            x = np.cross([1.0, 0.0, 0.0], z)
        x /= np.linalg.norm(x)
        return np.concatenate([center, _quat(np.stack([x, np.cross(z, x), z], 1))])


def _joint_chain(m, body, allowed):
    """Hinge/slide joints of the ancestors of ``body`` whose dofs are in ``allowed``."""
    out = []
    b = body
    while b > 0:
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            if j in allowed:
                out.append(j)
        b = m.body_parentid[b]
    return out[::-1]


def _geom_points(m, d, g):
    """Points of a geom in the world frame: mesh vertices, or a box around a primitive."""
    R, p = d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g]
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
        mid = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[mid]: m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    else:
        s = m.geom_rbound[g]
        v = np.array([[x, y, z] for x in (-s, s) for y in (-s, s) for z in (-s, s)])
    return v @ R.T + p


@dataclass
class Pad:
    body: int
    point: np.ndarray    # body frame, on the pad surface
    normal: np.ndarray   # body frame, outward from the pad


def find_pads(S: Scene, frac: float = 0.6) -> list[Pad]:
    """The pad of each fingertip body: a surface point ``frac`` of the way from the
    distal joint to the tip, on the side the distal joint flexes toward."""
    m, desc = S.m, S.desc
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    pads = []
    for name, b, geoms in zip([desc.thumb, *desc.fingers], S.finger_bodies, S.finger_geoms):
        j = m.body_jntadr[b]
        if m.body_jntnum[b] < 1:
            raise JacctlError(f"hand {desc.name!r}: fingertip body {name!r} has no joint")
        anchor, axis = m.jnt_pos[j].copy(), m.jnt_axis[j].copy()
        Rb, pb = d.xmat[b].reshape(3, 3), d.xpos[b]
        if name in desc.tip_sites:
            tip = Rb.T @ (d.site(desc.tip_sites[name]).xpos - pb)
        else:
            pts = (np.concatenate([_geom_points(m, d, g) for g in geoms]) - pb) @ Rb
            tip = pts[np.argmax(np.linalg.norm(pts - anchor, axis=1))]
        c = anchor + frac * (tip - anchor)
        n = float(desc.flex_sign.get(name, 1.0)) * np.cross(axis, c - anchor)
        n /= np.linalg.norm(n)
        # ray from outside toward the centre line, onto this body's collision geoms
        start = pb + Rb @ (c + 0.05 * n)
        vec = -(Rb @ n)
        best = None
        for g in geoms:
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                dist = mujoco.mj_rayMesh(m, d, g, start, vec)
            else:
                dist = mujoco.mju_rayGeom(d.geom_xpos[g], d.geom_xmat[g], m.geom_size[g],
                                          start, vec, m.geom_type[g])
            if dist >= 0 and (best is None or dist < best):
                best = dist
        if best is None:
            raise JacctlError(f"hand {desc.name!r}: no pad surface found on {name!r}")
        point = c + (0.05 - best) * n
        pads.append(Pad(b, point, n))
    return pads


# ----------------------------------------------------------------------------
# 1. tripod IK (hand at its model pose, mount at identity)
# ----------------------------------------------------------------------------
def tripod_ik(desc: HandDescription, scene: dict | None = None, seed: int = 0,
              n_starts: int = 6, clearance: float = 0.002, margin: float = 0.1,
              finger_gap: float = 0.018):
    """Joint angles, grip point and pen axis of a tripod (see the module doc)."""
    sc = dict(scene or {}, mount_pos=[0, 0, 0], mount_quat=[1, 0, 0, 0])
    S = Scene(desc, sc)
    m = S.m
    d = mujoco.MjData(m)
    pads = find_pads(S)
    jid = [int(m.actuator_trnid[a, 0]) for a in S.ids]
    allowed = set(jid)
    chains = [_joint_chain(m, p.body, allowed) for p in pads]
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
        for i in range(1, len(s)):                          # fingers side by side on the axis
            r.append([300 * max(0.0, abs(s[i] - s[0]) - finger_gap)])
            for k in range(i + 1, len(s)):
                r.append([300 * max(0.0, finger_gap - abs(s[i] - s[k]))])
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
        if best is None or sol.cost < best.cost:
            best = sol
    q, c, u = unpack(best.x)
    setq(q, c, u)
    # the tip end: the one pointing away from the hand's root (the wrist above the paper)
    tip_dir = u if (c - root_pos) @ u >= 0 else -u
    qpos = d.qpos.copy()
    return dict(qpos=qpos, joints=joints, grip=c, tip_dir=tip_dir, cost=float(best.cost),
                fun=best.fun,
                root=root_pos, finger_dir=fingers_pos - root_pos)


# ----------------------------------------------------------------------------
# 2. mount, 3. settle
# ----------------------------------------------------------------------------
def _rot_y(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def mount_for(ik: dict, tip_offset: float, tip_gap: float, tilt_deg: float = 0.0):
    """Mount rotation/position: pen tip straight down (tilted by ``tilt_deg`` about y),
    the hand's finger direction along +x, the tip ``tip_gap`` above the desk origin."""
    t = ik["tip_dir"] / np.linalg.norm(ik["tip_dir"])
    f = ik["finger_dir"] - (ik["finger_dir"] @ t) * t
    f /= np.linalg.norm(f)
    A = np.stack([t, f, np.cross(t, f)], 1)
    B = np.stack([[0, 0, -1.0], [1.0, 0, 0], np.cross([0, 0, -1.0], [1.0, 0, 0])], 1)
    Rm = _rot_y(tilt_deg) @ B @ A.T
    tip0 = ik["grip"] + t * tip_offset
    pos = np.array([0, 0, tip_gap]) - Rm @ tip0
    return pos, _quat(Rm)


def _transform_qpos(S: Scene, qpos_hand, ik, pos, quat, tip_offset):
    """Hand joints from the IK; the pen placed in the mounted frame."""
    L = float(S.sc["pen_length"])
    Rm = _mat(quat)
    qpos = np.asarray(qpos_hand, float).copy()
    t = Rm @ ik["tip_dir"]
    grip = pos + Rm @ ik["grip"]
    center = grip + t * (tip_offset - L / 2)
    qpos[S.pen_qadr:S.pen_qadr + 7] = S.pen_qpos(center, t)
    return qpos


def settle(S: Scene, qpos, ctrl_base, squeeze: float, hold_s=1.0, settle_s=3.0):
    """Squeeze the kinematically held pen, release it, let it settle. -> (data, ctrl)."""
    m = S.m
    d = S.data(qpos, ctrl_base)
    pads = find_pads(S)
    pen_q = d.qpos[S.pen_qadr:S.pen_qadr + 7].copy()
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
    qa = S.pen_qadr
    va = m.jnt_dofadr[m.joint("pen_free").id]
    for _ in range(int(hold_s / m.opt.timestep)):
        mujoco.mj_step(m, d)
        d.qpos[qa:qa + 7] = pen_q
        d.qvel[va:va + 6] = 0
    mujoco.mj_step(m, d, nstep=int(settle_s / m.opt.timestep))
    return d, ctrl


# ----------------------------------------------------------------------------
# 4. command-space Jacobian and grip poses
# ----------------------------------------------------------------------------
def command_jacobian(S: Scene, qpos, ctrl, delta=0.01, settle_s=0.5):
    """3 x N finite-difference map from controlled command to the settled tip (m/rad)."""
    J = np.zeros((3, len(S.ids)))
    for k, a in enumerate(S.ids):
        tips = []
        for sgn in (1.0, -1.0):
            d = S.data(qpos, ctrl)
            d.ctrl[a] += sgn * delta
            mujoco.mj_step(S.m, d, nstep=int(settle_s / S.m.opt.timestep))
            tips.append(S.tip(d))
        J[:, k] = (tips[0] - tips[1]) / (2 * delta)
    return J


#: tip displacement directions of the six poses; consecutive poses differ so the
#: sweep's velocities span all three axes
POSE_DIRECTIONS = np.array([[1, 0, 1], [0, 1, -1], [-1, 0, 1], [0, -1, -1], [1, 1, 0],
                            [-1, -1, 0]], float) / np.sqrt(2)


def grip_poses(J, q0, amplitude=0.003, weights=None, axes="xyz", max_dq=0.05):
    """q0 + W J^T (J W J^T)^-1 dx for each of :data:`POSE_DIRECTIONS` (on ``axes``),
    each scaled down so no joint moves more than ``max_dq`` (rad) from q0."""
    rows = ["xyz".index(a) for a in axes]
    Jt = J[rows]
    W = np.diag(weights if weights is not None else np.ones(J.shape[1]))
    Jw = W @ Jt.T @ np.linalg.inv(Jt @ W @ Jt.T)
    out = []
    for dx in POSE_DIRECTIONS:
        dq = Jw @ (amplitude * dx[rows])
        out.append(q0 + dq * min(1.0, max_dq / (np.abs(dq).max() + 1e-12)))
    return np.array(out)


# ----------------------------------------------------------------------------
# 5. validation
# ----------------------------------------------------------------------------
def _hold(S, d, seconds, check_every=0.1):
    tip0 = S.tip(d)
    ok = True
    n = max(1, int(check_every / S.m.opt.timestep))
    for _ in range(int(seconds / check_every)):
        mujoco.mj_step(S.m, d, nstep=n)
        ok &= S.held(d)
    return 1e3 * float(np.linalg.norm(S.tip(d) - tip0)), bool(ok)


def validate(S: Scene, dj: dict, seeds=(0, 1, 2), start_noise=0.002, quick=False,
             circle_s: float = 60.0) -> dict:
    """Hold, tilted gravity, the sweep from seeded starts, pushes. Returns a report with
    ``passed`` and the measured numbers (mm, counts)."""
    from jacctl.excitation import CatmullRomSweep

    m = S.m
    qpos, ctrl = np.asarray(dj["qpos"], float), np.asarray(dj["ctrl"], float)
    q0 = ctrl[S.ids].copy()
    poses = np.asarray(dj["grip_poses"], float)
    lo, hi = m.actuator_ctrlrange[S.ids].T
    rep: dict = {}
    drift, ok = _hold(S, S.data(qpos, ctrl), 3.0 if quick else 10.0)
    rep["hold"] = dict(drift_mm=round(drift, 3), held=ok)
    fails = [] if ok and drift < 1.0 else ["hold"]
    if not quick:
        g0 = m.opt.gravity.copy()
        tilts = []
        for az in (0, 90, 180, 270):
            a, b = np.radians(30), np.radians(az)
            m.opt.gravity[:] = 9.81 * np.array([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b),
                                                -np.cos(a)])
            dr, okt = _hold(S, S.data(qpos, ctrl), 3.0)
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
        axes = ["xyz".index(a) for a in S.desc.task]      # where the tip comes back to
        end = 1e3 * float(np.linalg.norm((S.tip(d) - tip0)[axes]))
        okw = S.held(d) and end < 1.0 and lost < 45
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


def circle_test(S: Scene, dj: dict, radius=0.005, omega=0.2, duration=60.0, gain=0.3) -> dict:
    """Trace a circle on the task axes with the settled command Jacobian and the true tip
    (model-based, offline): does the grasp survive the finger motion writing needs?"""
    m = S.m
    qpos, ctrl = np.asarray(dj["qpos"], float), np.asarray(dj["ctrl"], float)
    J = np.asarray(dj["command_jacobian_mm_per_rad"], float) / 1e3
    axes = ["xyz".index(a) for a in S.desc.task]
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


# ----------------------------------------------------------------------------
# the pipeline
# ----------------------------------------------------------------------------
SEARCH = dict(squeeze=(1.0, 2.0, 0.5), tilt_deg=0.0, tip_gap=0.006, ik_starts=6, ik_seeds=(0, 1),
              amplitude=0.003, delta=0.01, max_dq=0.05, yaw_deg=0.0)


def yaw_grasp(desc: HandDescription, dj: dict, yaw_deg: float) -> dict:
    """The same settled grasp turned by ``yaw_deg`` about the vertical through the origin.

    Gravity is vertical, so the grasp is unchanged; only the direction the task's path
    runs relative to the hand changes (orca-sim writes only when its circle runs along
    the fingers' easy directions). Mount, pen pose and the stored Jacobian turn together.
    """
    if not yaw_deg:
        return dj
    dj = json.loads(json.dumps(dj))
    a = np.radians(yaw_deg)
    qz = np.array([np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)])
    Rz = _mat(qz)
    sc = dj["scene"]
    sc["mount_pos"] = (Rz @ np.asarray(sc["mount_pos"], float)).tolist()
    sc["mount_quat"] = _mulq(qz, sc["mount_quat"]).tolist()
    q, i = np.asarray(dj["qpos"], float), Scene(desc, sc).pen_qadr
    q[i:i + 3] = Rz @ q[i:i + 3]
    q[i + 3:i + 7] = _mulq(qz, q[i + 3:i + 7])
    dj["qpos"] = q.tolist()
    dj["command_jacobian_mm_per_rad"] = (Rz @ np.asarray(dj["command_jacobian_mm_per_rad"])
                                         ).round(3).tolist()
    sc["yaw_deg"] = float(yaw_deg)
    return dj


def make_grasp(desc: HandDescription, log=print, **search) -> dict:
    """Search, settle, grip poses, validate: the grasp file's content (best candidate)."""
    p = {**SEARCH, **desc.search, **search}
    t0 = time.time()
    S0 = Scene(desc)
    tip_offset = float(S0.sc["tip_offset"])
    best = None
    for ik_seed in p["ik_seeds"]:
        ik = tripod_ik(desc, seed=ik_seed, n_starts=int(p["ik_starts"]))
        log(f"  tripod (seed {ik_seed}): residual {ik['cost']:.3g}")
        pos, quat = mount_for(ik, tip_offset, float(p["tip_gap"]), float(p["tilt_deg"]))
        sc = dict(mount_pos=pos.tolist(), mount_quat=quat.tolist())
        S = Scene(desc, sc)
        qpos = _transform_qpos(S, ik["qpos"], ik, pos, quat, tip_offset)
        base = S.default_ctrl()
        for a in S.ids:
            base[a] = qpos[S.m.jnt_qposadr[S.m.actuator_trnid[a, 0]]]
        for squeeze in p["squeeze"]:
            d, ctrl = settle(S, qpos, base, float(squeeze))
            if not S.held(d):
                log(f"    squeeze {squeeze} N: pen not held after settling")
                continue
            J = command_jacobian(S, d.qpos.copy(), ctrl, float(p["delta"]))
            axes = desc.task
            rows = ["xyz".index(a) for a in axes]
            sv = np.linalg.svd(J[rows], compute_uv=False)
            poses = grip_poses(J, ctrl[S.ids], float(p["amplitude"]), axes=axes,
                               max_dq=float(p["max_dq"]))
            dj = dict(qpos=d.qpos.tolist(), ctrl=ctrl.tolist(), controlled=list(desc.controlled),
                      grip_poses=poses.tolist(), q0=ctrl[S.ids].tolist(),
                      command_jacobian_mm_per_rad=(1e3 * J).round(3).tolist(),
                      sweep=dict(duration_s=15.0, settle_s=3.0, spline="catmull-rom uniform",
                                 points="q0, pose1..pose6, q0"),
                      scene=dict(S.sc, desk_top=0.0, squeeze_N=float(squeeze)))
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
        if best is not None and best[1]["validation"]["passed"]:
            break
    if best is None:
        raise JacctlError(f"hand {desc.name!r}: no grasp held the pen after settling")
    out = yaw_grasp(desc, best[1], float(p["yaw_deg"]))
    out["search_wall_s"] = round(time.time() - t0, 1)
    return out


def revalidate(desc: HandDescription, path: str | Path, quick: bool = True) -> dict:
    """Re-run the validation of a grasp file (``quick``: hold + one sweep)."""
    dj = json.loads(Path(path).read_text())
    S = Scene(desc, dj.get("scene", {}))
    return validate(S, dj, quick=quick)


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(type(o))


def write_grasp(dj: dict, path: str | Path) -> None:
    Path(path).write_text(json.dumps(dj, indent=1, default=_json_default))


# ----------------------------------------------------------------------------
# jacctl grasp
# ----------------------------------------------------------------------------
def _make_command():
    import click

    @click.command("grasp")
    @click.option("--hand", required=True,
                  help="a MuJoCo hand plugin (wuji, orca-sim, mjcf, shadow, ...)")
    @click.option("--out", required=True, type=click.Path(dir_okay=False),
                  help="grasp file to write")
    @click.option("--set", "sets", multiple=True, metavar="hand.FIELD=VALUE",
                  help="hand config, e.g. --set hand.description=myhand.toml")
    @click.option("--squeeze", type=float, multiple=True, help="squeeze forces to try (N)")
    @click.option("--tilt", type=float, help="pen tilt from vertical in the writing pose (deg)")
    def grasp_command(hand, out, sets, squeeze, tilt):
        """Find, validate and write a pen grasp for a MuJoCo hand (model-based, offline)."""
        from jacctl import PluginManager
        from jacctl.config import build, parse_set

        pm = PluginManager()
        plugin = pm.get("hand", hand)
        values = parse_set(sets).get("hand", {})
        cfg = build(plugin.factory.Config, values, "hand")
        if hand == "shadow" or plugin.factory.__module__.endswith(".shadow"):
            from . import shadow_grasp
            from .shadow_scene import build_model

            click.echo("shadow: running its own pipeline (jacctl_hands.shadow_grasp)", err=True)
            dj = shadow_grasp.make(*(squeeze[:1] or ()))
            dj["validation"] = shadow_grasp.validate(build_model(data_json=dj), dj)
            write_grasp(dj, out)
            click.echo(json.dumps(dj["validation"], indent=1))
            return
        describe = getattr(plugin.factory, "description_for", None)
        if describe is None:
            raise JacctlError(f"hand {hand!r} is not a described MuJoCo hand; "
                              "jacctl grasp works for wuji, orca-sim, mjcf and shadow")
        desc = describe(cfg)
        search = {}
        if squeeze:
            search["squeeze"] = tuple(squeeze)
        if tilt is not None:
            search["tilt_deg"] = tilt
        click.echo(f"jacctl grasp: hand={hand} ({desc.name}), {len(desc.controlled)} joints",
                   err=True)
        dj = make_grasp(desc, log=lambda s: click.echo(s, err=True), **search)
        write_grasp(dj, out)
        rep = dj["validation"]
        click.echo(json.dumps(rep, indent=1))
        click.echo(f"{'passed' if rep['passed'] else 'FAILED: ' + ', '.join(rep['failed'])}; "
                   f"wrote {out} (use it with --set hand.grasp={out})", err=True)
        if not rep["passed"]:
            raise SystemExit(1)

    return grasp_command


grasp_command = _make_command()


def description_asdict(desc: HandDescription) -> dict:
    return asdict(desc)
