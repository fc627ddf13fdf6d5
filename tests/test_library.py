"""The core as a library in another project's loop (docs/library.md): examples/library_loop.py,
a 3-link planar arm in numpy, driven through the public names only."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import jacctl

ROOT = Path(__file__).resolve().parents[1]


def _example():
    spec = importlib.util.spec_from_file_location("library_loop",
                                                  ROOT / "examples" / "library_loop.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("seed", [40, 41])
def test_the_arm_learns_its_jacobian_and_tracks_the_circle(seed):
    """What docs/library.md promises: J within 10 % of the true one after the excitation,
    mean tip error under 0.05 mm and the largest under 0.5 mm (seeds 10-29 measured
    1.7-7.3 %, 0.032-0.035 mm, 0.26-0.36 mm)."""
    r = _example().run(seed)
    assert r["J_error_after_excitation"] < 0.10, r
    assert r["mean_mm"] < 0.05 and r["max_mm"] < 0.5, r


def test_the_plant_and_its_true_jacobian_agree():
    """The check above is only as good as the arm's own J: against finite differences."""
    ex = _example()
    arm = ex.PlanarArm(ex.Q0)
    J = arm.jacobian()
    h = 1e-6
    fd = np.array([(arm.tip(ex.Q0 + h * e) - arm.tip(ex.Q0 - h * e)) / (2 * h)
                   for e in np.eye(3)]).T
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-9)


def test_plant_info_is_what_the_controller_needs():
    from jacctl_plugins import DampedPinvController

    info = jacctl.HandInfo.for_plant(3, "xy", q0=[0.1, 0.2, 0.3], max_rate=0.5)
    assert info.n == 3 and info.axes == [0, 1] and info.grip_poses.shape == (0, 3)
    assert np.all(info.max_rate == 0.5) and np.all(np.isinf(info.lower))
    ctrl = DampedPinvController()
    ctrl.reset(info, info.q_grip)
    J = np.array([[0.3, 0.2, 0.1], [0.0, 0.2, 0.1]])
    q = ctrl.step(J, np.zeros(2), np.array([1e-3, 0.0]), np.zeros(2), info.q_grip,
                  info.q_grip, 0.02)
    assert q.shape == (3,) and (J @ (q - info.q_grip))[0] > 0  # toward the reference
    for bad in [dict(task_axes="yx"), dict(task_axes="xyzz"), dict(q0=[0.0, 0.0])]:
        with pytest.raises(jacctl.ConfigError):
            jacctl.HandInfo.for_plant(3, **bad)


def test_the_documented_names_are_the_public_ones():
    import jacctl_plugins

    doc = (ROOT / "docs" / "library.md").read_text()
    for name in jacctl_plugins.__all__:
        assert f"`{name}" in doc and hasattr(jacctl_plugins, name), name
    for name in ("HandInfo", "Timing", "CatmullRomSweep", "RateLimit", "RangeLimit"):
        assert name in jacctl.__all__ and f"`{name}" in doc, name
