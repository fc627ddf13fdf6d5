"""The ORCA hardware driver and ``jacctl check``, end to end against orca-core's own mock.

No fake of our own: the hand is orca-core's MockOrcaHand on its MockDynamixelClient.
What the mock receives is recorded by wrapping the SDK call the driver makes
(``set_joint_positions``, degrees by orca-core joint name). orca-core is required:
CI installs ``jacctl[orca]``; a missing SDK fails these tests rather than skipping them.
"""

from __future__ import annotations

import _thread
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import orca_core  # noqa: F401 - a missing extra must fail, not skip
import pytest
from click.testing import CliRunner
from orca_core import canonical_joint_ids

from jacctl import JacctlError
from jacctl.check import check
from jacctl_hands.orca import ALL_JOINTS, HELD_JOINTS, WRITING_JOINTS, OrcaHand

ROM = {  # orcahand-right v2 config.yaml, degrees
    "thumb_cmc": (-45, 33), "thumb_abd": (-18, 55), "thumb_mcp": (-25, 100),
    "thumb_dip": (-15, 107), "index_abd": (-25, 30), "index_mcp": (-25, 100),
    "index_pip": (-15, 107), "middle_abd": (-27, 27), "middle_mcp": (-25, 100),
    "middle_pip": (-15, 107),
}


@pytest.fixture
def home(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))
    return tmp_path


class Recorder:
    """Wraps the orca-core hand's set_joint_positions: (time, {joint: degrees}) per call."""

    def __init__(self, orca):
        self.calls, self._orig = [], orca.set_joint_positions

        def wrapped(joint_pos, *a, **kw):
            self.calls.append((time.perf_counter(), dict(joint_pos)))
            return self._orig(joint_pos, *a, **kw)

        orca.set_joint_positions = wrapped

    def array(self, joints=WRITING_JOINTS, since=0.0):
        return np.array([[d[j] for j in joints] for t, d in list(self.calls) if t >= since])


def open_mock(home, **kw):
    cfg = OrcaHand.Config(mock=True, folder=str(home / "orca"), **kw)
    hand = OrcaHand(cfg)
    info = hand.open(np.random.default_rng(0))
    return hand, info, Recorder(hand._orca)


def wait_until(pred, timeout=3.0):
    t_end = time.perf_counter() + timeout
    while time.perf_counter() < t_end:
        if pred():
            return True
        time.sleep(0.005)
    return False


def test_joint_names_match_orca_core_v2():
    assert WRITING_JOINTS == (
        "thumb_cmc", "thumb_abd", "thumb_mcp", "thumb_dip", "index_abd", "index_mcp",
        "index_pip", "middle_abd", "middle_mcp", "middle_pip")
    assert set(ALL_JOINTS) == set(canonical_joint_ids(type="right"))
    assert not set(HELD_JOINTS) & set(WRITING_JOINTS) and len(ALL_JOINTS) == 17


