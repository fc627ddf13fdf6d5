"""Safety limits as objects (jacctl.limits): each alone, and the loop's ordered list."""

from dataclasses import replace

import numpy as np
import pytest

from jacctl import GripBox, HandInfo, RangeLimit, RateLimit, UnsafeCommand
from jacctl.limits import Finite, apply_limits, default_limits
from jacctl.loop import guard


def info(n=3, **kw):
    base = HandInfo(joints=tuple(f"j{i}" for i in range(n)), lower=np.full(n, -0.5),
                    upper=np.full(n, 0.5), max_rate=np.full(n, 1.0), q_grip=np.zeros(n),
                    grip_poses=np.zeros((1, n)))
    return replace(base, **kw)


def test_each_limit_alone():
    q = np.zeros(3)
    np.testing.assert_allclose(RateLimit(np.ones(3)).apply(np.array([1, -1, 0.001]), q, 0.01),
                               [0.01, -0.01, 0.001])
    np.testing.assert_allclose(RangeLimit(-np.ones(3), np.ones(3)).apply(
        np.array([2.0, -2.0, 0.3]), q, 0.01), [1, -1, 0.3])
    np.testing.assert_allclose(GripBox(np.full(3, 0.1), np.full(3, 0.05)).apply(
        np.array([0.0, 0.2, 0.12]), q, 0.01), [0.05, 0.15, 0.12])
    with pytest.raises(UnsafeCommand, match=r"non-finite joint command \(j1\)"):
        Finite(("j0", "j1", "j2")).apply(np.array([0.0, np.nan, 0.0]), q, 0.01)


def test_the_guard_refuses_nan_and_inf():
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(UnsafeCommand):
            guard(np.array([0.0, bad, 0.0]), np.zeros(3), info(), 0.02)


def test_a_stalled_sensor_does_not_open_a_bigger_step():
    """The rate bound uses the nominal period, not the time since the last measurement."""
    limits = default_limits(info(), period=0.02)
    out = apply_limits(limits, np.full(3, 0.4), np.zeros(3), dt=1.0)  # 1 s without updates
    np.testing.assert_allclose(out, 0.02)  # 1 rad/s x 20 ms, not x 1 s
    out = apply_limits(limits, np.full(3, 0.4), np.zeros(3), dt=0.01)  # an early frame
    np.testing.assert_allclose(out, 0.01)


def test_limits_apply_in_order_and_a_hand_may_add_its_own():
    class NoNegative:
        def apply(self, q_next, q_cmd, dt):
            return np.maximum(q_next, 0.0)

    hi = info(grip_box=np.array([0.1, 0.2, 0.3]), limits=(NoNegative(),))
    limits = default_limits(hi, period=1.0)
    assert [type(lim).__name__ for lim in limits] == [
        "Finite", "RateLimit", "RangeLimit", "GripBox", "NoNegative"]
    out = apply_limits(limits, np.array([0.4, -0.4, 0.4]), np.zeros(3), 1.0)
    np.testing.assert_allclose(out, [0.1, 0.0, 0.3])
