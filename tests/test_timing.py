"""Timing in the loop: the command history, the pairing of cause and effect under a known
delay, the predictor, and timestamp faults (docs/architecture.md, "Timing")."""

import dataclasses

import numpy as np
import pytest
from fakes import N, LinearHand

from jacctl import JacctlError, Loop, Measurement, RunConfig, Sensor
from jacctl.timing import CommandHistory, TimingMeter
from jacctl_plugins.damped_pinv import DampedPinvController
from jacctl_plugins.ground_truth import GroundTruthSensor
from jacctl_plugins.kalman import KalmanEstimator
from jacctl_plugins.rls import RLSEstimator
from jacctl_tasks.circle import CircleTask



class PlantHand(LinearHand):
    """The linear test hand with a given J (3 x N), controlled in xyz, through random poses."""

    def __init__(self, J):
        super().__init__()
        self.A = np.asarray(J, float)

    def open(self, rng):
        super().open(rng)
        self.info = dataclasses.replace(self.info, task_axes="xyz",
                                        grip_poses=rng.uniform(-0.05, 0.05, (6, N)),
                                        max_rate=np.full(N, 2.0))
        return self.info


class Filtered(GroundTruthSensor):
    """Delivers x with a slow, smooth error (a tracker's lag-like drift) and the exact tip
    as ``raw``: what a filtered camera gives the loop."""

    def read(self):
        m = super().read()
        drift = 2e-3 * np.sin(0.7 * m.t + np.arange(3))  # correlated over seconds
        return dataclasses.replace(m, x=m.x + drift, raw=m.x)


def learned_J(pairing, latency, rate=15.0, seed=3, pair_s=-1.0, sensor_cls=GroundTruthSensor):
    J = np.random.default_rng(seed).normal(0.0, 0.05, (3, N))
    hand = PlantHand(J)
    sensor = sensor_cls(sensor_cls.Config(rate=rate, latency=latency, noise=0.0))
    # a full-covariance estimator: least squares, exact on a noise-free linear plant
    est = KalmanEstimator(KalmanEstimator.Config(r=1e-8, p_init=1.0, q=0.0))
    run = RunConfig(seed=seed, settle_s=0.2, sweep_s=6.0, excite_settle_s=0.0, duration=0.1,
                    pairing=pairing, pair_s=pair_s)
    loop = Loop(hand, sensor, est, DampedPinvController(), CircleTask(), run)
    loop.run()
    if pairing == "history":  # the pairs spanned pair_s (default: the delay), in captures
        span = pair_s if pair_s >= 0 else 1 / rate + latency
        assert loop.meter.timing().span == pytest.approx(max(1, round(span * rate)) / rate)
    return np.linalg.norm(est.J - J) / np.linalg.norm(J)


def test_pairing_learns_the_true_J_behind_a_two_frame_delay():
    assert learned_J("history", latency=2 / 15) < 1e-4  # pairs spanning the delay, 3 captures
    assert learned_J("history", latency=2 / 15, pair_s=0.0) < 1e-4  # consecutive captures
    # the last increment is not what caused the motion measured two frames later
    assert learned_J("last", latency=2 / 15) > 0.1
    # with no delay and consecutive pairs the two pairings are the same thing
    assert learned_J("last", latency=0.0) == pytest.approx(
        learned_J("history", latency=0.0, pair_s=0.0))


def test_J_is_learned_from_the_raw_measurement_not_the_filtered_one():
    # x carries a smooth 2 mm error; raw is exact: the estimate is as good as without it
    assert learned_J("history", latency=1 / 15, sensor_cls=Filtered) < 1e-4


def test_history_gives_the_command_in_effect_strictly_before_a_time():
    h = CommandHistory(0.0, np.zeros(2))
    h.add(1.0, np.array([1.0, 0.0]))
    h.add(2.0, np.array([1.0, 2.0]))
    np.testing.assert_array_equal(h.at(1.0), [0.0, 0.0])  # sent at the capture: acts after it
    np.testing.assert_array_equal(h.at(1.5), [1.0, 0.0])
    np.testing.assert_array_equal(h.moved(0.5, 2.5), [1.0, 2.0])
    np.testing.assert_array_equal(h.moved(1.5), [0.0, 2.0])  # since 1.5, up to the last command
    h.forget_before(1.5)
    np.testing.assert_array_equal(h.at(1.5), [1.0, 0.0])
    with pytest.raises(ValueError, match="backwards"):
        h.add(1.0, np.zeros(2))


def test_prediction_moves_the_delayed_tip_by_the_commands_sent_since_capture():
    # a tip measured at t = 1.0; since then the joints were commanded by (+0.01, -0.02)
    h = CommandHistory(0.0, np.array([0.1, 0.1]))
    h.add(1.05, np.array([0.11, 0.1]))
    h.add(1.10, np.array([0.11, 0.08]))
    J = np.array([[0.05, 0.0], [0.01, 0.03]])
    x = np.array([0.002, -0.001])
    # by hand: J @ (0.01, -0.02) = (0.0005, 0.0001 - 0.0006) = (0.0005, -0.0005)
    np.testing.assert_allclose(x + J @ h.moved(1.0), [0.0025, -0.0015], atol=1e-12)