def test_radians_inside_degrees_by_name_at_the_driver_edge(home):
    hand, info, rec = open_mock(home, stream_hz=200, max_rate=5.0)
    try:
        assert info.joints == WRITING_JOINTS and info.task_axes == "xy"
        np.testing.assert_allclose(info.lower, np.radians([ROM[j][0] for j in WRITING_JOINTS]))
        np.testing.assert_allclose(info.upper, np.radians([ROM[j][1] for j in WRITING_JOINTS]))
        q_grip_all = {j: math.radians(v) for j, v in hand._orca.config.neutral_position.items()}
        np.testing.assert_allclose(info.q_grip, [q_grip_all[j] for j in WRITING_JOINTS])
        # a distinct offset per joint, so any mix-up of names or order shows
        q = info.q_grip - 0.01 * np.arange(1, 11)
        hand.command(q)
        assert wait_until(lambda: rec.calls and np.allclose(
            rec.array()[-1], np.degrees(q), atol=1e-9))
        last = rec.calls[-1][1]
        for j, name in enumerate(WRITING_JOINTS):
            assert last[name] == pytest.approx(math.degrees(q[j]), abs=1e-9), name
        for name in HELD_JOINTS:  # the other 7 hold the grip
            assert last[name] == pytest.approx(math.degrees(q_grip_all[name]), abs=1e-9), name
        # the mock, through its own motor map (with inverted motors), reads the same back
        measured = hand._orca.get_joint_position().as_dict()
        for j, name in enumerate(WRITING_JOINTS):
            assert measured[name] == pytest.approx(math.degrees(q[j]), abs=1e-6), name
        # the velocity filter (20 ms) settles once the stream has read the new position a
        # few times: waited for, not slept for (a loaded machine streams late)
        assert wait_until(lambda: np.abs(hand.read()[1]).max() < 1e-3), hand.read()[1]
        q_read, qdot = hand.read()
        np.testing.assert_allclose(q_read, q, atol=1e-8)
    finally:
        hand.close()


def test_commands_are_clamped_to_the_config_rom(home):
    hand, info, rec = open_mock(home, stream_hz=200, max_rate=5.0)
    try:
        far = np.where(np.arange(10) % 2 == 0, 10.0, -10.0)
        hand.command(far)
        want = np.where(far > 0, info.upper, info.lower)
        assert wait_until(lambda: np.allclose(hand.read()[0], want, atol=1e-8))
        sent = rec.array()
        lo = np.array([ROM[j][0] for j in WRITING_JOINTS])
        hi = np.array([ROM[j][1] for j in WRITING_JOINTS])
        assert np.all(sent >= lo - 1e-9) and np.all(sent <= hi + 1e-9)
        np.testing.assert_allclose(sent[-1], np.where(far > 0, hi, lo), atol=1e-9)
    finally:
        hand.close()


def test_streamer_smooths_steps_to_the_rate_limit(home):
    max_rate, hz = 1.0, 200.0
    hand, info, rec = open_mock(home, stream_hz=hz, max_rate=max_rate)
    try:
        t0 = time.perf_counter()
        target = info.q_grip + 0.15  # one big control-loop step on every joint
        target[1] = info.q_grip[1] - 0.15  # thumb_abd has 5 degrees of room upward
        hand.command(target)
        assert wait_until(lambda: rec.calls and np.allclose(
            rec.array()[-1], np.degrees(target), atol=1e-9))
        sent = np.radians(rec.array(since=t0))
        steps = np.abs(np.diff(sent, axis=0))
        assert steps.max() <= max_rate / hz + 1e-9
        assert steps.max() >= 0.99 * max_rate / hz  # it moved at the limit, not slower
        assert len(sent) >= 0.15 / (max_rate / hz)  # at least 30 ticks for the 0.15 rad step
        times = np.array([t for t, _ in rec.calls])
        rate = (len(times) - 1) / (times[-1] - times[0])
        assert rate >= 100.0, f"streamed at {rate:.0f} Hz"
    finally:
        hand.close()
    assert hand.stream_stats["rate_hz"] >= 100.0


def test_hold_freezes_at_the_current_command(home):
    hand, info, rec = open_mock(home, stream_hz=200, max_rate=0.5)
    try:
        hand.command(info.lower)
        time.sleep(0.1)
        hand.hold()
        t_hold = time.perf_counter()
        time.sleep(0.15)
        after = rec.array(since=t_hold + 0.01)
        assert len(after) > 10
        assert np.ptp(after, axis=0).max() < 1e-9  # nothing moves after the hold
        q, _ = hand.read()
        assert np.all(q > info.lower + 0.1) and np.all(q < info.q_grip - 0.01)
        hand.command(info.q_grip)  # a new command resumes
        assert wait_until(lambda: np.allclose(hand.read()[0], info.q_grip, atol=1e-8))
    finally:
        hand.close()


