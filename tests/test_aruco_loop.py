"""The loop closed through rendered camera images of the simulated Shadow Hand."""

import numpy as np
import pytest

import jacctl
from jacctl import Plugin, PluginManager, hookimpl
from jacctl.runlog import load_steps
from jacctl_plugins.aruco.sensor import ArucoSensor

pytestmark = pytest.mark.slow


def test_vision_closes_the_loop(tmp_path):
    res = jacctl.run(sensor="aruco", seed=2, duration=5, out=tmp_path / "v")
    s = res.summary
    assert s["status"] == "completed", s["reason"]
    # errors against the true tip; the controller only ever saw the camera's estimate
    assert s["metrics_source"] == "true tip"
    assert s["metrics"]["mean_xy_mm"] < 0.6, s["metrics"]
    assert s["sensor_stats"]["frames"] > 0
    steps = load_steps(tmp_path / "v")
    rate = (len(steps["t"]) - 1) / (steps["t"][-1] - steps["t"][0])
    assert rate >= 15.0  # the loop keeps 15 Hz or better in simulated time
    meas = np.column_stack([steps["x_x"], steps["x_y"]])
    true = np.column_stack([steps["x_true_x"], steps["x_true_y"]])
    assert np.abs(meas - true).max() > 0  # it really measured (not the truth)


class CoveredCamera(ArucoSensor):
    """The real sensor whose lens is covered 4 s into the run: frames go black."""

    def open(self, hand, rng):
        super().open(hand, rng)
        grab = self.source.grab

        def covered(region=None):
            t, img = grab(region)
            return (t, np.zeros_like(img)) if t - self.t0 > 4.0 else (t, img)

        self.source.grab = covered


class _Plugins:
    @hookimpl
    def jacctl_plugins(self):
        return [Plugin("sensor", "covered", CoveredCamera)]


def test_losing_the_marker_holds_the_hand_and_aborts(tmp_path):
    pm = PluginManager()
    pm.register(_Plugins())
    res = jacctl.run(sensor="covered", out=tmp_path / "c", manager=pm)
    s = res.summary
    assert s["status"] == "aborted"
    assert "stale" in s["reason"]
    steps = load_steps(tmp_path / "c")
    assert 3.5 < steps["t"].max() < 4.6  # the log stops when the marker is lost
