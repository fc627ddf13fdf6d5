"""Peak memory of long simulated runs (prints numbers, asserts nothing).

    python bench/bench_memory.py                    # letters, 1800 s and 7200 s of tracking
    python bench/bench_memory.py 1800 3600 7200 14400

Each duration is one ``jacctl run --task letters`` in its own process (Shadow, ground
truth at 50 Hz, seed 0, figures on), the alphabet repeated until it covers the
duration; the peak resident set size of that process comes from ``os.wait4``. A run
that keeps every step grows with the duration; one that streams stays flat.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ALPHABET_S = 533.0  # the alphabet at 5 mm and 1 mm/s (docs/tasks.md)


def peak_rss(duration: float, folder: Path) -> tuple[float, float, dict]:
    out = folder / f"L{int(duration)}"
    repeat = math.ceil(duration / ALPHABET_S) + 1
    cmd = [sys.executable, "-m", "jacctl.cli", "run", "--task", "letters", "--set",
           f"task.repeat={repeat}", "--duration", str(duration), "--out", str(out), "--quiet"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "OMP_NUM_THREADS": "1"})
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    summary = json.loads((out / "summary.json").read_text()) if status == 0 else {}
    return usage.ru_maxrss / 1024, wall, summary  # ru_maxrss is in KiB on Linux


def main(argv: list[str]) -> None:
    durations = [float(a) for a in argv] or [1800.0, 7200.0]
    with tempfile.TemporaryDirectory() as tmp:
        for d in durations:
            mb, wall, s = peak_rss(d, Path(tmp))
            print(f"letters {d:7.0f} s tracking: peak RSS {mb:6.0f} MiB, {wall:6.0f} s wall, "
                  f"{s.get('steps', '?')} steps, status {s.get('status', 'failed')}",
                  flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
