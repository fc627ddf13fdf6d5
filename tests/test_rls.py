"""The paper's RLS estimator against hand-computed updates and a noisy linear plant."""

import numpy as np
import pytest

from jacctl import ConfigError
from jacctl_plugins.rls import RLSEstimator

MOVING = np.array([1.0])  # a measured joint velocity well above the gate


def make(**kw):
    kw.setdefault("adapt_delays", 0.0)  # the paper's update unless a test limits the step
    est = RLSEstimator(RLSEstimator.Config(**kw))
    return est


def test_one_update_by_hand_uses_one_scalar_denominator():
    # p = 0.1 (lambda = 1), r = 0.5, qdot = (1, 1, 1), xdot = 1, J = 0:
    # s = 0.1*1 + 0.1*1 + 0.1*1 + 0.5 = 0.8; J_i = 1 * 0.1 * 1 / 0.8 = 0.125
    # p_i = 0.1 * (1 - 0.1 / 0.8) = 0.0875
    est = make(r=0.5, p_init=0.1, p_floor=0.01, forgetting=1.0, gate=0.0)
    est.reset(1, 3)
    assert est.update(np.ones(3), np.array([1.0]), MOVING)
    np.testing.assert_allclose(est.J, [[0.125, 0.125, 0.125]])
    np.testing.assert_allclose(est.p, [0.0875] * 3)
    # prediction 0.375 < 1: no overshoot. Dividing per joint would give 3 * 0.1/0.6 = 0.5
    # here and, with a small r, approach 3x the target.
    assert est.J @ np.ones(3) == pytest.approx(0.375)


def test_per_joint_division_would_overshoot_but_scalar_does_not():
    est = make(r=1e-4, p_init=0.1, p_floor=0.01, forgetting=1.0, gate=0.0)
    est.reset(1, 3)
    est.update(np.ones(3), np.array([1.0]), MOVING)
    pred = float((est.J @ np.ones(3))[0])
    assert 0.99 < pred <= 1.0  # s = 0.3 + 1e-4 -> pred = 0.3/0.3001
    per_joint = 3 * 0.1 / (0.1 + 1e-4)
    assert per_joint > 2.9  # what the public reference code's update predicts


def test_second_update_with_forgetting_by_hand():
    est = make(r=1.0, p_init=0.5, p_floor=0.01, forgetting=0.5, gate=0.0)
    est.reset(1, 2)
    est.p = np.array([0.1, 0.2])
    est._J = np.array([[1.0, 0.0]])
    # p/lambda = (0.2, 0.4); qdot = (1, 2): s = 0.2 + 1.6 + 1 = 2.8;
    # innovation = 3 - (1*1 + 0*2) = 2; J += 2 * (0.2, 0.8) / 2.8
    # p = (0.2 * (1 - 0.2/2.8), 0.4 * (1 - 1.6/2.8))
    est.update(np.array([1.0, 2.0]), np.array([3.0]), MOVING)
    np.testing.assert_allclose(est.J, [[1 + 0.4 / 2.8, 1.6 / 2.8]])
    np.testing.assert_allclose(est.p, [0.2 * (1 - 0.2 / 2.8), 0.4 * (1 - 1.6 / 2.8)])


def test_covariance_is_clipped_to_floor_and_init():
    est = make(r=1e-6, p_init=0.1, p_floor=0.05, forgetting=0.9, gate=0.0)
    est.reset(1, 2)
    est.update(np.array([1.0, 0.0]), np.array([0.0]), MOVING)
    # joint 0 collapses below the floor and is clipped; joint 1 is only inflated
    # by 1/lambda, above p_init, and is clipped back to p_init
    np.testing.assert_allclose(est.p, [0.05, 0.1])


def test_gate_on_measured_velocity_skips_the_update():
    est = make(gate=0.01)
    est.reset(2, 3)
    assert not est.update(np.ones(3), np.ones(2), np.array([0.005, -0.009, 0.0]))
    np.testing.assert_array_equal(est.J, np.zeros((2, 3)))
    np.testing.assert_array_equal(est.p, np.full(3, est.p_init))
    assert est.update(np.ones(3), np.ones(2), np.array([0.0, -0.02, 0.0]))
    assert np.abs(est.J).sum() > 0


