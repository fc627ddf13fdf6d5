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

from .rotations import mat_from_quat, quat_from_mat, quat_from_xyaxes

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


# --- choosing the view from the scene -----------------------------------------------------

#: corner noise the view choice assumes (px, 1 sigma per coordinate): the sensor's measured
#: corner error with its default noise 3 + blur 0.7 (docs/perception.md)
CORNER_NOISE_PX = 0.06
#: geom groups the sensor's renders show (MuJoCo's default ``MjvOption``): the rays see these
RENDERED_GROUPS = np.array([1, 1, 1, 0, 0, 0], np.uint8)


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


def _plate_points(half: float, pad: float = 1.25) -> np.ndarray:
    """Points on a marker plate (its frame, z = 0) the camera must see: the plate's
    corners and edge midpoints just inside it, its centre, and a ring ``pad`` x its
    half-size around it (free space beside the plate: a margin against occluders)."""
    u = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [0, -1], [1, 0], [0, 1], [-1, 0]], float)
    pts = np.vstack([0.97 * half * u, [[0.0, 0.0]], pad * half * u])
    return np.column_stack([pts, np.zeros(len(pts))])


def camera_groups(m) -> list[int]:
    """The geom groups the desk camera renders (an ``MjvOption.geomgroup``): MuJoCo's default
    0-2, less a group made only of colliding meshes when another of them holds visual-only
    meshes: a model's collision copies of its visual meshes (wuji: group 2, orca-sim:
    group 1), which double the render time and which a real camera does not see."""
    groups = [1, 1, 1, 0, 0, 0]
    mesh = m.geom_type == int(mujoco.mjtGeom.mjGEOM_MESH)
    collide = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
    visual = {int(g) for g in m.geom_group[mesh & ~collide] if g <= 2}
    for g in range(3):
        sel = m.geom_group == g
        if sel.any() and (mesh[sel] & collide[sel]).all() and visual - {g}:
            groups[g] = 0
    return groups


def _visible(m, d, cam, points, groups=RENDERED_GROUPS) -> np.ndarray:
    """For each world point: is the straight line from ``cam`` to it free of rendered geoms?"""
    vec = np.asarray(points, float) - cam
    n = len(vec)
    dist = np.zeros(n)
    gid = np.zeros(n, np.int32)
    mujoco.mj_multiRay(m, d, np.asarray(cam, float), vec.flatten(),
                       np.asarray(groups, np.uint8), 1, -1,
                       gid, dist, None, n, 10.0)
    return (dist < 0) | (dist > 1.0 - 1e-4)  # vec is not normalised: the point is at x = 1


def _skews(r) -> np.ndarray:
    """Cross-product matrices of the rows of ``r`` (n x 3 -> n x 3 x 3)."""
    z = np.zeros(len(r))
    return np.stack([np.stack([z, -r[:, 2], r[:, 1]], 1), np.stack([r[:, 2], z, -r[:, 0]], 1),
                     np.stack([-r[:, 1], r[:, 0], z], 1)], 1)


def tip_sigma(R_wc, cam, Rms, pms, tip_off, size, f, sigma_px) -> np.ndarray:
    """Predicted in-plane (world xy) standard deviation of the tip (m) for each pen marker
    pose (rotations ``Rms``, centres ``pms``, world) seen from one camera whose corner
    measurements have ``sigma_px`` noise: the pose covariance of the linearised projection,
    ``sigma_px^2 (J^T J)^-1``, carried to the tip ``R @ tip_off + p``."""
    h = size / 2
    C = np.einsum("kj,nij->nki", np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]]),
                  Rms)                                            # corner offsets, world
    X = (C + pms[:, None] - cam) @ R_wc                           # camera frame, n x 4 x 3
    x, y, z = X[..., 0], X[..., 1], X[..., 2]
    zero = np.zeros_like(z)
    dpi = f * np.stack([np.stack([1 / z, zero, -x / z**2], -1),
                        np.stack([zero, 1 / z, -y / z**2], -1)], -2)   # n x 4 x 2 x 3
    n = len(Rms)
    dX = np.concatenate([-_skews(C.reshape(-1, 3)).reshape(n, 4, 3, 3),
                         np.broadcast_to(np.eye(3), (n, 4, 3, 3))], -1)  # world, n x 4 x 3 x 6
    J = np.einsum("nkab,bc,nkcd->nkad", dpi, R_wc.T, dX).reshape(n, 8, 6)
    cov = sigma_px ** 2 * np.linalg.inv(np.einsum("nki,nkj->nij", J, J))
    T = np.concatenate([-_skews(np.einsum("nij,j->ni", Rms, tip_off)),
                        np.broadcast_to(np.eye(3), (n, 3, 3))], -1)     # d tip / d pose
    P = np.einsum("nij,njk,nlk->nil", T, cov, T)
    return np.sqrt(P[:, 0, 0] + P[:, 1, 1])


