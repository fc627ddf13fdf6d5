"""Time per frame of the ``aruco`` sensor on rendered frames: full frames vs crops.

    MUJOCO_GL=egl python bench/bench_perception.py [frames]

On the hand-free pen scene (jacctl_plugins.aruco.demo), webcam-like noise on
(3 grey levels, 0.7 px blur), 30 Hz, one OpenCV thread (one core): for
``render = full`` (every frame 1280x720) and ``render = crop`` (256x256 crops around
the pen marker once the paper frame is frozen, a full frame when the marker is not in
its crop) the milliseconds per frame of rendering + noise (what only simulation pays),
of detection (detect + refine + pose + filter, what a webcam frame costs the loop)
and their total, side by side, plus the tip error against the true tip. Prints numbers;
asserts nothing.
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


def bench(render: str, frames: int, width: int = 1280, height: int = 720) -> dict:
    spec, _ = pen_scene()
    hand = ScriptedPenHand(spec.compile())
    sensor = ArucoSensor(ArucoSensor.Config(width=width, height=height, noise=3.0, blur=0.7,
                                            rate=30.0, render=render))
    sensor.open(hand, np.random.default_rng(0))
    grab, spent = sensor.source.grab, []

    def timed(region=None):
        t0 = time.perf_counter()
        out = grab(region)
        spent.append(time.perf_counter() - t0)
        return out

    sensor.source.grab = timed
    err, total = [], []
    for _ in range(frames):
        n0 = len(spent)
        t0 = time.perf_counter()
        m = sensor.read()
        total.append(time.perf_counter() - t0)
        spent[n0:] = [sum(spent[n0:])]  # a crop and its full-frame fallback: one frame
        if m.valid:
            err.append(np.linalg.norm(m.x - m.truth) * 1e3)
    st = sensor.stats()
    sensor.close()
    k = 5  # skip the first frames (renderer warm-up)
    e = np.array(err)
    return dict(render=np.median(spent[k:]) * 1e3, detect=np.median(sensor.times[k:]) * 1e3,
                total=np.median(total[k:]) * 1e3, mean=e.mean(), p95=np.percentile(e, 95),
                crops=st["crops"], full=st["full_frames"])


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 90
    cv2.setNumThreads(1)
    print(f"aruco sensor, 1280x720 camera, {n} frames of a moving pen at 30 Hz, noise 3 grey "
          f"levels + 0.7 px blur, 1 OpenCV thread; median ms per frame")
    print(f"{'render':<6} {'render+noise':>12} {'detect':>7} {'total':>7} | tip error mean / "
          f"p95 mm | crop / full frames")
    rows = {r: bench(r, n) for r in ("full", "crop")}
    for r, b in rows.items():
        print(f"{r:<6} {b['render']:12.1f} {b['detect']:7.2f} {b['total']:7.1f} | "
              f"{b['mean']:.3f} / {b['p95']:.3f}            | {b['crops']} / {b['full']}")
    print(f"total full / crop: {rows['full']['total'] / rows['crop']['total']:.2f}x")
