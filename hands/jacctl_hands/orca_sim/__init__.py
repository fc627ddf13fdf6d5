"""Hand ``orca-sim``: the ORCA hand in MuJoCo (orca-sim's model), holding a pen.

The MJCF is the one the ``orca-sim`` package ships (install ``jacctl[orca]``; its
``__init__`` imports gymnasium, so the file is located without importing it), assembled
into a writing scene by :mod:`jacctl_hands.grasping` from :data:`DESCRIPTION`. The grasp
lives in ``orca_sim/grasp.json``, made and validated by ``jacctl grasp --hand orca-sim``.

Controlled: the paper's 10 joints, with the same names and order as the hardware driver
(:data:`jacctl_hands.orca.WRITING_JOINTS`), so a config written for one runs on the other.
orca-sim uses orca-core v1 names (``right_thumb_mcp`` ... ): v2 ``thumb_cmc`` is v1
``thumb_mcp`` and v2 ``thumb_mcp`` is v1 ``thumb_pip``; the rest match. The command space is
the simulator's joint angle (rad; orca-sim's joints have nonzero ``ref``, so it is offset from
the hardware's calibrated zero). Wrist, ring and pinky hold their grip pose. Task xy.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from jacctl import Plugin, hookimpl, param

from ..grasping.described import DescribedHandConfig, PackagedHand
from .xc330 import PROFILE as XC330

DATA = Path(__file__).parent / "grasp.json"

#: jacctl/orca-core v2 joint name -> orca-sim (v1, right hand) joint name
SIM_JOINT = {
    "thumb_cmc": "right_thumb_mcp", "thumb_abd": "right_thumb_abd",
    "thumb_mcp": "right_thumb_pip", "thumb_dip": "right_thumb_dip",
    "index_abd": "right_index_abd", "index_mcp": "right_index_mcp",
    "index_pip": "right_index_pip",
    "middle_abd": "right_middle_abd", "middle_mcp": "right_middle_mcp",
    "middle_pip": "right_middle_pip",
}
#: the hardware driver's writing joints (kept in sync by tests/test_hands_sim.py)
WRITING_JOINTS = tuple(SIM_JOINT)

DESCRIPTION = dict(
    name="orca-sim",
    model="pkg:orca_sim/scene_right.xml",
    controlled=[SIM_JOINT[j] + "_actuator" for j in WRITING_JOINTS],
    joints=list(WRITING_JOINTS),
    thumb="right_thumb_dp",
    fingers=["right_index_ip", "right_middle_ip"],
    held={"right_ring_mcp_actuator": 1.2, "right_ring_pip_actuator": 1.2,
          "right_pinky_mcp_actuator": 1.2, "right_pinky_pip_actuator": 1.2},
    actuators={"xc330": XC330},   # --set hand.actuator=xc330 (orca_sim/xc330.py)
    axes="xy",
    grasp=str(DATA),
    # the paper's ORCA held the pen in a sleeve ~4x its diameter: a 15 mm radius pen rolls
    # and translates under finger motion (6 mm: stick-slip, y not controllable); tip 12 cm
    # from the grip for reach. The grasp is turned 90 deg about the vertical (search
    # yaw_deg), so the circle runs where the fingers reach. Squeeze 8 N per contact: the
    # writing motion moves the fingers relative to each other; at 2 N the index lost the pen
    # 6 s into tracking, the pen pivoted between thumb and middle and half the unseen seeds
    # diverged (6-12 N: 6/6 seeds 0-5; docs/hands.md). `jacctl grasp --hand orca-sim`
    # reproduces orca_sim/grasp.json exactly.
    scene=dict(pen_radius=0.015, pen_length=0.18, tip_offset=0.12, kp_scale=10.0),
    search=dict(max_dq=0.02, yaw_deg=90.0, squeeze=(8.0,), ik_seeds=(0,)),
    # no gains: the derived rules (rls step from J's scale, damping from it, k_pb 0.5) with
    # the estimator's gains anchor complete 20/20 judged seeds on stiff, asset and xc330
    # servos where the former tuned ones (rls p 2e-4 -> 2e-5, eps 1e-4, k_pb 3) did worse
    # (docs/results.md, "J keeps the gains the excitation measured")
)


class OrcaSimHand(PackagedHand):
    """ORCA hand (MuJoCo, orca-sim's model), the paper's 10 joints, pen tripod grip."""

    plugin_name = "orca-sim"

    DESCRIPTION = DESCRIPTION

    @dataclass(frozen=True)
    class Config(DescribedHandConfig):
        axes: str = param("xy", "task axes the pen tip is controlled in", choices=("xy", "xyz"))


@hookimpl
def jacctl_plugins():
    return [Plugin("hand", OrcaSimHand)]