def _view_axes(v) -> np.ndarray:
    """World-to-OpenCV camera axes (columns: x right, y down, z forward) of a camera
    looking along ``-v`` with world z up, as :func:`look_at` orients it."""
    x = np.cross([0.0, 0.0, 1.0], v)
    x /= np.linalg.norm(x)
    return np.column_stack([x, -np.cross(v, x), -v])


def pen_marker_mounts(body, tip_local, grip_span=None, stem: float = 0.01,
                      thickness: float = 0.001, size: float = 0.03):
    """Places for the pen marker on the pen body, in the order they are tried: ``(label,
    face centre, quaternion)`` in the pen body frame (pen along local z, tip at -z).

    First the pen's top end, the plate facing along the pen (:func:`pen_marker_default`,
    where a person glues the marker on a real pen); then tags on the shaft facing outwards
    (normal radial, or tilted 35 deg towards the top) on a ``stem`` standoff, at 8 azimuths
    around the pen: above the grip, then below it, clear of ``grip_span`` (the local z range
    of the keyframe's finger contacts) by the plate's half-size."""
    pos, quat = pen_marker_default(body, tip_local, stem, thickness)
    out = [("top", pos, quat)]
    radius = 0.0
    for g in body.geoms:
        if int(g.type) in (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)):
            radius = float(g.size[0])
            break
    half = size * (1 + 2 * MARGIN) / 2
    z_tip, z_top = float(np.asarray(tip_local)[2]), float(pos[2]) - stem - thickness
    lo, hi = grip_span if grip_span is not None else (z_tip, z_tip)
    heights = []
    if z_top - half - 0.005 > hi + half:
        heights.append(("above", (hi + half + z_top - half) / 2))
    if lo - half > z_tip + half + 0.02:
        heights.append(("below", max(lo - half - 0.005, z_tip + half + 0.02)))
    for where, z in heights:
        for tilt in (0.0, 35.0):
            for k in range(8):
                a, b = np.radians(45.0 * k), np.radians(tilt)
                r = np.array([np.cos(a), np.sin(a), 0.0])
                n = np.cos(b) * r + np.array([0.0, 0.0, np.sin(b)])
                x = np.cross([0.0, 0.0, 1.0], r)  # the plate's x: round the pen
                centre = np.array([0.0, 0.0, z]) + (radius + stem + thickness) * r
                out.append((f"shaft {where} grip, azimuth {45 * k} deg, tilt {tilt:g} deg",
                            centre, quat_from_xyaxes(x, np.cross(n, x))))
    return out


