"""Fingertip pads: where on each fingertip body the pen is to be touched.

A pad is a surface point of the fingertip's collision geoms, ``frac`` of the way from
the distal joint to the fingertip, on the side the joint flexes toward, with the outward
surface normal there. The fingertip is the description's ``[tip_sites]`` site, or else
the point of the body's collision geoms farthest from its joint: mesh vertices, or the
surface points of a primitive (box corners; the ends and rims of a capsule or cylinder;
the axis points of a sphere or ellipsoid).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from jacctl import JacctlError

from .scene import Scene


def joint_chain(m, body, allowed):
    """Hinge/slide joints of the ancestors of ``body`` whose dofs are in ``allowed``."""
    out = []
    b = body
    while b > 0:
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            if j in allowed:
                out.append(j)
        b = m.body_parentid[b]
    return out[::-1]


def _primitive_points(m, g) -> np.ndarray:
    """Surface points of a primitive geom in its own frame that bound its extent."""
    t, (a, b, c) = int(m.geom_type[g]), m.geom_size[g]
    G = mujoco.mjtGeom
    if t == G.mjGEOM_BOX:
        return np.array([[x, y, z] for x in (-a, a) for y in (-b, b) for z in (-c, c)])
    if t in (G.mjGEOM_CAPSULE, G.mjGEOM_CYLINDER):
        ring = [[x, y, z] for z in (-b, b) for x, y in ((a, 0), (-a, 0), (0, a), (0, -a))]
        ends = [[0, 0, b + a], [0, 0, -b - a]] if t == G.mjGEOM_CAPSULE else []
        return np.array(ring + ends, float)
    if t == G.mjGEOM_ELLIPSOID:
        return np.array([[a, 0, 0], [-a, 0, 0], [0, b, 0], [0, -b, 0], [0, 0, c], [0, 0, -c]])
    r = m.geom_rbound[g] if t != G.mjGEOM_SPHERE else a
    return r * np.vstack([np.eye(3), -np.eye(3)])


def _geom_points(m, d, g):
    """Points of a geom in the world frame: mesh vertices, or a primitive's surface points."""
    R, p = d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g]
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
        mid = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[mid]: m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    else:
        v = _primitive_points(m, g)
    return v @ R.T + p


@dataclass
class Pad:
    body: int
    point: np.ndarray    # body frame, on the pad surface
    normal: np.ndarray   # body frame, outward from the pad


def find_pads(S: Scene, frac: float = 0.6) -> list[Pad]:
    """The pad of each fingertip body: a surface point ``frac`` of the way from the
    distal joint to the tip, on the side the distal joint flexes toward."""
    m, desc = S.m, S.desc
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    pads = []
    for name, b, geoms in zip([desc.thumb, *desc.fingers], S.finger_bodies, S.finger_geoms):
        j = m.body_jntadr[b]
        if m.body_jntnum[b] < 1:
            raise JacctlError(f"hand {desc.name!r}: fingertip body {name!r} has no joint")
        anchor, axis = m.jnt_pos[j].copy(), m.jnt_axis[j].copy()
        Rb, pb = d.xmat[b].reshape(3, 3), d.xpos[b]
        if name in desc.tip_sites:
            tip = Rb.T @ (d.site(desc.tip_sites[name]).xpos - pb)
        else:
            pts = (np.concatenate([_geom_points(m, d, g) for g in geoms]) - pb) @ Rb
            tip = pts[np.argmax(np.linalg.norm(pts - anchor, axis=1))]
        c = anchor + frac * (tip - anchor)
        n = float(desc.flex_sign.get(name, 1.0)) * np.cross(axis, c - anchor)
        n /= np.linalg.norm(n)
        # ray from outside toward the centre line, onto this body's collision geoms
        start = pb + Rb @ (c + 0.05 * n)
        vec = -(Rb @ n)
        best = None
        for g in geoms:
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                dist = mujoco.mj_rayMesh(m, d, g, start, vec)
            else:
                dist = mujoco.mju_rayGeom(d.geom_xpos[g], d.geom_xmat[g], m.geom_size[g],
                                          start, vec, m.geom_type[g])
            if dist >= 0 and (best is None or dist < best):
                best = dist
        if best is None:
            raise JacctlError(
                f"hand {desc.name!r}: no pad surface found on {name!r} (a ray toward its "
                f"centre line missed its collision geoms); name a site at the fingertip: "
                f"[tip_sites] {name} = \"SITE\", or fix [flex_sign] {name} = -1")
        point = c + (0.05 - best) * n
        pads.append(Pad(b, point, n))
    return pads


