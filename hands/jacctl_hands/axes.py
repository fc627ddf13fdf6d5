"""``hand.axes``, the task axes a hand's tip is controlled in, and its old name ``hand.task``.

``hand.task`` collided with the ``task`` plugin kind; it is accepted for one release
with a one-line note (on the ``jacctl`` logger, stderr by default) and goes in the next.

An empty ``hand.axes`` (the MuJoCo hands' default) is the surface's: ``xy`` on paper, as
the paper wrote there ("we do not control the z-height": the sheet holds it, and a
fingers-only Shadow controlling the height against the sheet lost the pen, issue 20),
else ``xyz``.
"""

from __future__ import annotations

import logging

from jacctl import param

log = logging.getLogger("jacctl")


def deprecated_task():
    """The old ``task`` field: empty unless a user still sets it."""
    return param("", "deprecated name of hand.axes (goes in the next release)",
                 choices=("", "xy", "xyz"))


def note_task(old: str, new: str) -> None:
    """The one-line note every old name of the axes gives (once per use)."""
    log.warning("jacctl: %s is deprecated, use %s", old, new)


def axes_of(config, default: str = "", note: bool = True) -> str:
    """``config.axes``, or ``config.task`` (with the note, unless ``note`` is False) when
    the old name was used; when neither is set, ``default``, else the surface's
    (``xy`` on paper, else ``xyz``)."""
    if config.task:
        if note:
            note_task("hand.task", f"hand.axes={config.task}")
        return config.task
    surface = "xy" if getattr(config, "surface", "air") == "paper" else "xyz"
    return config.axes or default or surface
