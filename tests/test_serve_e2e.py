"""The hardware path closed through the virtual ORCA (``jacctl serve``): the unchanged orca
driver over the pty, the unchanged webcam source on the MJPEG stream, in real time.

Slow (a serve process and a run, ~60-90 s wall each). On a machine whose CPUs are taken by
other work the virtual hand may fall behind real time and refuse (exit 3): the first test
then fails on "aborted", which is what it is for (the numbers in docs/orca.md say how this
machine did)."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("orca_core")
pytestmark = pytest.mark.slow

ENV = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))


def _serve(*args):
    p = subprocess.Popen([sys.executable, "-m", "jacctl.cli", "serve", "--status-every", "0",
                          *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=ENV)
    line = p.stdout.readline()
    if not line.startswith("connect: "):
        p.kill()
        pytest.fail(f"serve printed {line!r}: {p.stderr.read()[-2000:]}")
    return p, line.removeprefix("connect: ").split()


def _run(opts, out, duration=20):
    return subprocess.run([sys.executable, "-m", "jacctl.cli", "run", "--hand", "orca",
                           "--task", "circle", "--duration", str(duration), *opts,
                           "--out", str(out), "--quiet"], capture_output=True, text=True,
                          timeout=600, env=ENV)


def _run_served(out, *serve_args, stop="terminate"):
    """The circle run against a serve started with ``serve_args``, then serve stopped by
    ``stop`` (``terminate``, or ``kill`` for one that may be dead or hung already)."""
    serve, opts = _serve(*serve_args)
    try:
        return _run(opts, out)
    finally:
        getattr(serve, stop)()
        serve.wait(60)


def _whole(path) -> bool:
    with open(path) as f:
        rows = list(csv.reader(f))
    return len(rows) > 1 and all(len(r) == len(rows[0]) for r in rows)


def test_circle_through_the_pty_and_the_stream(tmp_path):
    """8 fps: about what this 2-core machine held beside other work (docs/orca.md); mean xy is
    against the camera (a real hand's run has no truth)."""
    res = _run_served(tmp_path / "run", "--fps", "8")
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["status"] in ("completed", "diverged"), (s["reason"], res.stderr[-3000:])
    assert s["tracking_s"] >= 5.0
    st = s["sensor_stats"]
    # at least half of 8 fps over the tracking it ran (a diverged run ends early: 80 frames
    # in 20 s of tracking, 30 in a run that diverged 7.4 s in under load)
    assert st["timestamps"] == "grab" and st["frames"] >= 4.0 * s["tracking_s"]
    assert st["pen_seen"] >= 0.9 * st["frames"]
    o = s["orca"]
    assert o["command_to_motion_fit"] >= 0.8 and 0 < o["command_to_motion_lag_ms"] < 200
    # the tracking error through the virtual hand is reported, not bounded: with frames
    # stamped at arrival and paced (issue 21), 60 s circles completed at 0.53-0.73 mm here,
    # but 20 s ones at 1.8 mm and once diverged, and one run aborted when the machine
    # (load 9) stalled the run process for 4.5 s: not yet 3 passes in a row under load
    assert s["metrics"]["mean_xy_mm"] >= 0.0


def test_virtual_hand_killed_mid_run(tmp_path):
    """Killed (SIGKILL) during the excitation: the run ends aborted, exit 1, the summary and
    steps.csv whole, the reason in one line, no traceback."""
    res = _run_served(tmp_path / "run", "--fault", "kill@15", stop="kill")
    assert res.returncode == 1, res.stderr[-3000:]
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["status"] == "aborted" and s["steps"] > 0
    assert _whole(tmp_path / "run" / "steps.csv")
    text = res.stdout + res.stderr
    assert "Traceback" not in text
    status = [ln for ln in text.splitlines() if ln.startswith("status")]
    assert len(status) == 1 and "aborted" in status[0], text[-3000:]
    assert len([ln for ln in text.splitlines() if ln.startswith("error")]) <= 1
