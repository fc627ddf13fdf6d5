"""Summaries of real simulated runs match a recomputation from their steps.csv (issue 12)."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

import jacctl
from jacctl import Plugin, PluginManager, hookimpl
from jacctl.metrics import tracking_metrics
from jacctl_plugins.ground_truth import GroundTruthSensor

pytestmark = pytest.mark.slow
SHORT = {"run": {"settle_s": 0.5, "sweep_s": 3.0, "excite_settle_s": 1.0, "duration": 2.0}}


class NoTruthSensor(GroundTruthSensor):
    """Ground truth that leaves Measurement.truth unset: the loop asks hand.true_tip()."""

    def read(self):
        m = super().read()
        return dataclasses.replace(m, truth=None)


class _Plugins:
    @hookimpl
    def jacctl_plugins(self):
        return [Plugin("sensor", "no-truth", NoTruthSensor)]


def _check(res):
    data = jacctl.load_run(res.path)
    s, st = data.summary, data.steps
    assert s["steps"] == data.rows == len(st["t"])
    m = st["phase"] == 2
    ref = np.column_stack([st[f"x_ref_{a}"][m] for a in "xyz"])
    best = np.column_stack([st[f"x_true_{a}"][m] for a in "xyz"])
    assert s["metrics_source"] == "true tip" and np.ptp(best[:, 0]) > 1e-5
    for k, v in tracking_metrics(ref, best).items():
        assert s["metrics"][k] == pytest.approx(v, rel=1e-9), k


@pytest.mark.parametrize("hand", ["shadow", "wuji", "orca-sim"])
def test_every_builtin_hand(tmp_path, hand):
    _check(jacctl.run(hand=hand, set=SHORT, out=tmp_path / hand, figures=False))


def test_a_sensor_that_sets_no_truth(tmp_path):
    pm = PluginManager()
    pm.register(_Plugins())
    _check(jacctl.run(sensor="no-truth", set=SHORT, out=tmp_path / "r", manager=pm,
                      figures=False))


def test_a_refusal_after_the_excitation_exits_1_with_the_rows(tmp_path):
    r = subprocess.run([sys.executable, "-m", "jacctl.cli", "run", "--task", "letters",
                        "--text", "ABCDEFGHIJKLMNOP", "--set", "task.layout=line",
                        "--set", "task.fit=refuse", "--set", "task.height=0.006",
                        "--quiet", "--no-figures",
                        "--out", str(tmp_path / "r")], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["status"] == "aborted" and "measured during the excitation" in s["reason"]
    assert s["steps"] > 900 and s["steps"] == jacctl.load_run(tmp_path / "r").rows
