"""The webcam source: an OpenCV ``VideoCapture`` (a camera index, a /dev node, a stream's
URL or a video file) read on its own thread, each frame stamped at its arrival (or by the
driver where its timestamp is on the monotonic clock)."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from jacctl import JacctlError

from .camera import CameraSource, load_intrinsics, scale_intrinsics


def _quiet_opencv() -> None:
    try:
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    except AttributeError:  # pragma: no cover
        pass


class WebcamSource(CameraSource):
    """An OpenCV webcam (V4L2 / any VideoCapture backend) with timestamps and intrinsics.

    device: an index ("0") or a path or URL ("/dev/video2", "rtsp://..."), or a video
        file for replays. width, height, rate: requested format (the driver may refuse;
        the delivered size is checked against the intrinsics).
    intrinsics_file: written by ``jacctl calibrate camera``; "" = a rough guess
        (f = width, no distortion), good enough for calibration only.
    A live camera (an index, a /dev node, a stream) is read on its own thread
    (:class:`FrameReader`): ``grab()`` returns the newest frame that arrived since the
    last one, never a queued one (``skipped`` counts those overtaken); a file is read
    frame by frame.
    Timestamps (:meth:`capture_time`): the driver's buffer time where it is on
    ``time.monotonic()`` (V4L2), a file's position mapped onto it, else the frame's
    arrival time minus ``delay`` (the camera's exposure-to-arrival latency, s: declared,
    e.g. the connect line of ``jacctl serve``, or measured).
    """

    def __init__(self, device: str | int = 0, width: int = 1280, height: int = 720,
                 rate: float = 30.0, intrinsics_file: str = "", gray: bool = False,
                 delay: float = 0.0):
        self.device, self.width, self.height, self.rate = device, width, height, rate
        self.intrinsics_file, self.gray, self.delay = intrinsics_file, gray, delay
        self.stamp, self.ages = "", []  # timestamp source of the last frame; grab - capture
        self.cap = None
        self._K = self._dist = None
        self._offset = None
        self._last_t = -np.inf
        self.skipped = 0  # frames that arrived and were overtaken before the loop asked
        self.reconnects = 0  # reopenings after a failed grab (the reader's, via _reopen)
        self._reader = None

    def _device(self):
        d = self.device
        if isinstance(d, int) or (isinstance(d, str) and d.strip().isdigit()):
            return int(d)
        return str(d)

    def check_present(self) -> None:
        """Raise a one-line JacctlError if the device node does not exist (cheap, no open)."""
        dev = self._device()
        if isinstance(dev, int) and os.name == "posix" and Path("/dev").exists() \
                and not Path(f"/dev/video{dev}").exists():
            raise JacctlError(f"no camera attached: /dev/video{dev} does not exist "
                              f"(set sensor.device to a camera index or path)")
        if isinstance(dev, str) and dev.startswith("/dev/") and not Path(dev).exists():
            raise JacctlError(f"no camera attached: {dev} does not exist")

    def open(self) -> None:
        self.check_present()
        dev = self._device()
        _quiet_opencv()
        cap = self._capture(dev)
        if cap is None:
            raise JacctlError(f"no camera attached: cannot open camera {self.device!r}")
        ok, frame = cap.read()
        if not ok or frame is None:
            cap.release()
            raise JacctlError(f"camera {self.device!r} opened but delivers no frames")
        self.cap = cap
        h, w = frame.shape[:2]
        self.size = (w, h)
        if _is_live(dev):  # frames are read as they arrive; grab() takes the newest
            self._reader = FrameReader(cap, self.rate, reopen=self._reopen)
            self._reader.start()
        if self.intrinsics_file:
            K, dist, size = load_intrinsics(self.intrinsics_file)
            self._K, self._dist = scale_intrinsics(K, size, (w, h)), dist
        else:
            self._K = np.array([[w, 0, (w - 1) / 2], [0, w, (h - 1) / 2], [0, 0, 1.0]])
            self._dist = np.zeros(5)

    def _capture(self, dev):
        """An opened ``cv2.VideoCapture`` of ``dev`` with the source's settings, or None."""
        if _is_stream(dev):  # a stream that stalls must fail a grab, not block it for 30 s
            cap = cv2.VideoCapture(dev, cv2.CAP_FFMPEG, [
                cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, int(STREAM_OPEN_TIMEOUT_S * 1e3),
                cv2.CAP_PROP_READ_TIMEOUT_MSEC, int(STREAM_READ_TIMEOUT_S * 1e3)])
        else:
            cap = cv2.VideoCapture(dev)
        if not cap.isOpened():
            cap.release()
            return None
        if isinstance(dev, int) or dev.startswith("/dev/"):
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
            cap.set(cv2.CAP_PROP_FPS, self.rate)
            cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        return cap

    def _reopen(self):
        """The reader's reconnect: release the failed capture, open the device again."""
        if self.cap is not None:
            self.cap.release()
        self.cap = self._capture(self._device())
        self.reconnects += self.cap is not None
        return self.cap

    def grab(self, region=None) -> tuple[float, np.ndarray]:
        if self.cap is None:
            raise JacctlError("the webcam is not open")
        if self._reader is not None:  # a live camera: the newest frame, stamped on arrival
            got = self._reader.newest()
            if got is None:
                raise JacctlError(f"camera {self.device!r} stopped delivering frames")
            arrived, ms, frame, skipped = got
            self.skipped += skipped
        else:  # a file: every frame in turn
            if not self.cap.grab():
                raise JacctlError(f"camera {self.device!r} stopped delivering frames")
            arrived = time.monotonic()
            ok, frame = self.cap.retrieve()
            if not ok:
                raise JacctlError(f"camera {self.device!r} stopped delivering frames")
            ms = self.cap.get(cv2.CAP_PROP_POS_MSEC)
        t, self.stamp = self.capture_time(arrived, ms)
        now = time.monotonic()
        self.ages.append(now - t)
        del self.ages[:-1000]
        self._last_t = t
        if self.gray and frame.ndim == 3:
            frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        return t, frame

    def capture_time(self, now: float, ms: float) -> tuple[float, str]:
        """The capture time of a frame grabbed at monotonic time ``now`` whose driver
        timestamp is ``ms`` (``CAP_PROP_POS_MSEC``), and where it came from:

        * "driver": a live device whose timestamp is on the monotonic clock (V4L2 buffer
          timestamps are ``CLOCK_MONOTONIC``, taken at the start of the frame's transfer):
          used as is;
        * a network stream (``http://...``, an IP camera): its position is the demuxer's
          guess from an assumed frame rate (FFmpeg's MJPEG: 25 fps), not a clock, so it
          is never used: "grab";
        * "file": a video file's position, mapped onto the clock at the first frame;
        * "grab": no usable timestamp: the grab time minus ``delay`` (the estimated
          exposure-to-grab latency, ``sensor.latency``).
        """
        dev = self._device()
        live = _is_live(dev)
        if ms and ms > 0:
            if live and 0 <= now - ms / 1e3 < 1.0 and ms / 1e3 > self._last_t:
                return ms / 1e3, "driver"
            if not live:
                if self._offset is None:
                    self._offset = now - ms / 1e3
                tc = self._offset + ms / 1e3
                if tc > self._last_t and abs(tc - now) < 1.0:
                    return tc, "file"
        return max(now - self.delay, np.nextafter(self._last_t, np.inf)), "grab"

    @property
    def intrinsics(self):
        return self._K, self._dist

    def counts(self) -> dict:
        """Frames that arrived and were overtaken before the loop asked, and how often a
        failed grab had the camera reopened (:class:`FrameReader`)."""
        return {"frames_skipped": self.skipped, "camera_reconnects": self.reconnects}

    def close(self) -> None:
        if self._reader is not None:
            self._reader.stop()
            self._reader = None
        if self.cap is not None:
            self.cap.release()
            self.cap = None


