"""Planar writing paths: strokes of lines, Beziers and arcs, traversed at constant speed.

Every writing task (``letters``, ``flower``, ``heart``, ``star``, ``svg``) reduces to a
:class:`Drawing`: groups of *strokes* (pen down), each a chain of segments in the
paper plane, in metres. :class:`PathTask` turns it into a reference:

* **Placement.** With no reach box (or ``place = "tip"``) the first stroke starts at
  the tip ``x0``. With the excitation's reach box (``reset(x0, reach)``) each placement
  unit is centred in the box's xy extent, shrunk by ``margin`` on every side. A
  drawing that does not fit at its requested size raises :class:`jacctl.JacctlError`
  (``fit = "refuse"``) or is scaled down uniformly until it fits (``fit = "shrink"``);
  it is never scaled up. z stays at ``x0``'s z throughout. With an arm that moves
  (:meth:`PathTask.use_arm`) the drawing keeps its size: each letter is placed in the
  reach by the arm, and one larger than the reach is written in parts
  (:func:`parts_that_fit`), the arm moving between them.
* **Pen travel.** The tip moves from ``x0`` to the first stroke and from the end of
  each stroke to the start of the next as straight moves at the same speed (in the
  plane: z is not lifted). The reference is therefore continuous everywhere.
* **Timing.** The whole sequence (travel and strokes) is resampled by arc length and
  traversed at the constant tangential speed ``speed``; ``xdot*`` is the tangent
  velocity at the current target (the controller's feedforward). The speed ramps
  from 0 to ``speed`` over the first ``ramp`` metres of the run and back to 0 over
  the last ``ramp`` metres with a raised-cosine profile, and likewise around every
  *corner* (a tangent turn sharper than ``corner`` degrees: the apex of an A, the
  joint from a stroke into its travel move). So xdot* is continuous: it never jumps
  by more than ``speed * 2 sin(corner / 2)``. Sections shorter than ``2 ramp`` get
  a proportionally lower peak speed (same acceleration). Elsewhere ``|xdot*| ==
  speed`` to the accuracy of the arc-length table (~1e-4 relative).

Segments are sampled every ``STEP`` (5 um) of arc length into a table of points
and unit tangents (analytic where known); x* is interpolated linearly in arc
length, the tangent likewise and renormalised.

Bounds on the work a drawing may ask for, each refused with one line before the hand
moves: at most ``MAX_SEGMENTS`` (10 000) segments, ``MAX_SAMPLES`` (6 000 000) table
samples (30 m of path; the table holds 40 bytes a sample) and ``MAX_TRACKING_S``
(8 h) of tracking.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from jacctl import JacctlError, Task, param

STEP = 5e-6  # arc-length sampling of the reference table (m)
_EPS = 1e-9  # segments shorter than this (m) are dropped
MAX_SEGMENTS = 10_000
MAX_SAMPLES = 6_000_000
MAX_TRACKING_S = 8 * 3600.0


# ----------------------------------------------------------------------------- segments


class Segment:
    """A planar curve piece p(u), u in [0, 1]; ``point``/``deriv`` take arrays of u."""

    def point(self, u: np.ndarray) -> np.ndarray:  # (n, 2)
        raise NotImplementedError

    def deriv(self, u: np.ndarray) -> np.ndarray:  # (n, 2), dp/du
        # finite differences, one-sided at the ends (gives the limiting tangent at a cusp)
        h = 1e-6
        lo = np.clip(u - h, 0.0, 1.0)
        hi = np.clip(u + h, 0.0, 1.0)
        return (self.point(hi) - self.point(lo)) / (hi - lo)[:, None]

    def transformed(self, scale: float, offset) -> Segment:
        """The segment under p -> scale * p + offset."""
        return Transformed(self, scale, np.asarray(offset, float))

    def length(self, n: int = 1024) -> float:
        p = self.point(np.linspace(0.0, 1.0, n + 1))
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


class Line(Segment):
    def __init__(self, p0, p1):
        self.p0, self.p1 = np.asarray(p0, float), np.asarray(p1, float)

    def point(self, u):
        u = np.asarray(u, float)[:, None]
        return self.p0 + u * (self.p1 - self.p0)

    def deriv(self, u):
        return np.broadcast_to(self.p1 - self.p0, (len(np.atleast_1d(u)), 2)).copy()

    def transformed(self, scale, offset):
        return Line(scale * self.p0 + offset, scale * self.p1 + offset)


class Cubic(Segment):
    """Cubic Bezier with control points p0..p3 (2-vectors)."""

    def __init__(self, p0, p1, p2, p3):
        self.p = np.array([p0, p1, p2, p3], float)

    def point(self, u):
        u = np.asarray(u, float)[:, None]
        v = 1.0 - u
        p0, p1, p2, p3 = self.p
        return v**3 * p0 + 3 * v * v * u * p1 + 3 * v * u * u * p2 + u**3 * p3

    def deriv(self, u):
        u = np.asarray(u, float)[:, None]
        v = 1.0 - u
        p0, p1, p2, p3 = self.p
        d = 3 * v * v * (p1 - p0) + 6 * v * u * (p2 - p1) + 3 * u * u * (p3 - p2)
        # at a degenerate end (control point on the end point) use the limiting direction
        bad = np.linalg.norm(d, axis=1) < 1e-12 * max(1.0, float(np.abs(self.p).max()))
        if bad.any():
            d[bad] = Segment.deriv(self, np.clip(np.asarray(u)[bad, 0], 1e-4, 1 - 1e-4))
        return d

    def transformed(self, scale, offset):
        return Cubic(*(scale * self.p + offset))


class Arc(Segment):
    """Elliptic arc c + a cos(th) + b sin(th), th from th0 to th1 (a, b: axis vectors)."""

    def __init__(self, center, a, b, th0: float, th1: float):
        self.c, self.a, self.b = (np.asarray(v, float) for v in (center, a, b))
        self.th0, self.th1 = float(th0), float(th1)

    @classmethod
    def circle(cls, center, r: float, th0: float, th1: float) -> Arc:
        return cls(center, (r, 0.0), (0.0, r), th0, th1)

    def point(self, u):
        th = self.th0 + np.asarray(u, float) * (self.th1 - self.th0)
        return self.c + np.cos(th)[:, None] * self.a + np.sin(th)[:, None] * self.b

    def deriv(self, u):
        th = self.th0 + np.asarray(u, float) * (self.th1 - self.th0)
        d = -np.sin(th)[:, None] * self.a + np.cos(th)[:, None] * self.b
        return (self.th1 - self.th0) * d

    def transformed(self, scale, offset):
        return Arc(scale * self.c + offset, scale * self.a, scale * self.b, self.th0, self.th1)


class Curve(Segment):
    """Any smooth parametric curve ``f(u) -> (n, 2)``; tangent by finite differences."""

    def __init__(self, f):
        self.f = f

    def point(self, u):
        return np.asarray(self.f(np.asarray(u, float)), float).reshape(-1, 2)


class Transformed(Segment):
    def __init__(self, seg: Segment, scale: float, offset: np.ndarray):
        self.seg, self.scale, self.offset = seg, float(scale), offset

    def point(self, u):
        return self.scale * self.seg.point(u) + self.offset

    def deriv(self, u):
        return self.scale * self.seg.deriv(u)


class Part(Segment):
    """The stretch ``u`` in [a, b] of a segment, reparametrised to [0, 1]."""

    def __init__(self, seg: Segment, a: float, b: float):
        self.seg, self.a, self.b = seg, float(a), float(b)

    def point(self, u):
        return self.seg.point(self.a + (self.b - self.a) * np.asarray(u, float))

    def deriv(self, u):
        u = self.a + (self.b - self.a) * np.asarray(u, float)
        return (self.b - self.a) * self.seg.deriv(u)


# ----------------------------------------------------------------------------- drawings


@dataclass
class Stroke:
    """One pen-down chain of segments; ``label`` names what it belongs to (a letter)."""

    segments: list[Segment]
    label: str | None = None

    def start(self) -> np.ndarray:
        return self.segments[0].point(np.array([0.0]))[0]

    def end(self) -> np.ndarray:
        return self.segments[-1].point(np.array([1.0]))[0]

    def transformed(self, scale: float, offset) -> Stroke:
        return Stroke([s.transformed(scale, offset) for s in self.segments], self.label)

    def sample(self, n: int = 64) -> np.ndarray:
        u = np.linspace(0.0, 1.0, n + 1)
        return np.vstack([s.point(u) for s in self.segments])


@dataclass
class Drawing:
    """Strokes in the plane (m), in drawing order, grouped into placement units.

    ``groups[i]`` is a list of strokes placed together. With ``together`` all groups
    share one placement (a word on a line); otherwise each group is centred on its
    own (letters written one at a time in the same spot, as the paper's arm moved the
    hand between letters), all at one common scale.
    """

    groups: list[list[Stroke]]
    together: bool = True
    meta: dict = field(default_factory=dict)

    @property
    def strokes(self) -> list[Stroke]:
        return [s for g in self.groups for s in g]


def check_segments(n: int, what: str = "path") -> None:
    if n > MAX_SEGMENTS:
        raise JacctlError(f"{what}: {n} segments; at most {MAX_SEGMENTS} are allowed")


def bbox(strokes: list[Stroke]) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box of the strokes (1024 samples a segment, one segment at a time)."""
    check_segments(sum(len(s.segments) for s in strokes))
    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    u = np.linspace(0.0, 1.0, 1025)
    for st in strokes:
        for seg in st.segments:
            p = seg.point(u)
            lo, hi = np.minimum(lo, p.min(axis=0)), np.maximum(hi, p.max(axis=0))
    return lo, hi


