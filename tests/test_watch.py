"""jacctl_watch: --viewer without a display, --dry-run, doctor, state.csv, and (slow) a
recorded H.264 video and its replay from the run folder."""

import os
import subprocess
import sys
import tomllib

import cv2
import numpy as np
import pytest
from jacctl_watch.state import load_state

from jacctl.runlog import load_run, load_steps


def jacctl(*args, env=None, timeout=300):
    e = dict(os.environ, MUJOCO_GL="egl", MESA_SHADER_CACHE_DISABLE="true")
    e.update(env or {})
    for k in [k for k, v in e.items() if v is None]:
        del e[k]
    return subprocess.run([sys.executable, "-m", "jacctl.cli", *args], capture_output=True,
                          text=True, env=e, timeout=timeout)


def test_viewer_without_display_fails_in_one_line_before_the_hand_moves(tmp_path):
    r = jacctl("run", "--viewer", "--duration", "1", "--out", str(tmp_path / "run"),
               env={"DISPLAY": None, "WAYLAND_DISPLAY": None})
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "--viewer needs a display" in lines[0]
    assert not (tmp_path / "run").exists()  # no run folder: nothing started


def test_video_of_a_hardware_hand_fails_before_it_opens(tmp_path):
    r = jacctl("run", "--hand", "orca", "--sensor", "ground-truth", "--video",
               str(tmp_path / "v.mp4"), "--out", str(tmp_path / "run"))
    assert r.returncode == 2 and "--video needs a simulated MuJoCo hand" in r.stderr
    assert not (tmp_path / "run").exists()


def test_dry_run_prints_the_config_and_plan_without_a_hand(tmp_path):
    r = jacctl("run", "--dry-run", "--hand", "orca", "--duration", "20", "--out",
               str(tmp_path / "run"))
    assert r.returncode == 0, r.stderr
    toml_text, _, plan = r.stdout.partition("# plan")
    cfg = tomllib.loads(toml_text)
    assert cfg["hand"]["name"] == "orca" and cfg["sensor"]["source"] == "webcam"
    assert cfg["run"]["duration"] == 20.0
    assert "track       19.0 -    39.0 s" in plan and "nothing was opened" in plan
    assert not (tmp_path / "run").exists()


@pytest.mark.slow  # builds every simulated hand's model (~8 s)
def test_doctor_prints_one_line_per_check():
    r = jacctl("doctor")
    lines = r.stdout.strip().splitlines()
    checks = [ln for ln in lines if ln[:4] in ("ok  ", "FAIL", "info")]
    assert len(checks) >= 8 and len(checks) >= len(lines) - 1
    text = "\n".join(checks)
    for word in ("jacctl", "mujoco", "numpy", "opencv", "offscreen render", "hand shadow",
                 "serial ports", "cameras"):
        assert word in text, word
    assert "ok    offscreen render" in text
    assert r.returncode == (1 if "FAIL" in text else 0)


def test_state_log_drops_a_torn_last_line(tmp_path):
    (tmp_path / "state.csv").write_text(
        "t,time,qpos0,qpos1,mocap0_x,mocap0_y,mocap0_z,mocap0_qw,mocap0_qx,mocap0_qy,mocap0_qz\n"
        "0,1,0.1,0.2,0,0,0,1,0,0,0\n0.02,1.02,0.3,0.4,0,0,0.5,1,0,0,0\n0.04,1.04,0.5,0")
    t, q, mp, mq = load_state(tmp_path, nq=2, nmocap=1)
    assert np.allclose(t, [0, 0.02]) and np.allclose(q[1], [0.3, 0.4])
    assert mp.shape == (2, 1, 3) and mp[1, 0, 2] == 0.5 and mq.shape == (2, 1, 4)
    with pytest.raises(ValueError, match="columns"):
        load_state(tmp_path, nq=3, nmocap=1)


