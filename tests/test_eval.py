"""jacctl_eval: the ablation table, outcome classes, report statistics, the CLI.

Synthetic summaries and logs check the numbers against hand-computed values; the slow
tests run short simulated sweeps and compare them with independent runs.
"""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from jacctl_eval import report as rep
from jacctl_eval import table as tab
from jacctl_eval.conditions import BY_NAME, CONDITIONS, resolve, select
from jacctl_eval.expand import expand_records

from jacctl.cli import main
from jacctl.loop import Step
from jacctl.runlog import StepLog

CAPS = {"font": "capitals", "corner": 15.0}  # the 26 Bezier capitals, as before Hershey


def rec(cond, seed, mean, p95=None, status="completed", rmse=None, error=None):
    r = {"condition": cond, "seed": seed}
    if error:
        r["error"] = error
        return r
    r["summary"] = {"status": status, "seed": seed, "reason": "",
                    "metrics": {"mean_xy_mm": mean, "p95_xy_mm": p95,
                                "rmse_xyz_mm": rmse}}
    return r


CONDS = [("full", "Full"), ("x", "X")]


# ------------------------------------------------------------------ table statistics

def test_table_statistics_by_hand():
    records = [
        rec("full", 0, 0.1, 0.5, rmse=1.0), rec("full", 1, 0.2, 0.6, rmse=2.0),
        rec("full", 2, 0.3, 0.7, rmse=3.0),
        rec("x", 0, 0.3, 1.0),                       # complete (threshold 2 x 0.2 = 0.4)
        rec("x", 1, 0.5, 2.0),                       # degraded
        rec("x", 2, 3.0, 9.0, status="diverged"),    # diverged: not in the statistics
        rec("x", 3, None, None, status="aborted"),   # aborted counts as diverged
    ]
    t = tab.build(records, CONDS)
    assert t["degraded_mm"] == pytest.approx(0.4)
    full, x = t["rows"]
    assert (full["n"], full["complete"], full["degraded"], full["diverged"]) == (3, 3, 0, 0)
    assert full["mean_mm"] == pytest.approx(0.2)
    assert full["std_mm"] == pytest.approx(0.1)       # sample std of 0.1, 0.2, 0.3
    assert full["p95_mm"] == pytest.approx(0.6)
    assert full["rmse_xyz_mm"] == pytest.approx(2.0)
    assert full["outcome"] == "3/3 complete"
    assert (x["n"], x["complete"], x["degraded"], x["diverged"]) == (4, 1, 1, 2)
    assert x["mean_mm"] == pytest.approx(0.4)
    assert x["std_mm"] == pytest.approx(math.sqrt(0.02))
    assert x["p95_mm"] == pytest.approx(1.5)
    assert (x["min_mm"], x["max_mm"]) == (0.3, 0.5)
    assert x["outcome"] == "1 complete, 1 degraded, 2 diverged"
    assert [r["outcome"] for r in t["runs"]][3:] == ["complete", "degraded", "diverged",
                                                   "diverged"]


def test_degraded_threshold_rules():
    records = [rec("full", 0, 0.1), rec("full", 1, 0.3), rec("full", 2, 9.0, status="diverged"),
               rec("x", 0, 0.7)]
    thr, rule = tab.degraded_threshold(records)                 # median of completed full
    assert thr == pytest.approx(0.4) and "median" in rule
    assert tab.degraded_threshold(records, factor=3)[0] == pytest.approx(0.6)
    assert tab.degraded_threshold(records, absolute=0.8)[0] == 0.8
    assert tab.degraded_threshold([rec("x", 0, 0.7)])[0] == tab.FALLBACK_MM
    assert tab.classify(records[3], 0.4) == "degraded"
    assert tab.classify(records[3], 0.8) == "complete"
    assert tab.classify(rec("x", 0, None, error="boom"), 1.0) == "error"
    assert tab.classify(rec("x", 0, float("nan")), 1.0) == "diverged"


