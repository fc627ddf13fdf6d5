"""jacctl.load_run: the one reader of run folders."""

import json

import numpy as np
import pytest

import jacctl
from jacctl.loop import Step
from jacctl.runlog import StepLog, to_toml


def _folder(tmp_path, n=120, torn=True):
    d = tmp_path / "r"
    d.mkdir()
    log = StepLog(d / "steps.csv", ("a", "b"), "xy", flush_every=7)
    for k in range(n):
        log.append(Step(t=0.02 * k, phase=0 if k < 20 else 2, valid=True,
                        x_ref=np.full(3, k * 1.0), x=np.full(3, 0.5 * k),
                        x_true=np.full(3, np.nan), q=np.array([k, -k]), q_cmd=np.zeros(2),
                        J=np.arange(4.0).reshape(2, 2) * k, updated=k % 2 == 0))
    log.close()
    if torn:
        with open(d / "steps.csv", "a") as f:
            f.write("2.4,2,1,0,1.5")  # a run killed mid-row
    (d / "summary.json").write_text(json.dumps({"status": "aborted", "steps": n}))
    (d / "config.toml").write_text(to_toml({"run": {"seed": 2**63 - 1}}))
    return d


def test_whole_rows_come_back_and_a_torn_last_line_is_skipped(tmp_path):
    run = jacctl.load_run(_folder(tmp_path))
    assert run.rows == 120 and len(run.steps["t"]) == 120
    assert run.summary["status"] == "aborted" and run.config["run"]["seed"] == 2**63 - 1
    np.testing.assert_allclose(run.steps["q_a"], np.arange(120))
    assert np.isnan(run.steps["x_true_x"]).all()
    np.testing.assert_allclose(run.steps["J_y_b"], 3.0 * np.arange(120))
    assert run.columns[:4] == ("t", "phase", "valid", "updated")


def test_columns_and_phase_select_what_is_held(tmp_path):
    run = jacctl.load_run(_folder(tmp_path), columns=["t", "J_*"], phase=2)
    assert sorted(run.steps) == ["J_x_a", "J_x_b", "J_y_a", "J_y_b", "t"]
    assert len(run.steps["t"]) == 100 and run.rows == 120
    np.testing.assert_allclose(run.steps["t"][0], 0.4)


def test_a_malformed_row_inside_the_log_is_one_line(tmp_path):
    d = _folder(tmp_path, torn=False)
    lines = (d / "steps.csv").read_text().splitlines(keepends=True)
    lines[5] = "1,2,3\n"
    (d / "steps.csv").write_text("".join(lines))
    with pytest.raises(jacctl.JacctlError, match=r"steps.csv line 6: 3 fields, expected"):
        jacctl.load_run(d)
