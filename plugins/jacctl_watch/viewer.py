"""``jacctl run --viewer``: MuJoCo's passive viewer on a MuJoCo hand, paced to real time
(or ``--speed K`` times it), the target path and the tip trace drawn as ``user_scn``
geoms. Closing the window stops the run like Ctrl-C (the hand holds, the folder is
written). Without a display it fails in one line before the hand moves.
"""

from __future__ import annotations

import os
import time

from jacctl import JacctlError, SimulatedHand

from .scene import Overlay, frame_camera, model_and_data


def display_available() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class Viewer:
    """Per-step observer that shows the simulation in a window."""

    serves = ("viewer",)

    def __init__(self, speed: float = 1.0, track_s: float = 0.0):
        if not display_available():
            raise JacctlError("--viewer needs a display (DISPLAY is not set); record "
                              "offscreen instead with --video FILE.mp4")
        if not 0 < speed <= 1000:
            raise JacctlError(f"--speed {speed}: expected a factor in (0, 1000]")
        self.speed, self.handle, self.overlay = speed, None, Overlay()
        self.track_s = track_s
        self.wall0 = self.t0 = None

    def check(self, parts) -> None:
        """Before the hand opens: only a simulated (MuJoCo) hand can be shown."""
        if not isinstance(parts["hand"], SimulatedHand):
            raise JacctlError(f"--viewer needs a simulated MuJoCo hand; "
                              f"{type(parts['hand']).__name__} is hardware")

    def __call__(self, step, parts) -> None:
        self.overlay.add(step, parts.get("task"), self.track_s)
        if self.handle is None:
            import mujoco.viewer

            hand = parts["hand"]
            model, data = model_and_data(hand, "--viewer")
            self.handle = mujoco.viewer.launch_passive(model, data,
                                                       show_left_ui=False,
                                                       show_right_ui=False)
            cam = frame_camera(model, data, hand.true_tip())
            with self.handle.lock():
                self.handle.cam.lookat[:] = cam.lookat
                self.handle.cam.distance = cam.distance
                self.handle.cam.azimuth = cam.azimuth
                self.handle.cam.elevation = cam.elevation
            self.wall0, self.t0 = time.perf_counter(), step.t
        if not self.handle.is_running():
            raise KeyboardInterrupt  # the window was closed: stop like Ctrl-C
        ahead = (step.t - self.t0) / self.speed - (time.perf_counter() - self.wall0)
        if ahead > 0:
            time.sleep(ahead)
        with self.handle.lock():
            self.handle.user_scn.ngeom = 0
            self.overlay.draw(self.handle.user_scn)
        self.handle.sync()

    def close(self) -> None:
        if self.handle is not None:
            self.handle.close()
            self.handle = None
