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


def test_pivot_calibration_on_the_virtual_hand_finds_the_scenes_tip_offset():
    """`jacctl serve --pivot`'s pen, turned about its tip through the pose sequence and
    rendered by the desk camera as the webcam renders it, calibrated as `jacctl calibrate
    tip` does: the tip offset the scene's marker geometry says (191 mm from the marker on
    orca-sim), within 1 mm, the tip held still within 0.5 mm. A pose not about the tip
    (a pivot point that moved) would leave residuals of millimetres and another offset."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from jacctl import api
    from jacctl_plugins.aruco.calib import pivot_calibration, poses_from_images
    from jacctl_plugins.aruco.camera import MujocoCameraSource
    from jacctl_plugins.aruco.detect import Layout
    from jacctl_plugins.aruco.sensor import model_geometry
    from jacctl_serve.pivot import POSES, Pivot

    hand = api.build(api.plan({"hand": "orca-sim"}, sets={"hand": {"markers": True}}))["hand"]
    hand.open(np.random.default_rng(0))
    g = model_geometry(hand.model)
    pivot = Pivot(hand)
    tip0 = hand.data.site_xpos[hand.tip_id].copy()
    cam = MujocoCameraSource(hand, g["camera"]["name"], 1280, 720, 3.0, 0.7,
                             np.random.default_rng(0), gray=True,
                             geomgroup=g["camera"].get("geomgroup"))
    cam.open()
    views = []
    try:
        for k in range(len(POSES)):
            pivot.apply(hand.model, hand.data, (k + 0.5) * pivot.hold)
            assert np.allclose(hand.data.site_xpos[hand.tip_id], tip0, atol=1e-9)
            views.append(cam.grab()[1])
        K, dist = cam.intrinsics
    finally:
        cam.close()
    lay = Layout.printed(g["dictionary"], pen_id=g["pen"]["id"], pen_size=g["pen"]["size"])
    Rs, ts = poses_from_images(views, lay, K, dist)
    p, _, res = pivot_calibration(Rs, ts)
    assert len(Rs) >= 6
    assert np.linalg.norm(p - np.asarray(g["pen"]["tip_offset"])) < 1e-3
    assert res < 5e-4


def test_calibrate_tip_takes_one_source():
    from click.testing import CliRunner

    from jacctl_plugins.aruco.commands import calibrate_tip_cmd

    r = CliRunner()
    res = r.invoke(calibrate_tip_cmd, ["--device", "0", "--poses", "x.json", "--out", "t.json"])
    assert res.exit_code != 0 and "give one of --images or --device" in str(res.exception)
    res = r.invoke(calibrate_tip_cmd, ["--device", "0", "--out", "t.json"])
    assert res.exit_code != 0 and "--device needs --intrinsics" in str(res.exception)


def test_serve_without_the_pen_keeps_it_away_and_the_fingers_close_on_nothing():
    """`jacctl serve --no-pen` (the first check without the pen, as on a real hand): the pen
    stays 1 m below the desk touching nothing through 2 s of physics, while the fingers,
    held at the grasp's command, close past where the pen was (the squeeze has nothing to
    stop it), and --no-pen with --pivot is refused in one line."""
    import mujoco
    from click.testing import CliRunner

    from jacctl import api
    from jacctl_serve.command import serve
    from jacctl_serve.server import put_pen_away

    hand = api.build(api.plan({"hand": "orca-sim"}, sets={"hand": {"markers": True}}))["hand"]
    hand.open(np.random.default_rng(0))
    m, d = hand.model, hand.data
    ids = hand.ids
    before = d.actuator_length[ids] - d.ctrl[ids]  # the squeeze: short of the command
    tip0 = d.site_xpos[hand.tip_id].copy()
    put_pen_away(hand)
    mujoco.mj_step(m, d, nstep=int(2.0 / m.opt.timestep))
    tip = d.site_xpos[hand.tip_id]
    assert abs(tip[2] - (tip0[2] - 1.0)) < 1e-6 and np.allclose(tip[:2], tip0[:2], atol=1e-6)
    pen = {i for i in range(m.ngeom) if m.geom_bodyid[i] == hand.pen_body}
    assert not any({int(c.geom1), int(c.geom2)} & pen for c in d.contact[: d.ncon])
    after = d.actuator_length[ids] - d.ctrl[ids]
    assert np.abs(after).sum() < np.abs(before).sum()  # nearer their commands, unloaded

    res = CliRunner().invoke(serve, ["--no-pen", "--pivot"])
    assert res.exit_code == 2 and "the tip calibration needs the pen" in res.output
