"""A virtual webcam: the desk camera rendered at a webcam's size and rate, served as an
MJPEG stream over HTTP (``multipart/x-mixed-replace``, what IP cameras serve and what
OpenCV's ``VideoCapture`` opens from a URL through FFmpeg).

The render thread owns the GL context and runs at its own ``nice`` (below the bus and the
physics, above the run beside it: a webcam's frames are made by its own hardware, and
on a shared machine a starved renderer makes frames late). Every ``1 / rate`` s of wall
time it copies the scene under the plant's lock (``update_scene``, ~1 ms: the exposure,
stamped on the monotonic clock), renders and degrades it outside the lock (blur, noise:
the sensor's webcam-like defaults) and encodes a JPEG. Each frame is sent ``delay`` s
after its exposure, as a webcam's fixed pipeline delivers it (the delay the connect line
declares in ``sensor.latency``, with the transport); one not ready by then is dropped
(``dropped``), not sent late: a late frame would carry a wrong age, which nothing
downstream can tell. A client that is slow to read gets the newest due frame next
(frames in between are skipped, never queued), and the socket's send buffer is kept
small. Each part carries its capture time in an ``X-Timestamp`` header (FFmpeg ignores
it; :attr:`Webcam.ages` records capture-to-sent). ``stamp_frames`` (``serve
--frame-log``) paints each frame's index into its bottom-left edge and :meth:`write_log`
writes what happened to each frame, so a client can measure true ages
(``bench/serve_ages.py``).

Window (``window`` > 0, the default 448 px): rendering is the cost (llvmpipe, ~50 ms for a
640x480 frame of the collision-mesh hand on one free core, several times that on a loaded
one), so after one full render only a ``window`` px square around the pen marker is
rendered each frame, through the full camera's pixel geometry (the crop intrinsics of
:meth:`MujocoCameraSource.render`), and pasted into the first full frame. The desk, the
board and the far part of the hand are then the first frame's (they do not move in a run;
``refresh_every`` renders every n-th frame in full); the pen, its marker and the fingers
holding it are live. ``window=0``: every frame in full.

Calibration (``charuco``, ``serve --charuco``): a ChArUco board held up in front of the
scene in a sequence of poses (:mod:`.board`), for `jacctl calibrate camera --device URL`.

Faults: ``freeze_at`` (no frames from then on; the connection stays open), ``slow_at`` /
``slow_rate`` (the rate drops, e.g. to 5 fps).
"""

from __future__ import annotations

import os
import socket
import threading
import time
from collections import deque
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import cv2
import numpy as np

BOUNDARY = "jacctlframe"


