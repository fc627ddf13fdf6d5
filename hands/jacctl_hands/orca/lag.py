"""Command-to-motion lag of the ORCA hand, measured from its own command stream.

Every streamed tick records the command written and the joints read back. The lag is the
delay ``d`` that best maps the command onto the reading, per joint up to a constant offset
(a squeezing finger sits a steady distance from its command)::

    d* = argmin_d  sum_j sum_t (q_j(t) - c_j(t - d) - b_j)^2,   b_j = mean_t(q_j - c_j(t - d))

over ``d`` in [0, ``max_lag``] in ``step`` increments, ``c(t - d)`` interpolated linearly.
For a servo that follows its command as a first-order lag of time constant tau, d* ~ tau.
``fit`` is the share of the readings' variance (about their means) the delayed command
explains at d*: near 1 when the joints follow, low when they do not (a stalled joint).
"""

from __future__ import annotations

import numpy as np


def command_lag(t, cmd, q, max_lag: float = 0.3, step: float = 0.005) -> dict:
    """``{"lag_ms", "fit", "ticks"}`` from tick times (s), commands and readings (T, N)."""
    t, cmd, q = np.asarray(t, float), np.asarray(cmd, float), np.asarray(q, float)
    keep = t >= t[0] + max_lag if t.size else t.astype(bool)
    if t.size < 50 or keep.sum() < 20:
        return {"lag_ms": None, "fit": None, "ticks": int(t.size)}
    qk = q[keep]
    var = float(np.sum((qk - qk.mean(0)) ** 2))
    best = (np.inf, 0.0)
    for d in np.arange(0.0, max_lag + 1e-12, step):
        c = np.column_stack([np.interp(t[keep] - d, t, cmd[:, j]) for j in range(cmd.shape[1])])
        r = qk - c
        sse = float(np.sum((r - r.mean(0)) ** 2))
        if sse < best[0]:
            best = (sse, d)
    fit = 1.0 - best[0] / var if var > 0 else None
    return {"lag_ms": round(1e3 * float(best[1]), 1),
            "fit": None if fit is None else round(float(fit), 4),
            "ticks": int(t.size)}
