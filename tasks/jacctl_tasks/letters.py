"""Task ``letters``: text in a single-stroke Hershey font, or the capitals A-Z as Bezier glyphs.

``font`` (default ``futural``) is one of the Hershey fonts of the ``hershey-fonts``
package (:mod:`.hershey`): lowercase, capitals, digits and punctuation, single-stroke
vector glyphs, multi-stroke where a letter needs it (the dot of an i, the bar of a t),
laid out in words, spaces and lines (a newline, or the two characters ``\n``) at cap
height ``height``. ``font = "capitals"`` writes the 26 capitals below, made for jacctl,
one stroke each, the glyphs of the paper's alphabet run.

The glyphs were designed for jacctl (no font or other project's data): each letter
is **one stroke** (the pen never lifts inside a letter; where a letter needs it, a
stroke retraces a short piece of itself, e.g. the crossbar of A is reached by going
back up the right leg), built from cubic Beziers (straight pieces are cubics with
their control points at thirds). Glyph units: baseline y = 0, cap height y = 1,
x from 0 to the glyph's width; only the tail of Q dips below the baseline.

Start and end of each stroke (glyph units):

====== ================== ================== ==========================================
letter start              end                route
====== ================== ================== ==========================================
A      (0, 0)             (0.12, 0.35)       up the left leg, down the right, back up to
                                             the bar, bar leftwards
B      (0, 0)             (0, 0)             stem up, upper bowl, back to the stem,
                                             lower bowl, baseline back to the stem
C      (0.60, 0.85)       (0.60, 0.15)       counter-clockwise arc
D      (0, 0)             (0, 0)             stem up, bowl clockwise
E      (0.6, 1)           (0.6, 0)           top bar leftwards, stem down with the middle
                                             bar out and back, bottom bar
F      (0.6, 1)           (0, 0)             top bar, stem to the middle bar, out and
                                             back, stem down
G      (0.58, 0.88)       (0.38, 0.5)        counter-clockwise arc to the right side,
                                             bar leftwards
H      (0, 1)             (0.6, 0)           left stem down, back up to the bar, bar,
                                             right stem up and down
I      (0.1, 1)           (0.1, 0)           stem down
J      (0.5, 1)           (0, 0.28)          stem down into the hook
K      (0, 1)             (0.6, 0)           stem down, back up, upper arm out and back,
                                             leg
L      (0, 1)             (0.5, 0)           stem down, foot
M      (0, 0)             (0.7, 0)           up, down into the V, up, down
N      (0, 0)             (0.6, 1)           up, diagonal down, up
O      (0.35, 1)          (0.35, 1)          counter-clockwise ellipse from the top
P      (0, 0)             (0, 0.48)          stem up, bowl clockwise, back to the stem
Q      (0.62, 0.18)       (0.78, -0.1)       counter-clockwise ellipse, tail
R      (0, 0)             (0.6, 0)           as P, then out along the waist and the leg
S      (0.58, 0.85)       (0, 0.15)          top curl, spine, bottom curl
T      (0, 1)             (0.3, 0)           bar rightwards, back to the middle, stem
U      (0, 1)             (0.6, 1)           down, round the bottom, up
V      (0, 1)             (0.6, 1)           down, up
W      (0, 1)             (0.8, 1)           down, up, down, up
X      (0, 1)             (0, 0)             one diagonal, back to the centre, the other
                                             diagonal from its top
Y      (0, 1)             (0.3, 0)           left arm, right arm out and back, stem
Z      (0, 1)             (0.6, 0)           top, diagonal, bottom
====== ================== ================== ==========================================

Between letters the pen travels (in the plane, at the writing speed) to the next
letter's start. ``layout``: ``line`` sets the text on a line (letter gap
``spacing`` x height, a space one letter width); ``inplace`` writes every letter
centred in the same spot, the way the paper's arm moved the hand between letters,
so the whole alphabet fits a hand's small writable region; ``auto`` (default)
uses a line when the text fits the reach box at the requested height, else in place.

``summary()`` adds ``letters``: per written letter, over its own stroke only (not
the travel), ``mean_xy_mm`` and ``p95_xy_mm`` of the in-plane error and a
``status``: ``"completed"`` when the letter was written to its end with
``mean_xy_mm <= degraded_mm`` (default 1 mm, the paper's sub-millimetre bar),
``"degraded"`` above it, ``"incomplete"`` when the run stopped inside the letter,
``"not written"`` when it stopped before it. ``t_start_s``/``t_end_s`` give the
letter's window in tracking time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from jacctl import JacctlError, Plugin, hookimpl, param

from . import hershey
from .paths import (Cubic, Drawing, PathConfig, PathTask, Stroke, fit_scale, largest_unit,
                    place)

ALPHABET = "ABCDEFGHIJKLMNOPQRSTUVWXYZ"
DEFAULT_HEIGHT = 0.005  # cap height (m) when task.height is 0
MAX_LETTERS = 2000  # letters in one run (text x repeat); the alphabet takes ~9 min at 1 mm/s

# A small path language for the glyphs: M x y | L x y | C x1 y1 x2 y2 x y |
# E cx cy rx ry a0 a1 (elliptic arc, degrees, counter-clockwise when a1 > a0; it starts
# at the current point, or defines it when it comes first).
GLYPHS: dict[str, str] = {
    "A": "M 0 0 L 0.35 1 L 0.7 0 L 0.5775 0.35 L 0.1225 0.35",
    "B": "M 0 0 L 0 1 L 0.3 1 C 0.59 1 0.59 0.54 0.3 0.54 L 0 0.54 "
         "L 0.33 0.54 C 0.66 0.54 0.66 0 0.33 0 L 0 0",
    "C": "E 0.35 0.5 0.35 0.5 45 315",
    "D": "M 0 0 L 0 1 L 0.25 1 C 0.55 1 0.65 0.78 0.65 0.5 C 0.65 0.22 0.55 0 0.25 0 L 0 0",
    "E": "M 0.6 1 L 0 1 L 0 0.52 L 0.45 0.52 L 0 0.52 L 0 0 L 0.6 0",
    "F": "M 0.6 1 L 0 1 L 0 0.52 L 0.45 0.52 L 0 0.52 L 0 0",
    "G": "E 0.35 0.5 0.35 0.5 50 360 L 0.38 0.5",
    "H": "M 0 1 L 0 0 L 0 0.5 L 0.6 0.5 L 0.6 1 L 0.6 0",
    "I": "M 0.1 1 L 0.1 0",
    "J": "M 0.5 1 L 0.5 0.3 C 0.5 0.1 0.4 0 0.25 0 C 0.1 0 0 0.1 0 0.28",
    "K": "M 0 1 L 0 0 L 0 0.38 L 0.58 1 L 0.174 0.566 L 0.6 0",
    "L": "M 0 1 L 0 0 L 0.5 0",
    "M": "M 0 0 L 0 1 L 0.35 0.35 L 0.7 1 L 0.7 0",
    "N": "M 0 0 L 0 1 L 0.6 0 L 0.6 1",
    "O": "E 0.35 0.5 0.35 0.5 90 450",
    "P": "M 0 0 L 0 1 L 0.3 1 C 0.6 1 0.6 0.48 0.3 0.48 L 0 0.48",
    "Q": "E 0.35 0.5 0.35 0.5 -40 320 L 0.78 -0.1",
    "R": "M 0 0 L 0 1 L 0.3 1 C 0.6 1 0.6 0.48 0.3 0.48 L 0 0.48 L 0.22 0.48 L 0.6 0",
    "S": "M 0.58 0.85 C 0.5 0.96 0.4 1 0.3 1 C 0.12 1 0.02 0.9 0.02 0.76 "
         "C 0.02 0.6 0.13 0.55 0.3 0.5 C 0.47 0.45 0.6 0.38 0.6 0.23 "
         "C 0.6 0.08 0.47 0 0.3 0 C 0.17 0 0.06 0.05 0 0.15",
    "T": "M 0 1 L 0.6 1 L 0.3 1 L 0.3 0",
    "U": "M 0 1 L 0 0.35 C 0 0.12 0.13 0 0.3 0 C 0.47 0 0.6 0.12 0.6 0.35 L 0.6 1",
    "V": "M 0 1 L 0.3 0 L 0.6 1",
    "W": "M 0 1 L 0.2 0 L 0.4 0.7 L 0.6 0 L 0.8 1",
    "X": "M 0 1 L 0.6 0 L 0.3 0.5 L 0.6 1 L 0 0",
    "Y": "M 0 1 L 0.3 0.5 L 0.6 1 L 0.3 0.5 L 0.3 0",
    "Z": "M 0 1 L 0.6 1 L 0 0 L 0.6 0",
}


def _arc_cubics(c, r, a0: float, a1: float) -> list[np.ndarray]:
    """Control points of cubics approximating an elliptic arc (pieces of <= 90 deg)."""
    n = max(1, math.ceil(abs(a1 - a0) / (math.pi / 2) - 1e-9))
    out, c, r = [], np.asarray(c, float), np.asarray(r, float)
    for i in range(n):
        t0 = a0 + (a1 - a0) * i / n
        t1 = a0 + (a1 - a0) * (i + 1) / n
        k = 4.0 / 3.0 * math.tan((t1 - t0) / 4)
        p0 = c + r * (math.cos(t0), math.sin(t0))
        p3 = c + r * (math.cos(t1), math.sin(t1))
        p1 = p0 + k * r * (-math.sin(t0), math.cos(t0))
        p2 = p3 - k * r * (-math.sin(t1), math.cos(t1))
        out.append(np.array([p0, p1, p2, p3]))
    return out


def glyph_cubics(spec: str) -> list[np.ndarray]:
    """Parse a glyph's path text into (4, 2) control-point arrays, in drawing order."""
    tok = spec.split()
    out: list[np.ndarray] = []
    cur = None
    i = 0
    while i < len(tok):
        op = tok[i]
        n = {"M": 2, "L": 2, "C": 6, "E": 6}[op]
        v = [float(a) for a in tok[i + 1:i + 1 + n]]
        i += 1 + n
        if op == "M":
            if cur is not None:
                raise ValueError("a glyph is one stroke: M only at the start")
            cur = np.array(v)
        elif op == "L":
            p = np.array(v)
            out.append(np.array([cur, cur + (p - cur) / 3, cur + 2 * (p - cur) / 3, p]))
            cur = p
        elif op == "C":
            pts = np.array(v).reshape(3, 2)
            out.append(np.vstack([cur, pts]))
            cur = pts[-1]
        else:
            cx, cy, rx, ry, a0, a1 = v
            arcs = _arc_cubics((cx, cy), (rx, ry), math.radians(a0), math.radians(a1))
            if cur is not None and np.linalg.norm(arcs[0][0] - cur) > 1e-6:
                raise ValueError("an arc must start at the current point")
            out += arcs
            cur = arcs[-1][-1]
    return out


