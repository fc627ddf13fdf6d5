"""Hand ``shadow``: the Shadow Dexterous Hand in MuJoCo, holding a pen in a writing pose.

The model comes from gymnasium-robotics' asset files (install ``jacctl[shadow]``;
gymnasium itself is never imported), assembled into a writing scene by
:mod:`jacctl_hands.shadow.scene`. The grasp keyframe and the six grip poses of
the excitation live in ``shadow/grasp_fingers.json`` (fingers only, the default) and
``shadow/grasp.json`` (wrist assisted), made and checked offline by ``jacctl grasp
--hand shadow [--wrist-assisted]`` (:mod:`jacctl_hands.shadow.grasp`, which may use the
model; the online loop never does).

Controlled (N = 11, fingers only, the default, ``grasp_fingers.json``): index FFJ3, FFJ2,
FFJ1; middle MFJ3, MFJ2, MFJ1; thumb THJ4..THJ0; the wrist is held at its grip command and
the fingers alone write. With ``hand.fingers_only=false`` (N = 13, wrist assisted,
``grasp.json``) the wrist WRJ1, WRJ0 is controlled too and moves most of the pen's path.
J0 of each finger follows J1 through the model's coupling tendons, so only J1 is
commanded. Ring and little fingers hold their grasp pose.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from jacctl import Plugin, hookimpl, param

from ..axes import axes_of
from ..grasping.fingers import finger_names
from ..mujoco import Grasp, MujocoHand, MujocoHandConfig
from ..mujoco.actuators import profile_grasp
from ..mujoco.hand import check_joint_set
from .scene import CONTROLLED, WRIST, asset_dir
from .scene import DATA_JSON as DATA
from .scene import FINGERS_JSON as DATA_FINGERS


def add_paper(spec, tip, config) -> None:
    """The compliant sheet of :func:`jacctl_hands.mujoco.scene.add_paper` with this hand's
    ``paper_stiffness`` and ``paper_friction``."""
    from ..mujoco.scene import add_paper as shared

    shared(spec, tip, config.paper_stiffness, config.paper_friction)


class ShadowHand(MujocoHand):
    """Shadow Dexterous Hand (MuJoCo, gymnasium-robotics assets), pen tripod grip: the 11
    finger joints, the wrist held (default), or 13 with the wrist
    (``hand.fingers_only=false``)."""

    plugin_name = "shadow"  # its messages and its pen grasps' cache files use it

    @dataclass(frozen=True)
    class Config(MujocoHandConfig):
        fingers_only: bool = param(True, "write with the 11 finger joints, the wrist held at "
                                   "its grip command (pure in-hand writing); false: wrist "
                                   "assisted, 13 joints, the wrist moves most of the path")
        markers: bool = param(True, "add the ArUco desk board, pen marker and desk camera")
        surface: str = param("air", "write in the air, or on a compliant sheet of paper",
                             choices=("air", "paper"))
        paper_press: float = param(0.003, "how far the sheet is pressed into the tip when "
                                   "it comes up at the start of tracking (m)", "[0, 0.01]")
        paper_stiffness: float = param(30.0, "sheet compliance as a spring (N/m)",
                                       "(0, 1e5]")
        paper_friction: float = param(0.1, "tip-paper sliding friction", "[0, 2]")

    def __init__(self, config: Config = Config()):
        super().__init__(config)
        self.assets = asset_dir()  # fail before anything moves when the extra is missing

    @staticmethod
    def recommended(config: "ShadowHand.Config") -> dict[str, dict]:
        """With the wrist (``hand.fingers_only=false``), the estimator's step tuned on this
        hand in SI units (docs/hands.md says how it was found): the rule that derives it
        from the loop's measurements (J's scale, ``estimator.p_share``) does not match it
        there: the wrist-assisted circle with J frozen, the wrist-assisted xy circle on
        paper lost accuracy or diverged (issue 19, item 4 open). Fingers only (the
        default): none, the derived step. The controller's gains and damping
        are the defaults: the damping derives from J's measured scale (damped_pinv
        docstring, about 5e-5 (m/rad)^2 on the fingers-only hand, where 1e-4 was set here
        until issue 19: the same numbers on seeds 1400-1409, docs/results.md).
        """
        # xyz: p_init = p_floor = 0.03, a constant diagonal gain. The paper's shrinking p
        # (0.1 -> 0.01) diverged on 2 of 4 seeds at 50 um sensor noise; constant 0.03
        # completes 4/4 there, with a tighter spread at 20 um; constant 0.01 learned too
        # slowly and left a 1-4 mm transient at the start of tracking behind the camera.
        # xy: the paper's shrinking p; with a constant one the uncontrolled height drifted
        # 5 mm and lifted the pen off the paper.
        # fingers only (the default): nothing declared. The derived step (p_share x J's
        # measured scale^2, constant) is the 6e-5 this used to set, within the scale's
        # spread: seeds 1500-1505, ideal sensor, 0.0191 mm mean (this step: 0.0199), A
        # (15 Hz, 67 ms, 50 um) 0.0695 (0.0684), 12/12 complete either way (issue 19).
        if config.fingers_only:
            return {}
        constant = axes_of(config, note=False) == "xyz"
        # (p in (m/rad)^2, r measured: these were 0.03 and 0.1 -> 0.01 with r fixed at 0.001,
        # the same steps at the 50 Hz, 20 um sensor they were tuned with, where r = 2e-6)
        p_init, p_floor = (6e-5, 6e-5) if constant else (2e-4, 2e-5)
        return {"estimator.rls": {"p_init": p_init, "p_floor": p_floor}}

    @classmethod
    def make_grasp(cls, config, log=print, **search) -> dict:
        """Shadow's own tripod fit and remount, then the shared steps (:mod:`.grasp`)."""
        from .grasp import make_grasp

        from ..mujoco.pens import requested, scene_overrides
        from .scene import DEFAULT_SCENE

        squeeze = search.get("squeeze") or (None,)
        pen = scene_overrides(requested(config), {}, DEFAULT_SCENE)
        return make_grasp(squeeze[0], axes_of(config, note=False), log=log,
                          fingers_only=config.fingers_only, actuator=config.actuator,
                          pen=pen)

    @classmethod
    def grasp_material(cls, config) -> str:
        """The asset files and this scene's defaults (the cache key of other pens' grasps)."""
        import json

        from ..mujoco.pens import file_digest
        from .scene import DEFAULT_SCENE

        d = asset_dir()
        return json.dumps(dict(assets=file_digest(*(d / f for f in (
            "manipulate_pen.xml", "robot.xml", "shared.xml"))), scene=DEFAULT_SCENE),
            sort_keys=True)

    def wrist(self) -> list[str]:
        return list(WRIST)

    def paper_press(self) -> float:
        return self.config.paper_press

    def _build(self):
        from ..markers import add_scene_markers
        from .scene import build_spec, pen_ends

        fingers = self.config.fingers_only
        from .scene import DEFAULT_SCENE

        path = self.pen_grasp(self.config.grasp or profile_grasp(
            DATA_FINGERS if fingers else DATA, self.config.actuator), DEFAULT_SCENE)
        grasp = Grasp.load(path)
        check_joint_set(path, grasp.controlled,
                        finger_names(CONTROLLED, WRIST) if fingers else CONTROLLED,
                        "hand shadow " + ("(fingers only, hand.fingers_only=true)" if fingers
                                          else "(wrist assisted, hand.fingers_only=false)"))
        dj = json.loads(Path(path).read_text())

        def build(profile, g):
            return build_spec(data_json=dict(dj, ctrl=list(g.ctrl)),
                              scene={"actuator": profile})

        grasp = self._fit_grasp(grasp, lambda p, g: build(p, g).compile(), path)
        spec = build(self.config.actuator, grasp)
        if self.config.markers:
            # the shared placement (camera and board chosen from the scene); the marker
            # stays on the pen's top end with the 0.5 g per geom this hand was tuned with
            add_scene_markers(spec, grasp.qpos, grasp.ctrl, grasp.controlled,
                              grasp.grip_poses, pen_body="object", mass=0.0005, mount="top")
        if self.config.surface == "paper":
            tip, _ = pen_ends(grasp.qpos, spec)
            add_paper(spec, tip, self.config)
        return self._compile(spec), grasp


@hookimpl
def jacctl_plugins():
    return [Plugin("hand", "shadow", ShadowHand)]
