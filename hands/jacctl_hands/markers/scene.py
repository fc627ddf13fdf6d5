"""The markers of a hand's writing scene, placed from the scene: :func:`add_scene_markers`,
what every MuJoCo hand's scene builder calls."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np

from jacctl import cache

from ..rotations import mat_from_quat
from . import add_markers
from .poses import grip_configurations, grip_span
from .view import camera_groups, pen_marker_mounts


def add_scene_markers(spec: mujoco.MjSpec, qpos, ctrl, controlled, grip_poses, *,
                      pen_body: str = "pen", tip_site: str = "pen_tip", mass: float = 0.0,
                      pen_marker_size: float = 0.03, mount: str = "any", **kw) -> dict:
    """The markers and desk camera of a writing scene, placed from the scene: what every
    MuJoCo hand's scene builder calls (behind its ``hand.markers`` switch).

    ``qpos``/``ctrl``: the grasp keyframe; ``controlled``: the actuator names the grip
    poses ``grip_poses`` command. :func:`grip_configurations` poses the scene over the
    excitation, :func:`pen_marker_mounts` lists the marker places (``mount = "top"``: the
    top end only), :func:`.fallback.choose_lit_view` (:func:`.view.choose_view` per
    mount) picks mount, camera and board, and :func:`.fallback.wider_view` when that
    finds none. A scene without a light gets one (no shadows). ``mass``: of each
    pen-marker geom (0: visual only). Other keywords go to :func:`add_markers`. Returns
    the geometry (with ``view``); logs a warning when no candidate passed (the best
    rejected one is used)."""
    body = spec.body(pen_body)
    site = spec.site(tip_site)
    if body is None or site is None:
        raise ValueError(f"the scene has no pen body {pen_body!r} with a site {tip_site!r}")
    tip_local = np.asarray(site.pos, float)
    stem, thickness = kw.pop("stem", 0.01), kw.pop("thickness", 0.001)
    # the same scene and grasp give the same view: chosen once, kept in the user's cache
    # folder by content (the scene's XML, the grasp, the options and the search's own code)
    try:
        xml = spec.to_xml()
    except Exception:  # noqa: BLE001  (a spec MuJoCo cannot write: no cache)
        xml = None
    k = None if xml is None else cache.key(
        xml, np.asarray(qpos, float).tobytes(), np.asarray(ctrl, float).tobytes(),
        tuple(controlled), np.asarray(grip_poses, float).tobytes(), pen_body, tip_site,
        pen_marker_size, mount, stem, thickness, sorted(kw.items()), mujoco.__version__,
        *_SEARCH_CODE)
    view = None if k is None else _VIEWS.get(k) or cache.load("views", k)
    if view is None:
        view = _choose_scene_view(spec, qpos, ctrl, controlled, grip_poses, pen_body,
                                  tip_local, stem, thickness, pen_marker_size, mount, kw)
        view = json.loads(json.dumps(view, default=lambda o: o.tolist()))  # as cached: lists
        if k is not None:
            cache.store("views", k, view)
    if k is not None:
        _VIEWS[k] = view
    if not view["ok"]:
        import logging

        logging.getLogger("jacctl").warning(
            "jacctl: no desk-camera view sees the pen marker and the board unoccluded "
            "(%s); using the best one tried", view["rejected"])
    if not view["has_light"]:
        c = np.asarray(view["camera_target"], float)
        spec.worldbody.add_light(name="desk_light", pos=[c[0], c[1], c[2] + 1.0],
                                 dir=[0, 0, -1], diffuse=[0.7, 0.7, 0.7], castshadow=False)
    pen_marker_size = float(view.get("pen_marker_size", pen_marker_size))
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


_VIEWS: dict = {}  # this process's views by cache key (no file read per scene build)
#: the files whose code decides the view: a change to any of them misses the cache
_SEARCH_CODE = tuple(Path(__file__).with_name(n) for n in ("scene.py", "view.py", "poses.py",
                                                            "fallback.py", "__init__.py"))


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
    cam_kw = {k: kw[k] for k in ("fovy", "width", "height") if k in kw}
    from .fallback import choose_lit_view, wider_view

    view = choose_lit_view(m, configs, pb, mounts, tip_local, pen_marker_size=pen_marker_size,
                           desk_top=desk_top, desk_half=desk_half, groups=groups, **cam_kw)
    if not view["ok"] and mount != "top":  # a hand the placement was not tuned on

        first = view
        view = wider_view(m, configs, pb, body, tip_local, grip_span(m, qpos, pb), stem=stem,
                          thickness=thickness, groups=groups, desk_top=desk_top,
                          desk_half=desk_half, **cam_kw)
        view["first_search"] = {"tried": first["tried"], "rejected": first["rejected"]}
        if "camera_pos" not in view:
            view = dict(first, wider=view)
    if "camera_pos" not in view:
        raise ValueError(f"no desk-camera view fits this scene: {view}")
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    normal = d.xmat[pb].reshape(3, 3) @ mat_from_quat(view["marker_quat"])[:, 2]
    return dict(view, has_light=m.nlight > 0, marker_normal=normal.tolist(), geomgroup=groups)
