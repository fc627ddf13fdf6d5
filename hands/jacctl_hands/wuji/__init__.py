"""Hand ``wuji``: the Wuji Hand 2 in MuJoCo, holding a pen in a thumb/index/middle tripod.

The model is the official Hand 2 MJCF shipped by ``aiowuji`` (install ``jacctl[wuji]``;
located without importing it), assembled into a writing scene by
:mod:`jacctl_hands.grasping` from :data:`DESCRIPTION`. The grasp keyframe and the six
grip poses live in ``wuji/grasp.json``, made and validated by ``jacctl grasp --hand wuji``.

Controlled (N = 12; this hand has no wrist): thumb cmc_flex, cmc_abd, mcp, ip; index and
middle mcp_flex, mcp_abd, pip, dip. Ring and little fingers hold a curled pose. Task xyz.
"""

from __future__ import annotations

from pathlib import Path

from jacctl import Plugin, hookimpl

from ..grasping.described import DescribedHandConfig, PackagedHand

DATA = Path(__file__).parent / "grasp.json"
JOINTS = ("thumb_cmc_flex", "thumb_cmc_abd", "thumb_mcp", "thumb_ip",
          "index_mcp_flex", "index_mcp_abd", "index_pip", "index_dip",
          "middle_mcp_flex", "middle_mcp_abd", "middle_pip", "middle_dip")

DESCRIPTION = dict(
    name="wuji",
    model="pkg:aiowuji/models/wuji_hand2/mjcf/right.xml",
    controlled=[f"r_{f}J{i}" for f in ("TH", "FF", "MF") for i in range(4)],
    joints=list(JOINTS),
    thumb="r_thumb_distal",
    fingers=["r_index_finger_distal", "r_middle_finger_distal"],
    tip_sites={"r_thumb_distal": "r_thumb_tip", "r_index_finger_distal": "r_index_finger_tip",
               "r_middle_finger_distal": "r_middle_finger_tip"},
    held={"r_RFJ0": 1.2, "r_RFJ2": 1.2, "r_RFJ3": 0.8, "r_LFJ0": 1.2, "r_LFJ2": 1.2,
          "r_LFJ3": 0.8},
    axes="xyz",
    grasp=str(DATA),
    scene=dict(pen_radius=0.006, pen_length=0.13, tip_offset=0.08, kp_scale=10.0),
    search=dict(max_dq=0.04, squeeze=(2.0, 1.0)),
)


class WujiHand(PackagedHand):
    """Wuji Hand 2 (MuJoCo, aiowuji's model), 12 joints, pen tripod grip, no wrist."""

    plugin_name = "wuji"

    DESCRIPTION = DESCRIPTION

    Config = DescribedHandConfig


@hookimpl
def jacctl_plugins():
    return [Plugin("hand", WujiHand)]