@pytest.fixture
def torque(monkeypatch):
    """Every torque switch orca-core's mock client receives: [(enabled, motor ids)]."""
    from orca_core.hardware.mock_motor_client import MockMotorClient

    calls, orig = [], MockMotorClient.set_torque_enabled

    def wrapped(self, motor_ids, enabled, *a, **kw):
        calls.append((bool(enabled), list(motor_ids)))
        return orig(self, motor_ids, enabled, *a, **kw)

    monkeypatch.setattr(MockMotorClient, "set_torque_enabled", wrapped)
    return calls


def torque_off(calls) -> bool:
    return any(not enabled for enabled, _ in calls)


def test_close_holds_with_torque_on(home, torque):
    hand, info, rec = open_mock(home, stream_hz=200, max_rate=0.5)
    client = hand._orca.motor_client
    assert torque and torque[-1][0]  # init_joints enabled torque
    hand.command(info.lower)
    time.sleep(0.1)
    t_close = time.perf_counter()
    hand.close()
    after = rec.array(since=t_close + 0.006)
    assert np.ptp(after, axis=0).max() < 1e-9 if len(after) else True
    last = rec.array()[-1]
    assert np.all(last > np.degrees(info.lower) + 5)  # held short of the far target
    assert not torque_off(torque) and all(client._torque_enabled.values())
    assert client not in client.OPEN_CLIENTS  # orca-core's exit handler would release it
    assert not any(t.name == "orca-stream" for t in threading.enumerate())
    n = len(rec.calls)
    time.sleep(0.05)
    assert len(rec.calls) == n  # the stream is gone
    with pytest.raises(JacctlError):
        hand.read()
    assert not (home / ".jacctl").exists()  # nothing written to the user folder


def test_release_is_explicit(home, torque):
    hand, info, rec = open_mock(home, stream_hz=200, max_rate=0.5)
    client = hand._orca.motor_client
    hand.release()
    assert torque_off(torque) and not any(client._torque_enabled.values())
    assert not client.is_connected
    cfg = OrcaHand.Config(mock=True, folder=str(home / "orca"), release_on_close=True)
    hand = OrcaHand(cfg)
    hand.open(np.random.default_rng(0))
    torque.clear()
    hand.close()
    assert torque_off(torque)


def test_jacctl_release_command(home, torque):
    from jacctl_hands.orca import release_command

    res = CliRunner().invoke(release_command, ["--hand", "orca", "--mock",
                                               "--set", f"hand.folder={home / 'orca'}"])
    assert res.exit_code == 0, res.output
    assert torque_off(torque) and "torque off" in res.output
    res = CliRunner().invoke(release_command, ["--hand", "shadow"])
    assert res.exit_code == 2 and "has no release" in res.output


class _Sensor:
    """A stand-in tip sensor for the loop (the real ORCA's is a webcam): valid for
    ``valid_s`` s, then stale; raises KeyboardInterrupt ``ctrl_c_s`` s after it opened."""

    period, name = 0.02, "test"

    def __init__(self, valid_s=10.0, ctrl_c_s=None):
        self.valid_s, self.ctrl_c_s = valid_s, ctrl_c_s

    def check(self, hand):
        pass

    def open(self, hand, rng):
        self.hand, self.t0 = hand, time.monotonic()

    def read(self):  # stamped on the monotonic clock, as a webcam frame (Sensor.now)
        from jacctl import Measurement

        time.sleep(self.period)
        t = time.monotonic()
        if self.ctrl_c_s is not None and t - self.t0 >= self.ctrl_c_s:
            raise KeyboardInterrupt
        return Measurement(t=t, x=np.zeros(3), valid=t - self.t0 < self.valid_s)

    def close(self):
        pass


