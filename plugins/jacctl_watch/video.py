"""``jacctl run --video FILE.mp4`` and ``jacctl replay --video``: an H.264 mp4 of the hand
writing, rendered offscreen (MUJOCO_GL=egl) from a camera that frames hand and pen
(:func:`.scene.frame_camera`), with the target path and the true tip's trace drawn.

Frames are taken at ``fps`` in simulated time (one per 1/fps s, at the first logged
step at or after it) and encoded by the ffmpeg binary that ships in the
``imageio-ffmpeg`` wheel (libx264, yuv420p, faststart: plays in a browser).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from jacctl import JacctlError, SimulatedHand

from .scene import Overlay, frame_camera, inset, model_and_data


def parse_size(size: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in str(size).lower().split("x"))
    except ValueError:
        raise JacctlError(f"video size {size!r}: expected WIDTHxHEIGHT, e.g. 640x480") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096) or w % 2 or h % 2:
        raise JacctlError(f"video size {size!r}: width and height must be even, 16-4096 px")
    return w, h


class Encoder:
    """H.264 mp4 writer on imageio-ffmpeg's bundled ffmpeg."""

    @staticmethod
    def check() -> None:
        """Raise a one-line error if the encoder is not installed."""
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise JacctlError("--video needs imageio-ffmpeg: pip install 'jacctl[video]'") \
                from None

    def __init__(self, path: str | Path, size: tuple[int, int], fps: float):
        self.check()
        import imageio_ffmpeg

        self.path, self.n = Path(path), 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.gen = imageio_ffmpeg.write_frames(
            str(self.path), size, fps=fps, codec="libx264", pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p", quality=None, macro_block_size=2, ffmpeg_log_level="error",
            output_params=["-crf", "23", "-preset", "veryfast", "-movflags", "+faststart"])
        self.gen.send(None)

    def write(self, rgb: np.ndarray) -> None:
        self.gen.send(np.ascontiguousarray(rgb))
        self.n += 1

    def close(self) -> None:
        if self.gen is not None:
            self.gen.close()
            self.gen = None


class Painter:
    """Renders the framed view of a MuJoCo hand's scene with the overlay drawn."""

    def __init__(self, model, data, size: tuple[int, int], tip=None):
        w, h = size
        g = model.vis.global_
        g.offwidth, g.offheight = max(g.offwidth, w), max(g.offheight, h)
        try:
            self.renderer = mujoco.Renderer(model, h, w)
        except Exception as exc:  # noqa: BLE001  (no OpenGL: any error, one line)
            raise JacctlError(f"cannot render offscreen ({exc}); set MUJOCO_GL=egl") from None
        self.data, self.cam = data, frame_camera(model, data, tip)
        self.option = mujoco.MjvOption()
        self.option.sitegroup[:] = 0

    def render(self, overlay: Overlay, path=None) -> np.ndarray:
        self.renderer.update_scene(self.data, camera=self.cam, scene_option=self.option)
        overlay.draw(self.renderer.scene, path)
        return inset(self.renderer.render(), overlay.target_path(path), overlay.trace)

    def close(self) -> None:
        self.renderer.close()


class VideoRecorder:
    """Per-step observer: one frame per 1/fps s of simulated time into an H.264 mp4."""

    serves = ("video",)

    def __init__(self, path: str, fps: float = 30, size: str = "640x480", track_s: float = 0.0):
        self.path, self.fps, self.size = str(path), float(fps), parse_size(size)
        self.track_s = track_s  # tracking time (s) for the target path; 0 = the task's
        if not self.path.lower().endswith(".mp4"):
            raise JacctlError(f"--video {self.path}: the file name must end in .mp4")
        if not 1 <= self.fps <= 120:
            raise JacctlError(f"--video-fps {fps}: expected 1-120 frames per second")
        Encoder.check()
        self.painter = self.encoder = None
        self.overlay, self.next_t, self.off = Overlay(), None, False

    def check(self, parts) -> None:
        """Before the hand opens: only a simulated (MuJoCo) hand can be shown."""
        if not isinstance(parts["hand"], SimulatedHand):
            raise JacctlError(f"--video needs a simulated MuJoCo hand; "
                              f"{type(parts['hand']).__name__} is hardware")

    def __call__(self, step, parts) -> None:
        if self.off:
            return
        self.overlay.add(step, parts.get("task"), self.track_s)
        if self.painter is None:
            hand = parts["hand"]
            model, data = model_and_data(hand, "--video")
            tip = hand.true_tip() if hasattr(hand, "true_tip") else None
            self.painter = Painter(model, data, self.size, tip)
            self.encoder = Encoder(self.path, self.size, self.fps)
            self.next_t = step.t
        rgb = None
        while step.t + 1e-9 >= self.next_t:  # steps slower than the video: frames repeat
            rgb = self.painter.render(self.overlay) if rgb is None else rgb
            self.encoder.write(rgb)
            self.next_t += 1.0 / self.fps

    def close(self) -> None:
        if self.encoder is not None:
            self.encoder.close()
        if self.painter is not None:
            self.painter.close()
