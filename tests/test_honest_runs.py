"""Nothing lost, nothing false (issue 12): fast runs of the real loop on a linear test hand."""

import errno
import json
import os

import numpy as np
import pytest
from fakes import LinearHand, manager, sets

import jacctl
from jacctl import JacctlError
from jacctl.metrics import tracking_metrics


def run(tmp_path, name="r", **kw):
    kw.setdefault("hand", "linear")
    kw.setdefault("sensor", "truthless")
    kw.setdefault("task", "line")
    kw.setdefault("figures", False)
    kw.setdefault("set", sets())
    return jacctl.run(out=tmp_path / name, manager=kw.pop("manager", None) or manager(), **kw)


def recompute(path):
    s = jacctl.load_run(path).steps
    m = s["phase"] == 2
    ref = np.column_stack([s[f"x_ref_{a}"][m] for a in "xyz"])
    xt = np.column_stack([s[f"x_true_{a}"][m] for a in "xyz"])
    xm = np.column_stack([s[f"x_{a}"][m] for a in "xyz"])
    best = xt if np.isfinite(xt).all() else xm
    return tracking_metrics(ref, best), len(s["t"])


def test_summary_is_what_steps_csv_holds_with_a_live_truth_buffer(tmp_path):
    res = run(tmp_path)
    s = res.summary
    assert s["status"] == "completed" and s["metrics_source"] == "true tip"
    metrics, rows = recompute(res.path)
    assert s["steps"] == rows == res.outcome.steps
    phases = jacctl.load_run(res.path).steps["phase"]  # numbers, named by the summary
    assert [s["phases"][int(p)] for p in (phases[0], phases[-1])] == ["settle", "track"]
    for k, v in metrics.items():
        assert s["metrics"][k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
    steps = jacctl.load_run(res.path).steps
    assert np.ptp(steps["x_true_x"]) > 1e-4  # every row kept its own tip, not the last one
    assert s["line_rows"] == int((steps["phase"] == 2).sum())


def test_on_step_is_called_once_per_logged_step_with_the_parts(tmp_path):
    seen = []
    res = run(tmp_path, on_step=lambda step, parts: seen.append((step, sorted(parts))))
    assert len(seen) == res.summary["steps"] == res.outcome.steps
    assert isinstance(seen[0][0], jacctl.Step)
    assert seen[0][1] == ["arm", "controller", "estimator", "hand", "sensor", "task"]
    # each Step owns its arrays: the first one still holds the first tip
    x0 = jacctl.load_run(res.path).steps["x_true_x"][0]
    assert seen[0][0].x_true[0] == pytest.approx(x0, abs=1e-12)


def test_a_plugin_implementing_jacctl_step_is_called(tmp_path):
    class Counter:
        n = 0

        @jacctl.hookimpl
        def jacctl_step(self, step, parts):
            Counter.n += 1

    pm = manager()
    pm.register(Counter())
    res = run(tmp_path, manager=pm)
    assert Counter.n == res.summary["steps"] > 50


def test_ctrl_c_writes_the_folder_then_goes_on_to_the_caller(tmp_path):
    def stop(step, parts):
        if step.t > 1.0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, on_step=stop)
    data = jacctl.load_run(tmp_path / "r")
    s = data.summary
    assert s["status"] == "aborted" and "interrupted" in s["reason"]
    assert s["steps"] == data.rows == len(data.steps["t"]) > 40
    assert not (tmp_path / "r" / ".lock").exists()


def test_a_refusal_after_the_excitation_is_an_aborted_run_with_its_rows(tmp_path):
    res = run(tmp_path, set=sets(task__refuse=True))
    s = res.summary
    assert s["status"] == "aborted"
    assert "measured during the excitation" in s["reason"]
    assert s["steps"] == res.outcome.steps > 30 and "did not start" not in s["reason"]


def test_a_bug_mid_run_writes_the_truth_then_raises(tmp_path):
    with pytest.raises(RuntimeError, match="a bug in the task"):
        run(tmp_path, set=sets(task__bug_at=1.0))
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["status"] == "aborted" and "RuntimeError: a bug in the task" in s["reason"]
    metrics, rows = recompute(tmp_path / "r")
    assert s["steps"] == rows > 40
    assert s["metrics"]["mean_xy_mm"] == pytest.approx(metrics["mean_xy_mm"])
    assert s["tracking_s"] == pytest.approx(1.0, abs=0.03)


def test_a_run_that_never_started_leaves_no_folder(tmp_path):
    with pytest.raises(JacctlError, match="no hand attached"):
        run(tmp_path, set=sets(hand__fail_open=True))
    assert not (tmp_path / "r").exists()
    (tmp_path / "kept").mkdir()  # a folder the user made stays, empty
    with pytest.raises(JacctlError):
        run(tmp_path, "kept", set=sets(hand__fail_open=True))
    assert list((tmp_path / "kept").iterdir()) == []


def test_a_sensor_slower_than_1_hz_is_refused_before_the_hand_opens(tmp_path):
    with pytest.raises(JacctlError, match="at least one update every 1 s"):
        run(tmp_path, set=sets(sensor__rate=1e-9))
    assert not (tmp_path / "r").exists()


