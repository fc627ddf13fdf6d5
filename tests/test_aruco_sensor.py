"""The aruco sensor on rendered frames of a scripted pen (no hand): corners, tip error,
the Kalman gate, dropouts and the stale flag, the IPPE prior, the scene markers, and
the webcam source without a camera."""

import dataclasses
import os
import subprocess
import sys

import cv2
import mujoco
import numpy as np
import pytest
from jacctl_hands.markers import add_markers, geometry
from jacctl_plugins.aruco import ArucoSensor, TipFilter, WebcamSource, choose_pose
from jacctl_plugins.aruco.camera import MujocoCameraSource
from jacctl_plugins.aruco.demo import ScriptedPenHand, pen_scene
from jacctl_plugins.aruco.detect import (
    MarkerDetector,
    marker_pose_candidates,
    square_points,
)

from jacctl import JacctlError, PluginManager


@pytest.fixture(scope="module")
def model():
    spec, _ = pen_scene()
    return spec.compile()


def true_corners(hand, src, geom_name, size):
    """Ground-truth image corners (TL, TR, BR, BL) of a marker geom's printed face."""
    m, d = hand.model, hand.data
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, geom_name)
    R = d.geom_xmat[gid].reshape(3, 3)
    face = d.geom_xpos[gid] + R[:, 2] * m.geom_size[gid][2]
    P = face + square_points(size) @ R.T
    Rw, tw = src.camera_pose()
    uv = (P @ Rw.T + tw) @ src.intrinsics[0].T
    return uv[:, :2] / uv[:, 2:]


def test_scene_records_geometry_and_compiles(model):
    g = geometry(model)
    assert [m["id"] for m in g["desk"]] == [0, 1, 2] and g["pen"]["id"] == 10
    # the tip offset in the marker frame: straight down the pen, 13 cm + stem + plate
    assert np.allclose(g["pen"]["tip_offset"], [0, 0, -0.141], atol=1e-6)
    for name in ("aruco_desk0", "aruco_desk1", "aruco_desk2", "aruco_pen"):
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name) >= 0
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "desk_cam") >= 0
    assert model.vis.global_.offwidth >= 1280


def test_projected_corners_match_detected_within_half_pixel(model):
    hand = ScriptedPenHand(model)
    src = MujocoCameraSource(hand, "desk_cam", 1280, 720)
    src.open()
    det = MarkerDetector()
    worst = 0.0
    try:
        for t in (0.0, 2.0):
            hand.advance(t)
            _, img = src.grab()
            found = det.detect(img)
            assert set(found) == {0, 1, 2, 10}
            for k in range(3):
                err = np.abs(found[k] - true_corners(hand, src, f"aruco_desk{k}", 0.04)).max()
                worst = max(worst, err)
            err = np.abs(found[10] - true_corners(hand, src, "aruco_pen", 0.03)).max()
            worst = max(worst, err)
    finally:
        src.close()
    assert worst < 0.5, f"corner error {worst:.3f} px"


def run_sensor(model, frames, **cfg):
    hand = ScriptedPenHand(model)
    sensor = ArucoSensor(ArucoSensor.Config(**cfg))
    sensor.open(hand, np.random.default_rng(1))
    out = [sensor.read() for _ in range(frames)]
    stats = sensor.stats()
    sensor.close()
    return out, stats


@pytest.mark.parametrize("noise,blur,mean_mm,max_mm", [(0.0, 0.0, 0.15, 0.4), (3.0, 0.7, 0.4, 1.0)])
def test_tip_error_on_a_moving_pen(model, noise, blur, mean_mm, max_mm):
    ms, stats = run_sensor(model, 26, noise=noise, blur=blur, rate=10.0)
    assert not ms[0].valid  # the filter starts on two agreeing measurements
    ms = ms[1:]
    assert all(m.valid for m in ms)
    assert np.allclose(np.diff([m.t for m in ms]), 0.1)  # capture times, 10 Hz
    e = np.array([np.linalg.norm(m.x - m.truth) for m in ms]) * 1e3
    assert e.mean() < mean_mm and e.max() < max_mm, (e.mean(), e.max())
    assert stats["rejected"] == 0


def test_gate_rejects_outliers_and_coasts_through_dropouts(model):
    ms, stats = run_sensor(model, 45, noise=3.0, blur=0.7, rate=30.0, dropouts=0.1,
                           outliers=0.1, outlier_size=0.02)
    assert stats["outliers"] > 0 and stats["dropped"] > 0
    assert stats["rejected"] + stats["pending"] >= stats["outliers"]
    valid = [m for m in ms if m.valid]
    assert len(valid) >= 0.9 * len(ms)  # stale only after > coast_s without an accepted one
    e = np.array([np.linalg.norm(m.x - m.truth) for m in valid]) * 1e3
    assert e.max() < 2.0, e.max()  # ungated, 10-30 mm outliers would pass through