@pytest.mark.parametrize("ending", ["ctrl-c", "stale sensor"])
def test_a_run_ends_holding_the_pen(home, torque, ending):
    from jacctl import Loop, PluginManager, RunConfig

    pm = PluginManager()
    hand = OrcaHand(OrcaHand.Config(mock=True, folder=str(home / "orca"), stream_hz=200))
    est = pm.get("estimator", "rls").factory()
    ctl = pm.get("controller", "damped-pinv").factory()
    task = pm.get("task", "circle").factory()
    sensor = _Sensor(ctrl_c_s=0.4) if ending == "ctrl-c" else _Sensor(valid_s=0.3)
    run = RunConfig(settle_s=0.1, sweep_s=1.0, excite_settle_s=0.1)
    loop = Loop(hand, sensor, est, ctl, task, run)
    if ending == "ctrl-c":
        with pytest.raises(KeyboardInterrupt):  # held and closed first, then re-raised
            loop.run()
    else:
        loop.run()
    out = loop.outcome
    assert out.status == "aborted"
    assert ("interrupted" if ending == "ctrl-c" else "stale") in out.reason
    assert torque and not torque_off(torque)


def test_ctrl_c_in_the_caller_holds_the_hand(home):
    """Interrupted mid-motion, the caller stops commanding: the watchdog holds."""
    hand, info, rec = open_mock(home, stream_hz=200, max_rate=0.5, watchdog_s=0.1)
    # interrupt_main does nothing while SIGINT is ignored, as it is in a job started in the
    # background by a non-interactive shell: handle it as an interactive Python does
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        threading.Timer(0.1, _thread.interrupt_main).start()
        with pytest.raises(KeyboardInterrupt):
            deadline = time.monotonic() + 10.0  # fails, rather than hangs, if none comes
            while time.monotonic() < deadline:  # a control loop heading for the far end
                hand.command(info.lower)
                time.sleep(0.02)
        t_int = time.perf_counter()
        time.sleep(0.3)
        frozen = rec.array(since=t_int + 0.1 + 0.02)
        assert len(frozen) > 10 and np.ptp(frozen, axis=0).max() < 1e-9
        assert np.all(frozen[-1] > np.degrees(info.lower) + 5)
    finally:
        signal.signal(signal.SIGINT, old)
        hand.close()


def test_grips_file_in_degrees(home):
    folder = home / "orca"
    folder.mkdir()
    q_grip = {"thumb_mcp": 40.0, "index_mcp": 30.0, "middle_mcp": 35.0, "ring_mcp": 60.0}
    poses = [{"thumb_mcp": 42.0 + k, "index_pip": 10.0} for k in range(6)]
    (folder / "grips.json").write_text(json.dumps(
        {"units": "deg", "q_grip": q_grip, "grip_poses": poses}))
    hand, info, rec = open_mock(home, stream_hz=200, max_rate=5.0)
    try:
        assert info.extra["grips"].startswith("grips file")
        assert math.degrees(info.q_grip[WRITING_JOINTS.index("index_mcp")]) == pytest.approx(30)
        assert info.grip_poses.shape == (6, 10)
        np.testing.assert_allclose(np.degrees(info.grip_poses[:, 2]), 42.0 + np.arange(6))
        np.testing.assert_allclose(np.degrees(info.grip_poses[:, 6]), 10.0)
        np.testing.assert_allclose(np.degrees(info.grip_poses[:, 5]), 30.0)  # missing: q_grip
        hand.command(info.q_grip)
        assert wait_until(lambda: rec.calls and rec.calls[-1][1]["ring_mcp"] == pytest.approx(60))
    finally:
        hand.close()
    (folder / "grips.json").write_text('{"grip_poses": [[1, 2]]}')
    with pytest.raises(JacctlError, match="not an ORCA grips file"):
        open_mock(home)


def test_default_grip_poses_are_documented_and_exciting(home):
    hand, info, rec = open_mock(home)
    try:
        assert "defaults" in info.extra["grips"]
        assert info.grip_poses.shape == (6, 10)
        assert np.linalg.matrix_rank(info.grip_poses - info.q_grip) == 6
        assert np.all(info.grip_poses >= info.lower) and np.all(info.grip_poses <= info.upper)
    finally:
        hand.close()


