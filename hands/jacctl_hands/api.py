"""The hand-building API for MuJoCo hands: what a hand package imports (docs/plugins.md,
docs/new-hand.md). Everything else in ``jacctl_hands`` may change between releases.

* :class:`DescribedHand`, :class:`PackagedHand`, :class:`DescribedHandConfig`: a hand
  from a :class:`HandDescription` (a TOML file or a dict) and a grasp file;
* :class:`HandDescription` and its checked keys (:data:`SCENE_KEYS`, :data:`SEARCH_KEYS`;
  the defaults :data:`DEFAULT_SCENE`, :data:`SEARCH`);
  its ``edit`` field takes a callable ``edit(spec: mujoco.MjSpec)`` that changes the
  loaded model before the scene is built (remove or rename bodies, no files written);
* :class:`MujocoHand`, :class:`MujocoHandConfig`, :class:`Grasp`: the base of any MuJoCo
  hand (return ``(MjModel, Grasp)`` from ``_build``; override the classmethod
  ``make_grasp`` to contribute a grasp maker to ``jacctl grasp``);
* :func:`make_grasp`, :func:`write_grasp`, :func:`validate`, :class:`Scene`: the
  generic grasp pipeline, for scripts; :func:`render_grasp`: a picture of a grasp.
"""

from .grasping.described import DEFAULT_GAINS, DescribedHand, DescribedHandConfig, PackagedHand
from .grasping.description import SEARCH, SEARCH_KEYS, HandDescription
from .grasping.render import render_grasp
from .grasping.scene import GraspScene, Scene, build_spec
from .grasping.validate import validate
from .mujoco import Grasp, MujocoHand, MujocoHandConfig
from .mujoco.scene import DEFAULT_SCENE, SCENE_KEYS

__all__ = [
    "DEFAULT_GAINS", "DEFAULT_SCENE", "DescribedHand", "DescribedHandConfig", "Grasp",
    "GraspScene", "HandDescription", "MujocoHand", "MujocoHandConfig", "PackagedHand",
    "SCENE_KEYS", "SEARCH", "SEARCH_KEYS", "Scene", "build_spec", "make_grasp", "render_grasp",
    "validate", "write_grasp",
]


# the pipeline imports scipy.optimize (~0.4 s): only when a grasp is made
def make_grasp(desc: HandDescription, log=print, **search) -> dict:
    """Search, settle, grip poses, validate: a grasp file's content (see
    :mod:`jacctl_hands.grasping.pipeline`); write it with :func:`write_grasp`."""
    from .grasping.pipeline import make_grasp as _make

    return _make(desc, log=log, **search)


def write_grasp(dj: dict, path) -> None:
    """Write a grasp file (JSON)."""
    from .grasping.pipeline import write_grasp as _write

    _write(dj, path)
