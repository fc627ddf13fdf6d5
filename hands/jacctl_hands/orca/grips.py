"""The ORCA hand's joints (orca-core v2 names) and its grips file: the grip pose and the
excitation poses (docs/orca.md)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from jacctl import JacctlError

#: The controlled joints, in jacctl's command order (orca-core v2 names).
WRITING_JOINTS = (
    "thumb_cmc", "thumb_abd", "thumb_mcp", "thumb_dip",
    "index_abd", "index_mcp", "index_pip",
    "middle_abd", "middle_mcp", "middle_pip",
)
#: The joints that hold the grip pose and are never moved by the controller.
HELD_JOINTS = (
    "wrist",
    "ring_abd", "ring_mcp", "ring_pip",
    "pinky_abd", "pinky_mcp", "pinky_pip",
)
ALL_JOINTS = WRITING_JOINTS + HELD_JOINTS

#: The default excitation: six grip poses q_grip + grip_amplitude * row (rows in
#: WRITING_JOINTS order). Coordinated flex/extend and abduction patterns, rank 6.
DEFAULT_EXCITATION = np.array([
    # cmc abd  mcp  dip | abd  mcp  pip | abd  mcp  pip
    [+1, +0, +1, +1,    +0, +1, +1,    +0, +1, +1],   # all flex
    [-1, +0, +0, -1,    +0, -1, +0,    +0, +0, -1],   # partial extension
    [+0, +1, +0, +0,    +1, +0, +0,    +1, +0, +0],   # abduct
    [+0, -1, +1, +0,    -1, +1, +0,    -1, +0, +1],   # adduct, flex
    [+1, -1, +0, +1,    +0, +0, -1,    +1, +1, +0],
    [-1, +1, -1, +0,    +1, +0, +1,    +0, -1, +1],
], float)


def _one_line(text) -> str:
    return " ".join(str(text).split())


@dataclass(frozen=True)
class Grips:
    """Grip pose of all 17 joints (rad, by name); excitation poses (K, N), WRITING_JOINTS order."""

    q_grip: dict[str, float]
    poses: np.ndarray
    source: str


def load_grips(path: str | Path | None, neutral_deg: dict[str, float],
               amplitude: float) -> Grips:
    """The grip pose and the excitation poses, from ``path`` or from defaults.

    File format (JSON)::

        {"units": "deg",                       # or "rad" (the default)
         "q_grip": {"thumb_cmc": 2.0, ...},    # any of the 17 joints; missing: neutral pose
         "grip_poses": [{"thumb_mcp": 40, ...}, ...]}   # K >= 1 poses, dicts over the 10
                                                # writing joints (missing: q_grip) or lists
                                                # of 10 in WRITING_JOINTS order

    Without a file: q_grip is the config's neutral pose and the six poses are
    q_grip + ``amplitude`` * :data:`DEFAULT_EXCITATION`. These are not a pen grasp;
    pose the hand around the pen and write your own file (docs/orca.md).
    """
    neutral = {j: math.radians(float(neutral_deg.get(j, 0.0))) for j in ALL_JOINTS}
    if not path:
        q = neutral
        poses = np.array([q[j] for j in WRITING_JOINTS]) + amplitude * DEFAULT_EXCITATION
        return Grips(q, poses, "defaults from the config's neutral pose (no grips file)")
    try:
        d = json.loads(Path(path).read_text())
        units = d.get("units", "rad")
        if units not in ("rad", "deg"):
            raise ValueError(f"units must be 'rad' or 'deg', not {units!r}")
        k = math.pi / 180 if units == "deg" else 1.0
        q = dict(neutral)
        for name, v in dict(d.get("q_grip", {})).items():
            if name not in ALL_JOINTS:
                raise ValueError(f"unknown joint {name!r} in q_grip")
            q[name] = float(v) * k
        rows = []
        for pose in d["grip_poses"]:
            if isinstance(pose, dict):
                bad = set(pose) - set(WRITING_JOINTS)
                if bad:
                    raise ValueError(f"grip pose names non-writing joints {sorted(bad)}")
                rows.append([float(pose[j]) * k if j in pose else q[j] for j in WRITING_JOINTS])
            else:
                if len(pose) != len(WRITING_JOINTS):
                    raise ValueError(f"a grip pose list needs {len(WRITING_JOINTS)} values")
                rows.append([float(v) * k for v in pose])
        if not rows:
            raise ValueError("grip_poses is empty")
    except FileNotFoundError:
        raise JacctlError(f"grips file {path} does not exist") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise JacctlError(f"grips file {path} is not an ORCA grips file: {_one_line(exc)}") \
            from None
    return Grips(q, np.array(rows, float), f"grips file {path}")
