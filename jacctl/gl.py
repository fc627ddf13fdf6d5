"""The one place that chooses how MuJoCo renders: offscreen through EGL when there is no
display. MuJoCo reads ``MUJOCO_GL`` when its rendering module is first imported, so this
runs before any plugin renders (the CLI's entry point, sweep workers)."""

from __future__ import annotations

import os


def use_offscreen_gl_if_headless() -> None:
    """Set ``MUJOCO_GL=egl`` unless a display exists or the user chose a backend."""
    if not os.environ.get("DISPLAY"):
        os.environ.setdefault("MUJOCO_GL", "egl")
