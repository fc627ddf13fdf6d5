"""Old import paths kept for one release: a name the previous release's docs told a hand
package to import from a module the redesign removed still imports from there, with a
``DeprecationWarning`` that names its new home; a name that has none fails in one line.

A shim module (:mod:`jacctl_hands.grasp`, :mod:`jacctl_hands.mjcf_hand`,
:mod:`jacctl_hands.mujoco_hand`) is a table and one line::

    __getattr__ = forward(__name__, {"HandDescription": "jacctl_hands.api", ...})

``from jacctl_hands.mjcf_hand import HandDescription`` then calls ``__getattr__`` (PEP 562),
which imports the new home, warns once per import statement (the warning points at the
package's own line) and returns the object itself: ``isinstance`` and subclassing work.
"""

from __future__ import annotations

import importlib
import warnings

#: the one module a hand package imports from
API = "jacctl_hands.api"
#: how every removed or internal name's message ends
API_HINT = "a hand package imports from jacctl_hands.api (docs/plugins.md)"


def forward(module: str, moved: dict[str, str]):
    """A module ``__getattr__`` that serves ``moved`` (old name -> new module, or
    ``"new.module:new_name"``) with a DeprecationWarning, and refuses any other name."""

    def __getattr__(name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        where = moved.get(name)
        if where is None:
            raise AttributeError(f"{module}.{name} is gone since the hands redesign: "
                                 f"{API_HINT}")
        home, _, new = where.partition(":")
        new = new or name
        value = getattr(importlib.import_module(home), new)
        internal = "" if home == API else f" (internal: it may change; {API_HINT})"
        warnings.warn(f"{module}.{name} is deprecated and goes in the next release: "
                      f"import {new} from {home}{internal}", DeprecationWarning, stacklevel=2)
        return value

    __getattr__.moved = dict(moved)  # what it serves (tests walk it)
    return __getattr__
