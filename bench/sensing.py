"""Accuracy under sensing conditions: hands x conditions x seeds (prints, asserts nothing).

    python bench/sensing.py --hands shadow,wuji,orca-sim --seeds 200-219 --out sensing.jsonl
    python bench/sensing.py --conditions A,B --seeds 0-4

Every run is an ordinary ``jacctl.run`` with the shipped configuration and only the sensor's
``--set``; each finished run appends one JSON line (hand, condition, seed, status, metrics,
the loop's measured timing) to ``--out``, and a table is printed at the end.
"""

from __future__ import annotations

import argparse
import json
import tempfile

import numpy as np

import jacctl
from jacctl import parse_set
from seeds import seed_list

#: name -> (description, sensor settings). Rates in Hz, latency and jitter in s, noise in m.
CONDITIONS = {
    "ideal": ("50 Hz, no latency, 20 um (default)", {}),
    "A": ("15 Hz, 67 ms (1 frame), 50 um", dict(rate=15, latency=0.067, noise=5e-5)),
    "B": ("15 Hz, 133 ms (2 frames), 100 um", dict(rate=15, latency=0.133, noise=1e-4)),
    "paper": ("15 Hz loop, 30 Hz camera, 33 ms, 50 um",
              dict(rate=15, camera_rate=30, latency=0.033, noise=5e-5)),
    "jitter": ("15 Hz, 67 ms + 0-30 ms jitter, 50 um",
               dict(rate=15, latency=0.067, jitter=0.03, noise=5e-5)),
    "30hz": ("30 Hz, 33 ms (1 frame), 50 um", dict(rate=30, latency=0.033, noise=5e-5)),
    "15hz": ("15 Hz, 67 ms (1 frame), 20 um (README)", dict(rate=15, latency=0.067)),
    "slow": ("10 Hz, 200 ms (2 frames), 50 um", dict(rate=10, latency=0.2, noise=5e-5)),
    "drops": ("15 Hz, 67 ms, 50 um, 5 % frames lost",
              dict(rate=15, latency=0.067, noise=5e-5, dropouts=0.05)),
    "outliers": ("15 Hz, 67 ms, 50 um, 1 % frames 5 mm off",
                 dict(rate=15, latency=0.067, noise=5e-5, outliers=0.01, outlier_size=0.005)),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hands", default="shadow,wuji,orca-sim")
    ap.add_argument("--conditions", default=",".join(CONDITIONS))
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--task", default="circle")
    ap.add_argument("--out", default=None, help="append one JSON line per run here")
    ap.add_argument("--set", dest="sets", action="append", default=[],
                    help="kind.field=value for every run (e.g. hand.fingers_only=false)")
    a = ap.parse_args()
    results: dict[tuple[str, str], list[dict]] = {}
    for hand in a.hands.split(","):
        for cond in a.conditions.split(","):
            for seed in seed_list(a.seeds):
                with tempfile.TemporaryDirectory() as d:
                    sets = parse_set(a.sets)
                    sets.setdefault("sensor", {}).update(CONDITIONS[cond][1])
                    r = jacctl.run(hand=hand, task=a.task, seed=seed, figures=False,
                                   set=sets, out=f"{d}/run")
                s = r.summary
                rec = {"hand": hand, "condition": cond, "seed": seed, "status": s["status"],
                       "reason": s["reason"], "metrics": s["metrics"],
                       "timing": {k: v for k, v in s["sensor_stats"].items()
                                  if "_s" in k or k == "frames_rejected"},
                       "wall_s": s["wall_s"]}
                results.setdefault((hand, cond), []).append(rec)
                print(json.dumps(rec), flush=True)
                if a.out:
                    with open(a.out, "a") as f:
                        f.write(json.dumps(rec) + "\n")
    print(f"\n{'hand':<9} {'condition':<40} {'completed':>9} {'mean_xy':>15} {'p95_xy':>7}")
    for (hand, cond), recs in results.items():
        done = [r["metrics"] for r in recs if r["status"] == "completed"]
        mean = np.array([m["mean_xy_mm"] for m in done])
        p95 = np.array([m["p95_xy_mm"] for m in done])
        stats = (f"{mean.mean():.3f} (<= {mean.max():.3f})" if done else "-")
        print(f"{hand:<9} {CONDITIONS[cond][0]:<40} {len(done):>4}/{len(recs):<4} {stats:>15} "
              f"{p95.max() if done else float('nan'):>7.3f}")


if __name__ == "__main__":
    main()
