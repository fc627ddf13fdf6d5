"""Tasks ``flower``, ``heart`` and ``star``: closed shapes at constant tangential speed.

Each shape is scaled so that its larger extent is ``size`` and placed like every
path task (see :mod:`jacctl_tasks.paths`: centred in the reach box measured during
the excitation, or starting at the tip with ``place = "tip"``). ``loops`` repeats the
closed shape; the speed only ramps at the very start and end (and, for the heart and
the star, at their corners).

* ``flower``: the polar curve r(th) = R (1 + a cos(n th)) / (1 + a), ``petals`` = n,
  ``depth`` = a; starts at the tip of the first petal (on +x) and runs counter-clockwise.
  Smooth everywhere.
* ``heart``: x = 16 sin^3 s, y = 13 cos s - 5 cos 2s - 2 cos 3s - cos 4s (the classic
  heart curve); starts at the notch at the top, runs clockwise down the right lobe to
  the point and up the left lobe. The notch and the point are corners (the pen slows).
* ``star``: a ``points``-pointed star outline, inner radius ``inner`` x outer; starts
  at the top point, runs clockwise; every vertex is a corner.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from jacctl import Plugin, hookimpl, param

from .paths import Curve, Drawing, Line, PathConfig, PathTask, Stroke, normalise


class _Shape(PathTask):
    def drawing(self) -> Drawing:
        segs = self.segments() * self.config.loops
        return Drawing([normalise([Stroke(segs, self.what)], self.config.size)])

    def segments(self):
        raise NotImplementedError


class FlowerTask(_Shape):
    """A flower (rounded petals around a centre) at constant tangential speed."""

    what = "flower"

    @dataclass(frozen=True)
    class Config(PathConfig):
        size: float = param(0.005, "larger extent of the shape (m)", "(0, 0.2]")
        petals: int = param(5, "number of petals", "[2, 12]")
        depth: float = param(0.35, "petal depth a in r = R(1 + a cos n th)/(1 + a)", "(0, 1)")
        loops: int = param(1, "times round the shape", "[1, 100]")

    def segments(self):
        n, a = self.config.petals, self.config.depth

        def f(u):
            th = 2 * np.pi * u
            r = (1 + a * np.cos(n * th)) / (1 + a)
            return np.column_stack([r * np.cos(th), r * np.sin(th)])

        return [Curve(f)]


class HeartTask(_Shape):
    """A heart (the classic sin^3 heart curve) at constant tangential speed."""

    what = "heart"

    @dataclass(frozen=True)
    class Config(PathConfig):
        size: float = param(0.005, "larger extent of the shape (m)", "(0, 0.2]")
        loops: int = param(1, "times round the shape", "[1, 100]")

    def segments(self):
        def half(s0):
            def f(u):
                s = s0 + np.pi * u
                x = 16 * np.sin(s) ** 3
                y = 13 * np.cos(s) - 5 * np.cos(2 * s) - 2 * np.cos(3 * s) - np.cos(4 * s)
                return np.column_stack([x, y])
            return Curve(f)

        return [half(0.0), half(np.pi)]  # right lobe down to the point, left lobe up


class StarTask(_Shape):
    """A star outline with straight edges at constant tangential speed."""

    what = "star"

    @dataclass(frozen=True)
    class Config(PathConfig):
        size: float = param(0.005, "larger extent of the shape (m)", "(0, 0.2]")
        points: int = param(5, "number of points", "[3, 12]")
        inner: float = param(0.45, "inner radius as a fraction of the outer", "(0, 1)")
        loops: int = param(1, "times round the shape", "[1, 100]")

    def segments(self):
        n, k = self.config.points, self.config.inner
        vs = []
        for i in range(2 * n + 1):
            th = math.pi / 2 - i * math.pi / n  # clockwise from the top point
            r = 1.0 if i % 2 == 0 else k
            vs.append((r * math.cos(th), r * math.sin(th)))
        return [Line(a, b) for a, b in itertools.pairwise(vs)]


@hookimpl
def jacctl_plugins():
    return [Plugin("task", "flower", FlowerTask), Plugin("task", "heart", HeartTask),
            Plugin("task", "star", StarTask)]
