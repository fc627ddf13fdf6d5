"""``page.png``: the sheet as a scanner would show it, white, with only the ink on it.

From ``steps.csv``: every step whose ``contact`` column says the tip touched the paper
contributes the true tip (``x_true``, or the measured ``x`` where the truth is unknown);
consecutive touching steps are joined by a line of the pen's width ``line_mm``, a step that
did not touch (a lift) breaks the line. The sheet is ``task.sheet`` of the run's config
(default 100 x 100 mm), centred where the tip was when tracking started, drawn at
``px_per_mm`` (>= 20) with the paper's x to the right and y up; no axes, title or legend.
With no contact reported (no column, or a hand that cannot tell), no page is written.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

PX_PER_MM = 20.0
LINE_MM = 0.3  # a fine ballpoint's line
SHEET_M = (0.1, 0.1)


def ink_polylines(t, xy, contact, gap_s: float = 0.1) -> list[np.ndarray]:
    """Runs of consecutive touching samples as (n, 2) arrays (m); a sample that did not
    touch, or a gap in time longer than ``gap_s``, ends a run."""
    t, xy = np.asarray(t, float), np.asarray(xy, float)
    on = np.asarray(contact, float) > 0.5
    on &= np.all(np.isfinite(xy), axis=1)
    out, start = [], None
    for i in range(len(t) + 1):
        cont = i < len(t) and on[i] and (start is None or t[i] - t[i - 1] <= gap_s)
        if cont and start is None:
            start = i
        elif not cont and start is not None:
            out.append(xy[start:i])
            start = i if i < len(t) and on[i] else None
    return out


def render(lines: list[np.ndarray], centre, sheet=SHEET_M, px_per_mm: float = PX_PER_MM,
           line_mm: float = LINE_MM) -> np.ndarray:
    """A white greyscale image of ``sheet`` (m) centred at ``centre`` with ``lines`` inked."""
    import cv2

    w, h = (int(round(1e3 * s * px_per_mm)) for s in sheet)
    img = np.full((h, w), 255, np.uint8)
    shift = 4  # OpenCV's sub-pixel coordinates: 1/16 px
    k = 1e3 * px_per_mm
    thick = max(1, int(round(line_mm * px_per_mm)))
    for pts in lines:
        u = (pts[:, 0] - centre[0]) * k + w / 2
        v = h / 2 - (pts[:, 1] - centre[1]) * k
        p = np.round(np.column_stack([u, v]) * (1 << shift)).astype(np.int32)
        if len(p) == 1:
            p = np.vstack([p, p])
        cv2.polylines(img, [p.reshape(-1, 1, 2)], False, 0, thick, cv2.LINE_AA, shift)
    return img


def write_page(run_dir: str | Path, steps: dict, config: dict | None = None,
               px_per_mm: float = PX_PER_MM, line_mm: float = LINE_MM) -> Path | None:
    """Write ``page.png`` from a run's step columns (all phases); None (no file) when the
    hand reported no contact at all (no column, or only blanks: a run without a sheet)."""
    import cv2

    if "contact" not in steps or "t" not in steps or not len(steps["t"]):
        return None
    if not np.isfinite(np.asarray(steps["contact"], float)).any():
        return None
    truth = np.column_stack([steps.get("x_true_x"), steps.get("x_true_y")])
    if not np.isfinite(truth).any():
        truth = np.column_stack([steps["x_x"], steps["x_y"]])
    track = np.flatnonzero(np.asarray(steps["phase"]) == 2)
    if not len(track):
        return None
    centre = truth[track[0]]
    sheet = tuple((config or {}).get("task", {}).get("sheet", SHEET_M))
    if len(sheet) != 2:
        sheet = SHEET_M
    lines = ink_polylines(steps["t"], truth, steps["contact"])
    img = render(lines, centre, sheet, px_per_mm, line_mm)
    out = Path(run_dir) / "page.png"
    cv2.imwrite(str(out), img)
    return out


def write_run_page(run_dir: str | Path) -> Path | None:
    """``page.png`` of a run folder (its ``steps.csv``), if the paper reported contact; the
    run writes it with or without the figures: the sheet is the run's output."""
    from .runlog import load_run

    run_dir = Path(run_dir)
    if not (run_dir / "steps.csv").is_file():
        return None
    page = load_run(run_dir, ["t", "phase", "contact", "x_x", "x_y", "x_true_x", "x_true_y"])
    return write_page(run_dir, page.steps, page.config)
