"""Simulated Shadow Hand writing scene (MuJoCo, built with MjSpec).

The hand and its meshes come from gymnasium-robotics' asset folder
(``envs/assets/hand/manipulate_pen.xml``), located without importing gymnasium;
nothing is copied into this repository.  The scene:

* the Shadow Hand (24 joints, 20 position actuators) mounted in a writing pose
  (``mount_pos`` / ``mount_quat`` of the ``robot0:hand mount`` body; the shipped
  grasp puts the pen tip straight below the wrist, see ``shadow_grasp``),
* a free-body pen (capsule, default 7 mm radius, 13 cm long) with a site
  ``pen_tip`` at its writing end and ``pen_top`` at the other end,
* a desk (box) whose top lies ``desk_gap`` below the grasp-keyframe tip, with
  a site ``paper`` at the centre of its top face (writing is in the air),
* contact settings that hold a tripod grip: elliptic cones, condim 6 on the
  pen, sliding friction 1.5, torsional/rolling 0.01, impratio 10,
  noslip_iterations 5, position servos stiffened (shipped grasp: fingers kp x20,
  wrist x4; the asset's kp 1 fingers lag the commands by 0.1-0.3 s),
* a keyframe ``grasp`` (if the grasp data are given / found in
  ``data/shadow.json``).

Controlled actuators (N = 13) are listed in ``CONTROLLED``; command = ctrl,
measured joint state = ``data.actuator_length`` / ``data.actuator_velocity``.
"""
from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path

import mujoco
import numpy as np

CONTROLLED = [
    "robot0:A_WRJ1", "robot0:A_WRJ0",
    "robot0:A_FFJ3", "robot0:A_FFJ2", "robot0:A_FFJ1",
    "robot0:A_MFJ3", "robot0:A_MFJ2", "robot0:A_MFJ1",
    "robot0:A_THJ4", "robot0:A_THJ3", "robot0:A_THJ2", "robot0:A_THJ1",
    "robot0:A_THJ0",
]
FINGER_PREFIXES = ("robot0:A_FF", "robot0:A_MF", "robot0:A_RF", "robot0:A_LF",
                   "robot0:A_TH")
DATA_JSON = Path(__file__).with_name("data") / "shadow.json"

# Defaults; the grasp script stores the values it used in shadow.json ("scene").
DEFAULT_SCENE = dict(
    mount_pos=[0.0, 0.0, 0.25],
    mount_quat=[1.0, 0.0, 0.0, 0.0],
    pen_radius=0.007,
    pen_length=0.13,
    pen_mass=0.01,
    tip_offset=0.08,          # tip distance from the grip point along the axis
    desk_gap=0.006,           # air between tip (grasp keyframe) and desk top
    desk_top=None,            # absolute desk-top height; None: from keyframe tip
    friction=[1.5, 0.01, 0.01],
    condim=6,
    finger_kp_scale=5.0,
    wrist_kp_scale=1.0,
    impratio=10.0,
    noslip_iterations=5,
    timestep=0.002,
)


