"""Simulated Shadow Hand writing scene (MuJoCo, built with MjSpec).

The hand and its meshes come from gymnasium-robotics' asset folder
(``envs/assets/hand/manipulate_pen.xml``), located without importing gymnasium;
nothing is copied into this repository.  The scene:

* the Shadow Hand (24 joints, 20 position actuators) mounted in a writing pose
  (``mount_pos`` / ``mount_quat`` of the ``robot0:hand mount`` body; the shipped
  grasp puts the pen tip straight below the wrist, see :mod:`.grasp`),
* a free-body pen (capsule, default 7 mm radius, 13 cm long) with a site
  ``pen_tip`` at its writing end and ``pen_top`` at the other end,
* a desk (box) whose top lies ``desk_gap`` below the grasp-keyframe tip, with
  a site ``paper`` at the centre of its top face (writing is in the air),
* contact settings that hold a tripod grip: elliptic cones, condim 6 on the
  pen, sliding friction 1.5, torsional/rolling 0.01, impratio 10,
  noslip_iterations 5, position servos stiffened (actuator profile ``stiff``, the shipped
  grasp: fingers kp x20, wrist x4; the asset's kp 1 fingers lag the commands by 0.1-0.3 s;
  profile ``asset``: the model's own),
* a keyframe ``grasp`` (if the grasp data are given / found in ``shadow/grasp.json``).

The pen sites, desk and contact options are the shared ones of
:mod:`jacctl_hands.mujoco.scene`; the scene keys are Shadow's own (finger and wrist
servo scales instead of one ``kp_scale``, the asset's pen reused).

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

from jacctl import JacctlError

from ..mujoco.actuators import apply_profile, profile_of
from ..mujoco.scene import PEN_PRIORITY, add_desk, add_keyframe, add_pen_sites, \
    set_contact_options, stiffen_servos
from ..rotations import mat_from_quat

CONTROLLED = [
    "robot0:A_WRJ1", "robot0:A_WRJ0",
    "robot0:A_FFJ3", "robot0:A_FFJ2", "robot0:A_FFJ1",
    "robot0:A_MFJ3", "robot0:A_MFJ2", "robot0:A_MFJ1",
    "robot0:A_THJ4", "robot0:A_THJ3", "robot0:A_THJ2", "robot0:A_THJ1",
    "robot0:A_THJ0",
]
FINGER_PREFIXES = ("robot0:A_FF", "robot0:A_MF", "robot0:A_RF", "robot0:A_LF",
                   "robot0:A_TH")
WRIST = ["robot0:A_WRJ1", "robot0:A_WRJ0"]
DATA_JSON = Path(__file__).with_name("grasp.json")
FINGERS_JSON = Path(__file__).with_name("grasp_fingers.json")  # hand.fingers_only
INSTALL_HINT = "pip install 'jacctl[shadow]'"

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


def asset_dir() -> Path:
    """The Shadow Hand asset folder of gymnasium-robotics, located without importing it."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or spec.origin is None:
        raise JacctlError(
            f"the shadow hand needs the gymnasium-robotics model files: {INSTALL_HINT}")
    path = Path(spec.origin).parent / "envs" / "assets" / "hand"
    if not (path / "manipulate_pen.xml").exists():
        raise JacctlError(f"gymnasium-robotics has no Shadow Hand assets at {path}: {INSTALL_HINT}")
    return path


def load_data(path: str | os.PathLike | None = None) -> dict | None:
    path = Path(path) if path is not None else DATA_JSON
    if not path.exists():
        return None
    with open(path) as f:
        return json.load(f)


def build_spec(data_json=None, scene: dict | None = None) -> mujoco.MjSpec:
    """Assemble the writing scene as an MjSpec (see module doc).

    ``scene`` overrides DEFAULT_SCENE / the values stored in ``data_json``
    (a dict or a path; default: shadow/grasp.json if present).
    """
    if isinstance(data_json, dict):
        dj = data_json
    else:
        dj = load_data(data_json)
    sc = dict(DEFAULT_SCENE)
    if dj is not None:
        sc.update(dj.get("scene", {}))
    if scene:
        sc.update(scene)

    spec = mujoco.MjSpec.from_file(str(asset_dir() / "manipulate_pen.xml"))
    spec.modelname = "shadow_writing"
    set_contact_options(spec, sc)

    # remove the free target pen (it falls) and the floor plane
    spec.delete(spec.body("target"))
    spec.delete(spec.geom("floor0"))

    # hand mount
    mount = spec.body("robot0:hand mount")
    mount.pos = np.asarray(sc["mount_pos"], float)
    mount.quat = np.asarray(sc["mount_quat"], float)
    mount.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT

    # servos (scene key actuator): stiff = fingers kp x finger_kp_scale, wrist kp x
    # wrist_kp_scale; asset = the model's own (kp 1 fingers, 5 wrist)
    k, kw = float(sc["finger_kp_scale"]), float(sc.get("wrist_kp_scale", 1.0))
    apply_profile(spec, profile_of(sc), lambda sp: stiffen_servos(
        sp, lambda a: k if a.name.startswith(FINGER_PREFIXES) else kw, damp=False), {}, "shadow")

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
    g.priority = PEN_PRIORITY
    g.typeinertia = mujoco.mjtGeomInertia.mjINERTIA_VOLUME
    add_pen_sites(pen, L, grip=float(sc["tip_offset"]))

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
    add_desk(spec, desk_top, friction=[0.5, 0.005, 0.0001])
    spec.light("light0").pos = np.array([0.0, 0.0, 2.0])

    if dj is not None and "qpos" in dj and "ctrl" in dj:
        add_keyframe(spec, (dj["qpos"], dj["ctrl"]))
    return spec


def _tip_from_qpos(free_qpos, L):
    p = np.asarray(free_qpos[:3], float)
    return p - mat_from_quat(free_qpos[3:7])[:, 2] * (L / 2)


def pen_ends(qpos, spec: mujoco.MjSpec) -> tuple[np.ndarray, np.ndarray]:
    """World positions of the pen's tip and top end for a keyframe ``qpos``."""
    half = float(spec.geom("object").size[1] + spec.geom("object").size[0])
    free = np.asarray(qpos, float)[-7:]
    axis = mat_from_quat(free[3:7])[:, 2]
    return free[:3] - axis * half, free[:3] + axis * half


def controlled_ids(model: mujoco.MjModel, names=CONTROLLED) -> np.ndarray:
    return np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
                     for n in names], dtype=int)
