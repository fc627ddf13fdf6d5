"""Safety limits: small objects the loop applies, in order, to every joint command.

Each limit maps the proposed next command ``q_next`` (given the last command sent,
``q_cmd``, and the step's time ``dt``) to a command it allows::

    q = q_next
    for limit in limits:
        q = limit.apply(q, q_cmd, dt)

The loop builds its list once a hand is open (:func:`default_limits`), from the
hand's :class:`~jacctl.HandInfo`:

1. :class:`Finite`: a command with NaN or inf raises :class:`UnsafeCommand` (the loop
   holds the hand and ends the run "aborted" with the reason); nothing later sees it;
2. :class:`RateLimit`: ``|q_i - q_cmd_i| <= max_rate_i * min(dt, period)``, where
   ``period`` is the sensor's nominal period, so a sensor that stalls and resumes
   cannot open a bigger step;
3. :class:`RangeLimit`: ``lower <= q <= upper``;
4. :class:`GripBox`: ``|q - q_grip| <= grip_box`` where the hand sets a grip box;

then every limit in ``HandInfo.limits`` and in ``Hand.limits(info)``, in that order.
A hand adds its own as any object with ``apply(q_next, q_cmd, dt) -> q``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np


class UnsafeCommand(Exception):
    """A command the limits refuse outright (not finite); the run stops with the reason."""


class Limit(Protocol):
    def apply(self, q_next: np.ndarray, q_cmd: np.ndarray, dt: float) -> np.ndarray:
        """The command this limit allows for ``q_next``, given the last command ``q_cmd``."""


class Finite:
    """Refuses a command with a non-finite entry: raises :class:`UnsafeCommand`."""

    def __init__(self, joints: Sequence[str] = ()):
        self.joints = tuple(joints)

    def apply(self, q_next, q_cmd, dt):
        bad = ~np.isfinite(q_next)
        if bad.any():
            names = [self.joints[i] if i < len(self.joints) else str(i)
                     for i in np.flatnonzero(bad)[:3]]
            raise UnsafeCommand(f"non-finite joint command ({', '.join(names)}"
                                f"{', ...' if bad.sum() > 3 else ''}); hand held still")
        return q_next


class RateLimit:
    """Per-joint step bound ``max_rate * min(dt, period)`` (rad); ``period`` is the
    sensor's nominal period (None: ``dt`` alone)."""

    def __init__(self, max_rate: np.ndarray, period: float | None = None):
        self.max_rate = np.asarray(max_rate, float)
        self.period = period

    def apply(self, q_next, q_cmd, dt):
        h = dt if self.period is None else min(dt, self.period)
        lim = self.max_rate * max(h, 0.0)
        return q_cmd + np.clip(q_next - q_cmd, -lim, lim)


class RangeLimit:
    """The joint command range ``[lower, upper]`` (rad)."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray):
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)

    def apply(self, q_next, q_cmd, dt):
        return np.clip(q_next, self.lower, self.upper)


class GripBox:
    """Keeps each command within ``box`` (rad) of the grip pose ``q_grip``: a model-free
    bound that keeps the fingers where the grasp holds."""

    def __init__(self, q_grip: np.ndarray, box: np.ndarray):
        self.q_grip, self.box = np.asarray(q_grip, float), np.asarray(box, float)

    def apply(self, q_next, q_cmd, dt):
        return np.clip(q_next, self.q_grip - self.box, self.q_grip + self.box)


def default_limits(info, period: float | None = None, extra: Sequence = ()) -> list:
    """The loop's limits for a hand with ``info`` (see the module docstring)."""
    out: list = [Finite(info.joints), RateLimit(info.max_rate, period),
                 RangeLimit(info.lower, info.upper)]
    if info.grip_box is not None:
        out.append(GripBox(info.q_grip, info.grip_box))
    return out + list(getattr(info, "limits", ()) or ()) + list(extra)


def apply_limits(limits: Sequence, q_next: np.ndarray, q_cmd: np.ndarray,
                 dt: float) -> np.ndarray:
    q = np.asarray(q_next, float)
    for limit in limits:
        q = limit.apply(q, q_cmd, dt)
    if not np.isfinite(q).all():  # a hand's own limit that broke it
        raise UnsafeCommand("a limit returned a non-finite joint command; hand held still")
    return q
