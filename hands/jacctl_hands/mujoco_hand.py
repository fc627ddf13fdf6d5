"""Deprecated (one release): :class:`MujocoHand` and its config are in
:mod:`jacctl_hands.api`; the names still import from here, with a DeprecationWarning
naming their home (:mod:`jacctl_hands.moved`)."""

from .moved import forward

_API = "jacctl_hands.api"
__getattr__ = forward(__name__, {"Grasp": _API, "MujocoHand": _API, "MujocoHandConfig": _API})