def choose_view(m, configs, pen_body: int, mounts, tip_local, *,
                pen_marker_size: float = 0.03, desk_marker_size: float = 0.04,
                desk_spacing: float = 0.12, desk_top: float | None = None,
                desk_half: float | None = 0.3, fovy: float = 45.0, width: int = 1280,
                height: int = 720, crop_size: int = 256, min_pen_px: float = 40.0,
                max_view_deg: float = 65.0, frame_margin: float = 0.1, min_distance=0.15,
                board_offsets=(0.10, 0.13, 0.16), azimuths=range(0, 360, 15),
                elevations=(25, 35, 45, 55, 65, 75), sigma_px: float = CORNER_NOISE_PX,
                groups=RENDERED_GROUPS) -> dict:
    """The pen-marker mount, desk camera and board placement of a scene, chosen from it.

    ``configs``: the scene's qpos over the grip and excitation (:func:`grip_configurations`;
    the first, the keyframe, is where the paper frame is taken). ``mounts``: candidate pen
    marker places ``(label, pos, quat)`` in the pen body frame, in order of preference
    (:func:`pen_marker_mounts`): the first mount that has a passing view is taken.
    Views: the camera on a direction of azimuth x elevation from the work area, the board
    on the desk ``board_offsets`` m from the tip towards the camera, square to it; the
    camera looks at the middle of what it must see (the pen marker in every
    configuration, the board) from the nearest distance (>= ``min_distance``) that fits
    all of it ``frame_margin`` inside the image. A view passes when, in every configuration,
    the pen marker faces the camera within ``max_view_deg``, is >= ``min_pen_px`` a side
    and fits a ``crop_size`` crop, and the straight lines (``mj_multiRay``, the rendered
    geom groups) from the camera to points on and just around the plate meet no geom;
    and in the keyframe the same holds for the three desk markers. Of those, the one with
    the smallest predicted tip error (:func:`tip_sigma`, worst configuration). Returns the
    placement (``mount``, ``marker_pos``, ``marker_quat``, ``camera_pos``, ``camera_target``,
    ``desk_origin``, ``desk_yaw``) and the view's figures; ``ok = False`` (the best
    rejected view) when none passed."""
    half_pen = pen_marker_size * (1 + 2 * MARGIN) / 2
    half_desk = desk_marker_size * (1 + 2 * MARGIN) / 2
    plate = _plate_points(half_pen)
    sq4 = np.array([[-1, 1, 0], [1, 1, 0], [1, -1, 0], [-1, -1, 0]], float)
    tan_v = np.tan(np.radians(fovy) / 2)
    f = (height / 2) / tan_v
    k_v, k_h = tan_v * (1 - frame_margin), tan_v * width / height * (1 - frame_margin)
    bodies, datas = [], []
    for q in configs:
        dq = mujoco.MjData(m)
        dq.qpos[:] = q
        mujoco.mj_kinematics(m, dq)
        datas.append(dq)
        bodies.append((dq.xmat[pen_body].reshape(3, 3).copy(), dq.xpos[pen_body].copy()))
    tip0 = bodies[0][1] + bodies[0][0] @ np.asarray(tip_local, float)
    top = float(desk_top) if desk_top is not None else float(tip0[2]) - 0.006
    sq = sq4[:, :2] * half_desk
    rejected = {"off the desk": 0, "facing away": 0, "marker size": 0, "occluded": 0}
    best_bad, tried = None, 0

    def views(Rms, pms, pts, mk, ou, tip_off):
        """Every candidate view of one mount that passes the cheap tests, with its figures."""
        nonlocal tried
        pen_pts = pts.reshape(-1, 3)
        out = []
        for az in azimuths:
            a = np.radians(az)
            u = np.array([np.cos(a), np.sin(a), 0.0])   # from the work area to the camera
            ex, ey = np.cross([0.0, 0.0, 1.0], u), -u    # board x: camera right; y: away
            for off in board_offsets:
                origin = np.array([tip0[0], tip0[1], top]) + off * u \
                    - desk_spacing / 2 * (ex + ey)
                boards = [origin + desk_spacing * (i * ex + j * ey)
                          for i, j in ((0, 0), (1, 0), (0, 1))]
                if desk_half is not None and max(np.abs(b[:2]).max() for b in boards) \
                        + half_desk > desk_half:
                    rejected["off the desk"] += len(elevations)
                    continue
                desk_pts = np.vstack([b + sq[:, :1] * ex + sq[:, 1:] * ey + [0, 0, 0.001]
                                      for b in boards] + boards)
                every = np.vstack([pen_pts, desk_pts])
                target = (every.min(0) + every.max(0)) / 2
                for el in elevations:
                    tried += 1
                    e = np.radians(el)
                    v = np.cos(e) * u + np.array([0.0, 0.0, np.sin(e)])
                    R_wc = _view_axes(v)
                    P0 = (every - target) @ R_wc   # the camera at distance dd adds dd to z
                    dist = max(min_distance, float(np.max(np.abs(P0[:, 0]) / k_h - P0[:, 2])),
                               float(np.max(np.abs(P0[:, 1]) / k_v - P0[:, 2])),
                               float(np.max(0.05 - P0[:, 2])))
                    cam = target + dist * v
                    to_cam = cam - pms
                    cosang = np.einsum("ij,ij->i", Rms[:, :, 2], to_cam) \
                        / np.linalg.norm(to_cam, axis=1)
                    view_max = float(np.degrees(np.arccos(np.clip(cosang.min(), -1, 1))))
                    X = (mk - cam) @ R_wc
                    uv = f * X[..., :2] / X[..., 2:]
                    side = np.linalg.norm(np.roll(uv, -1, 1) - uv, axis=2).mean(1).min()
                    Xo = (ou - cam) @ R_wc
                    uvo = f * Xo[..., :2] / Xo[..., 2:]
                    extent = (uvo.max(1) - uvo.min(1)).max()
                    fig = dict(azimuth_deg=float(az), elevation_deg=float(el),
                               distance_m=round(dist, 3), board_offset_m=float(off),
                               pen_px_min=round(float(side), 1),
                               view_angle_deg_max=round(view_max, 1))
                    place = dict(camera_pos=cam, camera_target=target, desk_origin=origin,
                                 desk_yaw=float(np.arctan2(ex[1], ex[0])))
                    if view_max > max_view_deg:
                        rejected["facing away"] += 1
                        continue
                    if side < min_pen_px or extent > crop_size - 40:
                        rejected["marker size"] += 1
                        continue
                    sig = float(tip_sigma(R_wc, cam, Rms, pms, tip_off, pen_marker_size, f,
                                          sigma_px).max())
                    fig["tip_sigma_um"] = round(sig * 1e6, 1)
                    out.append((sig, fig, place, desk_pts))
        return out

    for label, mpos, mquat in mounts:
        Rl = mat_from_quat(mquat)
        Rms = np.array([Rb @ Rl for Rb, _ in bodies])
        pms = np.array([pb + Rb @ np.asarray(mpos, float) for Rb, pb in bodies])
        pts = np.einsum("kj,nij->nki", plate, Rms) + pms[:, None]
        mk = np.einsum("kj,nij->nki", sq4 * pen_marker_size / 2, Rms) + pms[:, None]
        ou = np.einsum("kj,nij->nki", sq4 * half_pen, Rms) + pms[:, None]
        tip_off = Rl.T @ (np.asarray(tip_local, float) - np.asarray(mpos, float))
        for sig, fig, place, desk_pts in sorted(views(Rms, pms, pts, mk, ou, tip_off),
                                                key=lambda c: c[0]):
            cam = place["camera_pos"]
            seen = bool(_visible(m, datas[0], cam, pts[0][8:9], groups).all())  # centre first
            for dq, p in zip(datas, pts):
                if not seen or not _visible(m, dq, cam, p, groups).all():
                    seen = False
                    break
            seen = seen and bool(_visible(m, datas[0], cam, desk_pts, groups).all())
            res = dict(mount=label, marker_pos=np.asarray(mpos, float).round(6).tolist(),
                       marker_quat=np.asarray(mquat, float).round(9).tolist(),
                       **{k: (np.round(v, 6).tolist() if isinstance(v, np.ndarray) else v)
                          for k, v in place.items()}, **fig)
            if seen:
                return dict(ok=True, tried=tried, rejected=rejected, **res)
            rejected["occluded"] += 1
            if best_bad is None:
                best_bad = res
    return dict(ok=False, tried=tried, rejected=rejected, **(best_bad or {}))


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