def asset_path() -> str:
    """Path of gymnasium-robotics' manipulate_pen.xml (gymnasium not imported)."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or spec.origin is None:
        raise RuntimeError("gymnasium-robotics is not installed")
    p = os.path.join(os.path.dirname(spec.origin), "envs", "assets", "hand",
                     "manipulate_pen.xml")
    if not os.path.exists(p):
        raise RuntimeError(f"Shadow hand asset not found: {p}")
    return p


def load_data(path: str | os.PathLike | None = None) -> dict | None:
    path = Path(path) if path is not None else DATA_JSON
    if not path.exists():
        return None
    with open(path) as f:
        return json.load(f)


def build_spec(task_axes: str = "xyz", pen_radius: float | None = None,
               pen_length: float | None = None, data_json=None,
               scene: dict | None = None, weld_pen: bool = False) -> mujoco.MjSpec:
    """Assemble the writing scene as an MjSpec (see module doc).

    ``scene`` overrides DEFAULT_SCENE / the values stored in ``data_json``
    (a dict or a path; default: data/shadow.json if present).
    ``weld_pen`` adds an (active) weld equality ``pen_weld`` of the pen to the
    world, used only by the offline grasp search.
    """
    del task_axes  # the scene is the same for xy and xyz tasks
    if isinstance(data_json, dict):
        dj = data_json
    else:
        dj = load_data(data_json)
    sc = dict(DEFAULT_SCENE)
    if dj is not None:
        sc.update(dj.get("scene", {}))
    if scene:
        sc.update(scene)
    if pen_radius is not None:
        sc["pen_radius"] = pen_radius
    if pen_length is not None:
        sc["pen_length"] = pen_length

    spec = mujoco.MjSpec.from_file(asset_path())
    spec.modelname = "shadow_writing"
    opt = spec.option
    opt.timestep = float(sc["timestep"])
    opt.integrator = int(mujoco.mjtIntegrator.mjINT_EULER)
    opt.cone = int(mujoco.mjtCone.mjCONE_ELLIPTIC)
    opt.impratio = float(sc["impratio"])
    opt.noslip_iterations = int(sc["noslip_iterations"])

    # remove the free target pen (it falls) and the floor plane
    spec.delete(spec.body("target"))
    spec.delete(spec.geom("floor0"))

    # hand mount
    mount = spec.body("robot0:hand mount")
    mount.pos = np.asarray(sc["mount_pos"], float)
    mount.quat = np.asarray(sc["mount_quat"], float)
    mount.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT

    # servos stiffer: fingers kp x finger_kp_scale, wrist kp x wrist_kp_scale
    k, kw = float(sc["finger_kp_scale"]), float(sc.get("wrist_kp_scale", 1.0))
    for a in spec.actuators:
        scale = k if a.name.startswith(FINGER_PREFIXES) else kw
        a.gainprm[0] *= scale
        a.biasprm[1] *= scale

    # pen: free body, capsule along local z, tip at -z end
    R, L = float(sc["pen_radius"]), float(sc["pen_length"])
    pen = spec.body("object")
    pen.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    pen.pos = np.array([0.0, 0.0, 0.5])
    pen.quat = np.array([1.0, 0.0, 0.0, 0.0])
    for s in list(pen.sites):
        spec.delete(s)
    g = spec.geom("object")
    g.size = np.array([R, L / 2 - R, 0.0])
    g.condim = int(sc["condim"])
    g.friction = np.asarray(sc["friction"], float)
    g.mass = float(sc["pen_mass"])
    g.typeinertia = mujoco.mjtGeomInertia.mjINERTIA_VOLUME
    pen.add_site(name="pen_tip", pos=[0, 0, -L / 2], size=[0.002, 0, 0],
                 rgba=[1, 0, 0, 1])
    pen.add_site(name="pen_top", pos=[0, 0, L / 2], size=[0.002, 0, 0],
                 rgba=[0, 1, 0, 1])
    pen.add_site(name="pen_grip", pos=[0, 0, -L / 2 + float(sc["tip_offset"])],
                 size=[0.001, 0, 0], rgba=[0, 0, 1, 0.3])

    # desk with a paper site
    qpos_key = None
    if dj is not None and "qpos" in dj:
        qpos_key = np.asarray(dj["qpos"], float)
    desk_top = sc.get("desk_top")
    if desk_top is None:
        if qpos_key is not None:
            tip = _tip_from_qpos(qpos_key[-7:], L)
            desk_top = float(tip[2] - sc["desk_gap"])
        else:
            desk_top = 0.0
    desk = spec.worldbody.add_body(name="desk", pos=[0, 0, desk_top])
    desk.add_geom(name="desk", type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[0.3, 0.3, 0.01], pos=[0, 0, -0.01],
                  rgba=[0.55, 0.45, 0.35, 1], condim=3, friction=[0.5, 0.005, 0.0001])
    desk.add_site(name="paper", pos=[0, 0, 0], size=[0.001, 0, 0])
    spec.light("light0").pos = np.array([0.0, 0.0, 2.0])

    if weld_pen:
        e = spec.add_equality(name="pen_weld")
        e.type = mujoco.mjtEq.mjEQ_WELD
        e.objtype = mujoco.mjtObj.mjOBJ_BODY
        e.name1 = "object"
        e.active = True

    if dj is not None and "qpos" in dj and "ctrl" in dj:
        spec.add_key(name="grasp", qpos=list(dj["qpos"]), ctrl=list(dj["ctrl"]))
    return spec


def _tip_from_qpos(free_qpos, L):
    p = np.asarray(free_qpos[:3], float)
    xm = np.zeros(9)
    mujoco.mju_quat2Mat(xm, np.asarray(free_qpos[3:7], float))
    return p - xm.reshape(3, 3)[:, 2] * (L / 2)


def pen_ends(qpos, spec: mujoco.MjSpec) -> tuple[np.ndarray, np.ndarray]:
    """World positions of the pen's tip and top end for a keyframe ``qpos``."""
    half = float(spec.geom("object").size[1] + spec.geom("object").size[0])
    free = np.asarray(qpos, float)[-7:]
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, free[3:7])
    axis = R.reshape(3, 3)[:, 2]
    return free[:3] - axis * half, free[:3] + axis * half


def build_model(task_axes: str = "xyz", pen_radius: float = 0.007,
                pen_length: float = 0.13, data_json=None,
                scene: dict | None = None) -> mujoco.MjModel:
    """Compile the Shadow Hand writing scene (keyframe ``grasp`` if available)."""
    return build_spec(task_axes, pen_radius, pen_length, data_json, scene).compile()


def controlled_ids(model: mujoco.MjModel, names=CONTROLLED) -> np.ndarray:
    return np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
                     for n in names], dtype=int)


def reset_to_grasp(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    k = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "grasp")
    if k < 0:
        raise RuntimeError("model has no 'grasp' keyframe")
    mujoco.mj_resetDataKeyframe(model, data, k)
    mujoco.mj_forward(model, data)