def test_a_non_finite_command_holds_the_hand_and_aborts(tmp_path, monkeypatch):
    hands = []
    monkeypatch.setattr(LinearHand, "open", lambda self, rng, _o=LinearHand.open:
                        (hands.append(self), _o(self, rng))[1])
    res = run(tmp_path, controller="nan")
    s = res.summary
    assert s["status"] == "aborted" and "non-finite joint command" in s["reason"]
    hand = hands[0]
    assert all(np.isfinite(q).all() for q in hand.commands) and hand.holds >= 1


def test_a_singular_pseudo_inverse_is_one_aborted_run(tmp_path):
    res = run(tmp_path, set=sets(controller__eps=0, run__sweep_s=0, run__excite_settle_s=0))
    assert res.summary["status"] == "aborted"
    assert "numerical failure" in res.summary["reason"]


def test_a_full_disk_keeps_whole_rows_and_says_why(tmp_path, monkeypatch):
    import jacctl.runlog as rl

    real, calls = os.write, {"n": 0}

    def write(fd, data):
        if fd > 2 and len(data) > 1000:  # the step log's batches
            calls["n"] += 1
            if calls["n"] == 3:
                real(fd, bytes(data)[: len(data) // 2])  # half a batch reaches the disk
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, data)

    monkeypatch.setattr(rl.os, "write", write)
    res = run(tmp_path)
    s = res.summary
    assert s["status"] == "aborted" and "No space left on device" in s["reason"]
    text = (res.path / "steps.csv").read_text()
    assert text.endswith("\n")
    lines = text.splitlines()
    assert len({ln.count(",") for ln in lines}) == 1  # no torn row
    assert s["steps"] == len(lines) - 1 == 100  # two whole batches of 50


def test_the_folder_is_locked_and_run_data_is_not_overwritten(tmp_path):
    from jacctl.runlog import RunFolder

    f = RunFolder.create(tmp_path / "r", "x")
    with pytest.raises(JacctlError, match="in use by another run"):
        RunFolder.create(tmp_path / "r", "x")
    with pytest.raises(JacctlError, match="in use by another run"):
        RunFolder.create(tmp_path / "r", "x", overwrite=True)
    f.release()
    res = run(tmp_path)
    with pytest.raises(JacctlError, match=r"already holds run data .*--overwrite"):
        run(tmp_path)
    assert jacctl.load_run(res.path).summary["steps"] == res.summary["steps"]
    # a killed run's stale lock: refused, unless overwriting
    (res.path / ".lock").write_text("999999999 " + __import__("socket").gethostname())
    with pytest.raises(JacctlError, match="was killed"):
        run(tmp_path)
    again = run(tmp_path, overwrite=True)
    assert again.summary["status"] == "completed" and not (res.path / ".lock").exists()
    (tmp_path / "file").write_text("")
    with pytest.raises(JacctlError, match="is a file"):
        run(tmp_path, "file")


def test_two_runs_without_out_get_their_own_folders(tmp_path, monkeypatch):
    from jacctl.runlog import RunFolder

    monkeypatch.chdir(tmp_path)
    a, b = RunFolder.create(None, "same"), RunFolder.create(None, "same")
    assert a.path != b.path and a.path.is_dir() and b.path.is_dir()


def test_the_summary_records_versions_command_and_revision(tmp_path):
    import platform
    import subprocess
    from pathlib import Path

    s = run(tmp_path).summary
    assert s["versions"]["python"] == platform.python_version()
    assert s["versions"]["numpy"] == np.__version__ and s["versions"]["jacctl"]
    assert isinstance(s["command"], list) and s["command"]
    root = Path(jacctl.__file__).resolve().parent.parent
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                          text=True)
    if head.returncode == 0 and (root / ".git").exists():
        assert s["git_revision"].startswith(head.stdout.strip())


@pytest.mark.parametrize("dip_at,dip_s,ends", [(1.5, 0.1, "diverged"), (1.5, 1.0, "completed")])
def test_a_moment_back_on_the_path_does_not_restart_the_divergence_count(tmp_path, dip_at,
                                                                          dip_s, ends):
    """10 mm off (run.diverge_mm 5) except for ``dip_s`` from 1.5 s: time above counts up,
    time below counts down. A 0.1 s dip between 1.5 s and 1.4 s away (the twin wrote a
    letter at 8.6 mm, 40 mm off, past a dip like it) is diverged at ~2.1 s; a 1 s dip
    between 1.5 s and 1.5 s away (2.5 s above in all) leaves at most 1.5 s: completed."""
    res = run(tmp_path, task="away", controller="hold",
              set=sets(task__duration=3.0 + dip_s - 0.1, task__dip_at=dip_at,
                       task__dip_s=dip_s))
    s = res.summary
    assert s["status"] == ends, s["reason"]
    if ends == "diverged":
        assert "tracking error above 5.0 mm for 2.0 s" in s["reason"]
