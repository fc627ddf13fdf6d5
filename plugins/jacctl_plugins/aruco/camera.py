"""Camera sources: where the ``aruco`` sensor's images come from.

A :class:`CameraSource` is opened, grabbed from (``grab() -> (t, image)``, the capture
time in seconds and a BGR or grey ``uint8`` image) and closed; ``intrinsics`` is the
OpenCV camera matrix and distortion ``(K, dist)`` for the images it delivers.

* :class:`WebcamSource` (:mod:`.webcam`): an OpenCV ``VideoCapture`` (device index or
  path), a requested resolution and rate, frames read as they arrive, capture timestamps,
  intrinsics from a file written by ``jacctl calibrate camera`` (JSON, or OpenCV YAML
  with ``camera_matrix`` / ``dist_coeffs``).
* :class:`MujocoCameraSource`: renders a named camera of a MuJoCo hand's scene at the
  hand's current time (the sensor advances the hand), intrinsics from the camera's
  ``fovy``, optional webcam-like blur and noise. ``grab(region)`` renders only a
  crop of the full frame at the full camera's pixel geometry (MuJoCo's camera
  intrinsics with the principal point shifted), 4-5x cheaper than the full frame.
"""

from __future__ import annotations

import json
import os
from abc import ABC, abstractmethod
from pathlib import Path

import cv2
import numpy as np

from jacctl import JacctlError


class CameraSource(ABC):
    """A stream of timestamped images with known intrinsics."""

    @abstractmethod
    def open(self) -> None:
        """Start the stream; raise :class:`jacctl.JacctlError` if the camera is absent."""

    @abstractmethod
    def grab(self, region: tuple[int, int, int, int] | None = None) -> tuple[float, np.ndarray]:
        """The next image and its capture time (s); ``region = (x0, y0, w, h)`` asks for
        that crop of the full frame only (a source that cannot crop ignores it)."""

    @property
    @abstractmethod
    def intrinsics(self) -> tuple[np.ndarray, np.ndarray]:
        """Camera matrix K (3x3) and distortion coefficients of the delivered images."""

    def close(self) -> None:
        """Stop the stream."""


# --- intrinsics files ------------------------------------------------------------------

def save_intrinsics(path: str | os.PathLike, K, dist, size, rms: float | None = None,
                    **extra) -> None:
    """Write an intrinsics file: JSON (default) or OpenCV YAML (``.yaml``/``.yml``)."""
    path = Path(path)
    K, dist = np.asarray(K, float), np.asarray(dist, float).ravel()
    if path.suffix.lower() in (".yaml", ".yml"):
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", int(size[0]))
        fs.write("image_height", int(size[1]))
        fs.write("camera_matrix", K)
        fs.write("dist_coeffs", dist.reshape(1, -1))
        if rms is not None:
            fs.write("reprojection_error_px", float(rms))
        fs.release()
        return
    d = {"width": int(size[0]), "height": int(size[1]), "K": K.tolist(), "dist": dist.tolist(),
         "reprojection_error_px": None if rms is None else float(rms)}
    d.update(extra)
    path.write_text(json.dumps(d, indent=2) + "\n")


