"""The calibration board the virtual webcam holds up (``jacctl serve --charuco``): what
`jacctl calibrate camera` finds from its frames is the camera the scene renders with."""

import numpy as np
import pytest

from jacctl_plugins.aruco.calib import calibrate_camera, charuco_board
from jacctl_serve.board import POSES, HeldBoard


def test_calibrating_on_the_held_board_finds_the_cameras_intrinsics():
    """Frames of the board in each held pose, blurred and noisy as the webcam makes them,
    calibrated as `jacctl calibrate camera` does: focal lengths within 0.5 %, the principal
    point within 3 px, no lens distortion to speak of. A board drawn at the wrong size or
    through another camera would give another K."""
    import cv2

    w, h = 1280, 720
    K = np.array([[900.0, 0, w / 2 - 0.5], [0, 900.0, h / 2 - 0.5], [0, 0, 1]])
    held = HeldBoard(K, (w, h), hold=1.0)
    rng = np.random.default_rng(0)
    views = []
    for k in range(len(POSES)):
        scene = np.full((h, w), 90, np.uint8)  # the desk behind the board
        img = held.paint(scene, k + 0.5)
        img = cv2.GaussianBlur(img, (0, 0), 0.7)
        img = np.clip(img + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8)
        views.append(img)
    r = calibrate_camera(views, charuco_board())
    assert r["used"] >= len(POSES) - 1
    np.testing.assert_allclose(np.diag(r["K"])[:2], [900.0, 900.0], rtol=5e-3)
    np.testing.assert_allclose(r["K"][:2, 2], K[:2, 2], atol=3.0)
    assert r["rms"] < 0.5
    assert np.all(np.abs(np.asarray(r["dist"]).ravel()[:2]) < 0.05)


def test_the_board_changes_pose_every_hold_and_stays_in_the_frame():
    K = np.array([[700.0, 0, 320], [0, 700.0, 240], [0, 0, 1]])
    held = HeldBoard(K, (640, 480), hold=0.5)
    seen = set()
    for t in np.arange(0, 0.5 * len(POSES), 0.5):
        img = held.paint(np.zeros((480, 640, 3), np.uint8), t + 0.1)
        ys, xs = np.nonzero(img[..., 0])
        assert xs.min() > 0 and xs.max() < 639 and ys.min() > 0 and ys.max() < 479
        seen.add(tuple(np.round(held.pose(t + 0.1)[1], 4)))
    assert len(seen) == len(POSES)
    assert held.pose(0.1)[1] == pytest.approx(held.pose(0.4)[1])
