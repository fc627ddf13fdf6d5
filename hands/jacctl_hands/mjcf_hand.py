"""Deprecated (one release): the described hands are in :mod:`jacctl_hands.api`; the
``mjcf`` hand is :mod:`jacctl_hands.mjcf`. Every name the previous release's
``jacctl_hands.mjcf_hand`` gave a package still imports from here, with a
DeprecationWarning naming its home (:mod:`jacctl_hands.moved`)."""

from .moved import forward

_API = "jacctl_hands.api"
__getattr__ = forward(__name__, {
    "DEFAULT_GAINS": _API, "DescribedHand": _API, "DescribedHandConfig": _API,
    "PackagedHand": _API, "HandDescription": _API, "Scene": _API, "Grasp": _API,
    "MujocoHand": _API, "MujocoHandConfig": _API,
    "MjcfHand": "jacctl_hands.mjcf", "grasp_command": "jacctl_hands.grasping.command",
})
