"""The Catmull-Rom excitation sweep: through the poses, C1, at rest at both ends."""

import numpy as np

from jacctl.excitation import CatmullRomSweep


def test_sweep_visits_every_pose_and_returns():
    rng = np.random.default_rng(0)
    q0, poses = np.zeros(4), rng.normal(0, 0.1, (6, 4))
    s = CatmullRomSweep(q0, poses, 14.0)  # 7 segments of 2 s
    np.testing.assert_allclose(s(0.0), q0)
    for k, pose in enumerate(poses, start=1):
        np.testing.assert_allclose(s(2.0 * k), pose, atol=1e-12)
    np.testing.assert_allclose(s(14.0), q0)
    np.testing.assert_allclose(s(100.0), q0)


def test_sweep_is_c1_and_starts_and_ends_at_rest():
    rng = np.random.default_rng(1)
    s = CatmullRomSweep(np.zeros(3), rng.normal(0, 0.1, (6, 3)), 14.0)
    h = 1e-6
    for t in (2.0, 4.0, 6.0, 8.0, 10.0, 12.0):
        left = (s(t) - s(t - h)) / h
        right = (s(t + h) - s(t)) / h
        np.testing.assert_allclose(left, right, atol=1e-4)
        assert np.linalg.norm(right) > 1e-3  # velocity does not vanish at waypoints
    assert np.linalg.norm((s(h) - s(0)) / h) < 1e-4
    assert np.linalg.norm((s(14.0) - s(14.0 - h)) / h) < 1e-4
