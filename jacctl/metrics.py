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
