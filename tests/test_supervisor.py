"""The supervisor: a stale sensor or Ctrl-C holds the hand, ends the run, keeps the log."""

import json

import numpy as np
import pytest

import jacctl
from jacctl import Measurement, Plugin, PluginManager, hookimpl

from jacctl_plugins.ground_truth import GroundTruthSensor

pytestmark = pytest.mark.slow


class DyingSensor(GroundTruthSensor):
    """The real ground-truth sensor, except that it stops delivering after 4 s."""

    def read(self):
        m = super().read()
        return Measurement(m.t, m.x, valid=m.t < 4.0)


class _Plugins:
    @hookimpl
    def jacctl_plugins(self):
        return [Plugin("sensor", "dying", DyingSensor)]


def test_stale_sensor_holds_the_hand_and_aborts(tmp_path):
    pm = PluginManager()
    pm.register(_Plugins())
    res = jacctl.run(sensor="dying", out=tmp_path / "r", manager=pm)
    s = res.summary
    assert s["status"] == "aborted"
    assert "stale" in s["reason"] and "held" in s["reason"]
    # the log survived and stops where the sensor died
    steps = jacctl.load_run(tmp_path / "r").steps
    assert 3.9 < steps["t"].max() <= 4.0  # captures are stamped with the simulation time
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["status"] == "aborted"
    assert (tmp_path / "r" / "config.toml").exists()


def test_ctrl_c_aborts_keeps_the_log_and_goes_on_to_the_caller(tmp_path):
    def progress(t, total, phase, err):
        if t > 5.0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):  # a script looping over runs stops here
        jacctl.run(out=tmp_path / "r", progress=progress)
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["status"] == "aborted"
    assert "interrupted" in s["reason"]
    steps = jacctl.load_run(tmp_path / "r").steps
    assert steps["t"].max() == pytest.approx(5.0, abs=0.05)
    assert s["steps"] == len(steps["t"]) > 200
    assert not (tmp_path / "r" / ".lock").exists()
    # the hand was left holding its last command
    hand_ctrl = np.array([v[-1] for k, v in steps.items() if k.startswith("q_cmd_")])
    assert np.all(np.isfinite(hand_ctrl))
