"""Choosing the pen-marker mount, the desk camera and the board from the scene
(:func:`choose_view`; docs/perception.md, "Simulated scenes")."""

from __future__ import annotations

import mujoco
import numpy as np

from ..rotations import mat_from_quat, quat_from_xyaxes
from . import MARGIN, pen_marker_default


#: corner noise the view choice assumes (px, 1 sigma per coordinate): the sensor's measured
#: corner error with its default noise 3 + blur 0.7 (docs/perception.md)
CORNER_NOISE_PX = 0.06
#: geom groups the sensor's renders show (MuJoCo's default ``MjvOption``): the rays see these
RENDERED_GROUPS = np.array([1, 1, 1, 0, 0, 0], np.uint8)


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
                groups=RENDERED_GROUPS, max_checks: int | None = None) -> dict:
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
    rejected view) when none passed. ``max_checks``: at most that many views of a mount get
    the occlusion test (the best predicted first; None: all)."""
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
                                                key=lambda c: c[0])[:max_checks]:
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
