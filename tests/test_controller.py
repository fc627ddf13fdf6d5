"""The damped pseudo-inverse, its nullspace projector, and the controller's limits."""

import numpy as np
import pytest

from jacctl import HandInfo
from jacctl_plugins.damped_pinv import DampedPinvController, damped_pinv


def info(n=6, rate=0.5, lower=-1.0, upper=1.0):
    return HandInfo(
        joints=tuple(f"j{i}" for i in range(n)), lower=np.full(n, lower),
        upper=np.full(n, upper), max_rate=np.full(n, rate), q_grip=np.zeros(n),
        grip_poses=np.zeros((1, n)), task_axes="xy",
    )


@pytest.fixture
def J():
    return np.random.default_rng(3).normal(0, 0.05, (2, 6))


def test_damped_pinv_matches_numpy(J):
    eps = 0.004
    ref = J.T @ np.linalg.inv(J @ J.T + eps * np.eye(2))
    np.testing.assert_allclose(damped_pinv(J, eps), ref, rtol=1e-10)
    np.testing.assert_allclose(damped_pinv(J, 0.0), np.linalg.pinv(J), rtol=1e-8)


def test_nullspace_projection_is_orthogonal_to_the_task(J):
    Jp = damped_pinv(J, 0.0)
    N = np.eye(6) - Jp @ J
    np.testing.assert_allclose(J @ N, 0.0, atol=1e-12)  # posture moves don't move the tip
    np.testing.assert_allclose(N @ N, N, atol=1e-12)  # a projector
    np.testing.assert_allclose(N, N.T, atol=1e-12)  # an orthogonal one
    np.testing.assert_allclose(N @ Jp, 0.0, atol=1e-12)  # orthogonal to the task space
    # with damping the projection is approximate: J N = eps (J J^T + eps I)^-1 J
    eps = 0.004
    Nd = np.eye(6) - damped_pinv(J, eps) @ J
    expected = eps * np.linalg.inv(J @ J.T + eps * np.eye(2)) @ J
    np.testing.assert_allclose(J @ Nd, expected, atol=1e-12)


def make(**kw):
    c = DampedPinvController(DampedPinvController.Config(**kw))
    c.reset(info(), np.zeros(6))
    return c


def test_proportional_step_moves_the_tip_toward_the_reference(J):
    c = make(kp=5.0, ki=0.0, kd=0.0, k_pb=0.0, eps=0.0, smoothing=0.0, max_rate=100.0)
    x, x_ref = np.zeros(2), np.array([1e-4, -2e-4])
    q = c.step(J, x, x_ref, np.zeros(2), np.zeros(6), np.zeros(6), 0.02)
    np.testing.assert_allclose(J @ q, 5.0 * (x_ref - x) * 0.02, rtol=1e-9)


def test_rate_clip_and_low_pass_leave_the_joint_range_to_the_loop(J):
    dt = 0.02
    c = make(kp=1e4, smoothing=0.2, max_rate=0.5, k_pb=0.0)
    x_ref = np.array([0.01, 0.0])
    q1 = c.step(J, np.zeros(2), x_ref, np.zeros(2), np.zeros(6), np.zeros(6), dt)
    # every raw increment saturates at 0.5 rad/s * dt; the low-pass passes 80 % of it
    assert np.all(np.abs(q1) <= 0.8 * 0.5 * dt + 1e-15)
    assert np.isclose(np.abs(q1).max(), 0.8 * 0.5 * dt)
    q2 = c.step(J, np.zeros(2), x_ref, np.zeros(2), q1, q1, dt)
    dq2 = q2 - q1
    raw = np.sign(dq2) * 0.5 * dt  # still saturated, same direction
    np.testing.assert_allclose(dq2[np.abs(dq2) > 1e-6], (0.8 * raw + 0.2 * q1)[np.abs(dq2) > 1e-6])
    # the joint range is the loop's limit (jacctl.limits), not clipped a second time here
    q = np.full(6, 0.999)
    out = c.step(J, np.zeros(2), x_ref, np.zeros(2), q, q, dt)
    assert np.any(out > 1.0)
    from jacctl.loop import guard

    assert np.all(np.abs(guard(out, q, c.info, dt)) <= 1.0)


def test_integral_is_clamped(J):
    c = make(kp=0.0, ki=1.0, i_clip=1e-3, k_pb=0.0)
    for _ in range(1000):
        c.step(J, np.zeros(2), np.array([0.01, -0.01]), np.zeros(2), np.zeros(6), np.zeros(6), 0.02)
    np.testing.assert_allclose(c.integral, [1e-3, -1e-3])


def test_posture_term_only_acts_in_the_nullspace(J):
    c = make(kp=0.0, ki=0.0, k_pb=1.0, eps=0.0, smoothing=0.0, max_rate=100.0)
    q_cmd = np.random.default_rng(1).normal(0, 0.1, 6)
    q = c.step(J, np.zeros(2), np.zeros(2), np.zeros(2), q_cmd, q_cmd, 0.02)
    dq = q - q_cmd
    np.testing.assert_allclose(J @ dq, 0.0, atol=1e-12)  # no tip motion
    assert dq @ (-q_cmd) > 0  # and it pulls toward q0 = 0