def glyph_stroke(letter: str, height: float, origin=(0.0, 0.0), label=None) -> Stroke:
    """Letter ``letter`` as one stroke, ``height`` m tall, its glyph origin at ``origin``."""
    o = np.asarray(origin, float)
    segs = [Cubic(*(height * c + o)) for c in glyph_cubics(GLYPHS[letter])]
    return Stroke(segs, label if label is not None else letter)


def glyph_width(letter: str) -> float:
    pts = np.vstack(glyph_cubics(GLYPHS[letter]))
    return float(pts[:, 0].max())  # glyphs start at x = 0


class LettersTask(PathTask):
    """Capital letters A-Z as single-stroke Bezier glyphs, written at constant speed."""

    what = "letters"

    @dataclass(frozen=True)
    class Config(PathConfig):
        text: str = param(ALPHABET, "what to write: letters, digits, punctuation, spaces and "
                          "line breaks (a newline or \\n) with a Hershey font; A-Z and spaces "
                          "with font=capitals")
        font: str = param("futural", "glyphs: a single-stroke Hershey font, or capitals "
                          "(jacctl's 26 one-stroke Bezier capitals)",
                          choices=("futural", "futuram", "rowmans", "scripts", "capitals"))
        corner: float = param(35.0, "tangent turn (deg) above which the pen slows to a stop "
                              "(a Hershey arc turns ~20 deg a vertex)", "[0, 180]")
        height: float = param(0.0, "letter (cap) height (m); 0 = 5 mm, or with an arm that "
                              "moves the largest up to 5 mm at which every letter fits the "
                              "fingers' reach at one placement (a height asked for is written "
                              "at that size, a letter larger than the reach in parts)",
                              "[0, 0.1]")
        spacing: float = param(0.3, "gap between capitals on a line (fraction of the height; "
                               "a Hershey glyph carries its own)", "[0, 5]")
        layout: str = param("auto", "line: side by side; inplace: each letter centred in the "
                            "same spot; auto: line if it fits the reach box, else in place",
                            choices=("auto", "line", "inplace"))
        degraded_mm: float = param(1.0, "a letter whose mean in-plane error exceeds this (mm) "
                                   "is reported degraded", "(0, inf)")
        repeat: int = param(1, "write the text this many times in one run (long runs)",
                            "[1, 10000]")

    def __init__(self, config: Config = Config()):
        text = config.text.replace("\\n", "\n")
        self.font = None if config.font == "capitals" else hershey.font(config.font)
        if self.font is None:
            bad = sorted({ch for ch in text if not (ch == " " or ch.upper() in GLYPHS)})
            hint = "use the letters A-Z and spaces (font=capitals), or a Hershey font"
        else:
            bad = sorted({ch for ch in text if ch not in " \n" and not self.font.has(ch)})
            hint = f"font {config.font} has {self.font.charset()!r}"
        if bad:
            raise JacctlError(f"task.text={config.text!r}: no glyph for {''.join(bad)!r}; {hint}")
        if not text.strip():
            raise JacctlError("task.text is empty: give at least one letter")
        n = sum(ch not in " \n" for ch in text) * config.repeat
        if n > MAX_LETTERS:
            raise JacctlError(f"task.text x task.repeat is {n} letters; at most {MAX_LETTERS} "
                              "are allowed in one run")
        self.text = " ".join([text] * config.repeat)
        self.auto_size = config.height == 0  # the arm's placement may scale it to the reach
        self.cap = float(config.height) or DEFAULT_HEIGHT
        up = self.font is None
        self.letters = [(i, ch.upper() if up else ch) for i, ch in enumerate(self.text)
                        if ch not in " \n"]
        super().__init__(config)

    def drawing(self, together: bool | None = None) -> Drawing:
        """The text as glyph groups; laid out side by side (``together``) in lines that
        wrap at the sheet's width when an arm that moves places the letters on it."""
        c = self.config
        together = c.layout != "inplace" if together is None else together
        moving = self.arm is not None and self.arm.moves
        width = float(c.sheet[0]) if moving and len(c.sheet) == 2 else np.inf
        if self.font is not None:
            return Drawing(self.font.layout(self.text, self.cap, together, width),
                           together=together)

        def advance(ch):
            return ((0.6 if ch == " " else glyph_width(ch.upper())) + c.spacing) * self.cap

        groups = []
        at = hershey.origins(self.text, advance, hershey.LINE_PITCH * self.cap, width)
        for i, (ch, o) in enumerate(zip(self.text, at)):
            if ch not in " \n":
                groups.append([glyph_stroke(ch.upper(), self.cap, o if together else (0, 0),
                                            f"{i}:{ch.upper()}")])
        return Drawing(groups, together=together)

    def _timeline(self, x0, reach):
        c = self.config
        if self.arm is not None and self.arm.moves:  # the arm places every letter
            if self.auto_size:
                self.cap = DEFAULT_HEIGHT
            self._drawing = self.drawing(together=True)
            room = self.arm_room(reach)
            k = 1.0
            if self.auto_size and room is not None:
                # no height asked: the largest up to the default at which every letter fits
                # the reach whole (a hair under it, so that no letter is cut in parts), laid
                # out again at that height so that lines wrap at the sheet's width
                k = fit_scale(largest_unit(self._drawing.groups), room) * (1 - 1e-3)
                self.cap = k * DEFAULT_HEIGHT
                self._drawing = self.drawing(together=True)
            tr = super()._timeline(x0, reach)
            self.placement["scale"] = round(k, 6)  # of the default height, if none was asked
            self.placement["height_mm"] = round(1e3 * self.cap, 3)
            return tr
        self._drawing = self.drawing()
        if c.layout == "auto" and reach is not None:
            try:  # a line, if the whole text fits at the requested height
                place(self._drawing, x0, reach, fit="refuse", margin=c.margin,
                      where=c.place, what=self.what)
            except JacctlError:
                self._drawing = self.drawing(together=False)
        return super()._timeline(x0, reach)

    def summary(self, t, x_ref, x) -> dict:
        t = np.asarray(t, float)
        x_ref, x = np.asarray(x_ref, float), np.asarray(x, float)
        err = 1e3 * np.linalg.norm((x_ref - x)[:, :2], axis=1) if len(t) else np.zeros(0)
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
        t_last = float(t.max()) if len(t) else -np.inf
        out = []
        for i, ch in self.letters:
            pcs = [p for p in self.trajectory.pieces if p.draw and p.label == f"{i}:{ch}"]
            t0, t1 = min(p.t0 for p in pcs), max(p.t1 for p in pcs)
            inside = np.zeros(len(t), bool)  # its strokes only, not the travel between them
            for p in pcs:
                inside |= (t >= p.t0) & (t <= p.t1)
            m = inside & np.isfinite(err)
            entry = {"letter": ch, "mean_xy_mm": None, "p95_xy_mm": None,
                     "t_start_s": round(t0, 3), "t_end_s": round(t1, 3)}
            if not m.any():
                entry["status"] = "not written"
            else:
                e = err[m]
                entry["mean_xy_mm"] = round(float(e.mean()), 4)
                entry["p95_xy_mm"] = round(float(np.percentile(e, 95)), 4)
                if t_last < t1 - 2 * dt - 1e-9:
                    entry["status"] = "incomplete"
                elif e.mean() > self.config.degraded_mm:
                    entry["status"] = "degraded"
                else:
                    entry["status"] = "completed"
            out.append(entry)
        return {"placement": self.placement, "letters": out}


@hookimpl
def jacctl_plugins():
    return [Plugin("task", "letters", LettersTask)]
