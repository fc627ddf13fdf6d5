"""Calibration: intrinsics from rendered ChArUco views, pivot calibration of the tip, and
the `jacctl calibrate` / `jacctl markers` commands."""

import json

import cv2
import mujoco
import numpy as np
import pytest
from click.testing import CliRunner
from jacctl_hands.markers import look_at
from jacctl_plugins.aruco.calib import (
    calibrate_camera,
    charuco_board,
    marker_page,
    pivot_calibration,
)
from jacctl_plugins.aruco.camera import (
    MujocoCameraSource,
    fovy_intrinsics,
    load_intrinsics,
    save_intrinsics,
)
from jacctl_plugins.aruco.commands import calibrate_group, markers_cmd
from jacctl_plugins.aruco.demo import ScriptedPenHand, pen_scene

FOVY, W, H = 50.0, 640, 480


class _Static:
    def __init__(self, model):
        self.model, self.data = model, mujoco.MjData(model)
        mujoco.mj_forward(model, self.data)


@pytest.fixture(scope="module")
def charuco_views(tmp_path_factory):
    """Eight rendered views of a 7x5 ChArUco board (30 mm squares) on the desk."""
    board = charuco_board()
    img = board.generateImage((700, 500), marginSize=0, borderBits=1)
    s = mujoco.MjSpec()
    s.worldbody.add_light(pos=[0, 0, 1.0], dir=[0, 0, -1], diffuse=[0.6, 0.6, 0.6])
    tex = s.add_texture()
    tex.name, tex.type = "board", mujoco.mjtTexture.mjTEXTURE_2D
    tex.width, tex.height, tex.nchannel = img.shape[1], img.shape[0], 3
    tex.data = np.repeat(img[..., None], 3, axis=2).tobytes()
    mat = s.add_material()
    mat.name = "board"
    mat.textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = "board"
    mat.rgba = [0.6, 0.6, 0.6, 1]
    s.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.105, 0.075, 0.001],
                         material="board")
    rng = np.random.default_rng(0)
    for k in range(8):
        az, el = rng.uniform(0, 2 * np.pi), rng.uniform(np.deg2rad(45), np.deg2rad(75))
        dist = rng.uniform(0.28, 0.36)
        pos = dist * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        target = np.array([*rng.uniform(-0.02, 0.02, 2), 0.0])
        c = s.worldbody.add_camera(name=f"c{k}", pos=pos, quat=look_at(pos, target))
        c.fovy = FOVY
    model = s.compile()
    hand = _Static(model)
    folder = tmp_path_factory.mktemp("charuco")
    views = []
    for k in range(8):
        src = MujocoCameraSource(hand, f"c{k}", W, H, noise=2.0, blur=0.5,
                                 rng=np.random.default_rng(k))
        src.open()
        _, g = src.grab()
        src.close()
        cv2.imwrite(str(folder / f"view{k}.png"), g)
        views.append(g)
    return folder, views


@pytest.mark.slow
def test_charuco_calibration_recovers_rendered_intrinsics(charuco_views):
    _, views = charuco_views
    r = calibrate_camera(views)
    K0 = fovy_intrinsics(FOVY, W, H)
    assert r["used"] >= 6 and r["rms"] < 0.3
    assert abs(r["K"][0, 0] / K0[0, 0] - 1) < 0.01 and abs(r["K"][1, 1] / K0[1, 1] - 1) < 0.01
    assert np.abs(r["K"][:2, 2] - K0[:2, 2]).max() < 3.0
    assert np.abs(r["dist"][:2]).max() < 0.05


def test_calibrate_camera_command_writes_intrinsics(charuco_views, tmp_path):
    folder, _ = charuco_views
    for out in ("cam.json", "cam.yaml"):
        res = CliRunner().invoke(calibrate_group, ["camera", "--images", str(folder), "--out",
                                                   str(tmp_path / out)])
        assert res.exit_code == 0, res.output
        assert "reprojection error" in res.output
        K, _, size = load_intrinsics(tmp_path / out)
        assert size == (W, H) and abs(K[0, 0] / fovy_intrinsics(FOVY, W, H)[0, 0] - 1) < 0.01


def test_pivot_calibration_synthetic():
    rng = np.random.default_rng(0)
    p_true, pivot = np.array([0.001, -0.002, -0.14]), np.array([0.05, 0.02, 0.0])
    Rs, ts = [], []
    for _ in range(30):
        R = cv2.Rodrigues(rng.normal(0, 0.4, 3))[0]
        Rs.append(R)
        ts.append(pivot - R @ p_true + rng.normal(0, 2e-4, 3))
    p, piv, res = pivot_calibration(Rs, ts)
    assert np.linalg.norm(p - p_true) < 5e-4 and np.linalg.norm(piv - pivot) < 5e-4
    assert 1e-4 < res < 6e-4


def test_calibrate_tip_command_on_rendered_pivot_images(tmp_path):
    """Pivot the scene's pen about its tip, render, and recover the scene's tip offset."""
    spec, geom = pen_scene()
    model = spec.compile()
    tip = np.array([0.02, 0.03, 0.0])

    def motion(t):  # t indexes a pose: lean towards the camera, +-0.3 rad about that
        az = t * 0.9
        ax = np.array([np.cos(az), np.sin(az), 0.0]) * (0.15 + 0.15 * (t % 2)) + [0.5, 0, 0]
        q = np.zeros(4)
        mujoco.mju_axisAngle2Quat(q, ax / np.linalg.norm(ax), float(np.linalg.norm(ax)))
        return tip, q

    hand = ScriptedPenHand(model, motion)
    src = MujocoCameraSource(hand, "desk_cam", 1280, 720, noise=2.0, blur=0.5)
    src.open()
    folder = tmp_path / "pivot"
    folder.mkdir()
    for k in range(10):
        hand.advance(float(k))
        cv2.imwrite(str(folder / f"p{k:02d}.png"), src.grab()[1])
    K, dist = src.intrinsics
    src.close()
    save_intrinsics(tmp_path / "cam.json", K, dist, (1280, 720), 0.0)
    res = CliRunner().invoke(calibrate_group, [
        "tip", "--images", str(folder), "--intrinsics", str(tmp_path / "cam.json"),
        "--out", str(tmp_path / "tip.json")])
    assert res.exit_code == 0, res.output
    d = json.loads((tmp_path / "tip.json").read_text())
    assert d["poses"] >= 8
    assert np.linalg.norm(np.array(d["tip_offset"]) - geom["pen"]["tip_offset"]) < 1.5e-3
    assert d["residual_mm"] < 1.0


def test_markers_page_true_size(tmp_path):
    page = marker_page(dpi=200)
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    corners, ids, _ = det.detectMarkers(page)
    sides = {int(i): np.linalg.norm(c[0][1] - c[0][0]) / 200 * 25.4 for c, i in
             zip(corners, ids.ravel())}
    assert set(sides) == {0, 1, 2, 10}
    assert abs(sides[0] - 40) < 0.5 and abs(sides[10] - 30) < 0.5
    for name in ("page.pdf", "page.png"):
        res = CliRunner().invoke(markers_cmd, ["--out", str(tmp_path / name), "--dpi", "100"])
        assert res.exit_code == 0, res.output
    assert (tmp_path / "page.pdf").read_bytes().startswith(b"%PDF-1.4")
    assert b"pHYs" in (tmp_path / "page.png").read_bytes()[:100]
