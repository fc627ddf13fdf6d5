"""Sensor ``aruco``: the pen tip from ArUco markers seen by a camera.

Pipeline per frame (see docs/perception.md): grab (webcam, or render the MuJoCo scene
at the frame's capture time after advancing the simulated hand to it) -> detect markers
unrefined, refine each one's corners -> the paper frame from the desk markers (first
frames, full frames, then frozen) -> the pen marker's IPPE_SQUARE pose chosen by a prior
(refused if its corners reproject ``misread_gate`` times worse than the run's median: a
misread corner) -> tip = pose + calibrated offset, in the paper frame -> constant-velocity
Kalman filter with a Mahalanobis gate -> ``Measurement`` with the capture time.
``valid=False`` once no measurement has been accepted for ``coast_s``.

Rendered frames (``source = "mujoco"``): once the paper frame is frozen only a crop
around the pen marker's predicted position is rendered (``render = "crop"``, the full
camera's pixel geometry, see :meth:`MujocoCameraSource.render`); a frame whose crop
does not show the whole marker is rendered in full. A webcam frame is searched in the
same crop first, and in full only where the crop does not show the marker. Timing
(:class:`FrameClock`): the camera exposes at ``camera_rate``, a frame arrives
``latency`` + U[0, ``jitter``] s
after its capture, and the loop, at most ``rate`` times a second, takes the newest
frame that has arrived (waiting for one if none is new). Only delivered frames are
rendered, each at its capture time; delivery happens later on the simulation clock.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from collections import deque
from pathlib import Path

import cv2
import numpy as np

from jacctl import JacctlError, Measurement, Sensor, SimulatedHand, param

from ..frames import FrameClock
from .camera import MujocoCameraSource, WebcamSource
from .detect import (
    Layout,
    MarkerDetector,
    PaperFrame,
    choose_pose,
    marker_pose_candidates,
    reprojection_rms,
)
from .tracker import TipFilter

GEOMETRY_TEXT = "aruco_markers"  # the custom text jacctl_hands.markers.add_markers writes


def model_geometry(model) -> dict | None:
    """The marker geometry stored in a MuJoCo model by ``add_markers`` (None if absent)."""
    import mujoco

    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, GEOMETRY_TEXT)
    if i < 0:
        return None
    adr, size = int(model.text_adr[i]), int(model.text_size[i])
    return json.loads(bytes(model.text_data[adr: adr + size]).split(b"\0", 1)[0].decode())


def load_tip_file(path: str) -> np.ndarray:
    p = Path(path)
    if not p.exists():
        raise JacctlError(f"tip file {p} does not exist (make one with `jacctl calibrate tip`)")
    try:
        off = np.asarray(json.loads(p.read_text())["tip_offset"], float)
        if off.shape != (3,):
            raise ValueError("tip_offset is not a 3-vector")
    except (ValueError, KeyError, TypeError) as exc:
        raise JacctlError(f"tip file {p} is not readable: {exc}") from None
    return off


def no_view_line(view: dict) -> str:
    """One line for a scene whose view search found no camera that sees the pen marker."""
    rej = ", ".join(f"{k} {n}" for k, n in view.get("rejected", {}).items() if n)
    return (f"the scene has no desk-camera view that sees the pen marker and the desk "
            f"board unoccluded over the grip poses ({view.get('tried', '?')} views tried: "
            f"{rej}); set sensor.camera=NAME (a camera of the model), or another pen "
            f"(hand.pen_length / hand.tip_offset: the marker needs free shaft beside the "
            f"fingers), or --sensor ground-truth")


#: poses the misread test's median spans, and the fewest it needs before it judges any
MISREAD_WINDOW, MISREAD_MIN = 300, 20


class ArucoSensor(Sensor):
    """Pen tip from ArUco markers in camera images (a webcam, or a rendered MuJoCo camera)."""

    @dataclass(frozen=True)
    class Config:
        source: str = param("mujoco", "image source: a rendered scene camera or a webcam",
                            choices=("mujoco", "webcam"))
        device: str = param("0", "webcam index or path (/dev/video2, a video file)")
        camera: str = param("", "MuJoCo camera name; empty = the one add_markers placed")
        width: int = param(1280, "image width (px)", "[64, 4096]")
        height: int = param(720, "image height (px)", "[48, 4096]")
        rate: float = param(30.0, "loop rate: frames delivered per second (Hz)", "[1, 240]")
        camera_rate: float = param(0.0, "camera frame rate (Hz, simulated); 0 = rate; the "
                                        "loop takes the newest frame", "[0, 240]")
        latency: float = param(0.0, "capture-to-delivery delay (s): simulated, or on a webcam "
                                    "the exposure-to-grab delay assumed where the driver "
                                    "gives no timestamp", "[0, 10]")
        jitter: float = param(0.0, "simulated random extra delay per frame, uniform in "
                                   "[0, jitter] (s, seeded)", "[0, 10]")
        render: str = param("crop", "crops around the pen marker once the paper frame is "
                                    "frozen (rendered; a webcam frame searched there first), "
                                    "or every frame in full",
                            choices=("crop", "full"))
        crop_size: int = param(256, "side of a crop (px)", "[64, 2048]")
        intrinsics: str = param("", "webcam intrinsics file from `jacctl calibrate camera`")
        noise: float = param(3.0, "simulated pixel noise, std (grey levels)", "[0, 100]")
        blur: float = param(0.7, "simulated optical blur, Gaussian sigma (px)", "[0, 10]")
        dictionary: str = param("DICT_4X4_50", "ArUco dictionary (webcam; a scene names its own)")
        desk_ids: tuple[int, ...] = param((0, 1, 2), "desk marker ids: origin, +x, +y (webcam)")
        pen_id: int = param(10, "pen marker id (webcam)", "[0, 1000]")
        desk_marker_size: float = param(0.04, "printed desk marker side (m, webcam)", "(0, 1]")
        desk_spacing: float = param(0.12, "desk marker centre spacing (m, webcam)", "(0, 2]")
        pen_marker_size: float = param(0.03, "printed pen marker side (m, webcam)", "(0, 1]")
        tip_offset: tuple[float, ...] = param(
            (), "tip in the pen-marker frame (m), 3 values; empty = the scene's / tip_file")
        tip_file: str = param("", "tip offset file from `jacctl calibrate tip` (webcam)")
        refine: str = param("edges", "corner refinement: edge-line fits (edges) or OpenCV's "
                            "methods on crops around each marker",
                            choices=("apriltag", "edges", "subpix", "contour", "none"))
        crop: int = param(150, "refinement crop side around each marker (px, OpenCV methods)",
                          "[32, 2048]")
        downscale: int = param(0, "detect on a frame shrunk by this factor, refine at full "
                                  "size; 0 = auto (2 from 1000 px wide)", "[0, 8]")
        paper_frames: int = param(10, "frames the paper frame is averaged over", "[1, 1000]")
        meas_noise: float = param(3e-4, "Kalman measurement noise, std per axis (m)", "(0, 0.1]")
        accel_noise: float = param(0.05, "Kalman white-acceleration density (m/s^2/sqrt(Hz))",
                                   "(0, 100]")
        gate: float = param(16.0, "Mahalanobis gate on d^2 (3 dof)", "(0, inf)")
        misread_gate: float = param(
            5.0, "refuse a pen pose whose corner reprojection RMS exceeds this multiple of "
                 "the run's running median (a misread corner; Gaussian corner noise exceeds 5x "
                 "once in 3e7 frames); 0 = off", "[0, inf)")
        resync_after: int = param(3, "consecutive consistent rejections before re-sync",
                                  "[1, 1000]")
        resync_spread: float = param(0.005, "max spread of those rejections (m)", "(0, 1]")
        coast_s: float = param(0.2, "predict-only time without an accepted measurement "
                                    "before the data are stale (valid=False)", "[0, 10]")
        smooth: bool = param(False, "control on the filtered tip (else the gated raw one); J and "
                                   "the noise are always learned from the raw one")
        dropouts: float = param(0.0, "fault test: fraction of frames dropped", "[0, 1]")
        outliers: float = param(0.0, "fault test: fraction of gross outliers", "[0, 1]")
        outlier_size: float = param(0.02, "fault test: outlier displacement (m)", "(0, 1]")
        preview: str = param("", "write annotated frames to this video (.avi/.mp4); a relative "
                                 "path is inside the run folder")
        preview_every: int = param(1, "annotate every n-th frame", "[1, 1000]")

    def __init__(self, config: Config = Config()):
        self.config = config
        self.source = None
        self.writer = None
        self._stamp = ""
        self._counts: dict = {}  # the camera's frame counts, kept at close

    @property
    def period(self) -> float:
        """The loop's period (s): it gets at most ``rate`` frames a second."""
        return 1.0 / self.config.rate

    @property
    def max_latency(self) -> float:
        """Largest capture-to-delivery delay set up (s): ``latency + jitter`` (simulated; a
        webcam's assumed delay), for the loop's stale-limit check before the hand moves."""
        return self.config.latency + self.config.jitter

    @property
    def camera_rate(self) -> float:
        return self.config.camera_rate or self.config.rate

    # --- setup -------------------------------------------------------------------------

    def _layout_mujoco(self, hand):
        g = model_geometry(hand.model)
        if g is None:
            raise JacctlError("this scene has no ArUco markers: set hand.markers=true, or "
                              "build it with jacctl_hands.markers.add_scene_markers (or use "
                              "sensor ground-truth)")
        view = g.get("view", {})
        if view.get("ok") is False and not self.config.camera:
            raise JacctlError(no_view_line(view))
        return Layout.from_geometry(g), g

    def _layout_webcam(self):
        c = self.config
        if len(c.desk_ids) != 3:
            raise JacctlError("sensor.desk_ids needs three ids: origin, +x, +y")
        lay = Layout.printed(c.dictionary, c.desk_ids, c.pen_id, c.desk_marker_size,
                             c.desk_spacing, c.pen_marker_size)
        if c.tip_file:
            lay.tip_offset = load_tip_file(c.tip_file)
        return lay

    def check(self, hand) -> None:
        """Before the hand moves: a webcam must exist, a rendered camera needs a simulation."""
        c = self.config
        if c.source == "webcam":
            WebcamSource(c.device, c.width, c.height, c.rate).check_present()
            return
        if not isinstance(hand, SimulatedHand):
            raise JacctlError("sensor.source=mujoco needs a simulated MuJoCo hand; "
                              "use sensor.source=webcam on hardware")
        if c.rate > self.camera_rate:
            raise JacctlError(f"sensor.rate={c.rate} Hz exceeds sensor.camera_rate="
                              f"{c.camera_rate} Hz: the loop cannot get more frames than "
                              f"the camera takes")
        if c.latency + c.jitter > c.coast_s:
            raise JacctlError(f"sensor.latency + sensor.jitter = {c.latency + c.jitter:g} s "
                              f"exceeds sensor.coast_s={c.coast_s:g} s: every frame would "
                              f"arrive older than the sensor's own stale limit")

    def open(self, hand, rng) -> None:
        c = self.config
        self.hand = hand
        seeds = rng.integers(0, 2**63, 3)
        noise_rng, self.fault_rng = np.random.default_rng(seeds[0]), np.random.default_rng(seeds[1])
        jitter_rng = np.random.default_rng(seeds[2])
        self.sim = c.source == "mujoco"
        if self.sim:
            if not isinstance(hand, SimulatedHand) or getattr(hand, "model", None) is None:
                raise JacctlError("sensor.source=mujoco needs a simulated MuJoCo hand; "
                                  "use sensor.source=webcam on hardware")
            self.check(hand)
            self.layout, g = self._layout_mujoco(hand)
            cam = c.camera or g["camera"]["name"]
            self.source = MujocoCameraSource(hand, cam, c.width, c.height, c.noise, c.blur,
                                             noise_rng, gray=True,
                                             geomgroup=g["camera"].get("geomgroup"))
        else:
            self.layout = self._layout_webcam()
            self.source = WebcamSource(c.device, c.width, c.height, self.camera_rate,
                                       c.intrinsics, gray=True, delay=c.latency)
        if c.tip_offset:
            if len(c.tip_offset) != 3:
                raise JacctlError("sensor.tip_offset needs 3 values (m, pen-marker frame)")
            self.layout.tip_offset = np.asarray(c.tip_offset, float)
        self.source.open()
        self.K, self.dist = self.source.intrinsics
        self.detector = MarkerDetector(self.layout.dictionary, c.refine, c.crop, self.layout.ids,
                                       c.downscale)
        self.paper = PaperFrame(self.layout, self.K, self.dist, c.paper_frames)
        self.filter = TipFilter(c.meas_noise, c.accel_noise, c.gate, c.resync_after,
                                c.resync_spread, c.coast_s)
        self.prev_R, self.prev_t = None, -np.inf
        self.reproj: deque = deque(maxlen=MISREAD_WINDOW)  # the pen pose's recent RMS (px)
        self.times: list[float] = []  # perception seconds per frame (detect..filter)
        self.counts = dict(frames=0, pen_seen=0, pending=0, accepted=0, rejected=0, resync=0,
                           missing=0, dropped=0, outliers=0, invalid=0, crops=0, full_frames=0,
                           misread=0)
        self.ages: list[float] = []  # delivery - capture time per delivered frame (s)
        self.t0 = hand.time if self.sim else None
        if self.sim:
            self.clock = FrameClock(self.t0, c.rate, c.camera_rate, c.latency, c.jitter,
                                    jitter_rng)
            self.queue: deque = deque()  # scheduled deliveries [i, capture, deliver, meas]
        self.pen_track: list[tuple[float, np.ndarray]] = []  # (t, marker centre px), last 2
        self._estimate_paper()
        if c.preview:  # a relative path lands in the run folder
            self._open_preview(str(Path(self.run_dir or ".") / c.preview))

    def _estimate_paper(self) -> None:
        """The paper frame from the first frames (the hand holds still meanwhile)."""
        seen = set()
        for _ in range(3 * self.config.paper_frames + 5):
            _, img = self.source.grab()
            dets = self.detector.detect(img)
            seen |= set(dets)
            if self.paper.add(dets):
                if self.sim and self.layout.pen_id not in seen and not self.config.camera:
                    # the hand holds still: a marker unseen now stays unseen (stale later)
                    view = (model_geometry(self.hand.model) or {}).get("view", {})
                    raise JacctlError(
                        f"the desk camera sees the desk board but not the pen marker (id "
                        f"{self.layout.pen_id}) in the first frames (the scene's view: "
                        f"{view.get('mount', '?')}, {view.get('pen_px_min', '?')} px, "
                        f"{view.get('view_angle_deg_max', '?')} deg off its normal); set "
                        f"sensor.camera=NAME (a camera of the model), another pen "
                        f"(hand.pen_length / hand.tip_offset), or --sensor ground-truth")
                return
        raise JacctlError(
            f"the paper frame needs >= 2 of the desk markers {sorted(self.layout.desk)} in "
            f"view; saw ids {sorted(seen) or 'none'} in {3 * self.config.paper_frames + 5} frames")

    def reset_paper(self) -> None:
        """Re-estimate the paper frame from the coming frames (measurements invalid meanwhile)."""
        self.paper.reset()

    # --- per frame ---------------------------------------------------------------------

    def read(self) -> Measurement:
        if self.sim:
            return self._read_sim()
        t, img = self.source.grab()
        tt = self.hand.true_tip() if self.hand is not None else None
        truth = None if tt is None else np.array(tt, float)
        region = self._crop_region(t)  # searched in a crop around the pen marker first
        if img.shape[:2] != (self.config.height, self.config.width):
            region = None
        x0, y0, w, h = region or (0, 0, 0, 0)
        m = self._crop_first(region, lambda: (t, img[y0:y0 + h, x0:x0 + w]),
                             lambda: (t, img), truth, preview=img)
        self.ages.append(self.source.ages[-1] if self.source.ages else 0.0)
        return m

    def _read_sim(self) -> Measurement:
        """Render (at capture time) every scheduled frame captured before the next delivery,
        then advance the hand to that delivery and hand over its frame's measurement."""
        q = self.queue
        if not q:
            q.append([*self.clock.next(), None])
        deliver = q[0][2]
        while q[-1][1] <= deliver + 1e-12:  # later deliveries captured before this one
            q.append([*self.clock.next(), None])
        for entry in q:
            if entry[1] > deliver + 1e-12:
                break
            if entry[3] is None:
                self.hand.advance(entry[1])
                entry[3] = self._frame(np.array(self.hand.true_tip(), float))
        self.hand.advance(deliver)
        _, tc, td, m = q.popleft()
        self.ages.append(td - tc)
        return m

    def _crop_region(self, t: float) -> tuple[int, int, int, int] | None:
        """The crop around the pen marker's predicted centre at time ``t`` (constant pixel
        velocity from the last two sightings), or None for a full frame: what is rendered
        of a scene, and where a webcam frame is searched first."""
        c, W, H = self.config, self.config.width, self.config.height
        n = c.crop_size
        if c.render != "crop" or not self.paper.ready or not self.pen_track or n >= min(W, H):
            return None
        t1, uv = self.pen_track[-1]
        if t - t1 > 0.5:
            return None
        if len(self.pen_track) == 2 and t1 - self.pen_track[0][0] > 0:
            t0, uv0 = self.pen_track[0]
            shift = (uv - uv0) / (t1 - t0) * (t - t1)
            uv = uv + np.clip(shift, -n / 4, n / 4)
        x0 = int(np.clip(round(uv[0] - n / 2), 0, W - n))
        y0 = int(np.clip(round(uv[1] - n / 2), 0, H - n))
        return x0, y0, n, n

    def _frame(self, truth: np.ndarray) -> Measurement:
        """Grab and process one rendered frame at the hand's current time: a crop around
        the pen marker if it shows the whole marker with a margin, else the full frame."""
        region = self._crop_region(self.hand.time)
        return self._crop_first(region, lambda: self.source.grab(region), self.source.grab,
                                truth)

    def _crop_first(self, region, crop, full, truth, preview=None) -> Measurement:
        """Measure ``crop()`` (a capture time and the image of ``region``) when it shows the
        whole pen marker with a margin, else ``full()`` (the full frame), charging it the
        crop's perception time too. ``preview``: the full image of a crop, if there is one.
        ``region`` None: the full frame only."""
        spent = 0.0  # perception time of a crop that did not show the marker
        if region is not None:
            t, img = crop()
            t_start = time.perf_counter()
            z, dets, pose = self.measure(img, region[:2])
            if z is not None and _inside(dets.get(self.layout.pen_id), region,
                                         self.config.width, self.config.height):
                self.counts["crops"] += 1
                return self._finish(t, z, dets, pose, truth, preview, t_start)
            spent = time.perf_counter() - t_start
        t, img = full()
        self.counts["full_frames"] += 1
        t_start = time.perf_counter() - spent
        return self._finish(t, *self.measure(img), truth, img, t_start)

    def measure(self, img, offset=(0, 0)) -> tuple[np.ndarray | None, dict, tuple | None]:
        """Raw tip (paper frame) of one image, the detections and the chosen pen pose;
        ``offset``: the image's top-left pixel in the full frame (a crop)."""
        dets = self.detector.detect(img)
        if offset[0] or offset[1]:
            dets = {i: c + np.asarray(offset, float) for i, c in dets.items()}
        if not self.paper.ready:
            self.paper.add(dets)
            return None, dets, None
        corners = dets.get(self.layout.pen_id)
        if corners is None:
            return None, dets, None
        cands = marker_pose_candidates(corners, self.layout.pen_size, self.K, self.dist)
        prior_normal = self.paper.R @ (self.layout.pen_normal if self.layout.pen_normal
                                       is not None else self.layout.paper_normal)
        R, t = choose_pose(cands, self.prior_R(), prior_normal)
        tip_cam = R @ self.layout.tip_offset + t
        rms = reprojection_rms(corners, self.layout.pen_size, R, t, self.K, self.dist)
        return self.paper.to_paper(tip_cam), dets, (R, t, rms)

    def misread(self, rms: float) -> bool:
        """Whether a pen pose whose corners reproject at ``rms`` px is a misread: more than
        ``misread_gate`` times the median of the last ``MISREAD_WINDOW`` poses' (every one
        counts, so the median follows a camera whose noise changes, and the rare misreads
        cannot move it)."""
        gate, hist = self.config.misread_gate, self.reproj
        bad = gate > 0 and len(hist) >= MISREAD_MIN and rms > gate * float(np.median(hist))
        hist.append(rms)
        return bad

    def prior_R(self):
        """The previous accepted pen rotation (camera frame) if recent, else None."""
        t = self.filter.t if self.filter.t is not None else -np.inf
        return self.prev_R if t - self.prev_t <= 0.5 else None

    def process(self, t: float, img: np.ndarray, truth=None) -> Measurement:
        """Measure one full frame captured at ``t`` (a webcam's, or a bench's)."""
        t_start = time.perf_counter()
        z, dets, pose = self.measure(img)
        return self._finish(t, z, dets, pose, truth, img, t_start)

    def _finish(self, t, z, dets, pose, truth, img, t_start=None) -> Measurement:
        """Fault injection, the Kalman filter and the preview for one measured frame."""
        c = self.config
        t_start = time.perf_counter() if t_start is None else t_start
        self.counts["frames"] += 1
        pen = dets.get(self.layout.pen_id)
        if pen is not None:
            self.pen_track = [*self.pen_track[-1:], (t, pen.mean(0))]
        if z is not None:
            self.counts["pen_seen"] += 1
            if self.misread(pose[2]):  # the tip of a misread corner is mm off: no measurement
                z = None
                self.counts["misread"] += 1
        if c.dropouts or c.outliers:
            u = self.fault_rng.random()
            if u < c.dropouts:
                z = None
                self.counts["dropped"] += 1
            elif u < c.dropouts + c.outliers and z is not None:
                d = self.fault_rng.normal(size=3)
                z = z + d / np.linalg.norm(d) * c.outlier_size * self.fault_rng.uniform(0.5, 1.5)
                self.counts["outliers"] += 1
        status = self.filter.step(t, z)
        self.counts["missing" if status == "missing" else
                    "accepted" if status in ("init", "accepted") else status] += 1
        if status in ("init", "accepted", "resync") and pose is not None:
            self.prev_R, self.prev_t = pose[0], t
        self.times.append(time.perf_counter() - t_start)
        if self.writer is not None and (self.counts["frames"] - 1) % c.preview_every == 0:
            if img is None:  # a crop was measured: the preview shows the clean full frame
                img = cv2.cvtColor(self.source.render(), cv2.COLOR_RGB2GRAY)
            self._write_preview(img, dets, pose)
        if not self.filter.initialised or self.filter.stale(t):
            self.counts["invalid"] += 1
            return Measurement(t=t, x=np.full(3, np.nan), valid=False, truth=truth)
        seen = status in ("init", "accepted", "resync")
        raw = np.asarray(z, float) if seen else np.full(3, np.nan)  # the gated measurement
        x = self.filter.position if c.smooth or not seen else raw
        # estimation learns from raw (NaN: none this frame); when x is raw it serves both
        return Measurement(t=t, x=x, valid=True, truth=truth, raw=None if x is raw else raw)

    def summary(self) -> dict:
        return self.stats() if hasattr(self, "times") else {}

    def stats(self) -> dict:
        """Frame counts and perception time per frame (ms) so far."""
        ms = np.array(self.times) * 1e3 if self.times else np.zeros(1)
        age = np.array(self.ages) * 1e3 if self.ages else np.zeros(1)
        out = dict(self.counts, perception_ms_mean=float(ms.mean()),
                   perception_ms_p95=float(np.percentile(ms, 95)),
                   paper_rms_px=self.paper.rms, age_ms_mean=float(age.mean()),
                   age_ms_max=float(age.max()))
        if not self.sim:  # kept at close: the summary is written after the sensor closes
            out["timestamps"] = self.source.stamp if self.source is not None else self._stamp
            counts = getattr(self.source, "counts", None)
            out.update(counts() if counts is not None else self._counts)
        return out

    # --- preview -----------------------------------------------------------------------

    def _open_preview(self, path: str) -> None:
        fourcc = cv2.VideoWriter_fourcc(*("mp4v" if path.endswith(".mp4") else "MJPG"))
        w, h = self.config.width, self.config.height
        if not self.sim and self.source.size:
            w, h = self.source.size
        self.writer = cv2.VideoWriter(path, fourcc, self.config.rate / self.config.preview_every,
                                      (w, h))
        if not self.writer.isOpened():
            self.writer = None
            raise JacctlError(f"cannot write the preview video {path}")

    def annotate(self, img, dets, pose, target=None) -> np.ndarray:
        """A BGR frame with the markers, the paper and pen axes, the tip and a target."""
        out = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img.copy()
        if dets:
            ids = np.array(list(dets), np.int32).reshape(-1, 1)
            cs = [d.reshape(1, 4, 2).astype(np.float32) for d in dets.values()]
            cv2.aruco.drawDetectedMarkers(out, cs, ids)
        if self.paper.ready:
            rp = cv2.Rodrigues(self.paper.R)[0]
            cv2.drawFrameAxes(out, self.K, self.dist, rp, self.paper.t, 0.05, 2)
            pts = []
            if self.filter.initialised:
                pts.append((self.filter.position, (0, 0, 255)))
            if target is not None:
                pts.append((np.asarray(target, float), (0, 255, 0)))
            for p, col in pts:
                uv, _ = cv2.projectPoints(p.reshape(1, 3), rp, self.paper.t, self.K, self.dist)
                cv2.circle(out, tuple(int(round(v)) for v in uv.ravel()), 5, col, 2)
        if pose is not None:
            cv2.drawFrameAxes(out, self.K, self.dist, cv2.Rodrigues(pose[0])[0], pose[1],
                              self.layout.pen_size, 2)
        return out

    def _write_preview(self, img, dets, pose) -> None:
        self.writer.write(self.annotate(img, dets, pose))

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self.writer = None
        if self.source is not None:
            self._stamp = getattr(self.source, "stamp", "")
            self.source.close()
            counts = getattr(self.source, "counts", None)
            self._counts = counts() if counts is not None else {}
            self.source = None


def _inside(corners, region, W: int, H: int, margin: float = 8.0) -> bool:
    """Whether a marker's corners lie ``margin`` px inside a crop's edges (edges that are
    the full frame's own edges excepted: a full frame would not show more there)."""
    if corners is None:
        return False
    x0, y0, w, h = region
    lo, hi = corners.min(0), corners.max(0)
    return bool((lo[0] >= x0 + margin or x0 == 0) and (lo[1] >= y0 + margin or y0 == 0)
                and (hi[0] <= x0 + w - 1 - margin or x0 + w == W)
                and (hi[1] <= y0 + h - 1 - margin or y0 + h == H))