def misread_run(model, gate, frames=(45, 55, 56), shift=(0.0, 1.5)):
    """70 frames at 30 Hz; the pen marker's first corner read ``shift`` px off in the
    ``frames``-th frames that show it (an edge locked on something else)."""
    hand = ScriptedPenHand(model)
    sensor = ArucoSensor(ArucoSensor.Config(rate=30.0, misread_gate=gate))
    sensor.open(hand, np.random.default_rng(1))
    detect, seen = sensor.detector.detect, [0]

    def misreading(img):
        d = detect(img)
        if 10 in d:
            seen[0] += 1
            if seen[0] in frames:
                d[10] = d[10].copy()
                d[10][0] += shift
        return d

    sensor.detector.detect = misreading
    ms = [sensor.read() for _ in range(70)]
    stats = sensor.stats()
    sensor.close()
    e = np.array([np.linalg.norm(m.x - m.truth) for m in ms if m.valid]) * 1e3
    return e.max(), stats


def test_a_misread_corner_is_refused_by_its_reprojection(model):
    # one corner 1.5 px off moves the tip millimetres (the 14 cm tag-to-tip lever) and
    # can pass the tip filter's gate; the pose's corners no longer fit a square, by ~15x
    # the rendered frames' usual residual
    worst, stats = misread_run(model, gate=0.0)
    assert stats["misread"] == 0 and worst > 3.0, worst
    worst, stats = misread_run(model, gate=5.0)
    assert stats["misread"] == 3 and stats["rejected"] == 0
    assert worst < 1.0, worst


def test_stale_after_the_coast_limit(model):
    hand = ScriptedPenHand(model)
    sensor = ArucoSensor(ArucoSensor.Config(noise=0.0, blur=0.0, rate=10.0, coast_s=0.25,
                                            width=640, height=480))
    sensor.open(hand, np.random.default_rng(0))
    assert [sensor.read().valid for _ in range(5)] == [False, True, True, True, True]
    sensor.config = dataclasses.replace(sensor.config, dropouts=1.0)  # marker lost
    valid = [sensor.read().valid for _ in range(6)]
    sensor.close()
    assert valid == [True, True, False, False, False, False]  # 0.1, 0.2 coast; 0.3 > 0.25


def test_filter_unit_gate_resync_and_stale():
    f = TipFilter(meas=3e-4, accel=0.05, resync_after=3, coast_s=0.2)
    rng = np.random.default_rng(0)
    t = np.arange(40) / 30
    assert f.step(t[0], np.array([0.3, 0, 0])) == "pending"  # an outlier cannot seed it
    assert not f.initialised
    for k in range(1, 30):
        f.step(t[k], np.array([0.001 * t[k], 0, 0]) + rng.normal(0, 3e-4, 3))
    assert f.step(t[30], np.array([0.02, 0, 0])) == "rejected"  # a 2 cm jump
    assert f.step(t[31], None) == "missing" and not f.stale(t[31])
    # the pen really moved: three consistent rejections re-sync the filter there
    res = [f.step(t[k], np.array([0.05, 0.0, 0.0])) for k in (32, 33, 34)]
    assert res == ["rejected", "rejected", "resync"]
    assert np.allclose(f.position, [0.05, 0, 0])
    assert f.stale(t[34] + 0.21) and not f.stale(t[34] + 0.19)


def test_ippe_choice_by_prior_not_reprojection():
    K = np.array([[900.0, 0, 639.5], [0, 900.0, 359.5], [0, 0, 1]])
    rng = np.random.default_rng(0)
    size, wrong_prior, wrong_reproj = 0.02, 0, 0
    for _ in range(200):
        # a small marker (45 px) 40 cm away, tilted ~25 deg from the line of sight
        rv = np.array([np.deg2rad(155), 0.0, 0.0]) + rng.normal(0, 0.1, 3)
        R = cv2.Rodrigues(rv)[0]
        t = np.array([0.02, 0.01, 0.4])
        uv, _ = cv2.projectPoints(square_points(size), rv, t, K, None)
        uv = uv.reshape(4, 2) + rng.normal(0, 0.3, (4, 2))
        cands = marker_pose_candidates(uv, size, K, np.zeros(5))
        assert len(cands) == 2

        right = min(cands, key=lambda c: np.linalg.norm(c[0][:, 2] - R[:, 2]))

        def ok(c, right=right):
            return c is right

        prior = R @ cv2.Rodrigues(rng.normal(0, 0.05, 3))[0]  # the previous frame's pose
        wrong_prior += not ok(choose_pose(cands, prior_R=prior))
        wrong_prior += not ok(choose_pose(cands, prior_normal=R[:, 2] + rng.normal(0, 0.05, 3)))
        _, _, _, errs = cv2.solvePnPGeneric(square_points(size), uv.reshape(4, 1, 2), K, None,
                                            flags=cv2.SOLVEPNP_IPPE_SQUARE)
        wrong_reproj += not ok(cands[int(np.argmin(np.ravel(errs)))])
    assert wrong_prior == 0
    assert wrong_reproj > 0  # why the prior is needed: reprojection error picks the flip


