"""Deprecated (one release): the described hands are in :mod:`jacctl_hands.api`; the
``mjcf`` hand is :mod:`jacctl_hands.mjcf`."""

import warnings

from .api import DEFAULT_GAINS, DescribedHand, DescribedHandConfig, PackagedHand  # noqa: F401
from .mjcf import MjcfHand  # noqa: F401

warnings.warn("jacctl_hands.mjcf_hand is deprecated: import from jacctl_hands.api",
              DeprecationWarning, stacklevel=2)
