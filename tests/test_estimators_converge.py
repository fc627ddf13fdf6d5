"""Both estimators recover a known J from a noisy linear system, and track a change."""

import numpy as np
import pytest

from jacctl_plugins.kalman import KalmanEstimator
from jacctl_plugins.rls import RLSEstimator

M, N = 3, 13


def excite(est, J_true, steps, rng, noise=1e-4):
    for _ in range(steps):
        qdot = rng.normal(0.0, 0.05, N)  # ~1e-3 rad increments at 50 Hz
        xdot = J_true @ qdot + rng.normal(0.0, noise, M)
        est.update(qdot, xdot, qdot)
    return np.linalg.norm(est.J - J_true) / np.linalg.norm(J_true)


@pytest.mark.parametrize(
    "est",
    [
        RLSEstimator(RLSEstimator.Config(r=1e-3, p_init=10.0, p_floor=0.1, forgetting=0.999)),
        KalmanEstimator(KalmanEstimator.Config(r=1e-3, p_init=10.0, q=1e-4)),
    ],
    ids=["rls", "kalman"],
)
def test_converges_on_noisy_linear_plant(est):
    rng = np.random.default_rng(7)
    J_true = rng.normal(0.0, 0.05, (M, N))  # ~5 cm lever arms
    est.reset(M, N)
    err0 = np.linalg.norm(est.J - J_true) / np.linalg.norm(J_true)
    assert err0 == pytest.approx(1.0)
    err = excite(est, J_true, 3000, rng)
    assert err < 0.05, err
    # a changed plant is tracked thanks to forgetting / process noise
    J_new = J_true + rng.normal(0.0, 0.02, (M, N))
    err_new = excite(est, J_new, 3000, rng)
    assert err_new < 0.08, err_new


def test_kalman_gate_and_shape():
    est = KalmanEstimator()
    est.reset(2, 4)
    assert not est.update(np.ones(4), np.ones(2), np.zeros(4))
    assert est.J.shape == (2, 4) and not est.J.any()
    assert est.update(np.ones(4), np.ones(2), np.ones(4))
    assert est.J.any()
    np.testing.assert_allclose(est.P, est.P.T)
