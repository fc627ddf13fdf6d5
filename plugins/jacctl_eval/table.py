"""Outcome classification and the ablation table (paper Table III).

Per run, from its ``summary.json``:

* ``diverged``: the run did not complete (``status`` "diverged" or "aborted": the
  supervisor stopped it, the pen was lost, the sensor went stale), or it has no
  in-plane mean;
* ``degraded``: it completed, but its ``mean_xy_mm`` is above the degraded threshold;
* ``complete``: it completed at or below the threshold;
* ``error``: the worker raised (a bug or a broken setup, not a result); listed, never
  averaged.

The degraded threshold is ``--degraded-mm`` when given, else ``--degraded-factor``
(default 2) times the median ``mean_xy_mm`` of the completed runs of the reference
condition (``full``), else, without any such run, 1 mm (the paper's sub-millimetre bar).

Per condition, over its non-diverged runs (complete + degraded): ``mean_mm`` the mean of
the runs' ``mean_xy_mm``, ``std_mm`` their sample standard deviation (n - 1; none for
one run), ``p95_mm`` the mean of the runs' ``p95_xy_mm``, ``min_mm``/``max_mm`` of the
means; and the outcome counts.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

OUTCOMES = ("complete", "degraded", "diverged", "error")
DEFAULT_FACTOR = 2.0
FALLBACK_MM = 1.0


def _mean_xy(rec: dict) -> float | None:
    m = (rec.get("summary") or {}).get("metrics") or {}
    v = m.get("mean_xy_mm")
    return None if v is None or not math.isfinite(v) else float(v)


def _p95_xy(rec: dict) -> float | None:
    m = (rec.get("summary") or {}).get("metrics") or {}
    v = m.get("p95_xy_mm")
    return None if v is None or not math.isfinite(v) else float(v)


def degraded_threshold(records: list[dict], factor: float = DEFAULT_FACTOR,
                       absolute: float | None = None, reference: str = "full"):
    """(threshold in mm, the rule in words) for :func:`classify`."""
    if absolute is not None:
        return float(absolute), f"mean_xy_mm > {absolute:g} mm (absolute)"
    ref = [_mean_xy(r) for r in records if r.get("condition") == reference
           and not r.get("error") and (r.get("summary") or {}).get("status") == "completed"]
    ref = [v for v in ref if v is not None]
    if ref:
        med = float(np.median(ref))
        return factor * med, (f"mean_xy_mm > {factor:g} x the median of the completed "
                              f"{reference!r} runs ({med:.4g} mm, n={len(ref)})")
    return FALLBACK_MM, f"mean_xy_mm > {FALLBACK_MM:g} mm (no completed {reference!r} run)"


def classify(rec: dict, degraded_mm: float) -> str:
    """``complete`` / ``degraded`` / ``diverged`` / ``error`` for one run record."""
    if rec.get("error"):
        return "error"
    s = rec.get("summary") or {}
    mean = _mean_xy(rec)
    if s.get("status") != "completed" or mean is None:
        return "diverged"
    return "degraded" if mean > degraded_mm else "complete"


def outcome_text(counts: dict[str, int]) -> str:
    n = sum(counts[k] for k in ("complete", "degraded", "diverged"))
    if n and counts["complete"] == n and not counts["error"]:
        return f"{n}/{n} complete"
    parts = [f"{counts[k]} {k}" for k in OUTCOMES if counts[k]]
    return ", ".join(parts) if parts else "no runs"


def rows(records: list[dict], conditions: list[tuple[str, str]], degraded_mm: float):
    """One row per (name, label) condition: statistics over its non-diverged runs."""
    out = []
    for name, label in conditions:
        recs = [r for r in records if r.get("condition") == name]
        counts = {k: 0 for k in OUTCOMES}
        ok_means, ok_p95, ok_rmse = [], [], []
        for r in recs:
            o = classify(r, degraded_mm)
            counts[o] += 1
            if o in ("complete", "degraded"):
                ok_means.append(_mean_xy(r))
                p = _p95_xy(r)
                if p is not None:
                    ok_p95.append(p)
                v = ((r.get("summary") or {}).get("metrics") or {}).get("rmse_xyz_mm")
                if v is not None:
                    ok_rmse.append(float(v))
        n_ok = len(ok_means)
        out.append({
            "condition": name,
            "label": label,
            "n": len(recs),
            **counts,
            "mean_mm": float(np.mean(ok_means)) if n_ok else None,
            "std_mm": float(np.std(ok_means, ddof=1)) if n_ok > 1 else None,
            "p95_mm": float(np.mean(ok_p95)) if ok_p95 else None,
            "min_mm": float(np.min(ok_means)) if n_ok else None,
            "max_mm": float(np.max(ok_means)) if n_ok else None,
            "rmse_xyz_mm": float(np.mean(ok_rmse)) if ok_rmse else None,
            "outcome": outcome_text(counts),
            "seeds": sorted(r.get("seed") for r in recs),
        })
    return out


def _f(v, nd=3):
    return "-" if v is None else f"{v:.{nd}f}"


def markdown(table: dict) -> str:
    lines = ["| Condition | n | Mean ± std (mm) | p95 (mm) | Outcome |", "|---|---|---|---|---|"]
    for r in table["rows"]:
        ms = "-" if r["mean_mm"] is None else (
            _f(r["mean_mm"]) + ("" if r["std_mm"] is None else f" ± {_f(r['std_mm'])}"))
        lines.append(f"| {r['label']} (`{r['condition']}`) | {r['n']} | {ms} | "
                     f"{_f(r['p95_mm'])} | {r['outcome']} |")
    lines += ["", f"In-plane (x, y) error of the true tip over tracking. Mean, std (n - 1) and "
              f"p95 (mean of the runs' p95) over non-diverged runs only. Degraded: "
              f"{table['degraded_rule']}."]
    return "\n".join(lines) + "\n"


CSV_COLUMNS = ("condition", "label", "n", *OUTCOMES, "mean_mm", "std_mm", "p95_mm", "min_mm",
               "max_mm", "rmse_xyz_mm", "outcome")


def to_csv(table: dict) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in table["rows"]:
        w.writerow(["" if r[c] is None else r[c] for c in CSV_COLUMNS])
    return buf.getvalue()


def run_entries(records: list[dict], degraded_mm: float) -> list[dict[str, Any]]:
    out = []
    for r in records:
        s = r.get("summary") or {}
        m = s.get("metrics") or {}
        out.append({"condition": r.get("condition"), "seed": r.get("seed"),
                    "path": r.get("path"), "status": s.get("status"),
                    "outcome": classify(r, degraded_mm), "reason": s.get("reason") or
                    r.get("error") or "", "mean_xy_mm": m.get("mean_xy_mm"),
                    "p95_xy_mm": m.get("p95_xy_mm"), "rmse_xyz_mm": m.get("rmse_xyz_mm"),
                    "tracking_s": s.get("tracking_s"), "wall_s": s.get("wall_s")})
    return out


def build(records: list[dict], conditions: list[tuple[str, str]], factor=DEFAULT_FACTOR,
          absolute=None, reference="full", meta: dict | None = None) -> dict:
    thr, rule = degraded_threshold(records, factor, absolute, reference)
    return {**(meta or {}), "degraded_mm": thr, "degraded_rule": rule,
            "rows": rows(records, conditions, thr), "runs": run_entries(records, thr)}


def write(table: dict, out: str | Path, stem: str = "ablation") -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / f"{stem}.md", out / f"{stem}.csv", out / f"{stem}.json"]
    files[0].write_text(markdown(table))
    files[1].write_text(to_csv(table))
    files[2].write_text(json.dumps(table, indent=2) + "\n")
    return files