def add_scene_markers(spec: mujoco.MjSpec, qpos, ctrl, controlled, grip_poses, *,
                      pen_body: str = "pen", tip_site: str = "pen_tip", mass: float = 0.0,
                      pen_marker_size: float = 0.03, mount: str = "any", **kw) -> dict:
    """The markers and desk camera of a writing scene, placed from the scene: what every
    MuJoCo hand's scene builder calls (behind its ``hand.markers`` switch).

    ``qpos``/``ctrl``: the grasp keyframe; ``controlled``: the actuator names the grip
    poses ``grip_poses`` command. :func:`grip_configurations` poses the scene over the
    excitation, :func:`pen_marker_mounts` lists the marker places (``mount = "top"``: the
    top end only), :func:`choose_view` picks mount, camera and board. A scene without a
    light gets one (no shadows). ``mass``: of each pen-marker geom (0: visual only). Other
    keywords go to :func:`add_markers`. Returns the geometry (with ``view``); logs a
    warning when no candidate passed (the best rejected one is used)."""
    body = spec.body(pen_body)
    site = spec.site(tip_site)
    if body is None or site is None:
        raise ValueError(f"the scene has no pen body {pen_body!r} with a site {tip_site!r}")
    tip_local = np.asarray(site.pos, float)
    stem, thickness = kw.pop("stem", 0.01), kw.pop("thickness", 0.001)
    # the same scene and grasp give the same view: choose it once per process
    try:
        xml = spec.to_xml()
    except Exception:  # noqa: BLE001  (a spec MuJoCo cannot write: no cache)
        xml = None
    key = (xml, np.asarray(qpos, float).tobytes(), np.asarray(ctrl, float).tobytes(),
           tuple(controlled), np.asarray(grip_poses, float).tobytes(), pen_body, tip_site,
           pen_marker_size, mount, stem, thickness, repr(sorted(kw.items())))
    view = _VIEWS.get(key) if xml is not None else None
    if view is None:
        view = _choose_scene_view(spec, qpos, ctrl, controlled, grip_poses, pen_body,
                                  tip_local, stem, thickness, pen_marker_size, mount, kw)
        if xml is not None:
            _VIEWS[key] = view
    if not view["ok"]:
        import logging

        logging.getLogger("jacctl").warning(
            "jacctl: no desk-camera view sees the pen marker and the board unoccluded "
            "(%s); using the best one tried", view["rejected"])
    if not view["has_light"]:
        c = np.asarray(view["camera_target"], float)
        spec.worldbody.add_light(name="desk_light", pos=[c[0], c[1], c[2] + 1.0],
                                 dir=[0, 0, -1], diffuse=[0.7, 0.7, 0.7], castshadow=False)
    normal = np.asarray(view["marker_normal"], float)
    groups = view["geomgroup"]
    view = {k: v for k, v in view.items() if k not in ("has_light", "marker_normal",
                                                       "geomgroup")}
    return add_markers(spec, pen_body, tip_site=tip_site, desk_origin=view["desk_origin"],
                       desk_yaw=view["desk_yaw"], camera_pos=view["camera_pos"],
                       camera_target=view["camera_target"], pen_normal=normal,
                       pen_marker_pos=view["marker_pos"], pen_marker_quat=view["marker_quat"],
                       stem=stem, thickness=thickness, mass=mass,
                       pen_marker_size=pen_marker_size, view=view, geomgroup=groups,
                       group=1 if groups[1] else groups.index(1), **kw)