class FrameReader:
    """Reads a live camera's frames on its own thread as they arrive, keeping only the
    newest with its arrival time (``time.monotonic()`` when the grab returned).

    A loop that reads a camera only when it wants a frame gets the oldest one buffered:
    the driver's queue (V4L2's buffers; a stream's socket and FFmpeg's buffer hold several
    frames) fills whenever the loop is slower than the camera, and every frame it then
    gets is older than its stamp says (measured through ``jacctl serve``'s webcam: up to
    3.5 s). Read here, a frame waits for nobody: the stamp ``arrival - delay`` is as true
    as the delay, and a frame overtaken before the loop asks is dropped, not queued.
    :meth:`newest` waits for a frame newer than the last one it gave (up to ``timeout``,
    a few frame periods and at least :data:`STREAM_READ_TIMEOUT_S`).

    A grab that fails (a stream's read timed out: a loaded machine or network held it a
    second; a USB camera reset) is not the end of the camera: with ``reopen`` (a callable
    that opens the device again and returns the new capture, or None) the reader reopens it
    and goes on, retrying for as long as the loop would wait for a frame (``timeout``). Only
    then does it fail; the loop's stale-sensor watchdog judges the gap either way.
    ``reconnects`` counts the reopenings."""

    def __init__(self, cap, rate: float, reopen=None):
        self.cap, self.reopen = cap, reopen
        self.timeout = max(STREAM_READ_TIMEOUT_S, 4.0 / max(rate, 1e-3)) + 0.5
        self.reconnects = 0
        self.cond = threading.Condition()
        self.seq, self.taken = 0, 0
        self.frame = None  # (arrival, CAP_PROP_POS_MSEC, image)
        self.failed = False
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name="webcam-reader", daemon=True)

    def start(self) -> None:
        self.thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            cap = self.cap
            ok = cap.grab()
            arrived = time.monotonic()
            if ok:
                ok, frame = cap.retrieve()
            if not ok and self._reconnect():
                continue
            with self.cond:
                if not ok:
                    self.failed = True
                    self.cond.notify_all()
                    return
                self.frame = (arrived, cap.get(cv2.CAP_PROP_POS_MSEC), frame)
                self.seq += 1
                self.cond.notify_all()

    def _reconnect(self) -> bool:
        """Reopen the camera after a failed grab, retrying until ``timeout`` has passed;
        True when a new capture is in place."""
        if self.reopen is None:
            return False
        deadline = time.monotonic() + self.timeout
        while not self._stop.is_set() and time.monotonic() < deadline:
            try:
                cap = self.reopen()
            except Exception:  # noqa: BLE001 - a camera that cannot open yet: try again
                cap = None
            if cap is not None:
                self.cap = cap
                self.reconnects += 1
                return True
            self._stop.wait(0.1)
        return False

    def newest(self):
        """``(arrival, ms, image, frames skipped)`` of the newest frame not yet given, or
        None when none came within the timeout or the camera failed."""
        with self.cond:
            self.cond.wait_for(lambda: self.seq > self.taken or self.failed, self.timeout)
            if self.seq <= self.taken:
                return None
            skipped, self.taken = self.seq - self.taken - 1, self.seq
            return (*self.frame, skipped)

    def stop(self) -> None:
        self._stop.set()
        self.thread.join(STREAM_READ_TIMEOUT_S + 1.0)  # a grab in flight times out


#: a network stream's open and read timeouts (s): OpenCV's FFmpeg backend waits 30 s by
#: default, so a camera that froze held the loop that long before its stale check ran
STREAM_OPEN_TIMEOUT_S = 10.0
STREAM_READ_TIMEOUT_S = 1.0


def _is_live(dev) -> bool:
    """A camera (an index, a /dev node) or a stream, not a video file."""
    return isinstance(dev, int) or dev.startswith("/dev/") or _is_stream(dev)


def _is_stream(dev) -> bool:
    """A network stream's URL (an IP camera, or ``jacctl serve``'s webcam)."""
    return isinstance(dev, str) and "://" in dev