def load_intrinsics(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """Read an intrinsics file: ``(K, dist, (width, height))``."""
    path = Path(path)
    if not path.exists():
        raise JacctlError(f"intrinsics file {path} does not exist "
                          f"(make one with `jacctl calibrate camera`)")
    try:
        if path.suffix.lower() in (".yaml", ".yml"):
            fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
            K = fs.getNode("camera_matrix").mat()
            dist = fs.getNode("dist_coeffs").mat()
            size = (int(fs.getNode("image_width").real()), int(fs.getNode("image_height").real()))
            fs.release()
            if K is None:
                raise ValueError("no camera_matrix")
            dist = np.zeros(5) if dist is None else dist.ravel()
        else:
            d = json.loads(path.read_text())
            K, dist, size = np.asarray(d["K"], float), np.asarray(d["dist"], float), (
                int(d["width"]), int(d["height"]))
        if K.shape != (3, 3):
            raise ValueError("K is not 3x3")
    except (ValueError, KeyError, TypeError, cv2.error) as exc:
        raise JacctlError(f"intrinsics file {path} is not readable: {exc}") from None
    return np.asarray(K, float), np.asarray(dist, float).ravel(), size


def scale_intrinsics(K, size_from, size_to) -> np.ndarray:
    """K for the same lens at another resolution of the same aspect ratio."""
    (w0, h0), (w1, h1) = size_from, size_to
    if (w0, h0) == (w1, h1):
        return np.asarray(K, float)
    if abs(w0 / h0 - w1 / h1) > 1e-3:
        raise JacctlError(f"the intrinsics were calibrated at {w0}x{h0}; the camera delivers "
                          f"{w1}x{h1} (another aspect ratio): recalibrate at this resolution")
    s = w1 / w0
    K = np.asarray(K, float).copy()
    K[0, 0] *= s
    K[1, 1] *= s
    K[0, 2] = (K[0, 2] + 0.5) * s - 0.5
    K[1, 2] = (K[1, 2] + 0.5) * s - 0.5
    return K


def fovy_intrinsics(fovy_deg: float, width: int, height: int) -> np.ndarray:
    """The camera matrix of a MuJoCo camera: f = (H/2)/tan(fovy/2), c = ((W-1)/2, (H-1)/2)."""
    f = (height / 2) / np.tan(np.deg2rad(fovy_deg) / 2)
    return np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]])


# --- MuJoCo ----------------------------------------------------------------------------

def _renderer(model, height: int, width: int):
    """A MuJoCo renderer whose frames cast no shadows: a shadow map costs 35 ms to 2 s
    per render on llvmpipe whatever the viewport (orca-sim's two shadow-casting lights:
    a 256 px crop in ~2.2 s with shadows, ~65 ms without), and the detector does not need
    them. The scene itself is left as it is (videos keep its shadows)."""
    import mujoco

    r = mujoco.Renderer(model, height, width)
    r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    return r