_VIEWS: dict = {}


def _choose_scene_view(spec, qpos, ctrl, controlled, grip_poses, pen_body, tip_local, stem,
                       thickness, pen_marker_size, mount, kw) -> dict:
    body = spec.body(pen_body)
    m = spec.compile()
    pb = m.body(pen_body).id
    ids = [m.actuator(n).id for n in controlled]
    configs = grip_configurations(m, qpos, ctrl, ids, grip_poses, pb)
    mounts = pen_marker_mounts(body, tip_local, grip_span(m, qpos, pb), stem, thickness,
                               pen_marker_size)
    if mount == "top":
        mounts = mounts[:1]
    paper = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "paper")
    desk = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "desk")
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    desk_top = float(d.site_xpos[paper][2]) if paper >= 0 else None
    desk_half = float(min(m.geom_size[desk][:2])) if desk >= 0 else None
    groups = camera_groups(m)
    view = choose_view(m, configs, pb, mounts, tip_local, pen_marker_size=pen_marker_size,
                       desk_top=desk_top, desk_half=desk_half, groups=groups,
                       **{k: kw[k] for k in ("fovy", "width", "height") if k in kw})
    if "camera_pos" not in view:
        raise ValueError(f"no desk-camera view fits this scene: {view}")
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    normal = d.xmat[pb].reshape(3, 3) @ mat_from_quat(view["marker_quat"])[:, 2]
    return dict(view, has_light=m.nlight > 0, marker_normal=normal.tolist(), geomgroup=groups)