def test_single_run_has_no_std_and_errors_are_not_averaged():
    t = tab.build([rec("full", 0, 0.2, 0.4), rec("full", 1, None, error="worker died")],
                  [("full", "Full")])
    row = t["rows"][0]
    assert row["mean_mm"] == 0.2 and row["std_mm"] is None
    assert row["error"] == 1 and row["outcome"] == "1 complete, 1 error"
    assert "0.200 |" in tab.markdown(t) and "± " not in tab.markdown(t).split("\n")[2]


def test_table_files(tmp_path):
    t = tab.build([rec("full", 0, 0.1, 0.5), rec("full", 1, 0.2, 0.6), rec("x", 0, 9, 9,
                                                                          "diverged")], CONDS)
    md, csv, js = tab.write(t, tmp_path)
    lines = csv.read_text().splitlines()
    assert lines[0].split(",")[:7] == ["condition", "label", "n", "complete", "degraded",
                                       "diverged", "error"]
    assert lines[2].startswith("x,X,1,0,0,1,0,,,")       # no statistics over no runs
    assert json.loads(js.read_text())["rows"][0]["mean_mm"] == pytest.approx(0.15)
    text = md.read_text()
    assert "| Full (`full`) | 2 | 0.150 ± 0.071 | 0.550 | 2/2 complete |" in text
    assert "| X (`x`) | 1 | - | - | 1 diverged |" in text


def test_merged_jobs_count_under_each_condition():
    r = {**rec("full", 0, 0.1), "also": ["speed-1x"]}
    out = expand_records([r])
    assert [o["condition"] for o in out] == ["full", "speed-1x"]
    assert out[1]["summary"] is r["summary"]


def test_conditions_are_plain_overrides():
    assert [c.name for c in CONDITIONS][:5] == ["full", "frozen-excitation", "frozen-12s",
                                                "frozen-30s", "no-nullspace"]
    base = {"run": {"sweep_s": "6"}}
    assert resolve(BY_NAME["frozen-12s"], base, 0.001) == {"run": {"sweep_s": "6",
                                                                    "freeze_after": 12.0}}
    assert resolve(BY_NAME["frozen-excitation"], {}, None)["run"]["freeze_after"] == 0.0
    assert resolve(BY_NAME["no-nullspace"], {}, None) == {"controller": {"k_pb": 0.0}}
    assert resolve(BY_NAME["no-plant"], {}, None) == {"run": {"plant": False}}
    assert resolve(BY_NAME["speed-3x"], {}, 0.001)["task"]["speed"] == pytest.approx(0.003)
    assert [c.name for c in select("speed-2x,full")] == ["full", "speed-2x"]


# ------------------------------------------------------------------ report statistics