class MujocoCameraSource(CameraSource):
    """Renders camera ``camera`` of a MuJoCo hand's scene at the hand's current time.

    hand: anything with ``model`` and ``data`` (jacctl's MuJoCo hands) and ``time``.
    noise: Gaussian pixel noise, standard deviation in grey levels; blur: Gaussian blur
    sigma (px), both applied after rendering like a webcam's optics and sensor.
    gray: deliver grey images (what the detector uses; cheaper to add noise to).
    Sites are not rendered (a real camera does not see them); ``geomgroup``: the geom
    groups shown (the scene's ``camera.geomgroup``; None: MuJoCo's default 0-2).
    """

    def __init__(self, hand, camera: str, width: int = 1280, height: int = 720,
                 noise: float = 0.0, blur: float = 0.0, rng: np.random.Generator | None = None,
                 gray: bool = True, geomgroup=None):
        self.hand, self.camera, self.width, self.height = hand, camera, width, height
        self.geomgroup = geomgroup
        self.noise, self.blur, self.gray = noise, blur, gray
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.renderer = self.crop_renderer = None
        self._banks: dict[tuple, np.ndarray] = {}

    def open(self) -> None:
        import mujoco

        model = getattr(self.hand, "model", None)
        if model is None or getattr(self.hand, "data", None) is None:
            raise JacctlError("the mujoco camera source needs a MuJoCo hand (model and data)")
        self.cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera)
        if self.cam_id < 0:
            raise JacctlError(f"the scene has no camera {self.camera!r}: add the markers and "
                              f"desk camera with jacctl_hands.markers.add_markers")
        g = model.vis.global_
        g.offwidth, g.offheight = max(g.offwidth, self.width), max(g.offheight, self.height)
        try:
            self.renderer = _renderer(model, self.height, self.width)
        except Exception as exc:  # noqa: BLE001  (no OpenGL: any error, one line)
            raise JacctlError(f"cannot render offscreen ({exc}); set MUJOCO_GL=egl") from None
        self.option = mujoco.MjvOption()
        self.option.sitegroup[:] = 0
        if self.geomgroup is not None:  # the scene's choice (add_scene_markers)
            self.option.geomgroup[:] = self.geomgroup
        self._K = fovy_intrinsics(float(model.cam_fovy[self.cam_id]), self.width, self.height)

    def render(self, region: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """The clean RGB render of the current state: the full frame, or only the crop
        ``region = (x0, y0, w, h)`` of it (top-left pixel and size, full-frame pixels).

        A crop is rendered through MuJoCo's camera intrinsics: a sensor of w x h pixels,
        the full camera's focal length in pixels and the principal point moved to where
        the full frame's centre lies relative to the crop. It reproduces the full
        frame's pixels there (not bit for bit: 99.9+ % identical, the rest off by a
        grey level or two at edges). One renderer per size is kept: a new one costs
        ~400 ms."""
        if region is None:
            self.renderer.update_scene(self.hand.data, camera=self.cam_id,
                                       scene_option=self.option)
            return self.renderer.render()

        x0, y0, w, h = (int(v) for v in region)
        m, i = self.hand.model, self.cam_id
        r = self.crop_renderer
        if r is None or (r.width, r.height) != (w, h):
            if r is not None:
                r.close()
            self.crop_renderer = r = _renderer(m, h, w)
        saved = m.cam_sensorsize[i].copy(), m.cam_intrinsic[i].copy()
        f = self._K[0, 0]
        m.cam_sensorsize[i] = [w, h]  # pixel units: only ratios matter
        m.cam_intrinsic[i] = [f, f, x0 + w / 2 - self.width / 2, y0 + h / 2 - self.height / 2]
        try:
            r.update_scene(self.hand.data, camera=i, scene_option=self.option)
        finally:
            m.cam_sensorsize[i], m.cam_intrinsic[i] = saved
        return r.render()

    def degrade(self, img: np.ndarray) -> np.ndarray:
        """Webcam-like blur and noise on a rendered image (uint8 in and out).

        The noise is drawn once into a bank (4 frames, 32 px larger) and each frame adds
        a random crop of it: fresh Gaussian noise for a 720p frame costs ~30 ms."""
        if self.blur > 0:
            img = cv2.GaussianBlur(img, (0, 0), self.blur)
        if self.noise > 0:
            shape = img.shape
            bank = self._banks.get(shape)  # one per image size (full frame, crop)
            if bank is None:
                bank = self.rng.standard_normal((4, shape[0] + 32, shape[1] + 32, *shape[2:]),
                                                dtype=np.float32) * np.float32(self.noise)
                self._banks[shape] = bank = np.round(bank).astype(np.int16)
            k, dy, dx = self.rng.integers(0, 4), *self.rng.integers(0, 33, 2)
            n = bank[k, dy:dy + shape[0], dx:dx + shape[1]]
            img = np.clip(img.astype(np.int16) + n, 0, 255).astype(np.uint8)
        return img

    def grab(self, region=None) -> tuple[float, np.ndarray]:
        rgb = self.render(region)
        img = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY if self.gray else cv2.COLOR_RGB2BGR)
        return float(self.hand.data.time), self.degrade(img)

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """True world-to-OpenCV-camera ``(R, t)``: x_cam = R @ x_world + t."""
        d = self.hand.data
        Rc = d.cam_xmat[self.cam_id].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        return Rc.T, -Rc.T @ d.cam_xpos[self.cam_id]

    @property
    def intrinsics(self):
        return self._K, np.zeros(5)

    def close(self) -> None:
        for r in (self.renderer, self.crop_renderer):
            if r is not None:
                r.close()
        self.renderer = self.crop_renderer = None


from .webcam import STREAM_OPEN_TIMEOUT_S, STREAM_READ_TIMEOUT_S, WebcamSource  # noqa: E402,F401
