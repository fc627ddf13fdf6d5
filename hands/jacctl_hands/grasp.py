"""Deprecated (one release): the grasp pipeline is :mod:`jacctl_hands.grasping`; a hand
package imports from :mod:`jacctl_hands.api`."""

import warnings

from .api import DEFAULT_SCENE, HandDescription, Scene, build_spec, make_grasp, validate, \
    write_grasp  # noqa: F401

warnings.warn("jacctl_hands.grasp is deprecated: import from jacctl_hands.api",
              DeprecationWarning, stacklevel=2)
