"""A picture of a grasp: the hand and pen from two sides, so an author sees what the
pipeline chose (``jacctl grasp --render FILE.png``).

Both views look at the pen's grip end (three quarters of the way from tip to top) from
``distance`` pen lengths away: ``front`` from world +x (the writing mount points the
fingers along +x) and ``side`` from -y, ``elevation`` degrees (negative: from above).
Rendered offscreen (headless machines: ``MUJOCO_GL=egl``, which the ``jacctl`` command
sets when there is no display).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from jacctl import JacctlError

#: (title, azimuth in degrees) of the two views; MuJoCo's azimuth 0 looks along +x
VIEWS = (("front (from +x)", 180.0), ("side (from -y)", 90.0))


def render_views(model: mujoco.MjModel, data: mujoco.MjData, size: int = 480,
                 distance: float = 3.0, elevation: float = -20.0) -> list[np.ndarray]:
    """RGB images (size x size) of the scene in ``data``, one per :data:`VIEWS`."""
    g = model.vis.global_
    g.offwidth, g.offheight = max(g.offwidth, size), max(g.offheight, size)
    try:
        renderer = mujoco.Renderer(model, size, size)
    except Exception as exc:  # noqa: BLE001  (no OpenGL: any error, one line)
        raise JacctlError(f"cannot render offscreen ({exc}); set MUJOCO_GL=egl") from None
    tip = data.site("pen_tip").xpos
    top = data.site("pen_top").xpos
    cam = mujoco.MjvCamera()
    cam.lookat[:] = tip + 0.75 * (top - tip)
    cam.distance, cam.elevation = distance * float(np.linalg.norm(top - tip)), elevation
    images = []
    try:
        for _, azimuth in VIEWS:
            cam.azimuth = azimuth
            renderer.update_scene(data, camera=cam)
            images.append(renderer.render().copy())
    finally:
        renderer.close()
    return images


def render_grasp(model: mujoco.MjModel, data: mujoco.MjData, path: str | Path,
                 title: str = "", size: int = 480) -> Path:
    """Write the two views side by side, titled, as a PNG; returns the path."""
    import cv2

    path = Path(path)
    if path.suffix.lower() != ".png":
        raise JacctlError(f"--render {path}: the picture is a PNG file (FILE.png)")
    tiles = []
    for (name, _), img in zip(VIEWS, render_views(model, data, size)):
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
        cv2.putText(img, f"{title} {name}".strip(), (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                    (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(img)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), np.hstack(tiles)):
        raise JacctlError(f"--render {path}: cannot write the file")
    return path
