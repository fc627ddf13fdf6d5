"""A jacctl hand package: the Wuji Hand 2, described by ``hand.toml``, with its grasp file.

Made step by step in docs/new-hand.md. ``jacctl grasp --hand example-wuji --out
jacctl_hand_example/grasp.json`` remakes the grasp this package ships.
"""

from pathlib import Path

from jacctl_hands.api import DescribedHand, DescribedHandConfig, HandDescription

from jacctl import Plugin, hookimpl

HERE = Path(__file__).parent


class ExampleWuji(DescribedHand):
    """Example package hand: Wuji Hand 2 from a TOML description."""

    plugin_name = "example-wuji"
    Config = DescribedHandConfig

    @classmethod
    def description_for(cls, config) -> HandDescription:
        desc = HandDescription.from_toml(HERE / "hand.toml")
        desc.axes = config.axes
        return desc


@hookimpl
def jacctl_plugins():
    return [Plugin("hand", ExampleWuji)]