class Stamped(Sensor):
    """Replays fixed capture times on a simulated hand (for timestamp faults)."""

    def __init__(self, times, latency=0.0):
        self.times, self.latency = list(times), latency

    period = 0.02

    def open(self, hand, rng):
        self.hand, self.i = hand, 0

    def read(self):
        t = self.times[min(self.i, len(self.times) - 1)]
        self.i += 1
        self.hand.advance(max(self.hand.time, t + self.latency))
        return Measurement(t=t, x=self.hand.true_tip(), truth=self.hand.true_tip())

    @property
    def max_latency(self):
        return self.latency


def test_timestamps_that_run_backwards_or_jump_are_counted_and_not_data():
    meter = TimingMeter(0.02)
    assert meter.interval_ok(0.02) and not meter.interval_ok(0.0)
    assert not meter.interval_ok(-0.01) and not meter.interval_ok(5.0)
    assert (meter.backwards, meter.jumps) == (2, 1)
    times = list(np.arange(0, 0.5, 0.02)) + [0.3, 10.0] + list(10.02 + np.arange(0, 1, 0.02))
    hand = PlantHand(np.full((3, N), 0.01))
    run = RunConfig(settle_s=0.1, sweep_s=0.5, excite_settle_s=0.0, duration=0.2)
    out = Loop(hand, Stamped(times), RLSEstimator(), DampedPinvController(), CircleTask(),
               run).run()
    assert out.timing["timestamps_backwards"] >= 1 and out.timing["timestamp_jumps"] == 1
    assert out.timing["age_median_s"] == pytest.approx(0.0, abs=1e-9)


def test_a_latency_beyond_the_stale_limit_fails_before_the_hand_moves():
    hand = PlantHand(np.full((3, N), 0.01))
    loop = Loop(hand, Stamped([0.0], latency=0.8), RLSEstimator(), DampedPinvController(),
                CircleTask(), RunConfig(stale_s=0.5))
    with pytest.raises(JacctlError, match=r"0\.8 s after capture.*stale_s=0\.5"):
        loop.run()
    assert hand.time == 0.0 and not hand.q.any()


def test_meter_measures_the_tip_noise_not_the_motion():
    from jacctl.timing import TimingMeter

    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(0.04, 0.09, 3000))  # uneven capture intervals
    path = np.stack([2e-3 * np.sin(0.4 * t), 1e-3 * t, np.zeros_like(t)], 1)  # mm/s motion
    for noise in (0.0, 5e-5):
        meter = TimingMeter(1 / 15)
        for k, (tk, xk) in enumerate(zip(t, path + rng.normal(0, noise, path.shape))):
            meter.tip(tk, xk, consecutive=k != 1500)  # one break in the chain
        assert meter.noise == pytest.approx(noise, rel=0.05, abs=1e-7)
        assert meter.timing().noise == meter.noise


def test_gate_rejects_a_frame_far_from_the_prediction_and_resyncs_on_the_next():
    """One frame far off is an outlier; a disagreement that outlasts the resync is not."""
    from jacctl.timing import OutlierGate

    gate = OutlierGate(k=10.0)
    rng = np.random.default_rng(0)
    assert all(gate.accept(d) for d in np.abs(rng.normal(0.0, 1e-4, 40)))
    assert not gate.accept(5e-3)  # 50 noise medians off: an outlier
    assert gate.accept(1e-4)  # the next frame agrees again: it was one
    assert not gate.accept(5e-3) and gate.accept(5e-3)  # a second in a row: resync
    # ... the disagreement lasts: the plant, not the sensor; the gate stands aside (it
    # rejected every other frame of it before, and J, starved of pairs, never caught up)
    assert all(gate.accept(d) for d in [5e-3, 4e-3, 3e-3])
    assert gate.accept(1e-4) and gate.rejected == 2  # agreement again re-arms it
    assert not gate.accept(5e-3) and gate.rejected == 3
    assert gate.accept(1e-4)
    assert gate.accept(float("nan"))  # nothing to judge (the last frame saw no tag) ...
    assert not gate.accept(5e-3)  # ... and it does not blind the gate
    patient = OutlierGate(k=10.0, resync=2)
    assert all(patient.accept(1e-4) for _ in range(40))
    assert [patient.accept(5e-3) for _ in range(3)] == [False, False, True]
    off = OutlierGate(k=0.0)
    assert all(off.accept(d) for d in [1e-4] * 40 + [1.0, 1.0, 1.0])


