"""Text in a single-stroke Hershey font (the ``hershey-fonts`` package), laid out in lines.

A Hershey glyph is a list of polylines in font units, y down, the baseline at y = 9 and the
cap line at y = -12 (cap height 21 units), x measured from the glyph's centre, its
advance ``char_width`` from ``left_offset``. At cap height ``H`` (m) a point maps to::

    x = pen_x + (gx - left_offset) H / 21,     y = line_y + (9 - gy) H / 21

(y up, the baseline at 0); the pen then advances by ``char_width H / 21`` (a space by the
space glyph's). A line break moves to x = 0 and down ``LINE_PITCH * H``; given a ``width``
(the sheet's, with an arm that moves) a line that would pass it breaks at the space before
the word that does not fit, or between letters in a word wider than the line
(:func:`origins`). Each glyph is one
placement unit (a group of its strokes, labelled ``"{index}:{char}"``), so an arm can step
the hand from letter to letter.

Why this package and not vpype (the pen plotters' toolkit, which renders the same Hershey
fonts): vpype's text returns one line collection for the whole text with no glyph
boundaries, and its stroke ordering (``linesort``) reorders paths across letters, where
jacctl writes letter by letter with the arm moving between them; vpype also pulls in 9
packages (multiprocess, dill, pnoise, pyphen, svgwrite, asteval, ...), hershey-fonts none.
"""

from __future__ import annotations

import numpy as np

from .paths import Line, Stroke

CAP_UNITS = 21.0  # base_line 9 - cap_line -12
BASE = 9.0
LINE_PITCH = 1.6  # line spacing, in cap heights


class Font:
    """One Hershey font: which characters it has, and text laid out as glyph groups."""

    def __init__(self, name: str):
        try:
            from HersheyFonts import HersheyFonts
        except ImportError as exc:  # pragma: no cover - a dependency of jacctl
            from jacctl import JacctlError

            raise JacctlError(f"the Hershey fonts need the hershey-fonts package ({exc})") \
                from None
        self.name = name
        self._f = HersheyFonts()
        self._f.load_default_font(name)
        self._glyphs = {}

    def glyph(self, ch: str):
        if ch not in self._glyphs:
            g = list(self._f.glyphs_for_text(ch))
            self._glyphs[ch] = g[0] if g else None
        return self._glyphs[ch]

    def has(self, ch: str) -> bool:
        return len(ch) == 1 and 32 <= ord(ch) < 127 and self.glyph(ch) is not None

    def charset(self) -> str:
        return "".join(chr(c) for c in range(33, 127) if self.has(chr(c)))

    def strokes(self, ch: str, height: float, origin, label: str) -> list[Stroke]:
        """Glyph ``ch`` at cap height ``height`` (m), its left edge and baseline at ``origin``."""
        g, s = self.glyph(ch), height / CAP_UNITS
        ox, oy = float(origin[0]), float(origin[1])
        out = []
        for line in g.strokes:
            p = np.array([[ox + (gx - g.left_offset) * s, oy + (BASE - gy) * s]
                          for gx, gy in line], float)
            segs = [Line(a, b) for a, b in zip(p[:-1], p[1:]) if np.linalg.norm(b - a) > 1e-9]
            if segs:
                out.append(Stroke(segs, label))
        return out

    def advance(self, ch: str, height: float) -> float:
        return self.glyph(ch).char_width * height / CAP_UNITS

    def layout(self, text: str, height: float, together: bool = True,
               width: float = np.inf) -> list[list[Stroke]]:
        """One group of strokes per written character of ``text`` (spaces and line breaks
        only move the pen), in lines no wider than ``width`` (m); ``together`` False puts
        every glyph at the origin."""
        groups = []
        at = origins(text, lambda ch: self.advance(ch, height), LINE_PITCH * height, width)
        for i, (ch, o) in enumerate(zip(text, at)):
            if ch not in " \n":
                st = self.strokes(ch, height, o if together else (0.0, 0.0), f"{i}:{ch}")
                if st:
                    groups.append(st)
        return groups


def origins(text: str, advance, pitch: float, width: float = np.inf) -> list[tuple]:
    """Where each character of ``text`` starts (x, y), written left to right in lines
    ``pitch`` apart: a newline starts the next line, and so does a line that would pass
    ``width``: at the space before a word that does not fit on it, or, for a word wider
    than a whole line, before the letter that would pass it. ``advance(ch)``: how far
    ``ch`` moves the pen."""
    out, x, y = [], 0.0, 0.0
    for i, ch in enumerate(text):
        if ch == "\n":
            out.append((x, y))
            x, y = 0.0, y - pitch
            continue
        if ch == " ":
            w = _word(text, i + 1, advance)
            if x > 0 and x + advance(" ") + w > width >= w:  # the next word fits a line only
                out.append((x, y))
                x, y = 0.0, y - pitch
                continue
        elif x > 0 and x + advance(ch) > width:  # a word wider than a line: break inside it
            x, y = 0.0, y - pitch
        out.append((x, y))
        x += advance(ch)
    return out


def _word(text: str, i: int, advance) -> float:
    """The width of the word that starts at ``text[i]``."""
    w = 0.0
    while i < len(text) and text[i] not in " \n":
        w, i = w + advance(text[i]), i + 1
    return w


def font(name: str) -> Font:
    """The Hershey font ``name``."""
    return Font(name)
