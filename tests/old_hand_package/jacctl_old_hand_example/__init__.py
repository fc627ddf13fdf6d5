"""A hand package: a MuJoCo hand described by ``hand.toml`` (+ the grasp file it names).

``jacctl grasp --hand example-wuji --out jacctl_hand_example/grasp.json`` remakes the grasp.
"""

from dataclasses import dataclass
from pathlib import Path

from jacctl_hands.grasp import HandDescription
from jacctl_hands.mjcf_hand import DescribedHand

from jacctl import Plugin, hookimpl, param

HERE = Path(__file__).parent


class ExampleWuji(DescribedHand):
    """Example package hand: Wuji Hand 2 from a TOML description."""

    plugin_name = "old-example-wuji"

    @dataclass(frozen=True)
    class Config:
        task: str = param("xyz", "task axes", choices=("xy", "xyz"))
        grasp: str = param("", "grasp file (JSON); empty = the one hand.toml names")
        max_rate: float = param(0.5, "per-joint command rate limit (rad/s)", "(0, 10]")
        start_noise: float = param(0.002, "seeded perturbation of the grip command (rad)",
                                   "[0, 0.05]")

    def __init__(self, config: Config = Config()):
        self.config = config

    @classmethod
    def description_for(cls, config) -> HandDescription:
        desc = HandDescription.from_toml(HERE / "hand.toml")
        desc.task = config.task
        return desc


@hookimpl
def jacctl_plugins():
    return [Plugin("hand", "old-example-wuji", ExampleWuji)]
