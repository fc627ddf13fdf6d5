"""Faults on the virtual ORCA (``jacctl serve --fault ...``) under ``jacctl run --hand orca``.

For each fault: start ``jacctl serve`` with it, wait for its ``connect:`` line, run
``jacctl run --hand orca --task circle --duration D <connect>``, and record the run's exit
status, its summary (status, reason), whether steps.csv is whole (every row has every
column), the lines it printed that are not orca-core/SDK log lines, and whether any of
them is a traceback. One JSON line per fault is appended to ``--out`` as it goes.

    python bench/serve_faults.py --out /tmp/faults.jsonl [--faults none,silent:5@25,...]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

DEFAULT = ["none", "silent:5@25", "corrupt:0.05@20", "truncate:0.05@20", "unplug@25",
           "freeze@25", "fps:5@25", "kill@25"]
LOG_PREFIXES = ("ERROR:root", "WARNING:root", "INFO:root", "[mjpeg", "ERROR:jacctl.orca",
                "WARNING:jacctl")


def start_serve(fault: str, log: Path):
    cmd = [sys.executable, "-m", "jacctl.cli", "serve", "--status-every", "5"]
    if fault != "none":
        cmd += ["--fault", fault]
    out = open(log, "w")
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=out, text=True)
    t0 = time.monotonic()
    line = p.stdout.readline()
    if not line.startswith("connect: "):
        raise RuntimeError(f"serve printed {line!r}")
    return p, line.removeprefix("connect: ").split(), time.monotonic() - t0


def whole(steps: Path) -> bool:
    if not steps.exists():
        return False
    with open(steps) as f:
        rows = list(csv.reader(f))
    return len(rows) > 1 and all(len(r) == len(rows[0]) for r in rows)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--faults", default=",".join(DEFAULT))
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--runs", default="/tmp/serve_faults")
    a = ap.parse_args()
    for fault in a.faults.split(","):
        run = Path(a.runs) / fault.replace(":", "_").replace("@", "_at_")
        run.mkdir(parents=True, exist_ok=True)
        serve, opts, t_up = start_serve(fault, run / "serve.log")
        t0 = time.monotonic()
        res = subprocess.run([sys.executable, "-m", "jacctl.cli", "run", "--hand", "orca",
                              "--task", "circle", "--duration", str(a.duration), *opts,
                              "--out", str(run / "run"), "--overwrite", "--quiet"],
                             capture_output=True, text=True, timeout=400)
        wall = time.monotonic() - t0
        if serve.poll() is None:
            serve.terminate()
            serve.wait(30)
        lines = [ln for ln in (res.stdout + res.stderr).splitlines()
                 if ln.strip() and not ln.startswith(LOG_PREFIXES)]
        s = {}
        if (run / "run" / "summary.json").exists():
            s = json.loads((run / "run" / "summary.json").read_text())
        rec = dict(fault=fault, exit=res.returncode, status=s.get("status"),
                   reason=s.get("reason"), steps_whole=whole(run / "run" / "steps.csv"),
                   traceback=any("Traceback" in ln for ln in lines),
                   error_lines=[ln for ln in lines if ln.startswith("error")],
                   tracking_s=s.get("tracking_s"), mean_xy_mm=s.get("metrics", {}).get(
                       "mean_xy_mm"), orca=s.get("orca"), serve_up_s=round(t_up, 1),
                   wall_s=round(wall, 1),
                   serve_last=(run / "serve.log").read_text().strip().splitlines()[-1:])
        with open(a.out, "a") as f:
            f.write(json.dumps(rec) + "\n")
        print(json.dumps({k: rec[k] for k in ("fault", "exit", "status", "reason",
                                               "steps_whole", "traceback")}), flush=True)


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    main()
