"""Frame timing on both ends of the virtual webcam (fast: no rendering, no stream): the
server sends each frame its fixed delay after its exposure, the newest due one, never a
backlog; the webcam source hands the loop the newest frame that arrived, never a queued
one; the diagnostic frame index survives JPEG and noise."""

from __future__ import annotations

import threading
import time

import cv2
import numpy as np

from jacctl_plugins.aruco.webcam import FrameReader
from jacctl_serve.webcam import Webcam, paint_index, read_index


def _cam(delay: float) -> Webcam:
    return Webcam(None, "desk", 64, 48, 8.0, 0.0, 0.0, delay=delay)


def test_server_sends_the_newest_due_frame_and_none_before_its_time():
    cam = _cam(delay=0.15)
    now = time.monotonic()
    cam.frames.extend([(0, now - 2.0, b"a"), (1, now - 1.0, b"b"), (2, now + 100.0, b"c")])
    assert cam.next_frame(-1, timeout=0.05)[0] == 1  # 0 overtaken by 1; 2 not yet due
    assert cam.next_frame(1, timeout=0.05) is None  # 2 is not sent before its time


class _FakeCapture:
    """Frames delivered as fast as the reader grabs them, then none (a stalled camera)."""

    def __init__(self, n: int):
        self.left, self.k = n, 0
        self.more = threading.Event()

    def grab(self) -> bool:
        if self.left == 0:
            self.more.wait(2.0)
            return False
        self.left -= 1
        self.k += 1
        return True

    def retrieve(self):
        return True, np.full((4, 4), self.k, np.uint8)

    def get(self, prop) -> float:
        return 0.0


def test_webcam_reader_gives_the_newest_frame_and_counts_the_skipped():
    cap = _FakeCapture(5)
    reader = FrameReader(cap, rate=30.0)
    reader.start()
    with reader.cond:
        assert reader.cond.wait_for(lambda: reader.seq == 5 or reader.failed, 5.0)
    arrived, _, img, skipped = reader.newest()
    assert img[0, 0] == 5 and skipped == 4  # the last to arrive; four never reached the loop
    cap.more.set()  # the camera stops: no new frame, the grab fails
    assert reader.newest() is None
    reader.stop()


def test_webcam_reader_reopens_a_camera_whose_read_timed_out():
    """A stream's read that times out once (a loaded machine held it a second) reopens the
    camera and the frames go on; without a way to reopen, the same failure ends the camera,
    as does a camera that cannot be reopened within the reader's timeout."""
    first, second = _FakeCapture(3), _FakeCapture(4)
    first.more.set()  # after 3 frames its grab fails at once
    opened = []

    def reopen():
        opened.append(1)
        return second

    reader = FrameReader(first, rate=30.0, reopen=reopen)
    reader.start()
    with reader.cond:
        assert reader.cond.wait_for(lambda: reader.seq == 7 or reader.failed, 5.0)
    assert not reader.failed and reader.reconnects == 1 and len(opened) == 1
    assert reader.newest()[2][0, 0] == 4  # the reopened camera's last frame
    second.more.set()
    reader.reopen = lambda: None  # this time the camera does not come back
    assert reader.newest() is None  # none within the timeout the loop waits
    with reader.cond:  # and the reader gives up once reopening has failed that long
        assert reader.cond.wait_for(lambda: reader.failed, reader.timeout + 2.0)
    reader.stop()

    alone = _FakeCapture(2)
    alone.more.set()
    reader = FrameReader(alone, rate=30.0)  # no reopen: the first failure is final
    reader.start()
    with reader.cond:
        assert reader.cond.wait_for(lambda: reader.failed, 5.0)
    assert reader.seq == 2 and reader.reconnects == 0
    reader.stop()


def test_frame_index_survives_jpeg_and_noise():
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (720, 1280, 3), dtype=np.uint8)
    for k in (0, 1, 12345, 2**24 - 1):
        paint_index(img, k)
        noisy = cv2.GaussianBlur(img, (0, 0), 0.7)
        noisy = np.clip(noisy + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8)
        ok, jpg = cv2.imencode(".jpg", noisy, [cv2.IMWRITE_JPEG_QUALITY, 90])
        back = cv2.imdecode(jpg, cv2.IMREAD_GRAYSCALE)
        assert read_index(back) == k
