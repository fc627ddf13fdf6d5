"""Read the page back: OCR of each run folder's ``page.png`` against the text it wrote
(prints, asserts nothing).

    pip install rapidocr-onnxruntime          # the OCR engine (not a jacctl dependency)
    python bench/ocr.py runs/<run> [runs/<run> ...]

One line per run: the text asked for (``task.text`` of its ``config.toml``), what the OCR
read, and the character error rate (Levenshtein distance over the text's length, spaces
collapsed, case kept), then the status and the worst letter's mean xy (``summary.json``).
RapidOCR (PaddleOCR's detection and recognition models on ONNX Runtime, CPU) ships its
models in the wheel, so it runs offline; its text-direction classifier is off (the page is
upright). A run writes ``page.png`` with or without its
figures; for a folder written before that (``--no-figures`` skipped it), ``--figures``
makes the run's figures first (``jacctl.plots.write_figures``, page.png among them).
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path


def distance(a: str, b: str) -> int:
    """Levenshtein edit distance (insertions, deletions, substitutions)."""
    prev = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        cur = [i]
        for j, cb in enumerate(b, 1):
            cur.append(min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (ca != cb)))
        prev = cur
    return prev[-1]


def normalise(s: str) -> str:
    return " ".join(s.split())


def cer(read: str, text: str) -> float:
    text = normalise(text)
    return distance(normalise(read), text) / max(len(text), 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="run folders (with page.png)")
    ap.add_argument("--figures", action="store_true", help="write each run's figures first")
    args = ap.parse_args()
    try:
        from rapidocr_onnxruntime import RapidOCR
    except ImportError:
        sys.exit("error: no OCR engine: pip install rapidocr-onnxruntime")
    engine = RapidOCR()
    print(f"{'run':<40} {'text':<14} {'read':<14} {'CER':>6}  status     worst letter (mm)")
    for run in map(Path, args.runs):
        if args.figures:
            from jacctl.plots import write_figures

            write_figures(run)
        page = run / "page.png"
        if not page.exists():
            print(f"{run.name:<40} no page.png")
            continue
        text = tomllib.loads((run / "config.toml").read_text()).get("task", {}).get("text", "")
        # no text-direction classifier: a page is upright, and the classifier turned a
        # perfect "nap 7" upside down into "L dbu" (Wuji, seed 3630)
        res, _ = engine(str(page), use_cls=False)
        # lines top to bottom, each left to right, as a person reads the page
        boxes = sorted(res or [], key=lambda r: (round(r[0][0][1] / 40), r[0][0][0]))
        read = " ".join(r[1] for r in boxes)
        s = json.loads((run / "summary.json").read_text())
        worst = max((lt.get("mean_xy_mm") or float("nan") for lt in s.get("letters", [])),
                    default=float("nan"))
        print(f"{run.name:<40} {text!r:<14} {read!r:<14} {cer(read, text):>6.2f}  "
              f"{s.get('status', '?'):<10} {worst:.3f}")


if __name__ == "__main__":
    main()
