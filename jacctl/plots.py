"""Figures for a run folder, in the style of the paper's figures.

:func:`write_figures` reads ``steps.csv`` and ``summary.json`` and writes

* ``path.png``: the target path (x*, grey) and the achieved tip path coloured by
  time, in the paper plane (mm);
* ``error.png``: the in-plane error over tracking time: its x and y components with
  a +-RMS envelope (RMS of |e_xy| over a sliding window of ``window`` s, default a
  tenth of the tracking time within [2, 30] s), and |e_xy| with the same RMS;
* ``letters.png`` for a ``letters`` run: one panel per letter with its own mean and
  p95 error (the first ``MAX_PANELS``, 56, of a long run).

The achieved tip is the true tip where the log has it (simulation), else the
measured one, as for the metrics. Only the tracking phase is drawn. A run that
stopped early (during the excitation, or inside a letter) still gets its figures,
drawn from what was logged. matplotlib renders off-screen (Agg), without pyplot,
so it leaves the caller's matplotlib state alone.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .runlog import block, load_run
from .runlog import read_steps as _read_steps

_COLS = ["t", "x_ref_x", "x_ref_y", "x_x", "x_y", "x_true_x", "x_true_y"]  # in-plane only


def read_steps(path: str | Path) -> dict[str, np.ndarray]:
    """The columns :func:`write_figures` needs, tracking rows only (a torn last line is
    skipped)."""
    return _read_steps(path, _COLS, phase=2)[0]


def tracking(steps: dict) -> dict:
    """Tracking rows as arrays over the axes present: t (since tracking start), ref, x
    (the true tip where known, else the measured one). Rows of other phases are dropped
    where a ``phase`` column is given."""
    n = len(steps.get("t", ()))
    axes = [a for a in "xyz" if f"x_ref_{a}" in steps]
    m = steps["phase"] == 2 if n and "phase" in steps else None

    def get(prefix):
        if not n:
            return np.zeros((0, len(axes)))
        arr = block(steps, [f"{prefix}_{a}" for a in axes])
        return arr if m is None else arr[m]

    t = steps["t"] if m is None or not n else steps["t"][m]
    ref, xt = get("x_ref"), get("x_true")
    truth = len(t) > 0 and np.isfinite(xt).all()
    return {"t": t - t[0] if len(t) else t, "ref": ref, "x": xt if truth else get("x"),
            "source": "true tip" if truth else "sensor"}


def figure(w: float, h: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def _colored(ax, xy, t, cmap="viridis", lw=1.3, vmax=None):
    from matplotlib.collections import LineCollection

    if len(xy) < 2:
        return None
    seg = np.stack([xy[:-1], xy[1:]], axis=1)
    lc = LineCollection(seg, cmap=cmap, linewidths=lw)
    lc.set_array(t[:-1])
    lc.set_clim(0.0, vmax if vmax else max(float(t[-1]), 1e-9))
    ax.add_collection(lc)
    return lc


def thin(n: int, most: int = 20000) -> np.ndarray:
    return np.arange(0, n, max(1, n // most)) if n else np.zeros(0, int)


def sliding_rms(t: np.ndarray, e: np.ndarray, window: float) -> np.ndarray:
    cs = np.concatenate([[0.0], np.cumsum(e * e)])
    i0 = np.searchsorted(t, t - window / 2, side="left")
    i1 = np.searchsorted(t, t + window / 2, side="right")
    return np.sqrt((cs[i1] - cs[i0]) / np.maximum(i1 - i0, 1))


def _drawing_mask(t: np.ndarray, summary: dict):
    """True inside the letters' own strokes (``letters`` runs), else None."""
    wins = [(e.get("t_start_s"), e.get("t_end_s")) for e in summary.get("letters") or []]
    wins = [(a, b) for a, b in wins if a is not None and b is not None]
    if not wins:
        return None
    m = np.zeros(len(t), bool)
    for a, b in wins:
        m |= (t >= a) & (t <= b)
    return m


def title(summary: dict) -> str:
    met = summary.get("metrics") or {}
    parts = [summary.get("task", "run"), summary.get("status", "")]
    if met.get("mean_xy_mm") is not None:
        parts.append(f"mean {met['mean_xy_mm']:.2f} mm, p95 {met['p95_xy_mm']:.2f} mm")
    return " | ".join(p for p in parts if p)