def test_measured_r_follows_the_sensors_noise_and_rate():
    from jacctl import Timing

    est = make()  # r = 0: from the sensor
    est.set_timing(Timing(period=0.02, age=0.0, age_p95=0.0, noise=2e-5))
    assert est.r == pytest.approx(2 * (2e-5 / 0.02) ** 2)  # 2e-6 (m/s)^2
    est.set_timing(Timing(period=1 / 15, age=0.133, age_p95=0.133, noise=1e-4))
    assert est.r == pytest.approx(4.5e-6)  # consecutive pairs
    est.set_timing(Timing(period=1 / 15, age=0.133, age_p95=0.133, noise=1e-4, span=0.2))
    assert est.r == pytest.approx(2 * 1e-8 / (0.2 / 15))  # 3 overlapping pairs: 1.5e-6
    est.set_timing(Timing(period=0.02, age=0.0, age_p95=0.0, noise=0.0))  # noise-free
    assert est.r == pytest.approx(2 * (est.config.noise_floor / 0.02) ** 2)
    fixed = make(r=0.3)
    fixed.set_timing(Timing(period=0.02, age=0.0, age_p95=0.0, noise=1e-4))
    assert fixed.r == 0.3  # a set r is kept


def test_noisier_sensor_moves_J_less_per_update():
    from jacctl import Timing

    steps = []
    for noise in (2e-5, 1e-4):
        est = make(p_init=1e-4, p_floor=1e-4)
        est.reset(1, 2)
        est.set_timing(Timing(period=0.02, age=0.0, age_p95=0.0, noise=noise))
        est.update(np.array([0.05, 0.0]), np.array([1e-3]), MOVING)
        steps.append(float(est.J[0, 0]))
    assert 0 < steps[1] < steps[0] / 5  # 25x the variance: a much smaller step


def test_p_follows_the_scale_of_J_the_loop_measured():
    from jacctl import Timing

    est = make()  # p_init = 0: p_share (0.1) x scale^2, constant (p_floor = p_init)
    est.reset(1, 2)
    before = est.p.copy()
    est.set_timing(Timing(period=0.02, age=0.0, age_p95=0.0, scale=0.05))
    np.testing.assert_allclose(est.p, [0.1 * 0.05**2] * 2)
    assert (est.p_init, est.p_floor) == (pytest.approx(2.5e-4), pytest.approx(2.5e-4))
    assert before[0] == est.P_UNMEASURED  # before the loop measured J's scale
    est.p = np.array([2.5e-4, 1e-4])  # a shape the data gave it: kept, rescaled
    est.set_timing(Timing(period=0.02, age=0.0, age_p95=0.0, scale=0.1))
    np.testing.assert_allclose(est.p, [1e-3, 4e-4])
    own = make(p_init=1e-3, p_floor=1e-4)
    own.reset(1, 2)
    own.set_timing(Timing(period=0.02, age=0.0, age_p95=0.0, scale=0.05))
    np.testing.assert_allclose(own.p, [1e-3] * 2)  # a set p_init is kept


def test_floor_above_init_is_refused():
    with pytest.raises(ConfigError, match="p_floor"):
        make(p_floor=0.2, p_init=0.1)



def test_one_step_absorbs_at_most_its_share_of_the_innovation():
    from jacctl import Timing

    # 15 Hz, one frame late: delay 2 periods; J takes >= 5 delays = 10 updates, so one step
    # takes at most 1/10 of the innovation, however sure of itself the sensor is
    est = make(r=1e-9, p_init=1.0, p_floor=0.01, forgetting=1.0, gate=0.0, adapt_delays=5)
    est.reset(1, 2)
    est.set_timing(Timing(period=1 / 15, age=1 / 15, age_p95=1 / 15))
    assert est.step_max == pytest.approx(0.1)
    qdot = np.array([1.0, 0.5])
    est.update(qdot, np.array([1.0]), MOVING)
    assert (est.J @ qdot)[0] == pytest.approx(0.1)  # plain RLS: 1.25 / (1.25 + 1e-9)
    uncapped = make(r=1e-9, p_init=1.0, p_floor=0.01, forgetting=1.0, gate=0.0, adapt_delays=0)
    uncapped.reset(1, 2)
    uncapped.set_timing(Timing(period=1 / 15, age=1 / 15, age_p95=1 / 15))
    uncapped.update(qdot, np.array([1.0]), MOVING)
    assert (uncapped.J @ qdot)[0] == pytest.approx(1.0)


