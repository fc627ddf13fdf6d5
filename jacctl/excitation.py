"""The excitation sweep (paper Sec. III-C): a C1 Catmull-Rom spline through grip poses.

The sweep starts and ends at the grip pose q0 at rest and passes through the
hand's K grasp-preserving poses at equal time intervals. Interior tangents are
the uniform Catmull-Rom ones, m_i = (w_{i+1} - w_{i-1}) / 2, so the velocity is
continuous at every waypoint (unlike piecewise-linear interpolation) and does not
vanish there (unlike smoothstep), which excites the estimator better.
"""

from __future__ import annotations

import numpy as np


class CatmullRomSweep:
    """q(t) for t in [0, duration]: q0 -> poses[0] -> ... -> poses[-1] -> q0, then q0."""

    def __init__(self, q0: np.ndarray, poses: np.ndarray, duration: float):
        q0 = np.asarray(q0, float)
        poses = np.asarray(poses, float).reshape(-1, q0.size)
        self.waypoints = np.vstack([q0, poses, q0])
        w = self.waypoints
        tangents = np.zeros_like(w)  # at rest at both ends
        tangents[1:-1] = 0.5 * (w[2:] - w[:-2])
        self.tangents = tangents
        self.duration = float(duration)
        self.segments = len(w) - 1

    def __call__(self, t: float) -> np.ndarray:
        if self.duration <= 0 or self.segments == 0 or t >= self.duration:
            return self.waypoints[-1].copy()
        s = max(t, 0.0) / self.duration * self.segments
        i = min(int(s), self.segments - 1)
        u = s - i
        h00 = 2 * u**3 - 3 * u**2 + 1
        h10 = u**3 - 2 * u**2 + u
        h01 = -2 * u**3 + 3 * u**2
        h11 = u**3 - u**2
        w, m = self.waypoints, self.tangents
        return h00 * w[i] + h10 * m[i] + h01 * w[i + 1] + h11 * m[i + 1]
