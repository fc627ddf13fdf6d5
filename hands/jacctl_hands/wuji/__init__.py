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
    gains={  # tuned here; the derived step does not yet match it (issue 19, item 4)
        # p_floor = p_init: a constant diagonal gain (normalised LMS). With the paper's
        # shrinking diagonal p the 12 correlated joints get uneven gains, the learned J
        # leaves the excited subspace (row cosine to the true J 0.3-0.7) and 3 of 5
        # seeds drive the fingers to where the pen slips; constant p: 10/10 complete.
        # (p in (m/rad)^2 with r measured from the sensor: rls docstring.)
        # Derived instead (issue 19, item 4, seeds 300-302 and 1400-1405): the constant step
        # p_share x J's scale^2 (5e-5 here) with the derived damping completes 3/3 ideal and
        # behind a 15 Hz camera one frame late, but 23 % less accurate with the ideal sensor
        # (0.064 vs 0.052 mm); this step with the derived damping (6e-5) lost the pen on 5
        # of 6 seeds behind the camera. So both stay until one rule holds for both sensors.
        "estimator.rls": {"p_init": 2e-6, "p_floor": 2e-6},
        "controller.damped-pinv": {"eps": 1e-4},
    },
)


class WujiHand(PackagedHand):
    """Wuji Hand 2 (MuJoCo, aiowuji's model), 12 joints, pen tripod grip, no wrist."""

    plugin_name = "wuji"

    DESCRIPTION = DESCRIPTION

    Config = DescribedHandConfig


@hookimpl
def jacctl_plugins():
    return [Plugin("hand", WujiHand)]
