"""MuJoCo plumbing every simulated hand shares: the hand base (:mod:`.hand`) and the
pieces of a writing scene (:mod:`.scene`). The ArUco board, pen marker and desk camera
are added by :mod:`jacctl_hands.markers`."""

from .hand import Grasp, MujocoHand, MujocoHandConfig

__all__ = ["Grasp", "MujocoHand", "MujocoHandConfig"]
