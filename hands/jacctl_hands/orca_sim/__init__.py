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
    gains={  # tuned here; the derived rules do not yet match them (issue 19, item 4)
        # p in (m/rad)^2, r measured from the sensor (rls docstring). The derived constant
        # step (p_share x J's scale^2, 3.4e-4 here, 17x this floor) let J's weaker
        # direction collapse in the air on seed 1403 (pen lost at 64 s; this step: 6/6).
        "estimator.rls": {"p_init": 2e-4, "p_floor": 2e-5},
        # k_pb 3: the best tried under the ideal and both late sensors (window table in
        # docs/hands.md; with the ideal sensor alone 3-10 all complete). eps 1e-4: the
        # derived damping (0.01 N scale^2, 3.4e-4 here) with this step left seeds 1400 and
        # 1401 at 0.43 and 0.22 mm (ideal), where 1e-4 gives 0.09.
        "controller.damped-pinv": {"k_pb": 3.0, "eps": 1e-4},
    },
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
