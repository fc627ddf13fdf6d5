"""Task ``svg``: draw the paths of an SVG file at constant tangential speed.

The file is parsed by `svgelements <https://pypi.org/project/svgelements/>`_, which
applies every ``transform`` (on the element and all its groups), the root
``viewBox``/``width``/``height`` and unit conversions, and converts the basic shapes
(``rect``, ``circle``, ``ellipse``, ``line``, ``polyline``, ``polygon``) to paths. All
path commands are supported, absolute and relative: M L H V C S Q T A Z. Lines and
Beziers are kept exactly (quadratics become cubics), elliptic arcs stay exact arcs.

* ``path_id`` picks one element by its ``id``; empty draws every shape in document
  order.
* Each subpath (every ``M``) is one pen-down stroke; the pen travels between them.
  ``Z`` closes a subpath with a straight line.
* SVG's y axis points down; the drawing is flipped so that it appears upright in the
  paper frame (x right, y up).
* ``size`` scales the drawing so that its larger extent is ``size`` m; ``size = 0``
  keeps the file's physical size (user units at 96 per inch, after its units).

Placement and timing as for every path task (:mod:`jacctl_tasks.paths`). A missing,
empty, malformed or pathless file, an unknown ``path_id``, a file over ``MAX_BYTES``
(5 MB) or with more than ``paths.MAX_SEGMENTS`` (10 000) segments, or a drawing whose
path exceeds the path bounds raises :class:`jacctl.JacctlError` with one line, before
the hand moves.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from jacctl import JacctlError, Plugin, hookimpl, param

from .paths import (
    MAX_SEGMENTS, Arc, Cubic, Curve, Drawing, Line, PathConfig, PathTask, Stroke, normalise,
)

PX = 0.0254 / 96  # one SVG user unit (CSS pixel) in metres
MAX_BYTES = 5_000_000
_D_CHARS = re.compile(r"^[MmZzLlHhVvCcSsQqTtAa0-9eE.,+\-\s]*$")


def _pt(p) -> np.ndarray:
    return np.array([float(p[0]), -float(p[1])])  # y flipped: SVG y points down


def _segment(s, se):
    a, b = _pt(s.start), _pt(s.end)
    if isinstance(s, se.Line):
        return Line(a, b)
    if isinstance(s, se.CubicBezier):
        return Cubic(a, _pt(s.control1), _pt(s.control2), b)
    if isinstance(s, se.QuadraticBezier):
        c = _pt(s.control)
        return Cubic(a, a + 2 / 3 * (c - a), b + 2 / 3 * (c - b), b)
    if isinstance(s, se.Arc):
        # An affine image of an ellipse keeps the conjugate form c + a cos t + b sin t with
        # a = prx - c, b = pry - c (svgelements transforms these points), so arcs stay exact
        # under any transform, skew included. svgelements negates ``sweep`` for each
        # reflection; the sign of det[a b] undoes that.
        c, a_, b_ = (np.array([float(p[0]), float(p[1])]) for p in (s.center, s.prx, s.pry))
        A = np.column_stack([a_ - c, b_ - c])
        det = float(np.linalg.det(A))
        if abs(det) > 1e-12 * max(1.0, float(np.abs(A).max())) ** 2:
            cs = np.linalg.solve(A, np.array([float(s.start[0]), float(s.start[1])]) - c)
            t0 = float(np.arctan2(cs[1], cs[0]))
            sweep = float(s.sweep) * np.sign(det)
            flip = np.array([1.0, -1.0])
            arc = Arc(c * flip, (a_ - c) * flip, (b_ - c) * flip, t0, t0 + sweep)
            ends = arc.point(np.array([0.0, 1.0]))
            tol = 1e-6 * max(1.0, float(np.abs(A).max()))
            if np.linalg.norm(ends[0] - a) <= tol and np.linalg.norm(ends[1] - b) <= tol:
                return arc
        return Curve(lambda u, s=s: np.asarray(s.npoint(u), float) * (1.0, -1.0))
    raise TypeError(type(s).__name__)


def load_strokes(file: str | Path, path_id: str = "") -> list[Stroke]:
    """The strokes of ``file`` (user units, y up), one per subpath."""
    try:
        import svgelements as se
    except ImportError:
        raise JacctlError("task svg needs the svgelements package: pip install svgelements") \
            from None
    path = Path(file)
    if not str(file):
        raise JacctlError("task svg needs a file: set task.file=drawing.svg")
    if not path.is_file():
        raise JacctlError(f"svg file {path} does not exist")
    if path.stat().st_size > MAX_BYTES:
        raise JacctlError(f"svg file {path} is {path.stat().st_size / 1e6:.1f} MB; at most "
                          f"{MAX_BYTES / 1e6:g} MB are allowed")
    try:
        doc = se.SVG.parse(str(path), reify=True)
        elements = list(doc.elements()) if doc is not None else []
    except Exception as exc:  # noqa: BLE001 - the XML parser's errors vary
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise JacctlError(f"svg file {path} cannot be parsed: {msg}") from None
    if not any(isinstance(e, se.SVG) for e in elements):
        raise JacctlError(f"svg file {path} has no <svg> root element")
    shapes = [e for e in elements if isinstance(e, se.Shape)]
    if path_id:
        ids = [e.id for e in shapes if e.id]
        shapes = [e for e in shapes if e.id == path_id]
        if not shapes:
            known = ", ".join(ids[:10]) or "none"
            raise JacctlError(f"svg file {path} has no shape with id {path_id!r} (ids: {known})")
    strokes: list[Stroke] = []
    n_segments = 0
    for e in shapes:
        name = e.id or type(e).__name__.lower()
        if isinstance(e, se.Path):
            d = e.values.get("d", "") or ""
            bad = not _D_CHARS.match(d) or (d.strip() and d.strip()[0] not in "Mm")
            if not bad:
                try:
                    se.Path(d)
                except Exception:  # noqa: BLE001
                    bad = True
            if bad:
                raise JacctlError(f"svg file {path}: path {name!r} has malformed data d={d[:40]!r}")
        try:
            segs = list(se.Path(e).segments())
        except Exception as exc:  # noqa: BLE001
            raise JacctlError(f"svg file {path}: shape {name!r} cannot be read: {exc}") from None
        subpaths: list[list] = [[]]
        for s in segs:
            if isinstance(s, se.Move):
                subpaths.append([])
                continue
            if s.start is None or s.end is None:
                continue
            if isinstance(s, se.Close):
                s = se.Line(s.start, s.end)
            n_segments += 1
            if n_segments > MAX_SEGMENTS:
                raise JacctlError(f"svg file {path} has more than {MAX_SEGMENTS} segments; "
                                  "simplify the drawing")
            seg = _segment(s, se)
            if seg.length() > 1e-9:
                subpaths[-1].append(seg)
        subpaths = [sp for sp in subpaths if sp]
        strokes += [Stroke(sp, f"{name}#{k}") for k, sp in enumerate(subpaths)]
    if not strokes:
        what = f"shape {path_id!r}" if path_id else "file"
        raise JacctlError(f"svg file {path}: the {what} has nothing to draw (no path with length)")
    return strokes


class SvgTask(PathTask):
    """The paths of an SVG file (all commands, transforms, units), at constant speed."""

    what = "svg"

    @dataclass(frozen=True)
    class Config(PathConfig):
        file: str = param("", "the SVG file to draw")
        path_id: str = param("", "id of the one shape to draw; empty: every shape")
        size: float = param(0.01, "larger extent of the drawing (m); 0 keeps the file's size",
                            "[0, 0.5]")

    def drawing(self) -> Drawing:
        c = self.config
        strokes = load_strokes(c.file, c.path_id)
        if c.size > 0:
            strokes = normalise(strokes, c.size)
        else:
            strokes = [s.transformed(PX, (0.0, 0.0)) for s in strokes]
        return Drawing([strokes])


@hookimpl
def jacctl_plugins():
    return [Plugin("task", "svg", SvgTask)]
