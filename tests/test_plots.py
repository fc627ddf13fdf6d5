"""Run-folder figures from a synthetic steps.csv, complete and stopped early."""

import json

import numpy as np
from jacctl_tasks.letters import LettersTask

from jacctl.loop import Step
from jacctl.plots import read_steps, write_figures
from jacctl.runlog import StepLog

CAPS = {"font": "capitals", "corner": 15.0}  # the 26 Bezier capitals, as before Hershey

JOINTS = ("j0", "j1")


def _run(path, task, track_s=None, excite_s=2.0, truth=True, summary=True):
    """Write a run folder: settle + excite rows, then tracking of ``task`` with noise."""
    path.mkdir()
    rng = np.random.default_rng(0)
    log = StepLog(path / "steps.csv", JOINTS, "xy")
    x0 = np.array([0.01, 0.02, 0.03])
    task.reset(x0)
    dt = 0.02
    t_track = np.arange(0, task.duration if track_s is None else track_s, dt)
    rows = []
    for tau in np.arange(0, excite_s, dt):
        rows.append((tau, 0 if tau < 0.5 else 1, np.full(3, np.nan), x0))
    for ts in t_track:
        ref, _ = task.reference(ts)
        rows.append((excite_s + ts, 2, ref, ref + np.r_[rng.normal(0, 2e-4, 2), 0]))
    for tau, ph, ref, x in rows:
        log.append(Step(t=tau, phase=ph, valid=True, x_ref=ref, x=x,
                        x_true=x if truth else np.full(3, np.nan), q=np.zeros(2),
                        q_cmd=np.zeros(2), J=np.zeros((2, 2)), updated=False))
    log.close()
    if summary:
        refs = np.array([r[2] for r in rows if r[1] == 2]).reshape(-1, 3)
        xs = np.array([r[3] for r in rows if r[1] == 2]).reshape(-1, 3)
        s = {"status": "completed", "task": "letters",
             "metrics": {"mean_xy_mm": 0.25, "p95_xy_mm": 0.5}}
        s.update(task.summary(t_track, refs, xs))
        (path / "summary.json").write_text(json.dumps(s))
    return path


def _png(p):
    data = p.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, p
    return data


def test_figures_of_a_letters_run(tmp_path):
    run = _run(tmp_path / "r", LettersTask(LettersTask.Config(**CAPS, text="AB", height=0.004)))
    files = write_figures(run)
    assert sorted(f.name for f in files) == ["error.png", "letters.png", "path.png"]
    for f in files:
        _png(f)


def test_figures_of_a_run_stopped_inside_a_letter(tmp_path):
    task = LettersTask(LettersTask.Config(**CAPS, text="ABC", height=0.004))
    task.reset(np.zeros(3))
    b = next(p for p in task.trajectory.pieces if p.label == "1:B")
    run = _run(tmp_path / "r", task, track_s=(b.t0 + b.t1) / 2, truth=False)
    summary = json.loads((run / "summary.json").read_text())
    assert [e["status"] for e in summary["letters"]] == ["completed", "incomplete", "not written"]
    with open(run / "steps.csv", "a") as f:
        f.write("12.3,2,1,0,0.01,0.0")  # a torn last line, as after a kill
    files = write_figures(run)
    assert len(files) == 3
    for f in files:
        _png(f)


def test_figures_of_a_run_that_never_tracked(tmp_path):
    task = LettersTask(LettersTask.Config(**CAPS, text="A"))
    run = _run(tmp_path / "r", task, track_s=0.0, summary=False)
    files = write_figures(run)
    assert sorted(f.name for f in files) == ["error.png", "path.png"]
    for f in files:
        _png(f)


def test_no_steps_no_figures(tmp_path):
    assert write_figures(tmp_path) == []


def test_read_steps_skips_a_torn_line(tmp_path):
    run = _run(tmp_path / "r", LettersTask(LettersTask.Config(**CAPS, text="I")), summary=False)
    n = len(read_steps(run / "steps.csv")["t"])
    with open(run / "steps.csv", "a") as f:
        f.write("1,2,3")
    assert len(read_steps(run / "steps.csv")["t"]) == n
    assert n > 100  # the settle and excite rows and the tracking rows
