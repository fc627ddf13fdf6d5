"""A hand-free test scene for the ``aruco`` sensor: a desk and a free pen moved by a script.

Used by the tests, ``bench/bench_perception.py`` and docs/perception.md. The pen's
pose is set directly (no physics), so rendered frames of a known motion come out
the same on every machine.
"""

from __future__ import annotations

import mujoco
import numpy as np

from jacctl import HandInfo, SimulatedHand


def pen_scene(pen_length: float = 0.13, pen_radius: float = 0.007, **marker_kw):
    """``(MjSpec, geometry)``: a desk (top at z = 0), a free pen (body ``pen``, site
    ``pen_tip`` at its lower end) and the markers and desk camera of
    :func:`jacctl_hands.markers.add_markers` (``marker_kw`` passed on)."""
    from jacctl_hands.markers import add_markers

    s = mujoco.MjSpec()
    s.modelname = "aruco_pen_scene"
    # no shadows, like the hands' scenes (a shadow map costs ~35 ms per render on llvmpipe)
    s.worldbody.add_light(pos=[0, -0.3, 1.0], dir=[0, 0.3, -1], diffuse=[0.7, 0.7, 0.7],
                          castshadow=False)
    s.worldbody.add_geom(name="desk", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.3, 0.01],
                         pos=[0, 0, -0.01], rgba=[0.55, 0.45, 0.35, 1])
    pen = s.worldbody.add_body(name="pen", pos=[0.02, 0.03, pen_length / 2 + 0.005])
    pen.add_freejoint(name="pen_free")
    pen.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                 size=[pen_radius, pen_length / 2 - pen_radius, 0], rgba=[0.1, 0.3, 0.8, 1])
    pen.add_site(name="pen_tip", pos=[0, 0, -pen_length / 2])
    kw = dict(desk_origin=(-0.1, -0.06, 0.0))
    kw.update(marker_kw)
    geom = add_markers(s, "pen", **kw)
    return s, geom


def circle_motion(center=(0.02, 0.03, 0.002), radius=0.01, omega=0.5, tilt=0.35):
    """Tip on a horizontal circle; the pen leans ``tilt`` rad towards the camera and sways."""
    center = np.asarray(center, float)

    def motion(t: float):
        tip = center + radius * np.array([np.cos(omega * t), np.sin(omega * t), 0.0])
        ax = np.array([0.1 * np.cos(0.3 * t), tilt + 0.1 * np.sin(0.7 * t), 0.0])
        q = np.zeros(4)
        mujoco.mju_axisAngle2Quat(q, ax / np.linalg.norm(ax), float(np.linalg.norm(ax)))
        return tip, q

    return motion


class ScriptedPenHand(SimulatedHand):
    """A 'hand' that only moves the free pen along ``motion(t) -> (tip, quat)``."""

    def __init__(self, model: mujoco.MjModel, motion=None):
        self.model, self.data = model, mujoco.MjData(model)
        self.motion = motion or circle_motion()
        self.tip_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "pen_tip")
        self.L = -float(model.site_pos[self.tip_id][2])
        self.advance(0.0)

    def advance(self, t: float) -> None:
        tip, quat = self.motion(t)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, quat)
        self.data.qpos[:3] = tip + R.reshape(3, 3)[:, 2] * self.L
        self.data.qpos[3:7] = quat
        self.data.time = t
        mujoco.mj_forward(self.model, self.data)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def open(self, rng):
        self.info = HandInfo(joints=("none",), lower=-np.ones(1), upper=np.ones(1),
                             max_rate=np.ones(1), q_grip=np.zeros(1), grip_poses=np.zeros((1, 1)))
        return self.info

    def read(self):
        return np.zeros(1), np.zeros(1)

    def command(self, q) -> None:
        pass

    def true_tip(self):
        return self.data.site_xpos[self.tip_id].copy()