def test_windows_by_hand():
    t = np.arange(0, 60, 0.5)                     # 120 steps, 6 windows of 10 s
    e = np.repeat([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 20)
    e[19] = 11.0                                   # one high sample in window 1
    w = rep.windows(t, e, 6, t_end=60.0)
    assert [x["steps"] for x in w] == [20] * 6
    assert w[0]["mean_mm"] == pytest.approx((19 * 1.0 + 11.0) / 20)
    assert w[0]["p95_mm"] == pytest.approx(np.percentile(e[:20], 95))
    assert [x["mean_mm"] for x in w[1:]] == [2.0, 3.0, 4.0, 5.0, 6.0]
    assert (w[0]["t0_s"], w[-1]["t1_s"]) == (0.0, 60.0)
    assert rep.windows(np.zeros(0), np.zeros(0)) == []


def test_theil_sen_trend_is_robust():
    rng = np.random.default_rng(0)
    t = np.arange(0, 600, 0.02)                    # 10 min at 50 Hz
    flat = 0.6 + 0.05 * rng.standard_normal(len(t))
    flat[(t > 100) & (t < 101)] = 20.0             # a 20 mm transient like the paper's "K"
    tr = rep.trend(t, flat)
    assert abs(tr["slope_mm_per_min"]) < 0.002 and not tr["upward"]
    assert tr["bins"] == 600 and tr["bin_s"] == 1.0
    rising = 0.6 + 0.03 * t / 60 + 0.05 * rng.standard_normal(len(t))   # +0.03 mm/min
    tr = rep.trend(t, rising)
    assert tr["slope_mm_per_min"] == pytest.approx(0.03, abs=1e-3)
    assert tr["slope_low"] < 0.03 < tr["slope_high"]
    assert tr["rise_mm"] == pytest.approx(0.3, abs=0.01)
    assert tr["upward"]                            # 0.3 mm rise > 25 % of ~0.75 mm
    small = 0.6 + 0.01 * t / 60 + 0.05 * rng.standard_normal(len(t))    # 0.1 mm in 10 min
    tr = rep.trend(t, small)
    assert tr["slope_low"] > 0 and not tr["upward"]                     # real, but small
    falling = 0.6 - 0.03 * t / 60
    assert rep.trend(t, falling)["slope_mm_per_min"] == pytest.approx(-0.03)
    assert not rep.trend(t, falling)["upward"]


def _jac(s1, s2, n=5, seed=0):
    rng = np.random.default_rng(seed)
    u, _ = np.linalg.qr(rng.standard_normal((2, 2)))
    v, _ = np.linalg.qr(rng.standard_normal((n, 2)))
    return u @ np.diag([s1, s2]) @ v.T


def test_conditioning_from_a_synthetic_J():
    J = np.stack([_jac(0.2, 0.1), _jac(0.3, 0.1, seed=1), _jac(0.15, 0.15, seed=2)])
    c = rep.conditioning(J)
    np.testing.assert_allclose(c["ratio"], [2.0, 3.0, 1.0])
    assert c["xy"]["mean"] == pytest.approx(2.0) and c["xy"]["max"] == pytest.approx(3.0)
    J3 = np.concatenate([J, 1e-3 * np.ones((3, 1, 5))], axis=1)   # a third (z) row
    c3 = rep.conditioning(J3)
    np.testing.assert_allclose(c3["ratio"], [2.0, 3.0, 1.0])      # only the x, y rows
    assert c3["full"]["mean"] > 10
    z = rep.conditioning(np.zeros((2, 2, 5)))                     # J = 0: singular
    assert z["singular_steps"] == 2 and z["xy"]["mean"] is None


def _synthetic_run(path, letters=True, push=True):
    from jacctl_tasks.letters import LettersTask

    path.mkdir()
    task = LettersTask(LettersTask.Config(**CAPS, text="IL", height=0.004))
    joints = ("a", "b", "c")
    log = StepLog(path / "steps.csv", joints, "xyz")
    x0 = np.array([0.01, 0.02, 0.03])
    task.reset(x0)
    rng = np.random.default_rng(1)
    J = np.vstack([_jac(0.2, 0.1, n=3), [0.0, 0.0, 0.01]])          # sigma1/sigma2 = 2
    dt, t_ex = 0.02, 2.0
    refs, xs, ts = [], [], []
    for tau in np.arange(0, t_ex, dt):
        log.append(Step(t=tau, phase=1, valid=True, x_ref=np.full(3, np.nan), x=x0, x_true=x0,
                        q=np.zeros(3), q_cmd=np.zeros(3), J=np.zeros((3, 3)), updated=True))
    for ts_ in np.arange(0, task.duration, dt):
        ref, _ = task.reference(ts_)
        x = ref + np.r_[rng.normal(0, 2e-4, 2), 0]
        log.append(Step(t=t_ex + ts_, phase=2, valid=True, x_ref=ref, x=x, x_true=x,
                        q=np.zeros(3), q_cmd=np.zeros(3), J=J, updated=True))
        refs.append(ref)
        xs.append(x)
        ts.append(ts_)
    log.close()
    s = {"status": "completed", "reason": "", "hand": "shadow", "task": "letters", "seed": 0,
         "metrics": {"mean_xy_mm": 0.25, "p95_xy_mm": 0.5, "rmse_xyz_mm": 0.3}}
    if letters:
        s.update(task.summary(np.array(ts), np.array(refs), np.array(xs)))
    if push:
        s["disturbance"] = {"t_event_s": t_ex + 1.0, "peak_mm": 12.0, "peak_at_s": 3.1,
                            "recover_s": 1.5, "recovered": True}
    (path / "summary.json").write_text(json.dumps(s))
    (path / "steps.csv").write_text((path / "steps.csv").read_text() + "1.0,2,1")  # torn
    return path, task.duration


@pytest.mark.slow
def test_report_of_a_synthetic_letters_run(tmp_path):
    run, duration = _synthetic_run(tmp_path / "r")
    data = rep.report_run(run, tmp_path / "out")
    assert len(data["windows"]) == 6
    assert data["tracking_s"] == pytest.approx(duration, abs=0.03)
    assert data["conditioning"]["xy"]["mean"] == pytest.approx(2.0)
    assert data["conditioning"]["xy"]["max"] == pytest.approx(2.0)
    e_mean = np.mean([w["mean_mm"] for w in data["windows"]])
    assert 0.15 < e_mean < 0.4                      # |N(0, 0.2 mm)^2| has mean 0.25 mm
    assert data["trend"]["bins"] == round(duration)  # 1 s bins
    assert data["disturbance"]["t_event_tracking_s"] == pytest.approx(1.0)
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names == ["conditioning.png", "error_trend.png", "letters.png", "report.json",
                     "report.md"]
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## Disturbance" in md and "| I |" in md and "recovered: **True**" in md


def test_several_runs_are_grouped_by_configuration(tmp_path, capsys):
    from jacctl.runlog import to_toml

    for name, seed, kp, mean in [("a", 0, 10.0, 0.1), ("b", 1, 10.0, 0.3), ("c", 0, 5.0, 0.9)]:
        d = tmp_path / "runs" / name
        d.mkdir(parents=True)
        (d / "config.toml").write_text(to_toml({"run": {"seed": seed},
                                                "controller": {"name": "damped-pinv",
                                                               "kp": kp}}))
        (d / "summary.json").write_text(json.dumps(rec("?", seed, mean, 2 * mean)["summary"]))
    main(["report", str(tmp_path / "runs"), "--out", str(tmp_path / "rep")])
    t = json.loads((tmp_path / "rep" / "ablation.json").read_text())
    assert [(r["label"], r["n"]) for r in t["rows"]] == [("reference", 2),
                                                        ("controller.kp=5.0", 1)]
    assert t["rows"][0]["mean_mm"] == pytest.approx(0.2)
    assert t["rows"][1]["outcome"] == "1 degraded"       # 0.9 > 2 x 0.2
    assert "controller.kp=5.0" in capsys.readouterr().out


# ------------------------------------------------------------------ CLI errors

@pytest.mark.parametrize("args, expected", [
    (["ablate", "--conditions", "full,nosuch"], "unknown condition 'nosuch'"),
    (["ablate", "--seeds", "0"], "--seeds 0: need at least 1"),
    (["ablate", "--jobs", "0"], "--jobs 0: need at least 1"),
    (["ablate", "--set", "estimator.forgetting=1.5"], "estimator.forgetting=1.5 is out of range"),
    (["ablate", "--address", "auto"], "--address is for --backend ray"),
    (["report", "/nonexistent/run"], "is not a folder"),
])
def test_cli_errors_are_one_line(args, expected, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main([*args, "--out", str(tmp_path / "o")] if args[0] == "ablate" else args)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and expected in err[0], err
    assert not (tmp_path / "o").exists()


def test_report_of_an_empty_folder_is_one_line(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["report", str(tmp_path)])
    assert exc.value.code == 2
    assert "no run folders" in capsys.readouterr().err


def test_ray_missing_names_the_pip_command(tmp_path):
    code = ("import sys; sys.modules['ray'] = None; from jacctl.cli import main; "
            f"main(['ablate', '--backend', 'ray', '--out', {str(tmp_path / 'o')!r}])")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120, check=False)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'jacctl[ray]'" in lines[0], r.stderr
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ simulated sweeps

SHORT = ["--duration", "3", "--set", "run.sweep_s=6"]


def _ablate(*args):
    return subprocess.run([sys.executable, "-m", "jacctl.cli", "ablate", "--quiet", *SHORT,
                           *args], capture_output=True, text=True, timeout=600, check=False)


@pytest.mark.slow
def test_full_row_matches_independent_runs(tmp_path):
    import jacctl

    r = _ablate("--seeds", "2", "--jobs", "2", "--conditions", "full,speed-1x",
                "--out", str(tmp_path / "ab"))
    assert r.returncode == 0, r.stderr
    t = json.loads((tmp_path / "ab" / "ablation.json").read_text())
    runs = {(x["condition"], x["seed"]): x for x in t["runs"]}
    means = []
    for seed in (0, 1):
        ind = jacctl.run(seed=seed, duration=3, set={"run": {"sweep_s": "6"}},
                         out=tmp_path / f"ind{seed}", figures=False).summary
        assert ind["status"] == "completed"
        for cond in ("full", "speed-1x"):       # speed-1x is the same configuration
            assert runs[cond, seed]["mean_xy_mm"] == ind["metrics"]["mean_xy_mm"]
            assert runs[cond, seed]["p95_xy_mm"] == ind["metrics"]["p95_xy_mm"]
        swept = json.loads((tmp_path / "ab" / "full" / f"s{seed}" / "summary.json").read_text())
        assert swept["metrics"] == ind["metrics"] and swept["steps"] == ind["steps"]
        means.append(ind["metrics"]["mean_xy_mm"])
    full = t["rows"][0]
    assert full["mean_mm"] == pytest.approx(np.mean(means), rel=1e-12)
    assert full["std_mm"] == pytest.approx(np.std(means, ddof=1), rel=1e-9)
    assert full["outcome"] == "2/2 complete"
    assert not (tmp_path / "ab" / "speed-1x").exists()   # run once, counted twice
    # the report of the folder rebuilds the same table from the run folders
    main(["report", str(tmp_path / "ab")])
    again = json.loads((tmp_path / "ab" / "report" / "ablation.json").read_text())
    assert again["rows"] == t["rows"]


@pytest.mark.slow
def test_ray_backend_gives_the_local_table(tmp_path):
    pytest.importorskip("ray")
    args = ["--seeds", "1", "--jobs", "2", "--conditions", "full,frozen-excitation"]
    r = _ablate(*args, "--backend", "ray", "--out", str(tmp_path / "ray"))
    assert r.returncode == 0, r.stderr
    r2 = _ablate(*args, "--out", str(tmp_path / "local"))
    assert r2.returncode == 0, r2.stderr
    a = json.loads((tmp_path / "ray" / "ablation.json").read_text())
    b = json.loads((tmp_path / "local" / "ablation.json").read_text())
    assert a["backend"] == "ray" and b["backend"] == "local"
    assert a["rows"] == b["rows"] and len(a["rows"]) == 2
    assert (tmp_path / "ray" / "ablation.md").read_text() == \
        (tmp_path / "local" / "ablation.md").read_text()


def test_ctrl_c_stops_a_serial_sweep(monkeypatch):
    from jacctl_eval import sweep

    done = []
    monkeypatch.setattr(sweep, "run_job", lambda job: {"error": "interrupted", "job": job})
    with pytest.raises(KeyboardInterrupt):
        sweep.run_local(["a", "b", "c"], 1, done.append)
    assert [r["job"] for r in done] == ["a"]  # the next runs never start
