"""Perception time per frame of the ``aruco`` sensor, and render time separately.

    MUJOCO_GL=egl python bench/bench_perception.py [frames]

On the hand-free pen scene (jacctl_plugins.aruco.demo), webcam-like noise on
(3 grey levels, 0.7 px blur), at 1280x720 and 640x480: milliseconds per frame of
perception (detect + refine + pose + filter, what a webcam frame costs the loop) and
of rendering + noise (what only simulation pays), with one OpenCV thread (one core),
plus the tip error of the run. Prints numbers; asserts nothing.
"""

from __future__ import annotations

import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")

import cv2
import numpy as np
from jacctl_plugins.aruco import ArucoSensor
from jacctl_plugins.aruco.demo import ScriptedPenHand, pen_scene


def bench(width: int, height: int, frames: int, noise: float = 3.0, blur: float = 0.7) -> None:
    spec, _ = pen_scene()
    hand = ScriptedPenHand(spec.compile())
    sensor = ArucoSensor(ArucoSensor.Config(width=width, height=height, noise=noise,
                                            blur=blur, rate=30.0))
    sensor.open(hand, np.random.default_rng(0))
    render, err = [], []
    for k in range(frames):
        hand.advance(k / 30)
        t0 = time.perf_counter()
        t, img = sensor.source.grab()
        render.append(time.perf_counter() - t0)
        m = sensor.process(t, img, hand.true_tip())
        if m.valid:
            err.append(np.linalg.norm(m.x - m.truth) * 1e3)
    st = sensor.stats()
    sensor.close()
    p = np.array(sensor.times[5:]) * 1e3
    r = np.array(render[5:]) * 1e3
    e = np.array(err)
    print(f"{width}x{height}: perception median {np.median(p):5.2f} ms  p95 "
          f"{np.percentile(p, 95):5.2f} ms  max {p.max():5.2f} ms | render+noise median "
          f"{np.median(r):5.1f} ms | tip error mean {e.mean():.3f} p95 "
          f"{np.percentile(e, 95):.3f} max {e.max():.3f} mm over {len(e)} frames "
          f"(rejected {st['rejected']})")


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 90
    cv2.setNumThreads(1)
    print(f"aruco perception, {n} frames of a moving pen, noise 3 grey levels + 0.7 px blur, "
          f"1 OpenCV thread")
    for w, h in ((1280, 720), (640, 480)):
        bench(w, h, n)
