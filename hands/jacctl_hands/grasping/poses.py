"""The settled command-space Jacobian and the grip poses of the excitation.

:func:`command_jacobian` measures J (3 x N, m/rad) by central differences: each
controlled command is moved by +-delta from the settled grasp, the scene runs
``settle_s``, and J[:, k] = (tip(+delta) - tip(-delta)) / (2 delta). From it,
:func:`grip_poses` makes six small grasp-preserving poses, each the weighted least-norm
command for a 3 mm tip displacement: q_k = q0 + W J^T (J W J^T)^-1 dx_k.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .scene import GraspScene


def command_jacobian(S: GraspScene, qpos, ctrl, delta=0.01, settle_s=0.5):
    """3 x N finite-difference map from controlled command to the settled tip (m/rad)."""
    J = np.zeros((3, len(S.ids)))
    for k, a in enumerate(S.ids):
        tips = []
        for sgn in (1.0, -1.0):
            d = S.data(qpos, ctrl)
            d.ctrl[a] += sgn * delta
            mujoco.mj_step(S.m, d, nstep=int(settle_s / S.m.opt.timestep))
            tips.append(S.tip(d))
        J[:, k] = (tips[0] - tips[1]) / (2 * delta)
    return J


#: tip displacement directions of the six poses; consecutive poses differ so the
#: sweep's velocities span all three axes
POSE_DIRECTIONS = np.array([[1, 0, 1], [0, 1, -1], [-1, 0, 1], [0, -1, -1], [1, 1, 0],
                            [-1, -1, 0]], float) / np.sqrt(2)


def grip_poses(J, q0, amplitude=0.003, weights=None, axes="xyz", max_dq=0.05):
    """q0 + W J^T (J W J^T)^-1 dx for each of :data:`POSE_DIRECTIONS` (on ``axes``),
    each scaled down so no joint moves more than ``max_dq`` (rad) from q0."""
    rows = ["xyz".index(a) for a in axes]
    Jt = J[rows]
    W = np.diag(weights if weights is not None else np.ones(J.shape[1]))
    Jw = W @ Jt.T @ np.linalg.inv(Jt @ W @ Jt.T)
    out = []
    for dx in POSE_DIRECTIONS:
        dq = Jw @ (amplitude * dx[rows])
        out.append(q0 + dq * min(1.0, max_dq / (np.abs(dq).max() + 1e-12)))
    return np.array(out)
