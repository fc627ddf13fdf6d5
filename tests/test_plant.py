"""The loop measures the plant: a first-order lag behind a dead time, from the excitation
(jacctl.timing.PlantMeter), and pairs, predicts and derives its gains with it
(docs/architecture.md, "Timing"). On the linear test plant with soft joints."""

import numpy as np
import pytest
from fakes import N, LaggedHand, LinearHand

from jacctl import Loop, RunConfig
from jacctl.timing import CommandHistory, PlantResponse
from jacctl_plugins.damped_pinv import DampedPinvController
from jacctl_plugins.ground_truth import GroundTruthSensor
from jacctl_plugins.kalman import KalmanEstimator
from jacctl_plugins.rls import RLSEstimator
from jacctl_tasks.circle import CircleTask


def _run(hand, plant=True, sweep_s=6.0, duration=0.1, est=None, seed=1):
    sensor = GroundTruthSensor(GroundTruthSensor.Config(rate=50.0, latency=0.0, noise=0.0))
    run = RunConfig(seed=seed, settle_s=1.0, sweep_s=sweep_s, excite_settle_s=1.0,
                    duration=duration, plant=plant)
    est = est or RLSEstimator(RLSEstimator.Config(p_init=3e-3, p_floor=3e-4))
    loop = Loop(hand, sensor, est, DampedPinvController(), CircleTask(), run)
    return loop, loop.run()


def _J(seed=1):
    return np.random.default_rng(seed).normal(0.0, 0.05, (3, N))


def test_response_superposes_first_order_steps_behind_the_dead_time():
    h = CommandHistory(0.0, np.zeros(1))
    h.add(1.0, np.array([1.0]))
    np.testing.assert_array_equal(h.response(1.5), [1.0])  # no plant: the command in effect
    h.plant = PlantResponse(lag=0.1, dead=0.05)
    assert h.response(1.05)[0] == pytest.approx(0.0)  # still in the dead time
    assert h.response(1.15)[0] == pytest.approx(1 - np.exp(-1.0))  # one lag after it
    h.add(2.0, np.array([3.0]))
    # by hand: 3 - 2 exp(-(2.2 - 2.05) / 0.1) - 1 exp(-(2.2 - 1.05) / 0.1)
    assert h.response(2.2)[0] == pytest.approx(3 - 2 * np.exp(-1.5) - np.exp(-11.5))
    assert h.moved(2.2)[0] == pytest.approx(2 * np.exp(-1.5) + np.exp(-11.5))  # still to come


@pytest.mark.parametrize("lag, dead, backlash", [(0.06, 0.0, 0.0), (0.1, 0.03, 0.002)])
def test_measured_lag_is_within_20_percent_of_the_true_one(lag, dead, backlash):
    loop, out = _run(LaggedHand(_J(), lag=lag, dead=dead, backlash=backlash))
    assert out.timing["plant_lag_s"] + out.timing["plant_dead_s"] == pytest.approx(
        lag + dead, rel=0.2)
    assert out.timing["plant_reached"] == pytest.approx(1.0, abs=0.05)
    assert loop.meter.timing().plant == pytest.approx(lag + dead, rel=0.2)  # in the delay
    off, _ = _run(LaggedHand(_J(), lag=lag, dead=dead, backlash=backlash), plant=False)
    assert off.meter.timing().plant == 0.0  # measured, reported, not used


def test_a_hand_that_reads_back_its_commands_has_no_lag():
    loop, out = _run(LinearHand())
    assert out.timing["plant_lag_s"] == 0.0 and out.timing["plant_dead_s"] == 0.0
    assert loop.meter.timing().delay == pytest.approx(0.02)


def test_regressor_pairs_the_motion_the_joints_made():
    # a full-covariance estimator: least squares, exact when the regressor is the motion
    # that caused the tip's (the joints'), biased when it is the command's
    def err(plant):
        J = _J(3)
        est = KalmanEstimator(KalmanEstimator.Config(r=1e-8, p_init=1.0, q=0.0))
        _run(LaggedHand(J, lag=0.08, dead=0.02), plant=plant, est=est)
        return np.linalg.norm(est.J[:2] - J[:2]) / np.linalg.norm(J[:2])

    assert err(True) < 0.05
    assert err(False) > 3 * err(True)


@pytest.mark.slow
def test_loop_completes_where_it_diverged_without_the_plant_measurement():
    # joints 0.2 s behind their commands (a 0.1 s dead time, a 0.1 s lag, 2 mrad backlash):
    # the gains derived from the sensor's 20 ms alone drive the loop unstable
    def run(plant):
        return _run(LaggedHand(_J(), lag=0.1, dead=0.1, backlash=0.002), plant=plant,
                    sweep_s=10.0, duration=30.0)[1]

    assert run(False).status == "diverged"
    assert run(True).status == "completed"