def frames(path):
    cap = cv2.VideoCapture(str(path))
    fourcc = int(cap.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little").decode().lower()
    out = []
    while True:
        ok, f = cap.read()
        if not ok:
            return fourcc, out
        out.append(f)


@pytest.mark.slow
def test_video_of_a_short_run_and_its_replay(tmp_path):
    run, video = tmp_path / "run", tmp_path / "live.mp4"
    r = jacctl("run", "--duration", "1", "--set", "run.sweep_s=1", "--set",
               "run.excite_settle_s=0.5", "--quiet", "--no-figures", "--out", str(run),
               "--video", str(video), "--video-fps", "25", "--video-size", "320x240")
    assert r.returncode == 0, r.stderr
    t = load_steps(run)["t"]
    expected = int(np.floor((t[-1] - t[0]) * 25 + 1e-9)) + 1
    fourcc, live = frames(video)
    assert fourcc in ("h264", "avc1") and len(live) == expected
    assert live[0].shape == (240, 320, 3)
    # the hand and pen fill the view: the frame is not one colour
    assert live[-1].std() > 20
    replayed = tmp_path / "replay.mp4"
    r = jacctl("replay", str(run), "--video", str(replayed), "--fps", "25", "--size", "320x240")
    assert r.returncode == 0, r.stderr
    fourcc, again = frames(replayed)
    assert len(again) == expected
    # the logged states at the same instants: the same pictures (up to the encoder)
    for a, b in zip(live[::10], again[::10]):
        assert np.abs(a.astype(int) - b).mean() < 2.0


@pytest.mark.slow
def test_a_run_with_the_arm_replays_as_it_was_recorded(tmp_path):
    """A text's run mounts the hand on the arm's slide joints (three more qpos): the replay
    builds the same scene and renders what the live video showed."""
    run, video = tmp_path / "run", tmp_path / "live.mp4"
    r = jacctl("run", "--task", "letters", "--text", "i", "--surface", "paper", "--duration",
               "3", "--set", "run.sweep_s=1", "--set", "run.excite_settle_s=0.5", "--quiet",
               "--no-figures", "--out", str(run), "--video", str(video), "--video-fps", "10",
               "--video-size", "160x120")
    assert r.returncode == 0, r.stderr
    assert load_run(run).summary["arm"]["moves"] > 0  # the arm lifted and moved the pen
    replayed = tmp_path / "replay.mp4"
    r = jacctl("replay", str(run), "--video", str(replayed), "--fps", "10", "--size", "160x120")
    assert r.returncode == 0, r.stderr
    (_, live), (_, again) = frames(video), frames(replayed)
    assert len(again) == len(live) > 20
    for a, b in zip(live[::5], again[::5]):
        assert np.abs(a.astype(int) - b).mean() < 2.0


@pytest.mark.slow
def test_closing_the_viewer_stops_the_run_like_ctrl_c(tmp_path, monkeypatch):
    import mujoco.viewer
    from jacctl_watch import viewer

    from jacctl import api

    class Window:  # a viewer window the user closes after 20 steps
        def __init__(self):
            self.cam, self.user_scn, self.syncs = mujoco.MjvCamera(), mujoco.MjvScene(), 0

        def lock(self):
            import contextlib

            return contextlib.nullcontext()

        def is_running(self):
            return self.syncs < 20

        def sync(self):
            self.syncs += 1

        def close(self):
            pass

    win = Window()
    monkeypatch.setattr(viewer, "display_available", lambda: True)
    monkeypatch.setattr(mujoco.viewer, "launch_passive", lambda *a, **k: win)
    v = viewer.Viewer(speed=1000.0)
    p = api.plan(sets={"run": {"sweep_s": 1.0, "excite_settle_s": 0.5, "duration": 5.0}})
    with pytest.raises(KeyboardInterrupt):  # jacctl.run re-raises Ctrl-C after the summary
        api.execute(p, tmp_path / "run", figures=False, on_step=v)
    s = load_run(tmp_path / "run").summary
    assert s["status"] == "aborted" and "interrupted" in s["reason"]
    assert win.syncs == 20 and s["steps"] == 21
