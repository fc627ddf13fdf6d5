"""Hand ``mjcf``: any MuJoCo (MJCF) or URDF hand from a model file and a small TOML description.

::

    jacctl grasp --hand mjcf --set hand.description=myhand.toml --out myhand_grasp.json
    jacctl run   --hand mjcf --set hand.description=myhand.toml --set hand.grasp=myhand_grasp.json

The description's keys are documented in docs/new-hand.md
(:class:`jacctl_hands.api.HandDescription`). This module also contributes the
``jacctl grasp`` command (:mod:`jacctl_hands.grasping.command`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from jacctl import JacctlError, Plugin, hookimpl, param

from ..grasping.command import grasp_command
from ..grasping.described import DescribedHand, DescribedHandConfig
from ..grasping.description import HandDescription
from ..mujoco import MujocoHand


def _description(config) -> HandDescription:
    if not config.description:
        raise JacctlError("hand mjcf needs a description: --set hand.description=FILE.toml")
    return HandDescription.from_toml(config.description)


class MjcfHand(DescribedHand):
    """Any MuJoCo/URDF hand described by a TOML file (model, actuators, fingertips, pen)."""

    @dataclass(frozen=True)
    class Config(DescribedHandConfig):
        description: str = param("", "TOML hand description file")
        axes: str = param("", "task axes; empty = the description's", choices=("", "xy", "xyz"))
        grasp: str = param("", "grasp file (JSON); empty = the description's")

    def __init__(self, config: Config = Config()):
        desc = _description(config)
        if not config.axes and not config.task:
            config = dataclasses.replace(config, axes=desc.axes)
        super().__init__(config)

    @classmethod
    def description_for(cls, config) -> HandDescription:
        desc = _description(config)
        if config.axes or config.task:
            desc.axes = config.task or config.axes
        return desc


@hookimpl
def jacctl_plugins():
    return [Plugin("hand", MjcfHand)]


@hookimpl
def jacctl_step(step, parts):
    """Every MuJoCo hand (of any package) sees the logged steps: its ``motion_share``."""
    hand = parts.get("hand")
    if isinstance(hand, MujocoHand):
        hand.observe(step)


@hookimpl
def jacctl_commands():
    return [grasp_command]
