"""Sensor ``aruco`` and the commands ``jacctl calibrate camera|tip`` and ``jacctl markers``.

The pen tip from ArUco markers seen by a webcam or a rendered MuJoCo camera: see
:mod:`.sensor` for the pipeline, :mod:`.camera` for the image sources, :mod:`.detect`
for detection and poses, :mod:`.tracker` for the Kalman filter, :mod:`.calib` for
camera and pivot calibration and :mod:`.commands` for the command line. Docs:
``docs/perception.md``.
"""

from __future__ import annotations

import os

# Headless machines: MuJoCo picks its GL backend when first imported; EGL renders offscreen.
if not os.environ.get("DISPLAY") and "MUJOCO_GL" not in os.environ:
    os.environ["MUJOCO_GL"] = "egl"

from jacctl import Plugin, hookimpl

from .camera import CameraSource, MujocoCameraSource, WebcamSource
from .detect import (
    Layout,
    MarkerDetector,
    PaperFrame,
    choose_pose,
    marker_pose_candidates,
)
from .sensor import ArucoSensor
from .tracker import TipFilter

__all__ = ["ArucoSensor", "CameraSource", "Layout", "MarkerDetector", "MujocoCameraSource",
           "PaperFrame", "TipFilter", "WebcamSource", "choose_pose", "marker_pose_candidates"]


@hookimpl
def jacctl_plugins():
    return [Plugin("sensor", "aruco", ArucoSensor)]


@hookimpl
def jacctl_commands():
    from .commands import calibrate_group, markers_cmd

    return [calibrate_group, markers_cmd]