def _tracked_error(outliers: float, outlier_gate: float = 10.0):
    """Mean tip error while tracking a circle on the linear plant at 15 Hz, one frame late,
    50 um noise, with a fraction of frames 5 mm off."""
    J = np.random.default_rng(5).normal(0.0, 0.05, (3, N))
    sensor = GroundTruthSensor(GroundTruthSensor.Config(
        rate=15.0, latency=1 / 15, noise=5e-5, outliers=outliers, outlier_size=0.005))
    run = RunConfig(seed=2, settle_s=1.0, sweep_s=6.0, excite_settle_s=1.0, duration=40.0,
                    outlier_gate=outlier_gate)
    err = []

    def on_step(s):
        if s.phase == 2:
            err.append(np.linalg.norm(s.x_true - s.x_ref))

    est = RLSEstimator(RLSEstimator.Config(p_init=3e-3, p_floor=3e-4))  # J ~ 0.05 m/rad
    ctl = DampedPinvController()  # the gate works from the excitation on: no pinned damping
    out = Loop(PlantHand(J), sensor, est, ctl, CircleTask(), run, on_step=on_step).run()
    return float(np.mean(err)), out


def test_gate_keeps_gross_outliers_out_of_control_and_estimation():
    clean, _ = _tracked_error(0.0)
    gated, out = _tracked_error(0.03)  # 3 % of the frames 5 mm off
    assert out.status == "completed"
    assert 0.5 * 0.03 * 40 * 15 < out.timing["frames_rejected"] < 2 * 0.03 * 40 * 15
    assert gated < 1.6 * clean
    ungated, off = _tracked_error(0.03, outlier_gate=0.0)
    assert off.timing["frames_rejected"] == 0
    assert off.status == "diverged" or ungated > 2 * gated  # what the outliers do unguarded


class Coasting(GroundTruthSensor):
    """A camera whose tracker takes in one bad frame (a 3 mm pose error) every 3 s and then
    coasts on it: the next three frames carry no observation (``raw`` NaN) and ``x`` is its
    filter's extrapolation, the bad frame's jump continued each frame (orca-sim through the
    camera, seed 3666, 2 mm a frame)."""

    def read(self):
        m = super().read()
        k = getattr(self, "_k", 0)
        self._k = k + 1
        phase = k % 45  # 3 s at 15 Hz
        if k < 150 or phase > 3:  # from 10 s on (tracking): clean frames between the events
            self._last = m.x
            return m
        if phase == 0:
            self._jump = np.array([3e-3, 2e-3, 0.0])
            self._bad = self._last + self._jump
            return dataclasses.replace(m, x=self._bad.copy())  # seen: raw is x
        self._bad = self._bad + self._jump * 0.6  # coasting on the filter's velocity
        return dataclasses.replace(m, x=self._bad.copy(), raw=np.full(3, np.nan))


def test_frames_without_an_observation_are_controlled_on_the_commands_not_the_coast():
    """A frame the gate refuses, then frames with no observation whose ``x`` is the
    sensor's coast from that frame: the loop controls on the last frame it trusted and the
    commands since, so the tip stays on the circle (it followed the coast 5-13 mm away,
    orca-sim seed 3666, and lost the pen)."""
    J = np.random.default_rng(5).normal(0.0, 0.05, (3, N))
    sensor = Coasting(Coasting.Config(rate=15.0, latency=1 / 15, noise=5e-5))
    run = RunConfig(seed=2, settle_s=1.0, sweep_s=6.0, excite_settle_s=1.0, duration=24.0)
    err = []

    def on_step(s):
        if s.phase == 2:
            err.append(np.linalg.norm(s.x_true - s.x_ref))

    est = RLSEstimator(RLSEstimator.Config(p_init=3e-3, p_floor=3e-4))
    out = Loop(PlantHand(J), sensor, est, DampedPinvController(), CircleTask(), run,
               on_step=on_step).run()
    assert out.status == "completed", out.reason
    assert out.timing["frames_rejected"] >= 6  # each of the 7 bad frames refused
    # the tip never followed a coast: 0.24 mm at worst, 10.9 mm when the loop controlled on
    # the sensor's x through the frames without an observation
    assert max(err) < 1e-3, max(err)


class DepthQuiet(GroundTruthSensor):
    """A camera far noisier across than in depth: 100 um per axis in x and y, 1 um in z."""

    def read(self):
        m = super().read()
        rng = self._aniso = getattr(self, "_aniso", np.random.default_rng(4))
        return dataclasses.replace(m, x=m.x + rng.normal(0.0, [1e-4, 1e-4, 1e-6]))


def test_the_tip_noise_is_measured_on_the_task_axes():
    """An xy task's J and rls's r concern the x and y of the tip: a camera quieter in depth
    (orca-sim's desk camera: 72 / 51 um across, 25 um in z) must not pull the measured noise
    down. Measured over all three axes, 100 um across and 1 um in depth read as ~60 um."""
    hand = LinearHand()  # task axes xy
    sensor = DepthQuiet(DepthQuiet.Config(rate=30.0, noise=0.0))
    run = RunConfig(seed=1, settle_s=1.0, sweep_s=4.0, excite_settle_s=0.0, duration=5.0)
    out = Loop(hand, sensor, RLSEstimator(), DampedPinvController(), CircleTask(), run).run()
    assert out.timing["tip_noise_m"] == pytest.approx(1e-4, rel=0.15)