def fit_scale(extent, room) -> float:
    """The largest scale, at most 1, at which ``extent`` fits ``room`` (each axis)."""
    extent, room = np.asarray(extent, float), np.asarray(room, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(min(1.0, np.where(extent > 0, room / extent, np.inf).min()))


def largest_unit(groups: list[list[Stroke]]) -> np.ndarray:
    """The xy extent of the largest placement unit (each axis on its own), m."""
    return np.max([hi - lo for lo, hi in map(bbox, (g for g in groups if g))], axis=0)


def parts_that_fit(strokes: list[Stroke], room) -> list[list[Stroke]]:
    """The strokes, in drawing order, in as few consecutive runs as fit ``room`` (xy
    extent, m) each, the runs as even as that count allows: a group that fits is one run,
    and a stroke too large is cut (into :class:`Part` segments; the cut's two sides meet
    on the sheet), so a letter 1 % taller than the room is written in two halves, not in
    a whole and a sliver."""
    room = np.asarray(room, float)
    if not np.all(room > 0):
        raise JacctlError(f"no room to write in ({_dims(room)})")
    runs = _greedy_runs(strokes, room)
    if len(runs) > 1:  # the smallest room that needs no more runs (the count is monotone)
        a, b = 0.0, 1.0
        for _ in range(12):
            f = (a + b) / 2
            if len(_greedy_runs(strokes, f * room, room)) <= len(runs):
                b = f
            else:
                a = f
        runs = _greedy_runs(strokes, b * room, room)
    return runs


def _greedy_runs(strokes: list[Stroke], room, sampled=None) -> list[list[Stroke]]:
    """Runs that each fit ``room``, each as long as it can be: a run closes where the next
    point would leave its box. Points are checked at least every ``sampled / 20`` (default
    ``room``) along each segment."""
    step = float(np.min(room if sampled is None else sampled)) / 20
    runs: list[list[Stroke]] = []
    run: list[Stroke] = []
    lo = hi = None
    for st in strokes:
        segs: list[Segment] = []
        for seg in st.segments:
            n = max(32, math.ceil(seg.length() / step))
            u = np.linspace(0.0, 1.0, n + 1)
            p = seg.point(u)
            i0 = 0  # the current part of seg starts at u[i0]
            while True:
                a = p[i0:] if lo is None else np.vstack([[lo, hi], p[i0:]])
                cut_lo, cut_hi = np.minimum.accumulate(a), np.maximum.accumulate(a)
                if lo is not None:
                    cut_lo, cut_hi = cut_lo[2:], cut_hi[2:]
                ok = np.all(cut_hi - cut_lo <= room + 1e-12, axis=1)
                bad = np.flatnonzero(~ok)
                if not bad.size:  # the rest of seg fits
                    lo, hi = cut_lo[-1], cut_hi[-1]
                    segs.append(seg if i0 == 0 else Part(seg, u[i0], 1.0))
                    break
                j = i0 + int(bad[0])  # p[j] is the first point that does not fit
                if j - 1 > i0:
                    segs.append(Part(seg, u[i0], u[j - 1]))
                i0 = max(i0, j - 1)
                if segs:
                    run.append(Stroke(segs, st.label))
                if run:
                    runs.append(run)
                run, segs = [], []
                lo = hi = p[i0]
        if segs:
            run.append(Stroke(segs, st.label))
    if run:
        runs.append(run)
    return runs


def normalise(strokes: list[Stroke], size: float) -> list[Stroke]:
    """Strokes scaled so that their larger bbox side is ``size`` and centred at 0."""
    lo, hi = bbox(strokes)
    ext = float((hi - lo).max())
    if not ext > 0:
        raise JacctlError("the path has no extent (all its points coincide)")
    k = size / ext
    return [s.transformed(k, -k * (lo + hi) / 2) for s in strokes]


# ----------------------------------------------------------------------------- placement


def place(drawing: Drawing, x0, reach=None, *, fit: str = "shrink", margin: float = 0.0,
          where: str = "center", what: str = "path") -> tuple[list[Stroke], dict]:
    """Position ``drawing`` in the paper plane; return the placed strokes and a record.

    See the module docstring. ``what`` names the drawing in the refusal message.
    """
    x0 = np.asarray(x0, float)
    groups = [g for g in drawing.groups if g]
    if not groups:
        raise JacctlError(f"{what}: nothing to draw")
    units = [[s for g in groups for s in g]] if drawing.together else groups
    boxes = [bbox(u) for u in units]
    size = np.max([hi - lo for lo, hi in boxes], axis=0)  # the largest unit's extent
    reach = None if reach is None else np.asarray(reach, float)
    if reach is not None and (reach.shape != (2, 3) or not np.isfinite(reach).all()):
        reach = None
    if where == "tip" or reach is None:
        off = x0[:2] - units[0][0].start()
        placed = [s.transformed(1.0, off) for g in groups for s in g]
        return placed, {"scale": 1.0, "placed": "at the tip", "size_mm": _mm(size)}

    lo_r, hi_r = reach[0, :2], reach[1, :2]
    room = (hi_r - lo_r) * (1.0 - 2.0 * margin)
    centre = (lo_r + hi_r) / 2
    k = fit_scale(size, room)
    if k < 1.0 - 1e-9 and (fit == "refuse" or k <= 0):
        unit = "each letter" if not drawing.together and len(units) > 1 else what
        usable = f", usable {_dims(room)} with margin {margin:g}" if margin else ""
        raise JacctlError(
            f"{what}: {unit} ({_dims(size)}) does not fit the writable region measured "
            f"during the excitation ({_dims(hi_r - lo_r)}{usable}); make it smaller or "
            "set task.fit=shrink"
        )
    placed = []
    for u, (lo, hi) in zip(units, boxes):
        mid = (lo + hi) / 2
        placed += [s.transformed(k, centre - k * mid) for s in u]
    rec = {"scale": round(k, 6), "placed": "centred in the reach box",
           "size_mm": _mm(size * k), "reach_mm": _mm(hi_r - lo_r)}
    return placed, rec


def _mm(v) -> list[float]:
    return [round(1e3 * float(a), 3) for a in v]


def _dims(v) -> str:
    return f"{1e3 * v[0]:.1f} x {1e3 * v[1]:.1f} mm"


# ----------------------------------------------------------------------------- timing


@dataclass
class Piece:
    """A stretch of the timeline: a stroke (``draw``) or a pen-travel move."""

    draw: bool
    label: str | None
    s0: float
    s1: float
    t0: float = 0.0
    t1: float = 0.0


class Trajectory:
    """Strokes joined by travel moves, timed at constant speed with ramps at corners.

    ``reference(t)`` gives (x*, xdot*) as 3-vectors; ``sample(t)`` the same for an
    array of times; ``pieces`` lists every stroke and travel move with its times.
    """

    def __init__(self, strokes: list[Stroke], start_xy, z: float, speed: float,
                 ramp: float = 3e-4, corner: float = 15.0):
        if speed <= 0:
            raise ValueError("speed must be positive")
        self.speed, self.z, self.ramp = float(speed), float(z), max(0.0, float(ramp))
        pos = np.asarray(start_xy, float)
        chain: list[tuple[Segment, bool, str | None]] = []
        for st in strokes:
            if np.linalg.norm(st.start() - pos) > _EPS:
                chain.append((Line(pos, st.start()), False, None))
            chain += [(seg, True, st.label) for seg in st.segments]
            pos = st.end()
        check_segments(len(chain))
        lengths = [seg.length() for seg, _, _ in chain]
        samples = sum(max(8, math.ceil(L / STEP)) + 1 for L in lengths if L >= _EPS)
        total = math.fsum(lengths)
        if samples > MAX_SAMPLES or not math.isfinite(total):
            raise JacctlError(f"the path is {total:.3g} m long: at most "
                              f"{MAX_SAMPLES * STEP:g} m ({MAX_SAMPLES} samples of "
                              f"{STEP * 1e6:g} um) are allowed; make it smaller")
        if total / self.speed > MAX_TRACKING_S:
            raise JacctlError(f"the path takes {total / self.speed:.0f} s at "
                              f"{self.speed:g} m/s: at most {MAX_TRACKING_S:.0f} s of "
                              "tracking are allowed")
        joints, kinds = [], []
        if samples == 0:  # nothing to move: hold still at the start
            self.P, self.T, self.S = pos[None].copy(), np.array([[1.0, 0.0]]), np.zeros(1)
        else:  # filled in place: the table is the only copy (40 bytes a sample)
            self.P, self.T, self.S = np.empty((samples, 2)), np.empty((samples, 2)), \
                np.empty(samples)
        s_tot, last_t, i = 0.0, None, 0
        for (seg, draw, label), L in zip(chain, lengths):
            if L < _EPS:
                continue
            n = max(8, math.ceil(L / STEP))
            u = np.linspace(0.0, 1.0, n + 1)
            p, d = seg.point(u), seg.deriv(u)
            tan = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
            ds = np.linalg.norm(np.diff(p, axis=0), axis=1)
            s = s_tot + np.concatenate([[0.0], np.cumsum(ds)])
            if i:  # a joint: both tangents are kept, the new one 1e-12 m further on
                ang = math.degrees(math.acos(float(np.clip(last_t @ tan[0], -1.0, 1.0))))
                joints.append((s_tot, ang))
                s[0] += 1e-12
            self.P[i:i + n + 1], self.T[i:i + n + 1], self.S[i:i + n + 1] = p, tan, s
            i += n + 1
            kinds.append((draw, label, s_tot, s[-1]))
            s_tot, last_t = float(s[-1]), tan[-1]
        self.length = float(self.S[-1])
        # sections between stops (the ends and every corner)
        stops = [0.0] + [s for s, a in joints if a > corner] + [self.length]
        self._sections = []
        t = 0.0
        for a, b in itertools.pairwise(stops):
            L = b - a
            if L <= 0:
                continue
            d = min(self.ramp, L / 2)
            v = self.speed if L >= 2 * self.ramp else self.speed * math.sqrt(L / (2 * self.ramp))
            tr = 2 * d / v
            dur = 2 * tr + (L - 2 * d) / v
            self._sections.append((t, a, L, d, v, tr, dur))
            t += dur
        self.duration = t
        self._sec = np.array(self._sections, float).reshape(-1, 7)
        self._t0 = self._sec[:, 0] if len(self._sec) else np.zeros(1)
        # pieces with their times (merge consecutive segments of one stroke / one travel)
        self.pieces: list[Piece] = []
        for draw, label, a, b in kinds:
            if self.pieces and self.pieces[-1].draw == draw and self.pieces[-1].label == label \
                    and abs(self.pieces[-1].s1 - a) < 1e-12 and draw:
                self.pieces[-1].s1 = b
            else:
                self.pieces.append(Piece(draw, label, a, b))
        for pc in self.pieces:
            pc.t0, pc.t1 = self.time_at(pc.s0), self.time_at(pc.s1)

    @property
    def cruise(self) -> list[tuple[float, float]]:
        """(start, end) times of the constant-speed stretches (between the ramps)."""
        return [(t0 + tr, t0 + dur - tr) for t0, a, L, d, v, tr, dur in self._sections
                if v == self.speed and dur - 2 * tr > 0]

    # arc length as a function of time -----------------------------------------------
    def _s_of_t(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        if not self._sections:
            return np.zeros_like(t), np.zeros_like(t)
        i = np.clip(np.searchsorted(self._t0, t, side="right") - 1, 0, len(self._sections) - 1)
        t0, a, L, d, v, tr, dur = self._sec[i].T
        tau = np.clip(t - t0, 0.0, dur)
        s = np.empty_like(tau)
        sp = np.empty_like(tau)
        up = tau < tr
        down = tau > dur - tr
        mid = ~(up | down)
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.pi / tr
            r = tau[up]
            s[up] = v[up] * (r / 2 - np.sin(w[up] * r) / (2 * w[up]))
            sp[up] = v[up] * (1 - np.cos(w[up] * r)) / 2
            r = dur[down] - tau[down]
            s[down] = L[down] - v[down] * (r / 2 - np.sin(w[down] * r) / (2 * w[down]))
            sp[down] = v[down] * (1 - np.cos(w[down] * r)) / 2
        s[mid] = d[mid] + v[mid] * (tau[mid] - tr[mid])
        sp[mid] = v[mid]
        return a + s, sp

    def time_at(self, s: float) -> float:
        """The time at which the reference reaches arc length ``s`` (bisection)."""
        lo, hi = 0.0, self.duration
        for _ in range(60):
            m = (lo + hi) / 2
            if self._s_of_t(np.array([m]))[0][0] < s:
                lo = m
            else:
                hi = m
        return hi

    def sample(self, t) -> tuple[np.ndarray, np.ndarray]:
        """x*, xdot* for an array of times, shape (n, 3) each."""
        t = np.atleast_1d(np.asarray(t, float))
        s, sp = self._s_of_t(t)
        S = self.S
        if len(S) == 1:
            xy, tan = np.repeat(self.P, len(t), axis=0), np.repeat(self.T, len(t), axis=0)
        else:
            k = np.clip(np.searchsorted(S, s, side="right"), 1, len(S) - 1)
            f = ((s - S[k - 1]) / (S[k] - S[k - 1]))[:, None]
            xy = self.P[k - 1] + f * (self.P[k] - self.P[k - 1])
            tan = self.T[k - 1] + f * (self.T[k] - self.T[k - 1])
            tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-300)
        x = np.column_stack([xy, np.full(len(t), self.z)])
        xd = np.column_stack([tan * sp[:, None], np.zeros(len(t))])
        return x, xd

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        x, xd = self.sample(np.array([t]))
        return x[0], xd[0]

    def drawing_mask(self, t) -> np.ndarray:
        """True where time ``t`` lies inside a stroke (pen down), False on travel."""
        t = np.asarray(t, float)
        m = np.zeros(t.shape, bool)
        for pc in self.pieces:
            if pc.draw:
                m |= (t >= pc.t0) & (t <= pc.t1)
        return m


# ----------------------------------------------------------------------------- the task


@dataclass(frozen=True)
class PathConfig:
    """Options every path task shares (subclass configs inherit these fields)."""

    speed: float = param(0.001, "tangential speed (m/s)", "(0, 0.1]")
    ramp: float = param(3e-4, "distance to ramp speed up/down at the ends and corners (m)",
                        "[0, 0.01]")
    corner: float = param(15.0, "tangent turn (deg) above which the pen slows to a stop",
                          "[0, 180]")
    place: str = param("center", "where to write: centred in the reach box measured during "
                       "the excitation, or starting at the tip", choices=("center", "tip"))
    fit: str = param("shrink", "if the path does not fit the reach box: shrink it "
                     "uniformly, or refuse (error); with an arm that moves nothing is shrunk: a "
                     "letter larger than the reach is written in parts (refuse: error)",
                     choices=("shrink", "refuse"))
    margin: float = param(0.0, "margin kept inside the reach box per side, as a fraction of "
                          "its size (negative: the path may exceed the box)", "[-1, 0.45]")
    arm_fill: float = param(0.8, "with an arm that moves: the largest fraction of the reach "
                            "box (each axis) the fingers write in at one placement of the "
                            "arm; a letter larger than that is written in parts, the arm "
                            "moving between them (a letter as tall as the box drove the "
                            "fingers past the joints the excitation explored)",
                            "(0, 1]")
    sheet: tuple[float, ...] = param((0.1, 0.1), "the sheet (m, width height), centred where "
                                     "the pen first touches it: with an arm that moves, the "
                                     "drawing is laid out on it at its size or refused")


class PathTask(Task):
    """Base class: subclasses build a :class:`Drawing` in ``drawing()``.

    With an arm that lifts or moves (:meth:`use_arm`), the timeline is a
    :class:`~.penup.LiftedTrajectory`: pen lifts between strokes, each placement unit (a
    letter) written at its size inside the fingers' reach, the arm stepping between them.
    """

    Config = PathConfig
    what = "path"
    arm = None  # the run's ArmInfo, told before reset

    def __init__(self, config=None):
        self.config = config if config is not None else type(self).Config()
        self._drawing = self.drawing()
        # a first timeline (placed at the origin) so that ``duration`` is known before reset
        self.trajectory = self._timeline(np.zeros(3), None)

    def drawing(self) -> Drawing:
        raise NotImplementedError

    def use_arm(self, arm) -> None:
        """Plan with ``arm``; with one that moves, refuse (before the hand moves) a drawing
        that does not fit the sheet at its size."""
        self.arm = arm
        if arm is None or not arm.moves:
            return
        try:
            drawing = self.drawing(together=True)
        except TypeError:  # a drawing with one placement
            drawing = self._drawing
        lo, hi = bbox(drawing.strokes)
        sheet = np.asarray(self.config.sheet, float)
        if sheet.shape != (2,) or not np.all(sheet > 0):
            raise JacctlError(f"task.sheet={self.config.sheet}: expected width and height "
                              "(m) > 0")
        if np.any(hi - lo > sheet + 1e-12):
            raise JacctlError(
                f"{self.what}: {_dims(hi - lo)} does not fit the sheet ({_dims(sheet)}, "
                "task.sheet); write less, smaller (task.height), or on a larger sheet")

    def needs_arm(self) -> bool:
        """More than one stroke: lifts between them (and moves between letters)."""
        return len(self._drawing.strokes) > 1

    def lifted(self) -> bool:
        """Whether this run lifts the pen (an arm that lifts or moves)."""
        return self.arm is not None and (self.arm.lift > 0 or self.arm.moves)

    def _timeline(self, x0, reach):
        if self.lifted():
            return self._lifted_timeline(np.asarray(x0, float), reach)
        c = self.config
        strokes, self.placement = place(self._drawing, x0, reach, fit=c.fit, margin=c.margin,
                                        where=c.place, what=self.what)
        return Trajectory(strokes, np.asarray(x0, float)[:2], float(np.asarray(x0)[2]),
                          c.speed, c.ramp, c.corner)

    def _lifted_timeline(self, x0, reach):
        from .penup import LiftedTrajectory

        c, a = self.config, self.arm
        groups = [g for g in self._drawing.groups if g]
        if not groups:
            raise JacctlError(f"{self.what}: nothing to draw")
        if not a.moves:  # lifts only: placed in the reach as without an arm
            strokes, self.placement = place(self._drawing, x0, reach, fit=c.fit,
                                            margin=c.margin, where=c.place, what=self.what)
            units = [(np.zeros(2), strokes)]
        else:
            units, self.placement = self._arm_units(groups, x0, reach)
        return LiftedTrajectory(units, x0, c.speed, c.ramp, c.corner, arm_speed=a.speed,
                                lift=a.lift, hand_lift=0.0, settle_s=a.settle_s,
                                press=getattr(a, "press", 0.0))

    def arm_room(self, reach):
        """The xy extent the fingers write in at one placement of the arm (m), from the
        reach box; None without a usable box."""
        reach = None if reach is None else np.asarray(reach, float)
        if reach is None or reach.shape != (2, 3) or not np.isfinite(reach).all():
            return None
        c = self.config
        return (reach[1, :2] - reach[0, :2]) * (1.0 - 2.0 * c.margin) * c.arm_fill

    def _arm_units(self, groups, x0, reach):
        """Each group at its place on the sheet (the drawing at its size, centred at the tip
        ``x0``) with the arm offset that puts it in the middle of the reach box."""
        c, a = self.config, self.arm
        allst = [s for g in groups for s in g]
        lo, hi = bbox(allst)
        size = hi - lo
        sheet = np.asarray(c.sheet, float)
        if sheet.shape != (2,) or not np.all(sheet > 0):
            raise JacctlError(f"task.sheet={c.sheet}: expected width and height (m) > 0")
        unit = largest_unit(groups)
        room = self.arm_room(reach)
        reach = None if room is None else np.asarray(reach, float)
        if reach is not None:
            if c.fit == "refuse" and np.any(unit > room + 1e-12):
                raise JacctlError(
                    f"{self.what}: a letter ({_dims(unit)}) does not fit {c.arm_fill:g} of "
                    f"the fingers' reach measured during the excitation "
                    f"({_dims(reach[1] - reach[0])}, task.arm_fill); make it smaller or set "
                    "task.fit=shrink to write it in parts")
            centre = (reach[0, :2] + reach[1, :2]) / 2
        else:
            centre = x0[:2]
        if np.any(size > sheet + 1e-12):
            raise JacctlError(
                f"{self.what}: {_dims(size)} does not fit the sheet ({_dims(sheet)}, "
                "task.sheet); write less, smaller (task.height), or on a larger sheet")
        mid = (lo + hi) / 2
        placed, split = [], 0
        for g in groups:
            st = [s.transformed(1.0, x0[:2] - mid) for s in g]
            runs = [st] if room is None else parts_that_fit(st, room)
            split += len(runs) > 1
            for run in runs:
                glo, ghi = bbox(run)
                off = (glo + ghi) / 2 - centre
                if np.any(np.abs(off) > a.reach + 1e-9):
                    raise JacctlError(
                        f"{self.what}: a letter lies {1e3 * float(np.abs(off).max()):.1f} mm "
                        f"from the start, beyond the arm's reach of {1e3 * a.reach:g} mm "
                        "(arm.reach)")
                placed.append((off, run))
        rec = {"scale": 1.0, "placed": "on the sheet, each placement unit (a letter) in the "
               "reach by the arm, in parts where it is larger", "size_mm": _mm(size),
               "letter_mm": _mm(unit), "sheet_mm": _mm(sheet), "placements": len(placed),
               "letters_in_parts": split}
        if reach is not None:
            rec["reach_mm"] = _mm(reach[1, :2] - reach[0, :2])
            rec["part_mm"] = _mm(room)
        return placed, rec

    def arm_plan(self):
        tr = self.trajectory
        return tr.arm_plan() if hasattr(tr, "arm_plan") else []

    def arm_offset(self, t):
        tr = self.trajectory
        return tr.arm_offset(t) if hasattr(tr, "arm_offset") else np.zeros(3)

    def pen_down(self, t):
        tr = self.trajectory
        return tr.pen_down(t) if hasattr(tr, "pen_down") else True

    def reset(self, x0, reach=None) -> None:
        self.trajectory = None  # free the first table before the anchored one is built
        self.trajectory = self._timeline(np.asarray(x0, float), reach)

    def reference(self, t: float):
        return self.trajectory.reference(t)

    @property
    def duration(self) -> float:
        return self.trajectory.duration

    def summary(self, t, x_ref, x) -> dict:
        return {"placement": self.placement}
