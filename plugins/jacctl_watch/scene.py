"""What the video and the viewer show: a camera that frames the hand and the pen, the
target path (green) and the true tip's trace (red) drawn into the scene.

The camera is computed from the scene, not placed by hand: the bounding box of every
geom that moves (a body not welded to the world) -> look at its centre, from the side
the pen points to (the horizontal direction from the box centre to the pen tip), 30 deg
from above, at the distance where the box's bounding sphere fills the view.
"""

from __future__ import annotations

import mujoco
import numpy as np

from jacctl import JacctlError

TARGET_RGBA = (0.1, 0.8, 0.2, 1.0)
TRACE_RGBA = (0.9, 0.1, 0.1, 1.0)


def model_and_data(hand, option: str):
    """The hand's MuJoCo ``(model, data)``, or a one-line error naming the ``option``."""
    model, data = getattr(hand, "model", None), getattr(hand, "data", None)
    if model is None or data is None:
        raise JacctlError(f"{option} needs a MuJoCo hand; {type(hand).__name__} has no "
                          f"model/data")
    return model, data


def moving_geoms(model) -> np.ndarray:
    """Ids of the geoms on bodies that move relative to the world (hand, pen)."""
    return np.flatnonzero(model.body_weldid[model.geom_bodyid] != 0)


def frame_camera(model, data, tip: np.ndarray | None = None, elevation: float = -30.0,
                 reach: float = 0.12) -> mujoco.MjvCamera:
    """A free camera that frames the moving geoms (see the module docstring); with the
    pen ``tip`` known, only those within ``reach`` m of it (the fingers and the pen, not
    the whole forearm, so that a 5 mm letter is still visible)."""
    ids = moving_geoms(model)
    if tip is not None and ids.size:
        near = ids[np.linalg.norm(data.geom_xpos[ids] - np.asarray(tip, float), axis=1)
                   < reach]
        ids = near if near.size else ids
    if ids.size == 0:
        ids = np.arange(model.ngeom)
    pos, r = data.geom_xpos[ids], np.minimum(model.geom_rbound[ids], reach / 4)[:, None]
    lo, hi = (pos - r).min(0), (pos + r).max(0)
    centre, radius = (lo + hi) / 2, 0.5 * float(np.linalg.norm(hi - lo))
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = centre if tip is None else 0.5 * (centre + np.asarray(tip, float))
    d = (np.asarray(tip, float) - centre)[:2] if tip is not None else np.zeros(2)
    # MuJoCo's free camera looks along (cos az, sin az): stand on the tip's side
    cam.azimuth = float(np.degrees(np.arctan2(-d[1], -d[0]))) if np.linalg.norm(d) > 1e-6 \
        else 90.0
    cam.elevation = elevation
    fovy = float(model.vis.global_.fovy)
    cam.distance = 1.1 * radius / np.sin(np.radians(fovy) / 2)
    return cam


def add_polyline(scene, points: np.ndarray, rgba, width: float = 3.0) -> None:
    """Append a polyline (N x 3, world frame; NaN rows skipped) to an ``MjvScene``'s geoms,
    as far as its ``maxgeom`` allows."""
    pts = np.asarray(points, float)
    for a, b in zip(pts[:-1], pts[1:]):
        if scene.ngeom >= scene.maxgeom:
            return
        if not (np.isfinite(a).all() and np.isfinite(b).all()) or np.allclose(a, b):
            continue
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3),
                            np.zeros(9), np.asarray(rgba, np.float32))
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, width, a, b)
        scene.ngeom += 1


def thin(points: np.ndarray, n: int = 600) -> np.ndarray:
    """At most ``n`` of the points, evenly spaced, the last one kept."""
    pts = np.asarray(points, float).reshape(-1, 3)
    if len(pts) <= n:
        return pts
    return pts[np.unique(np.r_[np.linspace(0, len(pts) - 1, n).astype(int), len(pts) - 1])]


class Overlay:
    """The target path (the whole path once tracking starts, where the task is known;
    else the reference so far) and the achieved trace, from the logged steps."""

    def __init__(self):
        self.target: list[np.ndarray] = []
        self.trace: list[np.ndarray] = []
        self.path: np.ndarray | None = None  # the whole target path, once known

    def add(self, step, task=None, track_s: float = 0.0) -> None:
        """Collect one step; at the first tracking step sample the whole target path from
        ``task.reference`` over ``track_s`` (0 = the task's duration), if a task is given."""
        if step.phase != 2:
            return
        if not self.target and task is not None:
            T = track_s or float(getattr(task, "duration", 0.0))
            if T > 0:
                ts = np.linspace(0.0, T, min(2000, max(2, int(T * 20))))
                self.path = np.array([np.asarray(task.reference(t)[0], float) for t in ts])
        self.target.append(np.asarray(step.x_ref, float))
        self.trace.append(np.asarray(step.x_true, float))

    def target_path(self, path=None) -> np.ndarray:
        path = path if path is not None else self.path
        return path if path is not None else np.array(self.target).reshape(-1, 3)

    def draw(self, scene, path: np.ndarray | None = None) -> None:
        """Draw the whole target ``path`` if known (else the target so far) and the trace."""
        add_polyline(scene, thin(self.target_path(path)), TARGET_RGBA)
        add_polyline(scene, thin(np.array(self.trace).reshape(-1, 3)), TRACE_RGBA)


def inset(img: np.ndarray, target: np.ndarray, trace: np.ndarray, side: int = 0) -> np.ndarray:
    """Draw a magnified top view (x right, y up) of the target path (green) and the trace
    (red) into the top-right corner of an RGB image, with a scale bar. The 3-D lines are
    mm-sized and mostly hidden under the pen; this shows them."""
    import cv2

    tg = np.asarray(target, float).reshape(-1, 3)
    tg = tg[np.isfinite(tg).all(1)]
    if len(tg) < 2:
        return img
    tr = np.asarray(trace, float).reshape(-1, 3)
    tr = tr[np.isfinite(tr).all(1)]
    H, W = img.shape[:2]
    n = side or max(96, min(H, W) // 3)
    lo, hi = tg[:, :2].min(0), tg[:, :2].max(0)
    span = float(max((hi - lo).max(), 1e-3)) * 1.3
    mid = (lo + hi) / 2

    def px(p):
        u = (p[:, 0] - mid[0]) / span * n + n / 2
        v = n / 2 - (p[:, 1] - mid[1]) / span * n
        return np.column_stack([u + W - n - 4, v + 4]).round().astype(np.int32)

    out = img.copy()
    cv2.rectangle(out, (W - n - 4, 4), (W - 4, n + 4), (255, 255, 255), -1)
    cv2.polylines(out, [px(tg)], False, (40, 170, 60), 2, cv2.LINE_AA)
    if len(tr) >= 2:
        cv2.polylines(out, [px(tr)], False, (220, 30, 30), 1, cv2.LINE_AA)
    bar = 10 ** np.floor(np.log10(span / 2))  # a round length, m
    x0, y0 = W - n, n - 2
    cv2.line(out, (x0, y0), (x0 + int(bar / span * n), y0), (0, 0, 0), 2)
    cv2.putText(out, f"{bar * 1e3:g} mm", (x0, y0 - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                (0, 0, 0), 1, cv2.LINE_AA)
    return out
