"""The settled command-space Jacobian and the grip poses of the excitation.

:func:`command_jacobian` measures J (3 x N, m/rad) by central differences: each
controlled command is moved by +-delta from the settled grasp, the scene runs
``settle_s``, and J[:, k] = (tip(+delta) - tip(-delta)) / (2 delta). From it,
:func:`grip_poses` makes six small grasp-preserving poses, each the weighted least-norm
command for a 3 mm tip displacement: q_k = q0 + W J^T (J W J^T)^-1 dx_k.
:func:`reach_poses` makes the same six poses sized by a measured reach instead (the
fingers-only grasp, :mod:`.fingers`), so that the excitation sweeps the area the task
writes in: the loop's tasks place their drawing inside the box the tip covered during
the excitation.
"""

from __future__ import annotations

import dataclasses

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


def reach_poses(J, q0, reach_mm: dict, fraction: float, z: float = 0.0005, axes="xyz"):
    """Six grip poses sized by the fingers' measured reach (``reach_mm``: ``+x``, ``-x``,
    ``+y``, ``-y`` in mm, :func:`jacctl_hands.grasping.fingers.reach`): pose k is the
    least-norm command q0 + J^T (J J^T)^-1 dx_k (on ``axes``) for the in-plane direction
    (c_x, c_y) of :data:`POSE_DIRECTIONS` [k] (unit length) carried ``fraction`` of the
    reach on its side, dx_k = fraction (reach[+-x] c_x, reach[+-y] c_y), and the sign of
    its height component times ``z`` (m). The axis poses then reach ``fraction`` of the
    reach box on each side and the diagonal ones lie on the ellipse through them, inside
    the box's corners (where the grip gives first)."""
    rows = ["xyz".index(a) for a in axes]
    Jt = J[rows]
    Jw = Jt.T @ np.linalg.inv(Jt @ Jt.T)
    out = []
    for d in POSE_DIRECTIONS:
        c = d[:2] / np.linalg.norm(d[:2])
        dx = np.array([1e-3 * fraction * reach_mm["+x" if c[0] > 0 else "-x"] * c[0],
                       1e-3 * fraction * reach_mm["+y" if c[1] > 0 else "-y"] * c[1],
                       z * np.sign(d[2])])
        out.append(np.asarray(q0, float) + Jw @ dx[rows])
    return np.array(out)


def poses_for_axes(grasp, axes: str, amplitude: float, max_dq: float):
    """``grasp`` (a :class:`~jacctl_hands.mujoco.Grasp`) with its excitation poses made for
    ``axes`` when its own were made for more (xyz poses, a run on paper that controls xy):
    :func:`grip_poses` from the grasp's own settled Jacobian and grip, with the ``amplitude``
    and ``max_dq`` the grasp search used, on the axes the run controls. An xyz pose spends
    its joint budget on the height too: on Wuji, whose height is its weak direction,
    ``max_dq`` cut the in-plane part of the axis poses to 0.6-1.25 mm while the two in-plane
    diagonals went 3 mm, so the excitation swept a diagonal band, J's other in-plane
    direction came out of it at 1.3 mm/rad against a settled 80, and text on paper
    diverged. Unchanged where the poses are already for ``axes`` or cannot be made (a file
    without its axes, Jacobian or grip)."""
    if (not grasp.axes or not set(axes) < set(grasp.axes) or grasp.jacobian is None
            or grasp.q0 is None):
        return grasp
    poses = grip_poses(grasp.jacobian, grasp.q0, amplitude, axes=axes, max_dq=max_dq)
    return dataclasses.replace(grasp, grip_poses=poses, axes=axes)
