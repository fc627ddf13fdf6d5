"""What moved the pen: the in-hand share of the tip's path and each joint group's share.

``in_hand_share`` (docs/hands.md, "What moved the pen"). At the start of tracking the
palm body has pose (R_0, o_0) and the tip is at p_0, at r_0 = R_0^T (p_0 - o_0) in the
palm's frame. At each tracking step k, with palm pose (R_k, o_k) and tip p_k::

    rigid_k    = o_k + R_k r_0 - p_0      # the palm's rigid motion carrying the start grip
    in_hand_k  = p_k - p_0 - rigid_k      # the rest: the tip moving relative to the palm

    in_hand_share = V(in_hand) / (V(in_hand) + V(rigid))

with V(.) the in-plane path variance, the trace of the x-y covariance over the tracking
steps. It is 1 when the palm does not move (a hand with no wrist, or a held wrist) and
falls towards 0 as the wrist carries the tip. Kept as running sums: memory stays flat.

``motion_share``: per joint group g (wrist, thumb, index, ...) from the commanded
increments dq_k and the estimator's J_k (rows: the task axes) of each tracking step::

    share_g = sum_k |J_k[:, g] dq_k[g]|^2 / sum_h sum_k |J_k[:, h] dq_k[h]|^2
"""

from __future__ import annotations

import mujoco
import numpy as np

#: joint group by name (case-insensitive): a prefix or a word in the reported joint name
GROUPS = (("wrist", ("wr", "wrist")), ("thumb", ("th", "thumb")), ("index", ("ff", "index")),
          ("middle", ("mf", "middle")), ("ring", ("rf", "ring")),
          ("little", ("lf", "little", "pinky")))


def joint_group(name: str) -> str:
    """The group of a joint name: ``WRJ1`` -> wrist, ``thumb_mcp`` -> thumb, ``FFJ3`` ->
    index, ``middle_pip`` -> middle; a name that fits none is ``other``."""
    n = name.lower()
    for group, keys in GROUPS:
        if any(n.startswith(k) or k in n.replace("-", "_").split("_") for k in keys):
            return group
    return "other"


def palm_body(model: mujoco.MjModel, actuators, wrist: set[int]) -> int:
    """The body the controlled fingers hang from: the deepest common ancestor of the
    bodies of the controlled, non-wrist, joint-driven actuators (world if none)."""
    chains = []
    for a in actuators:
        if int(a) in wrist or int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            continue
        b, chain = int(model.jnt_bodyid[model.actuator_trnid[a, 0]]), []
        while b > 0:
            b = int(model.body_parentid[b])
            chain.append(b)
        chains.append(chain[::-1])  # world ... parent of the joint's body
    if not chains:
        return 0
    common = 0
    for level in zip(*chains):
        if len(set(level)) > 1:
            break
        common = level[0]
    return common


class InHandMeter:
    """Running sums of the rigid and in-hand parts of the tip's in-plane motion."""

    def __init__(self, palm: int, tip_site: int):
        self.palm, self.tip = palm, tip_site
        self.n = 0
        self.sums = np.zeros((2, 2))   # [rigid, in_hand] x (x, y)
        self.sq = np.zeros((2, 2))
        self.r0 = self.p0 = None

    def start(self, data: mujoco.MjData) -> None:
        R, o = data.xmat[self.palm].reshape(3, 3), data.xpos[self.palm]
        self.p0 = data.site_xpos[self.tip].copy()
        self.r0 = R.T @ (self.p0 - o)

    def add(self, data: mujoco.MjData) -> None:
        if self.r0 is None:
            return
        R, o = data.xmat[self.palm].reshape(3, 3), data.xpos[self.palm]
        rigid = o + R @ self.r0 - self.p0
        rel = data.site_xpos[self.tip] - self.p0 - rigid
        parts = np.array([rigid[:2], rel[:2]])
        self.n += 1
        self.sums += parts
        self.sq += parts * parts

    def variances(self) -> tuple[float, float]:
        """V(rigid), V(in_hand) in m^2 (0 before two steps)."""
        if self.n < 2:
            return 0.0, 0.0
        v = (self.sq - self.sums ** 2 / self.n) / self.n
        return float(max(v[0].sum(), 0.0)), float(max(v[1].sum(), 0.0))

    def summary(self, body_name: str) -> dict:
        rigid, rel = self.variances()
        total = rigid + rel
        return {
            "in_hand_share": round(rel / total, 4) if total > 0 else None,
            "in_hand": {"palm_body": body_name, "steps": self.n,
                        "rigid_rms_mm": round(1e3 * rigid ** 0.5, 4),
                        "in_hand_rms_mm": round(1e3 * rel ** 0.5, 4)},
        }


class MotionShare:
    """Running per-group sums of |J[:, g] dq[g]|^2 over the tracking steps."""

    def __init__(self, joints):
        names = [joint_group(j) for j in joints]
        self.groups = list(dict.fromkeys(names))
        self.cols = [np.array([i for i, g in enumerate(names) if g == grp])
                     for grp in self.groups]
        self.total = np.zeros(len(self.groups))
        self.q_prev = None

    def add(self, phase: int, J: np.ndarray, q_cmd: np.ndarray) -> None:
        q_cmd = np.asarray(q_cmd, float)
        if phase == 2 and self.q_prev is not None and np.isfinite(J).all():
            dq = q_cmd - self.q_prev
            for i, c in enumerate(self.cols):
                v = J[:, c] @ dq[c]
                self.total[i] += float(v @ v)
        self.q_prev = q_cmd.copy()

    def summary(self) -> dict:
        s = self.total.sum()
        if s <= 0:
            return {}
        return {"motion_share": {g: round(float(v / s), 4) for g, v in zip(self.groups,
                                                                            self.total)}}
