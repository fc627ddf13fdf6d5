"""How old the virtual webcam's frames really are, against what the run stamps them with.

Starts ``jacctl serve --frame-log`` (each frame's index painted into its bottom-left edge;
the server's frames.csv has its capture time on the monotonic clock, which both processes
share), then runs ``jacctl run --hand orca <connect> ...`` in this process with the webcam
source's ``grab`` wrapped to read the index back from each frame it returns. Per frame the
run used: the true age when the loop got it (return - capture), the age the loop believes
(return - the source's stamp) and the stamp's error (stamp - capture); and the run's error
against the true tip at each frame's capture (``true_mean_xy_mm``), beside the camera's.

    python bench/serve_ages.py --out /tmp/ages [--serve "--fps 8"] -- --task circle --duration 20
"""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--serve", default="", help="options for jacctl serve")
    ap.add_argument("run", nargs="*", help="options for jacctl run (after --)")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    folder = out / "serve"
    serve = subprocess.Popen(
        [sys.executable, "-m", "jacctl.cli", "serve", "--frame-log", "--folder", str(folder),
         *shlex.split(a.serve)], stdout=subprocess.PIPE, stderr=open(out / "serve.log", "w"),
        text=True)
    line = serve.stdout.readline()
    if not line.startswith("connect: "):
        sys.exit(f"serve printed {line!r}")
    opts = line.removeprefix("connect: ").split()

    from jacctl_plugins.aruco import webcam as camera
    from jacctl_serve.webcam import read_index

    got: list[tuple[int, float, float]] = []  # (index, stamp, returned)
    grab = camera.WebcamSource.grab

    def wrapped(self, region=None):
        t, img = grab(self, region)
        got.append((read_index(img), t, time.monotonic()))
        return t, img

    camera.WebcamSource.grab = wrapped
    from importlib.metadata import entry_points

    jacctl = entry_points(group="console_scripts")["jacctl"].load()  # the installed command

    try:
        jacctl(["run", "--hand", "orca", *opts, "--out", str(out / "run"), "--overwrite",
                "--quiet", *a.run])
    except SystemExit:
        pass
    finally:
        serve.terminate()
        serve.wait(60)
    with open(folder / "frames.csv") as f:
        frames = {int(r["index"]): r for r in csv.DictReader(f)}
    rows = [(k, t, r, float(frames[k]["t_capture"])) for k, t, r in got if k in frames]
    true = np.array([r - c for _, _, r, c in rows]) * 1e3
    told = np.array([r - t for _, t, r, _ in rows]) * 1e3
    err = np.array([t - c for _, t, _, c in rows]) * 1e3
    made = len(frames)
    late = sum(int(r["late"]) for r in frames.values())
    used = [k for k, *_ in rows]
    def pct(x):
        return {p: round(float(np.percentile(x, p)), 1) for p in (5, 50, 95, 100)}

    res = dict(frames_made=made, dropped_late=late, frames_returned=len(got),
               matched=len(rows), skipped=int(np.sum(np.clip(np.diff(used) - 1, 0, None)))
               if len(used) > 1 else 0,
               true_age_ms=pct(true), stamped_age_ms=pct(told), stamp_error_ms=pct(err),
               stamp_error_sd_ms=round(float(err.std()), 1))
    s = out / "run" / "summary.json"
    if s.exists():
        sm = json.loads(s.read_text())
        res.update(status=sm["status"], reason=sm.get("reason"),
                   mean_xy_mm=sm.get("metrics", {}).get("mean_xy_mm"),
                   loop=sm.get("sensor_stats", {}).get("loop_period_s"),
                   age=sm.get("sensor_stats", {}).get("age_median_s"))
    res.update(truth(folder / "frames.csv", rows, out / "run" / "steps.csv"))
    with open(out / "ages.csv", "w") as f:
        f.write("index,t_capture,t_stamp,t_returned\n")
        for k, t, r, c in rows:
            f.write(f"{k},{c:.6f},{t:.6f},{r:.6f}\n")
    print(json.dumps(res))


def truth(frames_csv: Path, rows, steps_csv: Path) -> dict:
    """The run's error against the true tip: frames.csv's tip at the capture of the frame
    each step used (the loop's steps are the last frames returned, one each: the sensor's
    open takes the first), moved into the paper frame by the median camera-minus-truth
    offset over the excitation. ``camera_vs_truth_rms_mm`` (excitation) says whether that
    alignment held: about the camera's noise when it did."""
    if not steps_csv.exists():
        return {}
    with open(frames_csv) as f:
        tip = {int(r["index"]): [float(r[k]) for k in ("tip_x", "tip_y", "tip_z")]
               for r in csv.DictReader(f)}
    with open(steps_csv) as f:
        st = list(csv.DictReader(f))
    n = min(len(rows), len(st))
    if n == 0:
        return {}
    num = lambda r, k: float(r[k]) if r.get(k) not in (None, "", "nan") else np.nan  # noqa: E731
    true = np.array([tip[k] for k, *_ in rows[len(rows) - n:]])
    meas = np.array([[num(r, "x_x"), num(r, "x_y"), num(r, "x_z")] for r in st[:n]])
    ref = np.array([[num(r, "x_ref_x"), num(r, "x_ref_y")] for r in st[:n]])
    phase = np.array([num(r, "phase") for r in st[:n]])
    ex = np.isfinite(meas[:, 0]) & (phase <= 1)
    if not ex.any():
        return {}
    off = np.nanmedian(meas[ex] - true[ex], axis=0)
    rms = np.sqrt(np.nanmean((meas[ex] - true[ex] - off) ** 2, axis=0))
    out = {"camera_vs_truth_rms_mm": [round(float(v), 3) for v in 1e3 * rms]}
    tr = phase == 2
    if tr.any():
        err = np.linalg.norm(true[tr, :2] + off[:2] - ref[tr], axis=1)
        out["true_mean_xy_mm"] = round(float(1e3 * np.nanmean(err)), 4)
    return out


if __name__ == "__main__":
    main()
