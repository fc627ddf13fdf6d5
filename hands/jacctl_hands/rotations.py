"""Rotations as MuJoCo stores them: unit quaternions ``(w, x, y, z)`` and 3x3 matrices.

The one set of helpers the scene builders, the grasp pipeline and the markers share.
Conversions go through MuJoCo's own ``mju_*`` functions, so a quaternion written into a
model is the one MuJoCo would compute.
"""

from __future__ import annotations

import mujoco
import numpy as np


def cross3(a, b) -> np.ndarray:
    """``np.cross`` of two 3-vectors, the same products and differences in the same order
    (so the same bits), without its general-axis machinery (~10x quicker; the tripod fit
    places the pen this way some 10^4 times)."""
    a0, a1, a2 = (float(v) for v in a)
    b0, b1, b2 = (float(v) for v in b)
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def quat_from_mat(R) -> np.ndarray:
    """Quaternion of the rotation matrix ``R`` (3x3, or its 9 entries row by row)."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, float).flatten())
    return q


def mat_from_quat(q) -> np.ndarray:
    """3x3 rotation matrix of the quaternion ``q``."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, float))
    return R.reshape(3, 3)


def mul_quat(a, b) -> np.ndarray:
    """The quaternion product ``a * b`` (rotate by ``b``, then by ``a``)."""
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out


def quat_about_z(deg: float) -> np.ndarray:
    """Rotation by ``deg`` degrees about the vertical (+z)."""
    a = np.radians(deg)
    return np.array([np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)])


def rot_y(deg: float) -> np.ndarray:
    """3x3 rotation by ``deg`` degrees about +y."""
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def skew(r) -> np.ndarray:
    """The cross-product matrix: ``skew(r) @ v == cross(r, v)``."""
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


def rotation_onto(a, b) -> np.ndarray:
    """The smallest rotation taking direction ``a`` onto direction ``b`` (Rodrigues):
    R = I + [v]x + [v]x^2 (1 - c) / |v|^2, v = a x b, c = a . b (a, b normalised)."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    v, c = np.cross(a, b), float(a @ b)
    V = skew(v)
    return np.eye(3) + V + V @ V * ((1 - c) / (v @ v))


def quat_from_xyaxes(x, y) -> np.ndarray:
    """Quaternion of the frame whose x axis is ``x`` and whose y axis is ``y`` made
    orthogonal to it (MuJoCo's ``xyaxes``)."""
    x = np.asarray(x, float)
    x = x / np.linalg.norm(x)
    y = np.asarray(y, float)
    y = y - x * (x @ y)
    y = y / np.linalg.norm(y)
    return quat_from_mat(np.column_stack([x, y, np.cross(x, y)]))