def test_sensor_plugin_registered_and_scene_without_markers_fails():
    pm = PluginManager()
    sensor = pm.build("sensor", "aruco", {"rate": 20})
    assert sensor.period == pytest.approx(0.05)
    s = mujoco.MjSpec()
    b = s.worldbody.add_body(name="pen")
    b.add_geom(size=[0.01, 0, 0])
    hand = ScriptedPenHand.__new__(ScriptedPenHand)
    hand.model = s.compile()
    hand.data = mujoco.MjData(hand.model)
    with pytest.raises(JacctlError, match="no ArUco markers"):
        sensor.open(hand, np.random.default_rng(0))


def test_markers_on_a_custom_scene_with_a_flag():
    """add_markers on another pen body: a flag marker tilted on the pen, camera elsewhere."""
    s = mujoco.MjSpec()
    s.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1])
    pen = s.worldbody.add_body(name="stylus", pos=[0, 0, 0.08])
    pen.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.005, 0.07, 0])
    pen.add_site(name="tip", pos=[0, 0, -0.07])
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, np.array([1.0, 0, 0]), 0.5)
    g = add_markers(s, "stylus", tip_site="tip", pen_marker_pos=[0, 0.01, 0.075],
                    pen_marker_quat=q, camera_pos=(0.1, -0.3, 0.3), desk_spacing=0.1)
    m = s.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    # the recorded offset maps the marker face pose onto the tip site
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "aruco_pen")
    R = d.geom_xmat[gid].reshape(3, 3)
    face = d.geom_xpos[gid] + R[:, 2] * m.geom_size[gid][2]
    tip = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip")]
    assert np.allclose(face + R @ np.array(g["pen"]["tip_offset"]), tip, atol=1e-9)
    assert np.allclose(g["desk"][1]["corners"][0][0] - g["desk"][0]["corners"][0][0], 0.1)


def test_webcam_absent_is_one_line():
    with pytest.raises(JacctlError) as e:
        WebcamSource("7").open()
    assert "no camera attached" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(JacctlError, match="no camera attached"):
        WebcamSource("/dev/video-none").open()
    env = dict(os.environ, OPENCV_LOG_LEVEL="ERROR")
    p = subprocess.run([sys.executable, "-m", "jacctl.cli", "calibrate", "camera", "--device",
                        "7", "--out", os.devnull], check=False, capture_output=True, text=True,
                       env=env, timeout=60)
    assert p.returncode == 2
    assert p.stderr.strip().count("\n") == 0 and "no camera attached" in p.stderr


def test_crop_render_matches_the_full_frame_slice(model):
    hand = ScriptedPenHand(model)
    hand.advance(1.3)
    src = MujocoCameraSource(hand, "desk_cam", 1280, 720)
    src.open()
    det = MarkerDetector()
    try:
        full = src.render().copy()
        pen = det.detect(cv2.cvtColor(full, cv2.COLOR_RGB2GRAY))[10]
        for dx, dy in ((-128, -128), (-90, -165), (-165, -90)):  # centred, off-centre
            x0, y0 = np.clip(pen.mean(0) + (dx, dy), 0, (1280 - 256, 720 - 256)).astype(int)
            crop = src.render((x0, y0, 256, 256))
            ref = full[y0:y0 + 256, x0:x0 + 256]
            assert crop.shape == ref.shape
            diff = np.abs(crop.astype(int) - ref).max(2)
            assert (diff == 0).mean() > 0.995 and diff.max() <= 8, ((diff == 0).mean(), diff.max())
            found = det.detect(cv2.cvtColor(crop, cv2.COLOR_RGB2GRAY))[10] + (x0, y0)
            assert np.abs(found - pen).max() < 0.05
        # the camera's own parameters are left as they were
        assert not model.cam_sensorsize.any()
    finally:
        src.close()


