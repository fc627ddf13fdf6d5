"""Deprecated (one release): :class:`MujocoHand` and its config are in
:mod:`jacctl_hands.api`."""

import warnings

from .api import Grasp, MujocoHand, MujocoHandConfig  # noqa: F401

warnings.warn("jacctl_hands.mujoco_hand is deprecated: import from jacctl_hands.api",
              DeprecationWarning, stacklevel=2)