def empty(ax, text):
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")


def _path_figure(tr: dict, summary: dict, out: Path) -> Path:
    fig = figure(6.4, 5.4)
    ax = fig.add_subplot(1, 1, 1)
    t, ref, x = tr["t"], 1e3 * tr["ref"], 1e3 * tr["x"]
    if len(t) >= 2:
        k = thin(len(t))
        draw = _drawing_mask(t, summary)
        rk = ref[thin(len(t), 50000)]  # the target at up to 50 000 points
        if draw is None:
            ax.plot(rk[:, 0], rk[:, 1], color="0.72", lw=2.4, label="target", zorder=1)
        else:  # letters: strokes solid, pen travel between them dotted
            dk = draw[thin(len(t), 50000)]
            ax.plot(*np.where(dk[:, None], rk[:, :2], np.nan).T, color="0.72", lw=2.4,
                    label="target", zorder=1)
            ax.plot(*np.where(dk[:, None], np.nan, rk[:, :2]).T, color="0.6", lw=0.8,
                    ls=":", label="pen travel", zorder=1)
        lw = 1.3 if draw is None else np.where(draw[k][:-1], 1.3, 0.5)  # thin on travel
        lc = _colored(ax, x[k, :2], t[k], lw=lw)
        ax.plot(*ref[0, :2], "o", color="0.4", ms=4, zorder=3)
        cb = fig.colorbar(lc, ax=ax, shrink=0.85)
        cb.set_label("time in tracking (s)")
        ax.autoscale()
        ax.legend(loc="upper right", fontsize=8, frameon=False)
    else:
        empty(ax, "no tracking data (the run stopped before tracking)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(title(summary) + f"\nachieved: {tr['source']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(out)
    return out


def _error_figure(tr: dict, summary: dict, out: Path, window: float | None) -> Path:
    fig = figure(8.0, 5.0)
    ax1 = fig.add_subplot(2, 1, 1)
    ax2 = fig.add_subplot(2, 1, 2, sharex=ax1)
    t = tr["t"]
    if len(t) >= 2:
        e = 1e3 * (tr["ref"] - tr["x"])[:, :2]
        en = np.linalg.norm(e, axis=1)
        w = window or float(np.clip(t[-1] / 10, 2.0, 30.0))
        rms = sliding_rms(t, en, w)
        k = thin(len(t))
        ax1.fill_between(t[k], -rms[k], rms[k], color="tab:blue", alpha=0.18, lw=0,
                         label=f"+-RMS ({w:.0f} s window)")
        ax1.plot(t[k], e[k, 0], lw=0.7, color="tab:red", label="e_x")
        ax1.plot(t[k], e[k, 1], lw=0.7, color="tab:green", label="e_y")
        ax1.axhline(0, color="0.5", lw=0.5)
        ax2.plot(t[k], en[k], lw=0.7, color="0.3", label="|e_xy|")
        ax2.plot(t[k], rms[k], lw=1.4, color="tab:blue", label="sliding RMS")
        ax2.axhline(float(en.mean()), color="tab:orange", lw=1, ls="--",
                    label=f"mean {en.mean():.2f} mm")
        for a in (ax1, ax2):
            a.legend(loc="upper right", fontsize=7, frameon=False, ncol=3)
        for i, let in enumerate(summary.get("letters") or []):
            t0, t1 = let.get("t_start_s"), let.get("t_end_s")
            if t0 is None or t0 > t[-1]:
                continue
            for a in (ax1, ax2):
                if i % 2 == 0:
                    a.axvspan(t0, min(t1, t[-1]), color="0.92", lw=0, zorder=0)
            ax2.text((t0 + min(t1, t[-1])) / 2, 1.0, let["letter"], ha="center", va="bottom",
                     fontsize=7, transform=ax2.get_xaxis_transform())
        ax2.set_ylim(bottom=0)
    else:
        empty(ax1, "no tracking data")
    ax1.set_ylabel("error (mm)")
    ax2.set_ylabel("|e_xy| (mm)")
    ax2.set_xlabel("time in tracking (s)")
    ax1.set_title(title(summary), fontsize=9)
    fig.tight_layout()
    fig.savefig(out)
    return out


MAX_PANELS = 56  # letters drawn in letters.png (a long run lists the rest in summary.json)


def letters_figure(tr: dict, summary: dict, out: Path) -> Path:
    letters = summary["letters"][:MAX_PANELS]
    n = len(letters)
    cols = min(n, 7)
    rows = -(-n // cols)
    fig = figure(max(1.55 * cols + 0.4, 4.8), 1.75 * rows + 0.5)  # wide enough for the title
    t, ref, x = tr["t"], 1e3 * tr["ref"], 1e3 * tr["x"]
    vmax = max(float(t[-1]), 1e-9) if len(t) else 1.0
    for i, let in enumerate(letters):
        ax = fig.add_subplot(rows, cols, i + 1)
        ax.set_xticks([])
        ax.set_yticks([])
        t0, t1 = let.get("t_start_s"), let.get("t_end_s")
        m = (t >= t0) & (t <= t1) if t0 is not None and len(t) else np.zeros(len(t), bool)
        bad = let.get("status") != "completed"
        if m.sum() >= 2:
            ax.plot(ref[m, 0], ref[m, 1], color="0.72", lw=2.2)
            _colored(ax, x[m, :2], t[m], lw=1.1, vmax=vmax)
            ax.autoscale()
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(f"{let['letter']}  {let['mean_xy_mm']:.2f}/{let['p95_xy_mm']:.2f}",
                         fontsize=8, color="tab:red" if bad else "black")
        else:
            ax.set_title(let["letter"], fontsize=8, color="0.5")
            empty(ax, let.get("status", ""))
        if bad and m.sum() >= 2:
            ax.text(0.5, 0.02, let.get("status", ""), transform=ax.transAxes, ha="center",
                    fontsize=6, color="tab:red")
    more = len(summary["letters"]) - n
    fig.suptitle("per letter: mean / p95 in-plane error (mm); target grey, achieved by time"
                 + (f"\n(the first {n} of {n + more} letters; all are in summary.json)"
                    if more > 0 else ""), fontsize=8)
    fig.tight_layout()
    fig.savefig(out)
    return out


def _ink_figure(tr: dict, summary: dict, ink: np.ndarray, out: Path) -> Path:
    """What the pen left on the paper (``ink.csv``: t, x, y where the tip touched it)."""
    fig = figure(6.4, 5.4)
    ax = fig.add_subplot(1, 1, 1)
    if len(tr["t"]) >= 2:
        ref = 1e3 * tr["ref"]
        ax.plot(ref[:, 0], ref[:, 1], color="0.75", lw=2.4, label="target", zorder=1)
    if len(ink):
        xy = 1e3 * ink[:, 1:3]
        gap = np.diff(ink[:, 0], prepend=ink[0, 0]) > 0.1  # lift-offs break the stroke
        xy[gap] = np.nan
        ax.plot(xy[:, 0], xy[:, 1], color="#1a2a6c", lw=1.0, label="ink", zorder=2)
    else:
        empty(ax, "the pen never touched the paper")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.legend(loc="upper right", fontsize=8, frameon=False)
    ax.set_title(title(summary) + f"\nink: {len(ink)} contact samples", fontsize=9)
    fig.tight_layout()
    fig.savefig(out)
    return out


def write_figures(run_dir: str | Path, window: float | None = None) -> list[Path]:
    """Write ``path.png``, ``error.png`` (``letters.png``, ``ink.png``, and ``page.png``
    where the paper reported contact, :mod:`jacctl.page`) into ``run_dir``.

    Returns the files written; none when the folder has no ``steps.csv``.
    """
    run_dir = Path(run_dir)
    if not (run_dir / "steps.csv").is_file():
        return []
    run = load_run(run_dir, _COLS, phase=2)
    summary = run.summary
    tr = tracking(run.steps)
    out = [_path_figure(tr, summary, run_dir / "path.png"),
           _error_figure(tr, summary, run_dir / "error.png", window)]
    if summary.get("letters"):
        out.append(letters_figure(tr, summary, run_dir / "letters.png"))
    if (run_dir / "ink.csv").is_file():
        ink = np.loadtxt(run_dir / "ink.csv", delimiter=",", skiprows=1, ndmin=2).reshape(-1, 3)
        out.append(_ink_figure(tr, summary, ink, run_dir / "ink.png"))
    from .page import write_run_page

    written = write_run_page(run_dir)
    if written is not None:
        out.append(written)
    return out
