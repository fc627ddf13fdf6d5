"""ArUco markers and a desk webcam for MuJoCo writing scenes (the ``aruco`` sensor's world).

:func:`add_markers` adds to a scene spec

* a **desk board**: three ArUco markers lying on the desk top that define the
  paper frame (marker ``desk_ids[0]`` at the origin, ``desk_ids[1]`` along +x,
  ``desk_ids[2]`` along +y; each is a thin textured box with a white margin),
* a **pen marker**: a thin textured plate on a short stem at the pen's top end
  (where fingers do not hide it), rigidly part of the pen body,
* a **camera** placed like a desk webcam, looking down at the work area,

and records the geometry the sensor needs in the model itself, as the custom text
``aruco_markers`` (JSON, see :func:`geometry`): dictionary, marker ids and sizes,
desk marker corners in the paper frame (= the world frame in simulation),
the pen-marker-to-tip offset (marker frame), the camera name and render size.

Where they go in a hand's writing scene is chosen from the scene itself: the scene
builders call :func:`add_scene_markers` (:mod:`.scene`), which poses the scene over the
grip and excitation (:mod:`.poses`) and picks the pen-marker mount, the camera and the
board (:mod:`.view`; docs/perception.md, "Simulated scenes").

Textures are generated from ``cv2.aruco`` dictionary images at build time and
passed to MuJoCo as raw pixel data (no image files). Marker frame convention
(OpenCV's): origin at the centre of the printed face, x to the right of the
printed image, y up the image, z out of the face; corners TL, TR, BR, BL are
``(-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2)``.
"""

from __future__ import annotations

import json

import mujoco
import numpy as np

from ..rotations import mat_from_quat, quat_from_xyaxes

GEOMETRY_TEXT = "aruco_markers"
DICTIONARY = "DICT_4X4_50"
DESK_IDS = (0, 1, 2)
PEN_ID = 10
#: white margin around each printed marker, as a fraction of the marker side
MARGIN = 0.25
TEX_CELL_PX = 32  # texture pixels per marker cell
BRIGHTNESS = 0.6  # material colour the texture is multiplied by


def marker_image(marker_id: int, dictionary: str = DICTIONARY, cell_px: int = TEX_CELL_PX,
                 margin: float = MARGIN) -> np.ndarray:
    """Grey image (uint8) of one marker with its white margin, rows top first."""
    import cv2

    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    cells = d.markerSize + 2
    img = cv2.aruco.generateImageMarker(d, int(marker_id), cells * cell_px, borderBits=1)
    pad = int(round(margin * cells * cell_px))
    return cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)


