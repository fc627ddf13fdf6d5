"""The pen pivoted about its tip in front of the virtual webcam (``jacctl serve --pivot``).

`jacctl calibrate tip` finds the pen-marker-to-tip offset from marker poses taken while
the pen turns about its tip, which stays put (on hardware: the tip in a dimple on the
desk, the pen tilted by hand). With ``--pivot`` the virtual hand's physics stops and the
pen alone is posed kinematically: its tip held where the grasp put it, the pen tilted
about it through a fixed sequence (upright, then 8-20 deg toward several azimuths), a new
pose every ``hold`` s, cycled for as long as the server runs. The fingers stay where they
were (they are drawn, but nothing collides: the pen passes through them where it leans
into them, and a view where they hide the marker is one the calibration does not find).
The pen and its marker are the scene's, rendered and detected like every frame, so what
the calibration should find is the scene's own offset: the ``tip.json`` the server writes.
"""

from __future__ import annotations

import mujoco
import numpy as np

from jacctl_hands.rotations import mat_from_quat, mul_quat

#: (tilt (deg), azimuth of the tilt (deg)): upright, then leaning about the tip toward +x
#: and +y (orca-sim's desk camera: leaning toward -x or -y hides the marker in the hand)
POSES = ((0, 0), (15, 0), (15, 90), (20, 45), (20, 135), (12, 20), (18, 110), (10, 60),
         (8, 180), (8, 270), (20, 0), (20, 90))


class Pivot:
    """Poses the pen of an open MuJoCo hand about its tip (see the module docstring)."""

    def __init__(self, hand, hold: float = 0.6):
        m, d = hand.model, hand.data
        self.hold = hold
        j = int(m.body_jntadr[hand.pen_body])
        if j < 0 or m.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError("the pen is not a free body: it cannot be posed")
        self.qadr = int(m.jnt_qposadr[j])
        self.pos0 = d.qpos[self.qadr:self.qadr + 3].copy()
        self.quat0 = d.qpos[self.qadr + 3:self.qadr + 7].copy()
        self.tip = d.site_xpos[hand.tip_id].copy()  # the pivot, fixed in the world
        self.dadr = int(m.jnt_dofadr[j])

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The pen body's (position, quaternion) at ``t`` s into the sequence."""
        tilt, az = POSES[int(t // self.hold) % len(POSES)]
        a = np.radians(az)
        axis = np.array([-np.sin(a), np.cos(a), 0.0])  # tilting the top toward azimuth az
        half = np.radians(tilt) / 2
        q = np.concatenate([[np.cos(half)], np.sin(half) * axis])  # about the tip
        pos = self.tip + mat_from_quat(q) @ (self.pos0 - self.tip)
        return pos, mul_quat(q, self.quat0)

    def apply(self, m, d, t: float) -> None:
        """Set the pen's pose for ``t`` and recompute the kinematics (no dynamics)."""
        pos, quat = self.pose(t)
        d.qpos[self.qadr:self.qadr + 3] = pos
        d.qpos[self.qadr + 3:self.qadr + 7] = quat
        d.qvel[self.dadr:self.dadr + 6] = 0.0
        mujoco.mj_kinematics(m, d)
