"""Tracking metrics over the tracking phase (names as in ``summary.json``).

With e = x* - x (reference minus the true tip where the hand knows it, else the
measured tip), all in mm:

* ``mean_xy_mm``, ``rmse_xy_mm``, ``p95_xy_mm``, ``max_xy_mm``: of the in-plane norm |e_xy|
  (the paper's metric, Table II);
* ``rmse_xyz_mm``: RMS of |e| over x, y, z (the paper's simulated-hand metric);
* ``std_x_mm``, ``std_y_mm``: standard deviation of each in-plane error component;
* ``z_drift_mm``: largest |z(t) - z(t_0)| of the tip over tracking (the uncontrolled
  height drift when the task is xy).
"""

from __future__ import annotations

import numpy as np

NAMES = (
    "mean_xy_mm", "rmse_xy_mm", "p95_xy_mm", "max_xy_mm",
    "rmse_xyz_mm", "std_x_mm", "std_y_mm", "z_drift_mm",
)


def tracking_metrics(x_ref: np.ndarray, x: np.ndarray) -> dict[str, float | None]:
    """Metrics of tip positions ``x`` (T, 3) against references ``x_ref`` (T, 3), in metres."""
    x_ref, x = np.asarray(x_ref, float), np.asarray(x, float)
    if len(x) == 0 or not np.isfinite(x).all():
        return {k: None for k in NAMES}
    e = 1e3 * (x_ref - x)
    exy = np.linalg.norm(e[:, :2], axis=1)
    z = 1e3 * x[:, 2]
    return {
        "mean_xy_mm": float(exy.mean()),
        "rmse_xy_mm": float(np.sqrt(np.mean(exy**2))),
        "p95_xy_mm": float(np.percentile(exy, 95)),
        "max_xy_mm": float(exy.max()),
        "rmse_xyz_mm": float(np.sqrt(np.mean(np.sum(e**2, axis=1)))),
        "std_x_mm": float(e[:, 0].std()),
        "std_y_mm": float(e[:, 1].std()),
        "z_drift_mm": float(np.abs(z - z[0]).max()),
    }


def recovery(t: np.ndarray, x_ref: np.ndarray, x: np.ndarray, t_event: float,
             threshold_mm: float = 1.0, hold_s: float = 2.0) -> dict[str, float | bool | None]:
    """How tracking came back after a disturbance at ``t_event``.

    ``peak_mm``: the largest in-plane error after the event; ``recover_s``: time from
    the peak until the error is below ``threshold_mm`` and stays there for ``hold_s``
    (None if it never does); ``recovered``: whether that happened.
    """
    after = np.asarray(t) >= t_event
    if not after.any():
        return {"t_event_s": t_event, "peak_mm": None, "recover_s": None, "recovered": False}
    e = 1e3 * np.linalg.norm((np.asarray(x_ref) - np.asarray(x))[after, :2], axis=1)
    ta = np.asarray(t)[after]
    i = int(np.argmax(e))
    below = e[i:] < threshold_mm
    recover_s = None
    for k in np.flatnonzero(below):
        j = i + k
        later = (ta >= ta[j]) & (ta <= ta[j] + hold_s)
        if ta[-1] >= ta[j] + hold_s and np.all(e[later] < threshold_mm):
            recover_s = float(ta[j] - ta[i])
            break
    return {"t_event_s": t_event, "peak_mm": float(e[i]), "peak_at_s": float(ta[i]),
            "recover_s": recover_s, "recovered": recover_s is not None}
