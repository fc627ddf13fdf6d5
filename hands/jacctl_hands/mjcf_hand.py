"""Hand ``mjcf``: any MuJoCo (MJCF) or URDF hand from a model file and a small TOML description.

::

    jacctl grasp --hand mjcf --set hand.description=myhand.toml --out myhand_grasp.json
    jacctl run   --hand mjcf --set hand.description=myhand.toml --set hand.grasp=myhand_grasp.json

The description (see ``docs/new-hand.md``)::

    name = "myhand"
    model = "myhand.xml"            # MJCF or URDF, relative to this file, or pkg:MODULE/path
    controlled = ["a_th0", "a_th1", "a_ix0", ...]   # actuators (or joints) in command order
    thumb = "thumb_distal"          # fingertip bodies
    fingers = ["index_distal", "middle_distal"]
    task = "xyz"                    # or "xy"
    grasp = "myhand_grasp.json"     # written by jacctl grasp
    [pen]
    radius = 0.006
    length = 0.13
    tip_offset = 0.08

:class:`DescribedHand` is the base the packaged ``wuji`` and ``orca-sim`` hands share:
a subclass only returns its :class:`~jacctl_hands.grasp.HandDescription`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from jacctl import JacctlError, Plugin, hookimpl, param

from .grasp import HandDescription, Scene, grasp_command
from .mujoco_hand import Grasp, MujocoHand, MujocoHandConfig

#: gains used when a description gives none (SI units; eps relative to J J^T). The RLS
#: covariance is held constant (p_floor = p_init, normalised LMS): J then stays in the span
#: of the excitation's command increments (see docs/hands.md, wuji)
DEFAULT_GAINS = {
    "estimator.rls": {"r": 0.01, "p_init": 0.01, "p_floor": 0.01, "forgetting": 0.999},
    "estimator.kalman": {"r": 0.001, "p_init": 0.003, "q": 1e-8},
    "controller.damped-pinv": {"kp": 10.0, "ki": 4.0, "eps": 1e-4, "k_pb": 0.5},
}


@dataclass(frozen=True)
class DescribedHandConfig(MujocoHandConfig):
    """The MuJoCo hand fields plus the grip box of a described hand."""

    grip_box: float = param(-1.0, "largest distance of any command from the grip (rad); "
                                  "-1 = the description's, 0 = no box", "[-1, 10]")


class DescribedHand(MujocoHand):
    """A MuJoCo hand built from a :class:`HandDescription` and a grasp file."""

    def description(self) -> HandDescription:
        return type(self).description_for(self.config)

    @classmethod
    def description_for(cls, config) -> HandDescription:
        raise NotImplementedError

    @classmethod
    def recommended(cls, config) -> dict[str, dict]:
        try:
            desc = cls.description_for(config)
        except JacctlError:
            return DEFAULT_GAINS
        return {k: dict(v) for k, v in (desc.gains or DEFAULT_GAINS).items()}

    def _grasp_file(self, desc: HandDescription) -> Path:
        path = Path(self.config.grasp) if self.config.grasp else desc.grasp_path()
        if path is None or not path.exists():
            raise JacctlError(
                f"hand {desc.name!r} has no grasp file{f' ({path})' if path else ''}; make one "
                f"with: jacctl grasp --hand {self.plugin_name} ... --out FILE, then "
                f"--set hand.grasp=FILE")
        return path

    plugin_name = "mjcf"

    def _build(self):
        desc = self.description()
        path = self._grasp_file(desc)
        grasp = Grasp.load(path)
        if list(grasp.controlled) != list(desc.controlled):
            raise JacctlError(f"grasp file {path} controls {list(grasp.controlled)}, "
                              f"hand {desc.name!r} controls {list(desc.controlled)}")
        S = Scene(desc, grasp.scene, keyframe=(grasp.qpos, grasp.ctrl))
        if S.m.nq != grasp.qpos.size or S.m.nu != grasp.ctrl.size:
            raise JacctlError(f"grasp file {path} does not fit the model of hand {desc.name!r}")
        return S.m, grasp

    def open(self, rng):
        info = super().open(rng)
        desc = self.description()
        if desc.joints:
            info = dataclasses.replace(info, joints=tuple(desc.joints))
        box = getattr(self.config, "grip_box", -1.0)
        box = desc.grip_box if box is None or box < 0 else box
        if box:
            info = dataclasses.replace(info, grip_box=np.full(info.n, float(box)))
        self.info = info
        return info


class PackagedHand(DescribedHand):
    """A described hand whose description ships with jacctl (class attribute ``DESCRIPTION``:
    a :class:`HandDescription` dict whose model comes from a PyPI package)."""

    DESCRIPTION: dict = {}

    def __init__(self, config):
        super().__init__(config)
        self.description_for(config).resolve(self.DESCRIPTION["model"])  # fail early: no package

    @classmethod
    def description_for(cls, config) -> HandDescription:
        return HandDescription.from_dict(dict(cls.DESCRIPTION, task=config.task))


class MjcfHand(DescribedHand):
    """Any MuJoCo/URDF hand described by a TOML file (model, actuators, fingertips, pen)."""

    @dataclass(frozen=True)
    class Config(DescribedHandConfig):
        description: str = param("", "TOML hand description file")
        task: str = param("", "task axes; empty = the description's", choices=("", "xy", "xyz"))
        grasp: str = param("", "grasp file (JSON); empty = the description's")

    def __init__(self, config: Config = Config()):
        if not config.description:
            raise JacctlError("hand mjcf needs a description: --set hand.description=FILE.toml")
        desc = HandDescription.from_toml(config.description)
        if not config.task:
            config = dataclasses.replace(config, task=desc.task)
        super().__init__(config)

    @classmethod
    def description_for(cls, config) -> HandDescription:
        if not config.description:
            raise JacctlError("hand mjcf needs a description: --set hand.description=FILE.toml")
        return HandDescription.from_toml(config.description)


@hookimpl
def jacctl_plugins():
    return [Plugin("hand", "mjcf", MjcfHand)]


@hookimpl
def jacctl_commands():
    return [grasp_command]
