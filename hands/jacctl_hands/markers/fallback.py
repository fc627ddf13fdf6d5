"""A second, wider view search for a scene whose first one found no view (a hand the
placement was never tuned on): more marker places, other marker sizes, more camera
directions (:func:`wider_view`).

The first search (:func:`.view.choose_view` over :func:`.view.pen_marker_mounts`) is left
as it is, so the hands it already serves keep their views. This one adds

* marker places: the shaft further below the grip (half way to the tip), at the grip's
  own height (a tag facing away from the fingers can still be seen), and a flag on a 2 cm
  stem beyond the top end facing sideways (a top end that ends inside the palm);
* marker sizes 20 mm (fits between the grip and the tip of a short shaft) and 40 mm
  (seen from farther away);
* camera elevations 15-85 deg every 10 deg and azimuths every 15 deg, the occlusion
  test on at most :data:`MAX_CHECKS` views per marker place;

and returns the first size's best passing view, or the best rejected one of all
(``ok`` False) with every rejection counted. Both searches hold a plate that faces
sideways to a stricter view angle (:func:`choose_lit_view`, :data:`SIDE_VIEW_DEG`).
"""

from __future__ import annotations

import numpy as np

from ..rotations import quat_from_xyaxes
from . import MARGIN
from .view import choose_view, pen_marker_mounts

#: marker sizes (m) the wider search tries, in order
SIZES = (0.03, 0.02, 0.04)
ELEVATIONS = tuple(range(15, 90, 10))
AZIMUTHS = tuple(range(0, 360, 15))
#: views of one marker place that get the occlusion test (the best predicted first): an
#: occluded place is given up after these, which bounds the search (unbounded, a scene
#: with no view took 570 s on 2 shared cores)
MAX_CHECKS = 24


def _radial(z, radius, stem, thickness, tilt_deg, k, n_az=8):
    """Centre and quaternion of a tag on the shaft at height ``z`` facing outwards at
    azimuth ``k`` of ``n_az`` (tilted ``tilt_deg`` towards the top)."""
    a, b = 2 * np.pi * k / n_az, np.radians(tilt_deg)
    r = np.array([np.cos(a), np.sin(a), 0.0])
    n = np.cos(b) * r + np.array([0.0, 0.0, np.sin(b)])
    x = np.cross([0.0, 0.0, 1.0], r)
    centre = np.array([0.0, 0.0, z]) + (radius + stem + thickness) * r
    return centre, quat_from_xyaxes(x, np.cross(n, x))


def more_mounts(body, tip_local, grip_span, stem: float = 0.01, thickness: float = 0.001,
                size: float = 0.03):
    """The first search's marker places (:func:`.view.pen_marker_mounts`) and the wider
    search's own (module doc), as ``(label, centre, quaternion)`` in the pen body frame."""
    out = list(pen_marker_mounts(body, tip_local, grip_span, stem, thickness, size))
    top_pos = out[0][1]
    radius = 0.0
    for g in body.geoms:
        if float(g.size[0]) > 0 and int(g.type) in (3, 5):  # capsule, cylinder
            radius = float(g.size[0])
            break
    half = size * (1 + 2 * MARGIN) / 2
    z_tip = float(np.asarray(tip_local)[2])
    z_top = float(top_pos[2]) - stem - thickness
    lo, hi = grip_span if grip_span is not None else (z_tip, z_tip)
    heights = []
    mid = (z_tip + half + 0.01 + lo - half) / 2
    if lo - half > z_tip + half + 0.01:
        heights.append(("half way to the tip", mid))
    heights.append(("at the grip", (lo + hi) / 2))
    for where, z in heights:
        for tilt in (0.0, 35.0, -35.0):
            for k in range(8):
                c, q = _radial(z, radius, stem, thickness, tilt, k)
                out.append((f"shaft {where}, azimuth {45 * k} deg, tilt {tilt:g} deg", c, q))
    flag = 0.02
    for k in range(8):
        c, q = _radial(z_top + flag, 0.0, half, thickness, 0.0, k)
        out.append((f"flag beyond the top, azimuth {45 * k} deg", c, q))
    return out


#: largest angle between the camera ray and a side-facing marker's normal (its normal
#: within 60 deg of horizontal in the keyframe): such a plate is lit mostly by the
#: camera's headlight, so it needs a frontal view. A shaft tag on a left Wuji hand at
#: 64.9 deg (the first search's 65 deg limit) rendered dark grey on grey and was never
#: detected (the run aborted, sensor stale); the same mount at 48.6 deg was (0.58 mm in
#: the first frame). Plates facing up keep the 65 deg limit (orca-sim's top end: 63 deg).
SIDE_VIEW_DEG = 50.0


def choose_lit_view(m, configs, pen_body: int, mounts, tip_local, *, max_view_deg=65.0,
                    side_view_deg=SIDE_VIEW_DEG, **kw) -> dict:
    """:func:`.view.choose_view` one mount at a time, in order, the first that passes
    winning (as there), with ``side_view_deg`` for a mount whose plate faces sideways in
    the keyframe and ``max_view_deg`` for the others; ``tried``/``rejected`` summed."""
    import mujoco

    from ..rotations import mat_from_quat

    d = mujoco.MjData(m)
    d.qpos[:] = configs[0]
    mujoco.mj_kinematics(m, d)
    Rb = d.xmat[pen_body].reshape(3, 3)
    total, tried, first_bad = {}, 0, None
    for mount in mounts:
        nz = float((Rb @ mat_from_quat(mount[2])[:, 2])[2])
        lim = max_view_deg if nz > np.sin(np.radians(30.0)) else min(max_view_deg,
                                                                      side_view_deg)
        v = choose_view(m, configs, pen_body, [mount], tip_local, max_view_deg=lim, **kw)
        tried += v["tried"]
        for k, n in v["rejected"].items():
            total[k] = total.get(k, 0) + n
        if v["ok"]:
            return dict(v, tried=tried, rejected=total)
        if first_bad is None and "camera_pos" in v:
            first_bad = v
    return dict(first_bad or {}, ok=False, tried=tried, rejected=total)


def wider_view(m, configs, pen_body: int, body, tip_local, grip_span, *, stem: float,
               thickness: float, groups, sizes=SIZES, **kw) -> dict:
    """The wider search (module doc): for each marker size in ``sizes``, every place of
    :func:`more_mounts` over :data:`ELEVATIONS` x :data:`AZIMUTHS`; the first size with
    a passing view wins. The result has ``pen_marker_size`` and ``search = "wider"``;
    ``rejected`` sums every size's rejections."""
    total = {}
    best_bad, tried = None, 0
    for size in sizes:
        mounts = more_mounts(body, tip_local, grip_span, stem, thickness, size)
        v = choose_lit_view(m, configs, pen_body, mounts, tip_local, pen_marker_size=size,
                        groups=groups, elevations=ELEVATIONS, azimuths=AZIMUTHS,
                        max_checks=MAX_CHECKS, **kw)
        tried += v["tried"]
        for k, n in v["rejected"].items():
            total[k] = total.get(k, 0) + n
        v = dict(v, pen_marker_size=size, search="wider")
        if v["ok"]:
            return dict(v, tried=tried, rejected=total)
        if best_bad is None and "camera_pos" in v:
            best_bad = v
    return dict(best_bad or {}, ok=False, tried=tried, rejected=total)