def test_check_passes_on_the_mock(home, torque):
    res = CliRunner().invoke(check, ["--hand", "orca", "--mock",
                                     "--set", f"hand.folder={home / 'orca'}",
                                     "--set", "hand.max_rate=2"])
    assert res.exit_code == 0, res.output
    assert "check passed: 10/10 joints" in res.output
    for name in WRITING_JOINTS:
        assert any(line.startswith(name) and line.rstrip().endswith("ok")
                   for line in res.output.splitlines()), name
    assert torque and not torque_off(torque)  # the check ends holding, torque on


def test_check_fails_a_joint_that_cannot_follow(home):
    """A calibration whose motor range runs into the mock's hardstop (motor 3 = index_mcp):
    the commanded move cannot be reached, and the check says so for that joint only."""
    folder = home / "orca"
    folder.mkdir()
    (folder / "calibration.yaml").write_text(
        "motor_limits:\n  3: [0.0, 4.625]\njoint_to_motor_ratios:\n  3: 0.037\n")
    res = CliRunner().invoke(check, ["--hand", "orca", "--mock", "--settle", "0.2",
                                     "--set", f"hand.folder={folder}",
                                     "--set", "hand.max_rate=2"])
    assert res.exit_code == 1, res.output
    failed = [line.split()[0] for line in res.output.splitlines() if line.endswith("FAIL")]
    assert failed == ["index_mcp"]
    assert "check FAILED: 9/10" in res.output


def test_check_user_errors_exit_2(home):
    r = CliRunner()
    res = r.invoke(check, ["--hand", "shadow", "--mock"])
    assert res.exit_code == 2 and "has no mock" in res.output
    res = r.invoke(check, ["--hand", "orca", "--mock", "--set", "hand.stream_hz=50"])
    assert res.exit_code == 2 and "hand.stream_hz=50.0 is out of range" in res.output
    res = r.invoke(check, ["--hand", "orca", "--set", "hand.port=/nonexistent/ttyUSB9"])
    assert res.exit_code == 2 and "does not exist" in res.output


def _commands():
    """``python -m jacctl.check``, and ``jacctl check`` once the CLI registers it."""
    cmds = [[sys.executable, "-m", "jacctl.check"]]
    from jacctl.cli import cli
    if "check" in cli.commands:
        cmds.append([sys.executable, "-m", "jacctl.cli", "check"])
    return cmds


@pytest.mark.parametrize("cmd", _commands(), ids=lambda c: " ".join(c[-2:]))
def test_check_without_a_hand_fails_fast_in_one_line(home, cmd):
    env = dict(os.environ, HOME=str(home))
    t0 = time.perf_counter()
    res = subprocess.run(cmd + ["--hand", "orca"], env=env, capture_output=True, text=True,
                         timeout=20, stdin=subprocess.DEVNULL)
    elapsed = time.perf_counter() - t0
    assert res.returncode == 2, res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: no ORCA hand"), res.stderr
    assert res.stdout == ""
    assert elapsed < 10.0, elapsed  # no port probing or retries (it took ~2 s; 5 s under load)
    assert not (home / ".jacctl").exists()


def test_check_ctrl_c_holds_closes_and_exits_1(home):
    env = dict(os.environ, HOME=str(home))
    proc = subprocess.Popen(
        [sys.executable, "-m", "jacctl.check", "--hand", "orca", "--mock",
         "--set", "hand.max_rate=0.05"],  # slow: a joint takes a second to move
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # a child of a background job inherits SIGINT ignored: give it the default back
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        header = proc.stdout.readline()
        assert header.startswith("jacctl check: hand=orca (mock)")
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == 1, err
    assert "interrupted: hand held, then closed" in err
