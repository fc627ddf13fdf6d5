"""End-to-end: the simulated Shadow Hand holds the pen and writes a circle, learned online."""

import json

import numpy as np
import pytest

import jacctl
from jacctl.runlog import load_steps

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("seed", [0, 3, 11])
def test_default_circle_is_accurate(seed, tmp_path):
    res = jacctl.run(hand="shadow", task="circle", seed=seed, out=tmp_path / "run")
    s = res.summary
    assert s["status"] == "completed", s["reason"]
    assert s["tracking_s"] == pytest.approx(90.0, abs=0.05)
    assert s["metrics_source"] == "true tip"
    # the paper's Shadow figure is 0.17 mm RMSE in xyz
    assert s["metrics"]["rmse_xyz_mm"] <= 0.17, s["metrics"]
    assert s["metrics"]["mean_xy_mm"] <= 0.15, s["metrics"]
    on_disk = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert on_disk["metrics"] == s["metrics"]


# issue 9: the shipped configuration behind a 15 Hz camera one frame late. Measured with
# bench/sensing.py (seeds 0-2, tuning): mean_xy_mm 0.047 worst; the issue's bar is 0.15.
# The loop before pairing, prediction and the delay-derived gains diverged there at ~22 s
# (seed 3, as the issue reported).
def test_writes_behind_a_15hz_sensor_one_frame_late(tmp_path):
    res = jacctl.run(hand="shadow", seed=5, out=tmp_path / "run", figures=False,
                     set={"sensor": {"rate": 15.0, "latency": 0.067, "noise": 5e-5}})
    s = res.summary
    assert s["status"] == "completed", s["reason"]
    assert s["metrics"]["mean_xy_mm"] <= 0.15, s["metrics"]
    # the loop measured the sensor's timing from timestamps, not from its config
    assert s["sensor_stats"]["loop_period_s"] == pytest.approx(1 / 15, rel=0.02)
    assert s["sensor_stats"]["age_median_s"] == pytest.approx(0.067, abs=0.003)


def test_commands_stay_inside_joint_ranges_and_rate_limit(tmp_path):
    res = jacctl.run(hand="shadow", seed=1, duration=20, out=tmp_path / "run",
                     set={"controller": {"kp": 200.0, "max_rate": 5.0}})  # an aggressive controller
    info = res.outcome.info
    steps = load_steps(tmp_path / "run")
    q_cmd = np.column_stack([steps[f"q_cmd_{j}"] for j in info.joints])
    assert np.all(q_cmd >= info.lower - 1e-12) and np.all(q_cmd <= info.upper + 1e-12)
    dt = np.diff(steps["t"])[:, None]
    assert np.all(np.abs(np.diff(q_cmd, axis=0)) <= info.max_rate * dt + 1e-7)


def test_kalman_estimator_also_writes(tmp_path):
    res = jacctl.run(hand="shadow", estimator="kalman", seed=2, duration=45, out=tmp_path / "k")
    s = res.summary
    assert s["status"] == "completed", s["reason"]
    assert s["metrics"]["rmse_xyz_mm"] <= 0.3, s["metrics"]


def test_xy_task_controls_only_the_plane(tmp_path):
    res = jacctl.run(hand="shadow", seed=4, duration=45, out=tmp_path / "xy",
                     set={"hand": {"axes": "xy"}})
    s = res.summary
    assert s["status"] == "completed", s["reason"]
    assert s["task_axes"] == "xy"
    assert s["metrics"]["mean_xy_mm"] <= 0.15, s["metrics"]
    steps = load_steps(tmp_path / "xy")
    assert not any(k.startswith("J_z_") for k in steps)  # J is 2 x N


def test_a_push_on_the_pen_is_reported_and_recovered_from(tmp_path):
    # wrist assisted (its numbers); fingers only with the reach-sized poses recovered in
    # 0.04 s (seed 0, measured once), with the earlier 1.5 mm poses it diverged (hands.md)
    res = jacctl.run(seed=0, duration=40, out=tmp_path / "p",
                     set={"hand": {"push_at": 30.0, "push_s": 0.1, "push_force": "(1, 0, 0)",
                                   "fingers_only": False}})
    d = res.summary["disturbance"]
    assert res.summary["status"] == "completed", res.summary["reason"]
    assert d["t_event_s"] == 30.0 and 30.0 <= d["peak_at_s"] < 32.0
    assert d["peak_mm"] > 0.5  # the push really moved the tip (the undisturbed error is ~0.02)
    assert d["recovered"] and d["recover_s"] < 2.0


def test_frozen_jacobian_stops_learning(tmp_path):
    # wrist assisted; fingers only, J frozen after the earlier 1.5 mm poses diverged, after
    # the reach-sized ones it completed (seed 0, 30 s; docs/hands.md)
    res = jacctl.run(seed=0, duration=10, out=tmp_path / "f", set={"run": {"freeze_after": 0},
                                                                   "hand": {"fingers_only": False}})
    steps = load_steps(tmp_path / "f")
    track = steps["phase"] == 2
    assert steps["updated"][steps["phase"] == 1].any()
    assert not steps["updated"][track].any()
    J = np.column_stack([steps[k] for k in steps if k.startswith("J_")])[track]
    assert np.ptp(J, axis=0).max() == 0.0
    assert res.summary["status"] == "completed"


def test_writing_on_paper_leaves_ink_and_keeps_the_accuracy(tmp_path):
    # wrist assisted: fingers only on paper completes at ~4x its error in the air (hands.md)
    common = {"hand": {"axes": "xy", "fingers_only": False}}
    air = jacctl.run(seed=0, duration=45, out=tmp_path / "air", set=common)
    paper = jacctl.run(seed=0, duration=45, out=tmp_path / "paper",
                       set={"hand": {**common["hand"], "surface": "paper"}})
    assert paper.summary["status"] == "completed", paper.summary["reason"]
    assert not (tmp_path / "air" / "ink.csv").exists()
    ink = np.loadtxt(tmp_path / "paper" / "ink.csv", delimiter=",", skiprows=1, ndmin=2)
    steps = load_steps(tmp_path / "paper")
    t0 = steps["t"][steps["phase"] == 2][0]
    assert (ink[:, 0] < t0).sum() == 0  # the sheet comes up only for tracking
    assert (ink[:, 0] >= t0).sum() > 0.9 * (steps["phase"] == 2).sum()  # and stays touching
    assert (tmp_path / "paper" / "ink.png").stat().st_size > 10_000
    # the ink lies on the target: every inked point within 0.5 mm of the path
    ref = np.column_stack([steps["x_ref_x"], steps["x_ref_y"]])[steps["phase"] == 2]
    d = np.min(np.linalg.norm(ink[:, None, 1:] - ref[None, ::10], axis=2), axis=1)
    assert np.percentile(d, 99) < 0.5e-3
    # in-plane accuracy on paper close to the air (the paper: 0.67 vs 0.62 mm)
    ratio = paper.summary["metrics"]["mean_xy_mm"] / air.summary["metrics"]["mean_xy_mm"]
    assert ratio < 1.3, ratio