class Webcam:
    def __init__(self, plant, camera: str, width: int, height: int, rate: float,
                 noise: float, blur: float, geomgroup=None, quality: int = 90,
                 freeze_at: float = -1.0, slow_at: float = -1.0, slow_rate: float = 5.0,
                 seed: int = 0, nice: int = 0, window: int = 448,
                 refresh_every: int = 0, delay: float = 0.0, stamp_frames: bool = False,
                 charuco: bool = False):
        self.plant, self.camera = plant, camera
        self.width, self.height, self.rate = width, height, rate
        self.noise, self.blur, self.geomgroup, self.quality = noise, blur, geomgroup, quality
        self.freeze_at, self.slow_at, self.slow_rate = freeze_at, slow_at, slow_rate
        self.rng = np.random.default_rng(seed)
        self.nice = nice
        self.window, self.refresh_every, self.windows = window, refresh_every, 0
        self.cond = threading.Condition()
        self.frames: deque = deque(maxlen=8)  # finished (index, capture time, jpeg), oldest first
        self.delay, self.stamp_frames = delay, stamp_frames
        self.charuco, self.board = charuco, None  # a calibration board held up (board.py)
        self.log: dict[int, list] = {}  # index -> [sim t, capture, ready, sent, late, tip]
        self.dropped = 0  # finished after their send time: never sent
        self.stop = threading.Event()
        self.ready = threading.Event()
        self.error: str | None = None
        self.render_s: list[float] = []
        self.late = 0
        self.sent = 0
        self.K = None
        self.stamps: list[float] = []  # capture times of the last frames
        self.ages: list[float] = []  # capture to sent (s), per frame sent

    # -------------------------------------------------------------- render
    def start(self) -> None:
        self.thread = threading.Thread(target=self._run, name="webcam", daemon=True)
        self.thread.start()
        self.ready.wait(60)
        if self.error:
            raise RuntimeError(self.error)

    def _run(self) -> None:
        from jacctl_plugins.aruco.camera import MujocoCameraSource, _renderer

        try:  # below the bus and the physics (Linux: per thread; Mesa's threads inherit it)
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), self.nice)
        except (AttributeError, OSError):
            pass
        try:
            src = MujocoCameraSource(self.plant.hand, self.camera, self.width, self.height,
                                     self.noise, self.blur, self.rng, gray=False,
                                     geomgroup=self.geomgroup)
            src.open()
        except Exception as exc:  # noqa: BLE001 - reported by start()
            self.error = f"the virtual webcam cannot render: {exc}"
            self.ready.set()
            return
        self.K = src.intrinsics[0]
        if self.charuco:
            from .board import HeldBoard

            self.board = HeldBoard(self.K, (self.width, self.height))
        self._marker(src)
        n = min(self.window, self.width, self.height)
        crop = _renderer(self.plant.model, n, n) if self.window > 0 else None
        bg = None
        self.ready.set()
        t0 = time.monotonic()
        k, next_t = 0, t0
        while not self.stop.is_set():
            now = time.monotonic()
            if now < next_t:
                time.sleep(next_t - now)
                continue
            el = now - t0
            if 0 <= self.freeze_at <= el:
                time.sleep(0.05)
                continue
            rate = self.slow_rate if 0 <= self.slow_at <= el else self.rate
            t_r = time.perf_counter()
            full = bg is None or (self.refresh_every and k % self.refresh_every == 0)
            region = None if full or self.window <= 0 else self._window(src)
            m, i = self.plant.model, src.cam_id
            r = src.renderer if region is None else crop
            with self.plant.lock:
                if region is not None:  # the crop's camera: the full one's pixel geometry
                    x0, y0, w, h = region
                    saved = m.cam_sensorsize[i].copy(), m.cam_intrinsic[i].copy()
                    f = src.intrinsics[0][0, 0]
                    m.cam_sensorsize[i] = [w, h]
                    m.cam_intrinsic[i] = [f, f, x0 + w / 2 - self.width / 2,
                                          y0 + h / 2 - self.height / 2]
                    try:
                        r.update_scene(self.plant.data, camera=i, scene_option=src.option)
                    finally:
                        m.cam_sensorsize[i], m.cam_intrinsic[i] = saved
                else:
                    r.update_scene(self.plant.data, camera=i, scene_option=src.option)
                t_cap = time.monotonic()  # the exposure: the state copied now
                t_sim = float(self.plant.data.time)
                tip = self.plant.data.site_xpos[self.plant.hand.tip_id].copy()
            rgb = r.render()
            if region is None:
                bg = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
                img = bg.copy()
            else:
                img = bg.copy()
                img[y0:y0 + h, x0:x0 + w] = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
                self.windows += 1
            if self.board is not None:
                img = self.board.paint(img, t_cap - t0)
            img = src.degrade(img)
            if self.stamp_frames:
                paint_index(img, k)
            ok, jpg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
            self.render_s.append(time.perf_counter() - t_r)
            del self.render_s[:-1000]
            self.stamps.append(t_cap)
            del self.stamps[:-200]
            t_ready = time.monotonic()
            late = self.delay > 0 and t_ready > t_cap + self.delay
            self.log[k] = [t_sim, t_cap, t_ready, float("nan"), late, tip]
            if len(self.log) > 20000:
                self.log.pop(next(iter(self.log)))
            if late:  # past its send time: a webcam that misses a frame drops it
                self.dropped += 1
            else:
                with self.cond:
                    self.frames.append((k, t_cap, jpg.tobytes()))
                    self.cond.notify_all()
            k += 1
            next_t += 1.0 / rate
            if time.monotonic() > next_t:  # the render took longer than a frame period
                self.late += 1
                next_t = time.monotonic()
        if crop is not None:
            crop.close()
        src.close()

    def _marker(self, src) -> None:
        """The pen marker's body and centre in it (from the scene's marker geometry)."""
        import mujoco

        from jacctl_plugins.aruco.sensor import model_geometry

        g = model_geometry(self.plant.model)["pen"]
        self.pen_body = mujoco.mj_name2id(self.plant.model, mujoco.mjtObj.mjOBJ_BODY, g["body"])
        self.pen_pos = np.asarray(g["pos"], float)

    def _window(self, src) -> tuple[int, int, int, int]:
        """The ``window`` px square around the pen marker's image (the world's own state:
        the camera knows where it looks)."""
        d = self.plant.data
        with self.plant.lock:
            p = d.xpos[self.pen_body] + d.xmat[self.pen_body].reshape(3, 3) @ self.pen_pos
            R, t = src.camera_pose()
        u, v, w = self.K @ (R @ p + t)
        n = min(self.window, self.width, self.height)
        x0 = int(np.clip(round(u / w - n / 2), 0, self.width - n))
        y0 = int(np.clip(round(v / w - n / 2), 0, self.height - n))
        return x0, y0, n, n

    def sent_rate(self, window: float = 5.0) -> float:
        """Frames made per second over the last ``window`` s."""
        now = time.monotonic()
        recent = [t for t in self.stamps if now - t <= window]
        return len(recent) / window if recent else 0.0

    def next_frame(self, after: int, timeout: float = 1.0):
        """The newest finished frame after index ``after`` whose send time (capture +
        ``delay``) has come, waiting until it has (None after ``timeout`` without one):
        every frame leaves ``delay`` after its exposure, as a webcam's fixed pipeline
        delivers it, and a frame a newer one has overtaken is skipped, never queued."""
        end = time.monotonic() + timeout
        with self.cond:
            while not self.stop.is_set():
                now = time.monotonic()
                new = [f for f in self.frames if f[0] > after]
                due = [f for f in new if f[1] + self.delay <= now]
                if due:
                    return due[-1]
                if now >= end:
                    return None
                wait = end - now
                if new:
                    wait = min(wait, new[0][1] + self.delay - now)
                self.cond.wait(max(wait, 0.0))
        return None

    # ---------------------------------------------------------------- http
    def serve(self, port: int = 0) -> int:
        cam = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def do_GET(self):
                if self.path.split("?")[0] not in ("/", "/stream.mjpg"):
                    self.send_error(404)
                    return
                self.connection.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 16)
                self.send_response(200)
                self.send_header("Content-Type",
                                 f"multipart/x-mixed-replace; boundary={BOUNDARY}")
                self.send_header("Cache-Control", "no-cache")
                self.end_headers()
                last = -1
                try:
                    while not cam.stop.is_set():
                        f = cam.next_frame(last)
                        if f is None or f[0] <= last:
                            continue
                        last, t_cap, jpg = f
                        self.wfile.write(
                            f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                            f"Content-Length: {len(jpg)}\r\n"
                            f"X-Timestamp: {t_cap:.6f}\r\n\r\n".encode() + jpg + b"\r\n")
                        cam.sent += 1
                        t_sent = time.monotonic()
                        cam.ages.append(t_sent - t_cap)
                        del cam.ages[:-2000]
                        row = cam.log.get(last)
                        if row is not None and row[3] != row[3]:  # the first client's
                            row[3] = t_sent
                except (BrokenPipeError, ConnectionResetError, OSError):
                    return

        self.httpd = ThreadingHTTPServer(("127.0.0.1", port), Handler)
        self.httpd.daemon_threads = True
        threading.Thread(target=self.httpd.serve_forever, name="webcam-http",
                         daemon=True).start()
        return self.httpd.server_address[1]

    def write_log(self, path) -> None:
        """frames.csv: per frame made, its simulated and monotonic capture time, when it
        was ready (rendered, encoded) and sent (first client; blank: never), whether it
        was dropped as late, and where the pen's tip truly was (world frame, m)."""
        with open(path, "w") as f:
            f.write("index,sim_t,t_capture,t_ready,t_sent,late,tip_x,tip_y,tip_z\n")
            for k, (t_sim, t_cap, t_ready, t_sent, late, tip) in sorted(self.log.items()):
                sent = "" if t_sent != t_sent else f"{t_sent:.6f}"
                f.write(f"{k},{t_sim:.6f},{t_cap:.6f},{t_ready:.6f},{sent},{int(late)},"
                        f"{tip[0]:.7f},{tip[1]:.7f},{tip[2]:.7f}\n")

    def close(self) -> None:
        self.stop.set()
        with self.cond:
            self.cond.notify_all()
        thread = getattr(self, "thread", None)
        if thread is not None and thread is not threading.current_thread():
            thread.join(5.0)  # its GL context goes with it, before the interpreter exits
        if getattr(self, "httpd", None) is not None:
            self.httpd.shutdown()
            self.httpd.server_close()


#: the frame index painted by ``stamp_frames``: bits, least significant first, as
#: BLOCK px squares (white = 1) along the image's bottom-left edge (a diagnostic, like a
#: webcam's timestamp overlay: ``read_index`` recovers it from a delivered frame)
INDEX_BITS, BLOCK = 24, 16


def paint_index(img: np.ndarray, k: int) -> None:
    h = img.shape[0]
    for b in range(INDEX_BITS):
        img[h - BLOCK:h, b * BLOCK:(b + 1) * BLOCK] = 255 if (k >> b) & 1 else 0


def read_index(img: np.ndarray) -> int:
    h, q = img.shape[0], BLOCK // 4
    k = 0
    for b in range(INDEX_BITS):
        block = img[h - BLOCK + q:h - q, b * BLOCK + q:(b + 1) * BLOCK - q]
        k |= int(block.mean() > 127) << b
    return k