def look_at(pos, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Quaternion of a MuJoCo camera at ``pos`` looking at ``target`` (camera -z forward)."""
    pos, target = np.asarray(pos, float), np.asarray(target, float)
    back = pos - target
    back /= np.linalg.norm(back)
    x = np.cross(np.asarray(up, float), back)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    return quat_from_xyaxes(x, np.cross(back, x / np.linalg.norm(x)))


def _add_texture_material(spec: mujoco.MjSpec, name: str, img: np.ndarray) -> str:
    tex = spec.add_texture()
    tex.name = f"{name}_tex"
    tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    h, w = img.shape
    tex.width, tex.height, tex.nchannel = w, h, 3
    # rows top first: on the box's +z face the image's right is +x and its up is +y
    tex.data = np.repeat(np.ascontiguousarray(img)[..., None], 3, axis=2).tobytes()
    mat = spec.add_material()
    mat.name = f"{name}_mat"
    mat.textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = tex.name
    mat.texrepeat = np.array([1.0, 1.0])
    mat.texuniform = False
    # grey, not white: a saturated white margin biases the edges towards the black border
    mat.rgba = np.array([BRIGHTNESS, BRIGHTNESS, BRIGHTNESS, 1.0])
    mat.specular = 0.0
    mat.shininess = 0.0
    mat.reflectance = 0.0
    return mat.name


def pen_marker_default(body, tip_local, stem: float = 0.01, thickness: float = 0.001):
    """The pen marker's printed-face centre and orientation in the pen body frame: a plate
    ``stem`` m beyond the pen's top end (the body's +z end of its first capsule/cylinder
    geom, opposite the tip), facing along the pen axis."""
    top = None
    for g in body.geoms:
        if int(g.type) in (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)):
            half_len = float(g.size[1]) + (float(g.size[0])
                                           if int(g.type) == int(mujoco.mjtGeom.mjGEOM_CAPSULE)
                                           else 0.0)
            top = np.asarray(g.pos, float) + np.array([0, 0, half_len])
            break
    if top is None:
        top = -np.asarray(tip_local, float)
    return top + np.array([0.0, 0.0, stem + thickness]), np.array([1.0, 0.0, 0.0, 0.0])


def add_markers(
    spec: mujoco.MjSpec,
    pen_body: str,
    *,
    tip_site: str = "pen_tip",
    dictionary: str = DICTIONARY,
    desk_ids: tuple[int, int, int] = DESK_IDS,
    pen_id: int = PEN_ID,
    desk_origin=(0.0, 0.0, 0.0),
    desk_marker_size: float = 0.04,
    desk_spacing: float = 0.12,
    desk_yaw: float = 0.0,
    pen_marker_size: float = 0.03,
    pen_marker_pos=None,
    pen_marker_quat=None,
    stem: float = 0.01,
    pen_normal=None,
    camera_name: str = "desk_cam",
    camera_pos=(0.0, -0.25, 0.32),
    camera_target=(0.0, 0.0, 0.05),
    fovy: float = 45.0,
    width: int = 1280,
    height: int = 720,
    thickness: float = 0.001,
    mass: float = 0.0,
    view: dict | None = None,
    geomgroup=None,
    group: int = 1,
) -> dict:
    """Add the desk board, the pen marker and a desk camera to ``spec``; return the geometry.

    pen_body: name of the pen's body; ``tip_site`` a site on it at the writing tip.
    desk_origin: world point on the desk top where the origin marker's centre lies; the
        other two sit ``desk_spacing`` m away along the board's x and y (rotated
        ``desk_yaw`` rad about world z). The paper frame the sensor reports in is the
        *world* frame, whatever the board's placement: the recorded corners are world points.
    pen_marker_pos, pen_marker_quat: the printed face's centre and orientation in the pen
        body frame. Default: a plate ``stem`` m beyond the pen's top end (the body's +z end
        of its first capsule/cylinder geom, opposite the tip), facing along the pen axis.
    pen_normal: the pen marker's expected normal in the paper (world) frame, e.g. its
        normal in the grasp keyframe; the sensor's IPPE prior before it has a pose.
        Default: the paper normal (+z), right while the marker faces up within ~25 deg.
    camera_pos, camera_target: world position of the webcam and the point it looks at;
        ``fovy`` (deg) and ``width`` x ``height`` the render the sensor should ask for
        (the offscreen buffer is enlarged to fit).
    mass: mass of each pen-marker geom (kg). Default 0: visual only (no contacts either),
        the pen's dynamics are those of the scene without markers. (The Shadow scene keeps
        the 0.5 g it was tuned with.)
    view: how the view was chosen (:func:`choose_view`), recorded in the geometry.
    geomgroup: the geom groups the camera renders (:func:`camera_groups`); None: MuJoCo's
        default (0-2). ``group``: the marker geoms' group (one the camera renders).
    """
    import cv2  # noqa: F401  (fail early if OpenCV is missing)

    body = spec.body(pen_body)
    if body is None:
        raise ValueError(f"the scene has no body {pen_body!r}")
    site = spec.site(tip_site)
    if site is None:
        raise ValueError(f"the scene has no site {tip_site!r}")
    tip_local = np.asarray(site.pos, float)

    # --- desk board -------------------------------------------------------------------
    c, s = np.cos(desk_yaw), np.sin(desk_yaw)
    ex, ey = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
    origin = np.asarray(desk_origin, float)
    board_quat = quat_from_xyaxes(ex, ey)
    desk = []
    for k, (mid, off) in enumerate(zip(desk_ids, [(0, 0), (1, 0), (0, 1)])):
        centre = origin + desk_spacing * (off[0] * ex + off[1] * ey)
        name = f"aruco_desk{k}"
        mat = _add_texture_material(spec, name, marker_image(mid, dictionary))
        half = desk_marker_size * (1 + 2 * MARGIN) / 2
        spec.worldbody.add_geom(
            name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[half, half, thickness / 2],
            pos=centre + [0, 0, thickness / 2], quat=board_quat, material=mat,
            contype=0, conaffinity=0, group=group, mass=0.0,
        )
        face = centre + [0, 0, thickness]
        h = desk_marker_size / 2
        signs = [(-1, 1), (1, 1), (1, -1), (-1, -1)]
        corners = [face + h * (sx * ex + sy * ey) for sx, sy in signs]
        desk.append({"id": int(mid), "size": desk_marker_size,
                     "corners": np.array(corners).round(9).tolist()})

    # --- pen marker -------------------------------------------------------------------
    if pen_marker_pos is None or pen_marker_quat is None:
        pos, quat = pen_marker_default(body, tip_local, stem, thickness)
        pen_marker_pos = pos if pen_marker_pos is None else pen_marker_pos
        pen_marker_quat = quat if pen_marker_quat is None else pen_marker_quat
    pm_pos = np.asarray(pen_marker_pos, float)
    pm_quat = np.asarray(pen_marker_quat, float)
    Rm = mat_from_quat(pm_quat)
    mat = _add_texture_material(spec, "aruco_pen", marker_image(pen_id, dictionary))
    half = pen_marker_size * (1 + 2 * MARGIN) / 2
    body.add_geom(
        name="aruco_pen", type=mujoco.mjtGeom.mjGEOM_BOX, size=[half, half, thickness / 2],
        pos=pm_pos - Rm[:, 2] * thickness / 2, quat=pm_quat, material=mat,
        contype=0, conaffinity=0, group=group, mass=float(mass),
    )
    if stem > 0:
        body.add_geom(
            name="aruco_pen_stem", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[0.002, stem / 2, 0], pos=pm_pos - Rm[:, 2] * (thickness + stem / 2),
            quat=pm_quat, rgba=[0.2, 0.2, 0.2, 1], contype=0, conaffinity=0, group=group,
            mass=float(mass),
        )
    tip_offset = Rm.T @ (tip_local - pm_pos)  # tip in the marker frame

    # --- camera -----------------------------------------------------------------------
    cam = spec.worldbody.add_camera(name=camera_name, pos=list(map(float, camera_pos)),
                                    quat=look_at(camera_pos, camera_target))
    cam.fovy = float(fovy)
    g = spec.visual.global_
    g.offwidth, g.offheight = max(int(g.offwidth), width), max(int(g.offheight), height)

    geom = {
        "dictionary": dictionary,
        "desk": desk,
        "pen": {"id": int(pen_id), "size": pen_marker_size,
                "tip_offset": tip_offset.round(9).tolist(), "body": pen_body,
                "pos": pm_pos.tolist(), "quat": pm_quat.tolist(),
                **({} if pen_normal is None else
                   {"normal": (np.asarray(pen_normal, float)
                               / np.linalg.norm(pen_normal)).tolist()})},
        "paper_normal": [0.0, 0.0, 1.0],
        "camera": {"name": camera_name, "width": int(width), "height": int(height),
                   "fovy": float(fovy),
                   **({} if geomgroup is None else {"geomgroup": [int(v) for v in geomgroup]})},
        **({} if view is None else {"view": view}),
    }
    spec.add_text(name=GEOMETRY_TEXT, data=json.dumps(geom))
    return geom


def geometry(model: mujoco.MjModel) -> dict | None:
    """The marker geometry :func:`add_markers` stored in a compiled model (None if absent)."""
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, GEOMETRY_TEXT)
    if i < 0:
        return None
    adr, size = int(model.text_adr[i]), int(model.text_size[i])
    raw = bytes(model.text_data[adr: adr + size]).split(b"\0", 1)[0]
    return json.loads(raw.decode())


from .poses import grip_configurations, grip_span  # noqa: E402
from .scene import add_scene_markers  # noqa: E402
from .view import (CORNER_NOISE_PX, camera_groups, choose_view, pen_marker_mounts,  # noqa: E402
                   tip_sigma)

__all__ = ["CORNER_NOISE_PX", "DESK_IDS", "DICTIONARY", "GEOMETRY_TEXT", "MARGIN", "PEN_ID",
           "add_markers", "add_scene_markers", "camera_groups", "choose_view", "geometry",
           "grip_configurations", "grip_span", "look_at", "marker_image", "pen_marker_default",
           "pen_marker_mounts", "tip_sigma"]
