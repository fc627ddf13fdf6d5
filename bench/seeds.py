"""Accuracy over seeds: one line per seed and the worst case (prints, asserts nothing).

    python bench/seeds.py --hand shadow --task circle --seeds 0-9
    python bench/seeds.py --hand shadow --estimator kalman --seeds 0-4 --set hand.axes=xy
"""

from __future__ import annotations

import argparse
import tempfile

import jacctl
from jacctl import parse_set


def seed_list(spec: str) -> list[int]:
    out = []
    for part in spec.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hand", default="shadow")
    ap.add_argument("--task", default="circle")
    ap.add_argument("--estimator", default=None)
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--set", dest="sets", action="append", default=[])
    a = ap.parse_args()
    rows = []
    print(f"{'seed':>4} {'status':<10} {'rmse_xyz':>9} {'mean_xy':>8} {'p95_xy':>7} "
          f"{'max_xy':>7} {'wall_s':>6}")
    for seed in seed_list(a.seeds):
        with tempfile.TemporaryDirectory() as d:
            r = jacctl.run(hand=a.hand, task=a.task, estimator=a.estimator, seed=seed,
                           set=parse_set(a.sets), out=f"{d}/run", figures=False)
        s, m = r.summary, r.summary["metrics"]
        rows.append(s)
        f = lambda k: f"{m[k]:.3f}" if m[k] is not None else "-"  # noqa: E731
        print(f"{seed:>4} {s['status']:<10} {f('rmse_xyz_mm'):>9} {f('mean_xy_mm'):>8} "
              f"{f('p95_xy_mm'):>7} {f('max_xy_mm'):>7} {s['wall_s']:>6.1f}", flush=True)
    done = [s for s in rows if s["status"] == "completed"]
    print(f"{len(done)}/{len(rows)} completed", end="")
    if done:
        worst = lambda k: max(s["metrics"][k] for s in done)  # noqa: E731
        print(f"; worst rmse_xyz_mm {worst('rmse_xyz_mm'):.3f}, "
              f"worst mean_xy_mm {worst('mean_xy_mm'):.3f}")
    else:
        print()


if __name__ == "__main__":
    main()
