"""The ground-truth sensor on the real simulated Shadow hand: timing, noise and faults."""

import numpy as np
import pytest

from jacctl import Hand, JacctlError
from jacctl_hands.shadow import ShadowHand
from jacctl_plugins.ground_truth import GroundTruthSensor


def opened(**cfg):
    hand = ShadowHand()
    hand.open(np.random.default_rng(0))
    sensor = GroundTruthSensor(GroundTruthSensor.Config(**cfg))
    sensor.open(hand, np.random.default_rng(1))
    return hand, sensor


def test_rate_latency_and_capture_timestamps():
    hand, sensor = opened(rate=25.0, latency=0.06, noise=0.0)
    times = []
    for _ in range(10):
        m = sensor.read()
        times.append(m.t)
        assert hand.time == pytest.approx(m.t + 0.06, abs=1e-9)  # delivered after the latency
        np.testing.assert_array_equal(m.x, m.truth)  # noise off: the true tip at capture
    np.testing.assert_allclose(np.diff(times), 0.04, atol=1e-9)


def test_noise_dropouts_and_outliers_have_the_set_statistics():
    hand, sensor = opened(noise=1e-4, dropouts=0.2, outliers=0.1, outlier_size=0.01)
    ms = [sensor.read() for _ in range(1000)]
    valid = np.array([m.valid for m in ms])
    assert 0.15 < 1 - valid.mean() < 0.25
    err = np.array([m.x - m.truth for m in ms])
    gross = np.abs(err).max(axis=1) > 1e-3
    assert 0.06 < gross.mean() < 0.14
    assert np.std(err[~gross]) == pytest.approx(1e-4, rel=0.15)


def test_refuses_a_hand_without_simulation():
    class Real(Hand):  # a hardware hand: no simulation time to advance
        open = read = command = lambda *a: None

    with pytest.raises(JacctlError, match="needs a simulated hand"):
        GroundTruthSensor().check(Real())