@pytest.mark.slow
def test_crop_loop_matches_full_frames_and_falls_back(model):
    crop, s_crop = run_sensor(model, 20, noise=0.0, blur=0.0, rate=30.0)
    full, s_full = run_sensor(model, 20, noise=0.0, blur=0.0, rate=30.0, render="full")
    assert s_crop["crops"] >= 17 and s_full["crops"] == 0 and s_full["full_frames"] == 20
    for a, b in zip(crop, full):
        assert a.t == b.t and a.valid == b.valid
        if a.valid:
            assert np.abs(a.x - b.x).max() < 2e-5  # 20 um: same corners, within rendering
    # a pen marker that jumps out of its predicted crop: the full frame finds it
    hand = ScriptedPenHand(model)
    sensor = ArucoSensor(ArucoSensor.Config(noise=0.0, blur=0.0, rate=30.0))
    sensor.open(hand, np.random.default_rng(0))
    [sensor.read() for _ in range(5)]
    n_full = sensor.counts["full_frames"]
    sensor.pen_track = [(hand.time, np.array([100.0, 600.0]))]  # a wrong prediction
    sensor.read()
    assert sensor.counts["full_frames"] == n_full + 1 and sensor.counts["pen_seen"] == 6
    sensor.close()


def test_two_frames_of_latency_deliver_late_with_the_capture_time(model):
    hand = ScriptedPenHand(model)
    sensor = ArucoSensor(ArucoSensor.Config(noise=0.0, blur=0.0, rate=15.0, latency=2 / 15))
    sensor.open(hand, np.random.default_rng(0))
    t0 = hand.time
    for k in range(8):
        m = sensor.read()
        assert m.t == pytest.approx(t0 + k / 15)  # the capture time
        assert hand.time == pytest.approx(m.t + 2 / 15, abs=1e-9)  # delivered 2 frames later
        assert np.allclose(m.truth, hand.motion(m.t)[0], atol=1e-9)  # the tip at capture
        if m.valid:
            assert np.linalg.norm(m.x - m.truth) < 5e-4
    assert sensor.stats()["age_ms_mean"] == pytest.approx(1e3 * 2 / 15)
    sensor.close()


def test_frame_clock_rates_latency_and_jitter():
    from jacctl_plugins.frames import FrameClock

    # the paper: a 30 Hz camera, a 15 Hz loop: every other frame, at its capture time
    c = FrameClock(0.0, rate=15, camera_rate=30)
    assert [c.next()[:2] for _ in range(3)] == [(0, 0.0), (2, pytest.approx(2 / 30)),
                                                (4, pytest.approx(4 / 30))]
    # jitter: in-order arrivals, each delay in [latency, latency + jitter + a wait]
    c = FrameClock(0.0, rate=30, latency=0.05, jitter=0.04, rng=np.random.default_rng(3))
    out = [c.next() for _ in range(300)]
    i, tc, td = (np.array(v) for v in zip(*out))
    age = td - tc
    assert (np.diff(i) >= 1).all() and (np.diff(td) >= 1 / 30 - 1e-9).all()
    assert age.min() >= 0.05 - 1e-9 and age.max() <= 0.05 + 0.04 + 1 / 30 + 1e-9
    assert 0.05 < age.mean() < 0.09 and np.ptp(age) > 0.02  # really random
    assert (np.diff(i) > 1).any()  # a late frame makes the loop skip to the newest one
    again = FrameClock(0.0, rate=30, latency=0.05, jitter=0.04, rng=np.random.default_rng(3))
    assert [again.next() for _ in range(300)] == out  # seeded


def test_check_refuses_impossible_timing(model):
    hand = ScriptedPenHand(model)
    for cfg, words in ((dict(rate=30.0, camera_rate=15.0), "sensor.rate=30.0 Hz exceeds"),
                       (dict(latency=0.15, jitter=0.1, coast_s=0.2), "0.25 s exceeds")):
        with pytest.raises(JacctlError, match=words):
            ArucoSensor(ArucoSensor.Config(**cfg)).check(hand)


def test_webcam_capture_times_from_driver_file_or_grab_minus_latency():
    cam = WebcamSource("0", delay=0.05)
    now = 1000.0
    # a live device whose driver stamps on the monotonic clock: used as is
    assert cam.capture_time(now, (now - 0.04) * 1e3) == (pytest.approx(now - 0.04), "driver")
    # no timestamp: the grab time minus the assumed exposure-to-grab delay
    assert cam.capture_time(now, 0.0) == (pytest.approx(now - 0.05), "grab")
    # a timestamp on another clock (not within a second before now): not trusted
    assert cam.capture_time(now, 5.0)[1] == "grab"
    # a video file: positions mapped onto the clock at the first frame
    f = WebcamSource("/tmp/clip.mp4")
    assert f.capture_time(now, 40.0) == (pytest.approx(now), "file")
    assert f.capture_time(now + 0.05, 73.3) == (pytest.approx(now + 0.0333), "file")
