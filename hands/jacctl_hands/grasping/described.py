"""Described hands: a MuJoCo hand built from a :class:`HandDescription` and a grasp file.

* :class:`DescribedHand` builds its scene from ``description_for(config)`` and the grasp
  file, and makes its grasp with the generic pipeline (``jacctl grasp``);
* :class:`PackagedHand` takes its description from a class attribute ``DESCRIPTION``
  (the packaged ``wuji`` and ``orca-sim``, and third-party packages);
* :class:`DescribedHandConfig` is the config base they require: the MuJoCo hand fields
  (axes, grasp, rate limit, start noise, push) plus the grip box.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from jacctl import JacctlError, param

from ..axes import axes_of
from ..axes import log as note
from ..mujoco import Grasp, MujocoHand, MujocoHandConfig
from ..mujoco.actuators import profile_grasp
from ..mujoco.hand import check_joint_set
from ..mujoco.scene import DEFAULT_SCENE
from .description import HandDescription, search_params
from .fingers import finger_names
from .poses import poses_for_axes
from .scene import Scene, build_spec

#: gains used when a description gives none: none. The estimator's and the controller's
#: steps derive from what the loop measures (J's scale, the noise, the sensor's and the
#: joints' delay: docs/architecture.md "Timing"); a user's ``[gains]`` in a hand TOML and
#: ``--set`` still set them.
DEFAULT_GAINS: dict[str, dict] = {}


@dataclass(frozen=True)
class DescribedHandConfig(MujocoHandConfig):
    """The MuJoCo hand fields plus the grip box of a described hand."""

    grip_box: float = param(-1.0, "largest distance of any command from the grip (rad); "
                                  "-1 = the description's, 0 = no box", "[-1, 10]")
    markers: bool = param(True, "add the ArUco desk board, pen marker and desk camera "
                                "(visual only: no mass, no contacts)")
    surface: str = param("air", "write in the air, or on a compliant sheet of paper",
                         choices=("air", "paper"))
    paper_press: float = param(0.003, "how far the sheet is pressed into the tip when it "
                                      "comes up at the start of tracking (m)", "[0, 0.01]")
    paper_stiffness: float = param(30.0, "sheet compliance as a spring (N/m)", "(0, 1e5]")
    paper_friction: float = param(0.1, "tip-paper sliding friction", "[0, 2]")


class DescribedHand(MujocoHand):
    """A MuJoCo hand built from a :class:`HandDescription` and a grasp file.

    A subclass implements the classmethod ``description_for(config)`` and sets
    ``plugin_name`` and ``Config`` (a :class:`DescribedHandConfig`)."""

    Config = DescribedHandConfig
    plugin_name = "mjcf"

    def description(self) -> HandDescription:
        return type(self).description_for(self.config)

    def wrist(self) -> list[str]:
        return list(self.description().wrist)

    def controlled(self, desc: HandDescription) -> list[str]:
        """The controlled actuators: the description's, without the wrist when
        ``hand.fingers_only`` is set."""
        if self.config.fingers_only and desc.wrist:
            return finger_names(desc.controlled, desc.wrist)
        return list(desc.controlled)

    @classmethod
    def description_for(cls, config) -> HandDescription:
        raise NotImplementedError

    @classmethod
    def recommended(cls, config) -> dict[str, dict]:
        """A described hand's own ``[gains]`` (a user's TOML); the built-ins declare none."""
        try:
            desc = cls.description_for(config)
        except JacctlError:
            return {}
        return {k: dict(v) for k, v in (desc.gains or DEFAULT_GAINS).items()}

    @classmethod
    def make_grasp(cls, config, log=print, **search) -> dict:
        """The generic pipeline (:func:`jacctl_hands.grasping.pipeline.make_grasp`)."""
        from .pipeline import make_grasp

        desc = cls.description_with_pen(config)
        own = cls.description_for(config)
        if desc.scene != own.scene:  # another pen: search for what it needs (pens.md)
            from .pipeline import PEN_PAD_FRACS, PEN_RELAX_S, squeezes_for_pen

            if "squeeze" not in search:
                search = dict(search, squeeze=squeezes_for_pen(own, desc))
            search.setdefault("relax_s", PEN_RELAX_S)
            search.setdefault("pad_frac", PEN_PAD_FRACS)
            log(f"  another pen than the description's: squeezes {list(search['squeeze'])} N, "
                f"settles relaxed {list(search['relax_s'])} s after the release, pads at "
                f"{list(search['pad_frac'])} of the fingertips")
        if config.actuator != "stiff":   # the pipeline's servos: the profile's (module doc)
            desc = dataclasses.replace(desc, scene={**desc.scene, "actuator": config.actuator})
        log(f"jacctl grasp: hand={cls.plugin_name} ({desc.name}), "
            f"{len(desc.controlled)} joints, actuator profile {config.actuator}")
        if config.fingers_only and not desc.wrist:
            note.warning("jacctl: hand %s controls no wrist joints: --fingers-only changes "
                         "nothing", desc.name)
        dj = make_grasp(desc, log=log, **search)
        if not (config.fingers_only and desc.wrist):
            return dj
        from .fingers import fingers_only, size_poses

        dj, Sf = fingers_only(Scene(desc, dj["scene"]), dj, desc.wrist)
        f = dj["fingers_only"]
        log(f"  fingers only: reach box {f['reach_box_mm'][0]} x {f['reach_box_mm'][1]} mm, "
            f"J singular values {f['singular_values_mm_per_rad']} mm/rad")
        return size_poses(Sf, dj, log=log)  # grip poses from the reach box, validated

    def profiles(self) -> dict:
        return dict(self.description().actuators)

    @classmethod
    def description_with_pen(cls, config) -> HandDescription:
        """``description_for(config)`` with the pen of ``hand.pen_*`` in its scene."""
        from ..mujoco.pens import requested, scene_overrides

        desc = cls.description_for(config)
        want = requested(config)
        if want:
            desc = dataclasses.replace(desc, scene={**desc.scene, **scene_overrides(
                want, desc.scene, DEFAULT_SCENE)})
        return desc

    @classmethod
    def grasp_material(cls, config) -> str:
        from ..mujoco.pens import material_of_description

        return material_of_description(cls.description_for(config))

    def _grasp_file(self, desc: HandDescription) -> Path:
        path = Path(self.config.grasp) if self.config.grasp else \
            profile_grasp(desc.grasp_path(), self.config.actuator)
        if path is None or not path.exists():
            raise JacctlError(
                f"hand {desc.name!r} has no grasp file{f' ({path})' if path else ''}; make one "
                f"with: jacctl grasp --hand {self.plugin_name} ... --out FILE, then "
                f"--set hand.grasp=FILE")
        return path

    def _build(self):
        desc = self.description()
        path = self.pen_grasp(self._grasp_file(desc), {**DEFAULT_SCENE, **desc.scene})
        grasp = Grasp.load(path)
        fingers = self.config.fingers_only and desc.wrist
        check_joint_set(path, grasp.controlled, self.controlled(desc),
                        f"hand {desc.name!r}" + (" (fingers only)" if fingers else ""),
                        f"; make one with: jacctl grasp --hand {self.plugin_name} "
                        f"--fingers-only ... --out FILE" if fingers else "")
        sp = search_params(desc.search)  # xyz poses for a run in xy: remade for xy
        grasp = poses_for_axes(grasp, desc.axes, float(sp["amplitude"]), float(sp["max_dq"]))
        grasp = self._fit_grasp(grasp, lambda p, g: build_spec(
            desc, {**g.scene, "actuator": p}, keyframe=(g.qpos, g.ctrl)).compile(), path)
        spec = build_spec(desc, grasp.scene, keyframe=(grasp.qpos, grasp.ctrl))
        m = spec.compile()
        if m.nq != grasp.qpos.size or m.nu != grasp.ctrl.size:
            raise JacctlError(f"grasp file {path} does not fit the model of hand {desc.name!r}")
        if not (self.config.markers or self.config.surface == "paper"):
            return (self._compile(spec) if self.mount_joints else m), grasp
        if self.config.markers:  # the shared placement: chosen from the scene
            from ..markers import add_scene_markers

            add_scene_markers(spec, grasp.qpos, grasp.ctrl, grasp.controlled, grasp.grip_poses)
        if self.config.surface == "paper":
            from ..mujoco.scene import add_paper

            d = mujoco.MjData(m)
            d.qpos[:] = grasp.qpos
            mujoco.mj_kinematics(m, d)
            add_paper(spec, d.site("pen_tip").xpos.copy(), self.config.paper_stiffness,
                      self.config.paper_friction)
        return self._compile(spec), grasp

    def paper_press(self) -> float:
        return self.config.paper_press

    def open(self, rng):
        info = super().open(rng)
        desc = self.description()
        if desc.joints:
            keep = set(self.grasp.controlled)
            info = dataclasses.replace(info, joints=tuple(
                j for c, j in zip(desc.controlled, desc.joints) if c in keep))
        box = self.config.grip_box
        box = desc.grip_box if box < 0 else box
        if box:
            info = dataclasses.replace(info, grip_box=np.full(info.n, float(box)))
        self.info = info
        return info


class PackagedHand(DescribedHand):
    """A described hand whose description ships with its package (class attribute
    ``DESCRIPTION``: a :class:`HandDescription` dict; the config's axes win)."""

    DESCRIPTION: dict = {}

    def __init__(self, config):
        super().__init__(config)
        self.description_for(config).resolve(self.DESCRIPTION["model"])  # fail early: no package

    @classmethod
    def description_for(cls, config) -> HandDescription:
        return HandDescription.from_dict(dict(cls.DESCRIPTION, axes=axes_of(config, note=False)))