def test_the_limit_leaves_a_step_that_is_already_small_alone():
    from jacctl import Timing

    # 50 Hz, no latency: at most 1/5; r = 4 h makes the step 1/5 exactly, r = 9 h 1/10
    for r, share in ((4.0, 0.2), (9.0, 0.1)):
        est = make(r=r, p_init=1.0, p_floor=0.01, forgetting=1.0, gate=0.0, adapt_delays=5)
        est.reset(1, 1)
        est.set_timing(Timing(period=0.02, age=0.0, age_p95=0.0))
        est.update(np.array([1.0]), np.array([1.0]), MOVING)
        assert float(est.J[0, 0]) == pytest.approx(share)


def _excite(est, J_true, rng, steps=400):
    """The excitation (every direction), then tracking starts: the loop tells the timing."""
    from jacctl import Timing

    est.reset(*J_true.shape)
    for _ in range(steps):
        qd = rng.normal(0, 0.05, J_true.shape[1])
        est.update(qd, J_true @ qd, MOVING)
    est.set_timing(Timing(period=0.02, age=0.0, age_p95=0.0))


J4 = np.array([[0.05, 0.02, -0.01, 0.03], [0.01, -0.04, 0.03, 0.02]])


@pytest.mark.parametrize("anchor", ["gains", "j"])
def test_a_gain_lost_after_the_excitation_comes_back(anchor):
    """A second of pairs in which the tip did not answer along y (stuck on the sheet) takes
    J's weaker gain away; afterwards the task moves only along x, which no longer excites
    it. With ``anchor`` (gains: a singular value below the excitation's relaxes back; j: J
    relaxes toward the excitation's J) the gain comes back at the forgetting's rate; with
    ``off`` it stays lost, since nothing excites it any more."""
    def run(anchor):
        rng = np.random.default_rng(7)
        est = make(r=1e-6, p_init=2e-4, p_floor=2e-4, forgetting=0.99, gate=0.0,
                   anchor=anchor)
        _excite(est, J4, rng)
        taught = np.linalg.svd(est.J, compute_uv=False)[-1]
        for _ in range(50):  # stuck: the tip does not move along y
            qd = rng.normal(0, 0.05, 4)
            est.update(qd, J4 @ qd * np.array([1.0, 0.0]), MOVING)
        lost = np.linalg.svd(est.J, compute_uv=False)[-1] / taught
        x_only = np.linalg.pinv(J4)[:, 0]  # then the task moves along x alone
        for _ in range(500):
            qd = x_only * rng.normal(0, 0.05)
            est.update(qd, J4 @ qd, MOVING)
        return lost, np.linalg.svd(est.J, compute_uv=False)[-1] / taught

    lost, back = run(anchor)
    assert lost < 0.5 and back > 0.8  # lost while stuck, then relaxed back
    assert run("off")[1] < 0.5  # forgetting toward nothing: what the stick took stays lost


def test_the_gains_anchor_follows_a_j_that_turns_with_the_posture():
    """Where the true J turns (the posture moved the fingers) and keeps its gains, ``gains``
    follows it as closely as no prior does; ``j`` holds the estimate back toward the
    excitation's J (what cost Shadow and Wuji 4-20 % mean xy)."""
    c, s_ = np.cos(0.6), np.sin(0.6)
    turned = np.array([[c, -s_], [s_, c]]) @ J4

    def err(anchor):
        rng = np.random.default_rng(3)
        est = make(r=1e-6, p_init=2e-4, p_floor=2e-4, forgetting=0.99, gate=0.0,
                   anchor=anchor)
        _excite(est, J4, rng)
        for _ in range(600):  # tracking, every direction excited, on the turned J
            qd = rng.normal(0, 0.05, 4)
            est.update(qd, turned @ qd, MOVING)
        return np.linalg.norm(est.J - turned) / np.linalg.norm(turned)

    assert err("off") < 1e-3 and err("gains") < 1e-3  # converged on the turned J
    assert err("j") > 0.02  # held 3.7 % back toward the excitation's
