"""``jacctl report``: statistics and figures of run folders.

One run (a folder with ``steps.csv`` and ``summary.json``), over the tracking phase,
with e = x* - x in the plane (the true tip in simulation, else the measured one, as for
the metrics):

* ``windows``: the tracking time cut into ``n`` (6) equal windows; per window the mean
  and p95 of |e_xy| (the paper's sustained-operation numbers);
* ``trend``: a Theil-Sen (scipy.stats.theilslopes) line through |e_xy| averaged over
  bins of max(1 s, T/2000) (the estimator is O(n^2), so not through every step), slope
  in mm/min with its 95 % interval and the rise over the run; ``upward`` is true when
  the whole interval is above zero *and* the rise is more than 25 % of the mean error
  (the interval assumes independent bins; a real error is autocorrelated, so the
  interval alone would call small drifts trends);
  ``window_trend`` the same estimator through the window means;
* ``conditioning``: sigma1/sigma2 of the in-plane rows (x, y) of the logged J at every
  tracking step (the paper: ~2 on average, below ~3.5), and for xyz hands also
  sigma1/sigma3 of the whole J;
* the per-letter repertoire (``letters.png``, the figure of :mod:`jacctl.plots`) and
  table for letters runs, and the ``disturbance`` block of a run with a push.

Several runs, or an ``ablate`` folder: the ablation table (:mod:`jacctl_eval.table`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from jacctl import JacctlError, load_run

N_WINDOWS = 6
UPWARD_FRACTION = 0.25  # a trend is 'upward' only if it adds this much of the mean


# ----------------------------------------------------------------------------- reading

COLUMNS = ("t", "phase", "x_ref_*", "x_x", "x_y", "x_z", "x_true_*", "J_*")


def read_steps(path: str | Path, columns=COLUMNS) -> dict[str, np.ndarray]:
    """The tracking rows of a run folder's ``steps.csv`` (``jacctl.load_run``; names, or
    ``"J_*"`` for a prefix); a torn last line is skipped."""
    path = Path(path)
    if path.is_file():
        path = path.parent
    if not (path / "steps.csv").is_file():
        raise JacctlError(f"{path / 'steps.csv'} does not exist: not a run folder")
    return load_run(path, columns, phase=2).steps


def jacobians(steps: dict[str, np.ndarray]) -> tuple[str, tuple[str, ...], np.ndarray]:
    """(axes, joints, J of shape (T, m, n)) from the ``J_<axis>_<joint>`` columns."""
    cols = [c for c in steps if c.startswith("J_")]
    axes: list[str] = []
    joints: list[str] = []
    for c in cols:
        a, j = c[2:].split("_", 1)
        if a not in axes:
            axes.append(a)
        if j not in joints:
            joints.append(j)
    T = len(steps.get("t", ()))
    J = np.zeros((T, len(axes), len(joints)))
    for c in cols:
        a, j = c[2:].split("_", 1)
        J[:, axes.index(a), joints.index(j)] = steps[c]
    return "".join(axes), tuple(joints), J


# ----------------------------------------------------------------------------- analysis

def windows(t: np.ndarray, e: np.ndarray, n: int = N_WINDOWS, t_end: float | None = None):
    """``n`` equal time windows over [0, t_end] with the mean and p95 of ``e`` in each."""
    t, e = np.asarray(t, float), np.asarray(e, float)
    if len(t) == 0:
        return []
    t_end = float(t[-1]) if t_end is None else float(t_end)
    edges = np.linspace(0.0, t_end, n + 1)
    out = []
    for i in range(n):
        m = (t >= edges[i]) & ((t < edges[i + 1]) if i < n - 1 else (t <= edges[i + 1]))
        w = e[m]
        out.append({"window": i + 1, "t0_s": float(edges[i]), "t1_s": float(edges[i + 1]),
                    "steps": int(m.sum()),
                    "mean_mm": float(w.mean()) if len(w) else None,
                    "p95_mm": float(np.percentile(w, 95)) if len(w) else None})
    return out


def bin_means(t: np.ndarray, e: np.ndarray, width: float):
    """Means of ``e`` over consecutive time bins of ``width`` (empty bins dropped)."""
    t, e = np.asarray(t, float), np.asarray(e, float)
    k = np.floor((t - t[0]) / width).astype(int)
    n = np.bincount(k)
    s = np.bincount(k, weights=e)
    tc = np.bincount(k, weights=t)
    ok = n > 0
    return tc[ok] / n[ok], s[ok] / n[ok]


def theil_sen(x: np.ndarray, y: np.ndarray) -> dict[str, float] | None:
    from scipy.stats import theilslopes

    if len(x) < 3:
        return None
    r = theilslopes(y, x, alpha=0.95)
    return {"slope": float(r[0]), "intercept": float(r[1]), "low": float(r[2]),
            "high": float(r[3])}


def trend(t: np.ndarray, e: np.ndarray, most_bins: int = 2000) -> dict[str, Any] | None:
    """Theil-Sen trend of ``e`` (mm) over ``t`` (s), see the module docstring."""
    t, e = np.asarray(t, float), np.asarray(e, float)
    if len(t) < 3 or t[-1] - t[0] <= 0:
        return None
    span = float(t[-1] - t[0])
    width = max(1.0, span / most_bins)
    if span / width < 3:
        width = span / 10
    tb, eb = bin_means(t, e, width)
    fit = theil_sen(tb / 60.0, eb)
    if fit is None:
        return None
    rise = fit["slope"] * span / 60.0
    mean = float(e.mean())
    return {"slope_mm_per_min": fit["slope"], "slope_low": fit["low"],
            "slope_high": fit["high"], "intercept_mm": fit["intercept"],
            "rise_mm": rise, "bin_s": width, "bins": len(tb),
            "upward": bool(fit["low"] > 0 and rise > UPWARD_FRACTION * mean)}


def conditioning(J: np.ndarray) -> dict[str, Any]:
    """sigma1/sigma2 of the in-plane rows of each J (T, m, n); sigma1/sigma_m as well."""
    J = np.asarray(J, float)
    if J.ndim != 3 or len(J) == 0 or J.shape[1] < 2:
        return {"steps": 0}
    s_xy = np.linalg.svd(J[:, :2, :], compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(s_xy[:, 1] > 0, s_xy[:, 0] / s_xy[:, 1], np.inf)
    fin = np.isfinite(ratio)
    out: dict[str, Any] = {"steps": len(J), "singular_steps": int((~fin).sum()),
                           "ratio": ratio, "sigma_xy": s_xy}
    r = ratio[fin]
    out["xy"] = _stats(r)
    if J.shape[1] > 2:
        s = np.linalg.svd(J, compute_uv=False)
        with np.errstate(divide="ignore", invalid="ignore"):
            rf = np.where(s[:, -1] > 0, s[:, 0] / s[:, -1], np.inf)
        out["sigma"] = s
        out["full"] = _stats(rf[np.isfinite(rf)])
    return out


def _stats(v: np.ndarray) -> dict[str, float | None]:
    if len(v) == 0:
        return {"mean": None, "median": None, "p95": None, "max": None, "first": None,
                "last": None}
    return {"mean": float(v.mean()), "median": float(np.median(v)),
            "p95": float(np.percentile(v, 95)), "max": float(v.max()),
            "first": float(v[0]), "last": float(v[-1])}


def tracking(steps: dict[str, np.ndarray]) -> dict[str, Any]:
    """Tracking rows: tracking time, reference, achieved tip, |e_xy| (mm), J."""
    from jacctl.plots import tracking

    tr = tracking(steps)
    m = steps["phase"] == 2 if len(steps.get("t", ())) else np.zeros(0, bool)
    tr["tau0"] = float(steps["t"][m][0]) if m.any() else 0.0
    tr["e"] = 1e3 * (tr["ref"] - tr["x"])[:, :2]
    tr["en"] = np.linalg.norm(tr["e"], axis=1)
    axes, joints, J = jacobians(steps)
    tr["axes"], tr["joints"], tr["J"] = axes, joints, J[m]
    return tr


def analyse_run(run_dir: str | Path, n_windows: int = N_WINDOWS) -> dict[str, Any]:
    """Everything ``report`` says about one run folder (arrays kept for the figures)."""
    run_dir = Path(run_dir)
    summary = _summary(run_dir)
    tr = tracking(read_steps(run_dir))
    t, en = tr["t"], tr["en"]
    res: dict[str, Any] = {
        "run": str(run_dir), "summary": summary, "tr": tr,
        "tracking_s": float(t[-1]) if len(t) else 0.0, "steps": len(t),
        "metrics_source": tr["source"],
        "windows": windows(t, en, n_windows),
        "trend": trend(t, en),
        "conditioning": conditioning(tr["J"]),
    }
    wm = [w["mean_mm"] for w in res["windows"] if w["mean_mm"] is not None]
    wc = [0.5 * (w["t0_s"] + w["t1_s"]) / 60 for w in res["windows"] if w["mean_mm"] is not None]
    res["window_trend"] = theil_sen(np.array(wc), np.array(wm)) if len(wm) >= 3 else None
    if summary.get("disturbance"):
        d = dict(summary["disturbance"])
        if d.get("t_event_s") is not None:
            d["t_event_tracking_s"] = d["t_event_s"] - tr["tau0"]
        res["disturbance"] = d
    return res


def _summary(run_dir: Path) -> dict:
    if not (run_dir / "summary.json").is_file():
        raise JacctlError(f"{run_dir} has no summary.json: not a finished run folder")
    return load_run(run_dir, steps=False).summary


# ----------------------------------------------------------------------------- figures

def error_figure(res: dict, out: Path) -> Path:
    """Signed in-plane error with its +-RMS envelope and the Theil-Sen trend of |e|;
    below, the per-window mean and p95."""
    from jacctl.plots import empty, figure, sliding_rms, thin, title

    tr, summary = res["tr"], res["summary"]
    t, e, en = tr["t"], tr["e"], tr["en"]
    fig = figure(8.4, 5.6)
    ax1 = fig.add_subplot(2, 1, 1)
    ax2 = fig.add_subplot(2, 1, 2, sharex=ax1)
    if len(t) >= 2:
        w = float(np.clip(t[-1] / 10, 2.0, 30.0))
        rms = sliding_rms(t, en, w)
        k = thin(len(t))
        ax1.fill_between(t[k], -rms[k], rms[k], color="tab:blue", alpha=0.18, lw=0,
                         label=f"+-RMS ({w:.0f} s window)")
        ax1.plot(t[k], e[k, 0], lw=0.5, alpha=0.6, color="tab:red", label="e_x")
        ax1.plot(t[k], e[k, 1], lw=0.5, alpha=0.6, color="tab:green", label="e_y")
        tdr = res.get("trend")
        if tdr:
            tt = np.array([t[0], t[-1]])
            ax1.plot(tt, tdr["intercept_mm"] + tdr["slope_mm_per_min"] * tt / 60, "k--", lw=1.2,
                     label=f"Theil-Sen |e| {tdr['slope_mm_per_min']:+.2g} mm/min")
        ax1.axhline(0, color="0.5", lw=0.5)
        d = res.get("disturbance")
        if d and d.get("t_event_tracking_s") is not None:
            ax1.axvline(d["t_event_tracking_s"], color="tab:purple", lw=1, ls=":",
                        label="push")
        ax1.legend(loc="upper right", fontsize=7, frameon=False, ncol=3)
        ws = [x for x in res["windows"] if x["mean_mm"] is not None]
        c = [0.5 * (x["t0_s"] + x["t1_s"]) for x in ws]
        wd = [x["t1_s"] - x["t0_s"] for x in ws]
        ax2.bar(c, [x["p95_mm"] for x in ws], width=wd, color="0.85", edgecolor="0.5",
                label="window p95")
        ax2.bar(c, [x["mean_mm"] for x in ws], width=[0.5 * v for v in wd], color="tab:blue",
                label="window mean")
        for x in ws:
            ax2.text(0.5 * (x["t0_s"] + x["t1_s"]), x["p95_mm"], f"{x['mean_mm']:.2f}/"
                     f"{x['p95_mm']:.2f}", ha="center", va="bottom", fontsize=7)
        ax2.legend(loc="upper right", fontsize=7, frameon=False, ncol=2)
        ax2.set_ylim(0, 1.2 * max(x["p95_mm"] for x in ws))
    else:
        empty(ax1, "no tracking data")
    ax1.set_ylabel("in-plane error (mm)")
    ax2.set_ylabel("|e_xy| (mm)")
    ax2.set_xlabel("time in tracking (s)")
    ax1.set_title(title(summary), fontsize=9)
    fig.tight_layout()
    fig.savefig(out)
    return out


def conditioning_figure(res: dict, out: Path) -> Path:
    from jacctl.plots import empty, figure, thin

    tr, c = res["tr"], res["conditioning"]
    t = tr["t"]
    fig = figure(8.0, 4.6)
    ax1 = fig.add_subplot(2, 1, 1)
    ax2 = fig.add_subplot(2, 1, 2, sharex=ax1)
    if c.get("steps"):
        k = thin(len(t))
        s = c["sigma_xy"]
        ax1.plot(t[k], s[k, 0], lw=1, label="sigma1 (x, y rows)")
        ax1.plot(t[k], s[k, 1], lw=1, label="sigma2 (x, y rows)")
        ax1.set_ylabel("singular value (m/rad)")
        ax1.legend(loc="upper right", fontsize=7, frameon=False)
        r = c["ratio"]
        ax2.plot(t[k], r[k], lw=1, color="tab:purple", label="sigma1/sigma2")
        if c["xy"]["mean"] is not None:
            ax2.axhline(c["xy"]["mean"], color="tab:orange", ls="--", lw=1,
                        label=f"mean {c['xy']['mean']:.2f}")
        ax2.legend(loc="upper right", fontsize=7, frameon=False)
        ax2.set_ylim(bottom=1)
    else:
        empty(ax1, "no J logged in tracking")
    ax2.set_ylabel("in-plane condition")
    ax2.set_xlabel("time in tracking (s)")
    ax1.set_title("conditioning of the estimated in-plane Jacobian", fontsize=9)
    fig.tight_layout()
    fig.savefig(out)
    return out


# ----------------------------------------------------------------------------- writing

def _f(v, nd=3):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{nd}f}"


def run_json(res: dict) -> dict:
    c = res["conditioning"]
    s = res["summary"]
    return {
        "run": res["run"], "status": s.get("status"), "reason": s.get("reason"),
        "hand": s.get("hand"), "task": s.get("task"), "seed": s.get("seed"),
        "tracking_s": res["tracking_s"], "steps": res["steps"],
        "metrics_source": res["metrics_source"], "metrics": s.get("metrics"),
        "windows": res["windows"], "trend": res["trend"], "window_trend": res["window_trend"],
        "conditioning": {k: c[k] for k in ("steps", "singular_steps", "xy", "full") if k in c},
        "letters": s.get("letters"), "disturbance": res.get("disturbance"),
        "in_hand_share": s.get("in_hand_share"), "motion_share": s.get("motion_share"),
    }


def moved_line(s: dict) -> list[str]:
    """What moved the pen (summary's ``in_hand_share`` / ``motion_share``, docs/hands.md)."""
    share, groups = s.get("in_hand_share"), s.get("motion_share") or {}
    if share is None and not groups:
        return []
    parts = ", ".join(f"{g} {100 * v:.0f} %" for g, v in groups.items())
    return ["", f"What moved the pen: in-hand share {_f(share, 3)} of the in-plane path "
                f"variance (1 = fingers only, relative to the palm)"
                + (f"; commanded motion by joint group: {parts}." if parts else ".")]


def run_markdown(res: dict) -> str:
    s, m = res["summary"], res["summary"].get("metrics") or {}
    L = [f"# Run report: {res['run']}", "",
         f"hand `{s.get('hand')}`, task `{s.get('task')}`, seed {s.get('seed')}: "
         f"**{s.get('status')}**" + (f" ({s['reason']})" if s.get("reason") else ""), "",
         f"Tracking {res['tracking_s']:.1f} s, {res['steps']} steps; against the "
         f"{res['metrics_source']}: mean {_f(m.get('mean_xy_mm'))} mm, p95 "
         f"{_f(m.get('p95_xy_mm'))} mm, RMSE xyz {_f(m.get('rmse_xyz_mm'))} mm.",
         *moved_line(s), "",
         f"## {len(res['windows'])} equal windows (in-plane |e|, mm)", "",
         "| window | time (s) | steps | mean | p95 |", "|---|---|---|---|---|"]
    for w in res["windows"]:
        L.append(f"| {w['window']} | {w['t0_s']:.0f}-{w['t1_s']:.0f} | {w['steps']} | "
                 f"{_f(w['mean_mm'])} | {_f(w['p95_mm'])} |")
    wm = [w["mean_mm"] for w in res["windows"] if w["mean_mm"] is not None]
    wp = [w["p95_mm"] for w in res["windows"] if w["p95_mm"] is not None]
    if wm:
        L += ["", f"Window means {min(wm):.3f}-{max(wm):.3f} mm, p95 {min(wp):.3f}-"
                  f"{max(wp):.3f} mm (paper, 31 min alphabet on ORCA: 0.59-0.69 and 1.2-1.6)."]
    tdr = res["trend"]
    if tdr:
        L += ["", f"Theil-Sen trend of |e| ({tdr['bins']} bins of {tdr['bin_s']:.1f} s): "
                  f"{tdr['slope_mm_per_min']:+.3g} mm/min (95 % {tdr['slope_low']:+.3g} .. "
                  f"{tdr['slope_high']:+.3g}), {tdr['rise_mm']:+.3g} mm over the run: "
                  + ("**upward trend**" if tdr["upward"] else "no upward trend") + "."]
    c = res["conditioning"]
    if c.get("steps") and c["xy"]["mean"] is not None:
        x = c["xy"]
        L += ["", "## Conditioning of the estimated J", "",
              f"sigma1/sigma2 of the in-plane rows over tracking: mean {x['mean']:.2f}, "
              f"median {x['median']:.2f}, p95 {x['p95']:.2f}, max {x['max']:.2f} (first "
              f"{x['first']:.2f}, last {x['last']:.2f}; paper: ~2 on average, below ~3.5)."]
        if c.get("full") and c["full"]["mean"] is not None:
            f = c["full"]
            L.append(f"Whole J (x, y, z rows) sigma1/sigma3: mean {f['mean']:.1f}, median "
                     f"{f['median']:.1f}, max {f['max']:.1f}.")
    d = res.get("disturbance")
    if d:
        L += ["", "## Disturbance", "",
              f"Push at t = {d.get('t_event_s')} s (tracking t = "
              f"{_f(d.get('t_event_tracking_s'), 2)} s): peak {_f(d.get('peak_mm'))} mm at "
              f"{_f(d.get('peak_at_s'), 2)} s; back under 1 mm (held 2 s) after "
              f"{_f(d.get('recover_s'), 2)} s; recovered: **{d.get('recovered')}** "
              "(no re-excitation: the loop has none)."]
    if s.get("letters"):
        L += ["", "## Letters", "", "| letter | mean (mm) | p95 (mm) | status |",
              "|---|---|---|---|"]
        for e in s["letters"]:
            L.append(f"| {e['letter']} | {_f(e.get('mean_xy_mm'))} | {_f(e.get('p95_xy_mm'))} "
                     f"| {e.get('status')} |")
    L += ["", "Figures: `error_trend.png`, `conditioning.png`"
          + (", `letters.png`" if s.get("letters") else "") + "."]
    return "\n".join(L) + "\n"


def report_run(run_dir: str | Path, out: str | Path, n_windows: int = N_WINDOWS) -> dict:
    from jacctl.plots import letters_figure

    res = analyse_run(run_dir, n_windows)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [error_figure(res, out / "error_trend.png"),
             conditioning_figure(res, out / "conditioning.png")]
    if res["summary"].get("letters"):
        files.append(letters_figure(res["tr"], res["summary"], out / "letters.png"))
    data = run_json(res)
    (out / "report.json").write_text(json.dumps(data, indent=2) + "\n")
    (out / "report.md").write_text(run_markdown(res))
    data["files"] = [str(f) for f in files] + [str(out / "report.json"), str(out / "report.md")]
    return data


# ----------------------------------------------------------------------------- many runs

def _config(run_dir: Path) -> dict:
    return load_run(run_dir, steps=False).config


def _flat(cfg: dict) -> dict[str, Any]:
    return {f"{k}.{f}": v for k, t in cfg.items() for f, v in t.items()}


def group_runs(run_dirs: list[Path]) -> tuple[list[dict], list[tuple[str, str]]]:
    """Records grouped by configuration without the seed; each group's label is what
    differs from the first group (``reference`` when nothing does)."""
    flats = [{k: v for k, v in _flat(_config(d)).items() if k != "run.seed"} for d in run_dirs]
    keys = []
    for f in flats:
        key = json.dumps(f, sort_keys=True, default=str)
        if key not in keys:
            keys.append(key)
    ref = json.loads(keys[0]) if keys else {}
    labels = []
    for key in keys:
        f = json.loads(key)
        diff = [f"{k}={f.get(k)}" for k in sorted(set(f) | set(ref)) if f.get(k) != ref.get(k)]
        labels.append(", ".join(diff) or "reference")
    names = [f"g{i + 1}" if i else "full" for i in range(len(keys))]
    records = []
    for d, f in zip(run_dirs, flats):
        i = keys.index(json.dumps(f, sort_keys=True, default=str))
        s = _summary(d)
        records.append({"condition": names[i], "seed": s.get("seed"), "path": str(d),
                        "summary": s})
    return records, list(zip(names, labels))


def ablate_records(folder: Path) -> tuple[dict, list[dict]]:
    """The manifest of an ``ablate`` folder and its run records, read back from disk."""
    meta = json.loads((folder / "ablate.json").read_text())
    records = []
    for job in meta["jobs"]:
        path = folder / job["dir"]
        rec = {"condition": job["condition"], "seed": job["seed"], "path": str(path),
               "also": job.get("also", [])}
        if (path / "summary.json").is_file():
            rec["summary"] = load_run(path, steps=False).summary
        else:
            rec["error"] = "no summary.json (the run did not finish)"
        records.append(rec)
    return meta, records


def find_runs(folder: Path) -> list[Path]:
    return sorted(p.parent for p in folder.rglob("summary.json"))