def test_guard_rate_limit_range_and_grip_box():
    from dataclasses import replace

    from jacctl.loop import guard

    hi = info(n=3, rate=1.0, lower=-0.5, upper=0.5)
    q = np.zeros(3)
    out = guard(np.array([1.0, -1.0, 0.001]), q, hi, dt=0.01)
    np.testing.assert_allclose(out, [0.01, -0.01, 0.001])  # 1 rad/s for 10 ms
    out = guard(np.array([0.6, -0.6, 0.0]), np.array([0.495, -0.495, 0.0]), hi, dt=1.0)
    np.testing.assert_allclose(out, [0.5, -0.5, 0.0])  # the joint range
    boxed = replace(hi, grip_box=np.array([0.1, 0.2, 0.3]))
    out = guard(np.array([0.4, -0.4, 0.4]), np.zeros(3), boxed, dt=1.0)
    np.testing.assert_allclose(out, [0.1, -0.2, 0.3])  # the grip box around q_grip = 0


@pytest.mark.parametrize("period, age, plant, kp, ki", [
    (0.02, 0.0, 0.0, 10.0, 4.0),       # 50 Hz, no latency: the configured gains
    (1 / 15, 1 / 15, 0.0, 10.0, 4.0),  # 15 Hz, one frame late: 1.6 / 0.133 > 10
    (1 / 15, 2 / 15, 0.0, 8.0, 4.0),   # two frames late: Kp = 1.6 / 0.2
    (0.02, 0.0, 0.3, 5.0, 4.0),        # joints lagging 0.3 s (soft orca-sim): T 0.32 s
    (0.5, 0.5, 0.0, 1.6, 1.152),       # T = 1 s: Ki limited to 0.45 Kp^2
])
def test_gains_fall_with_the_measured_loop_delay(period, age, plant, kp, ki, J):
    from jacctl import Timing

    c = DampedPinvController(DampedPinvController.Config(kp=10.0, ki=4.0))
    c.set_timing(Timing(period=period, age=age, age_p95=age, plant=plant))
    c.reset(info(), np.zeros(6))
    assert (c.kp, c.ki) == (pytest.approx(kp), pytest.approx(ki))
    # and the law uses them: a unit error with no integral yet moves v by Kp' (+ Ki' dt e)
    dt = 1e-3
    e = np.array([1e-4, 0.0])
    v = c.kp * e + c.ki * e * dt
    dq = c.step(J, np.zeros(2), e, np.zeros(2), np.zeros(6), np.zeros(6), dt)
    eps = 0.01 * np.sum(J * J) / 2  # the default damping: eps_rel 0.01 of trace(J J^T) / m
    np.testing.assert_allclose(dq, np.clip(0.8 * damped_pinv(J, eps) @ v * dt,
                                           -0.5 * dt, 0.5 * dt), rtol=1e-9)


def test_damping_is_relative_to_the_J_it_inverts(J):
    # the same hand scaled 10x: the same joint motion for 10x the tip velocity (eps follows)
    c = make(kp=1.0, ki=0.0, k_pb=0.0, smoothing=0.0, max_rate=100.0)
    big = make(kp=1.0, ki=0.0, k_pb=0.0, smoothing=0.0, max_rate=100.0)
    e = np.array([1e-4, -2e-4])
    dq = c.step(J, np.zeros(2), e, np.zeros(2), np.zeros(6), np.zeros(6), 0.01)
    dq_big = big.step(10 * J, np.zeros(2), 10 * e, np.zeros(2), np.zeros(6), np.zeros(6), 0.01)
    np.testing.assert_allclose(dq_big, dq, rtol=1e-9)
    fixed = make(kp=1.0, ki=0.0, k_pb=0.0, smoothing=0.0, max_rate=100.0, eps=0.0)
    dq0 = fixed.step(J, np.zeros(2), e, np.zeros(2), np.zeros(6), np.zeros(6), 0.01)
    assert np.linalg.norm(dq) < np.linalg.norm(dq0)  # damped: a shorter step than J+'s


def test_damping_follows_the_measured_scale_not_the_learned_j():
    """A learned J that still underestimates one direction (at the start of tracking) gets
    the damping of the J the excitation measured, so the command along that direction stays
    bounded; damping relative to the learned J (the fallback without a measured scale)
    would invert the weak direction at full gain."""
    from jacctl import Timing

    n, s = 6, 0.02  # J's measured scale: rms entry 0.02 m/rad
    U = np.linalg.qr(np.random.default_rng(5).normal(size=(n, 2)))[0]
    # learned so far: a third of the true size along one direction, 1 mm/rad along the other
    J = np.array([[0.3 * s * np.sqrt(n), 0.0], [0.0, 0.001]]) @ U.T
    e = np.array([0.0, 1e-4])  # an error along the underestimated direction
    steps = {}
    for scale in (s, 0.0):
        c = DampedPinvController(DampedPinvController.Config(
            ki=0.0, k_pb=0.0, smoothing=0.0, max_rate=100.0))
        c.set_timing(Timing(period=0.02, age=0.0, age_p95=0.0, scale=scale))
        c.reset(info(n), np.zeros(n))
        assert c.eps == pytest.approx(0.01 * n * s**2) if scale else c.eps < 0
        steps[scale] = np.linalg.norm(c.step(J, np.zeros(2), e, np.zeros(2), np.zeros(n),
                                             np.zeros(n), 0.02))
    # damping 2.4e-5 measured against 1.1e-6 relative: ~12x less motion along it
    assert steps[s] < steps[0.0] / 10
