"""Pen up, pen down: strokes joined by lifts, with the arm stepping the hand between letters.

A drawing's placement units (the letters of a text; the parts of a letter larger than the
fingers' reach, :func:`~.paths.parts_that_fit`) are each given an arm offset ``o_k``
that puts the unit's centre at the centre of the fingers' reach box; the fingers write
every stroke at the requested size inside their reach, the arm only moves between units.
In the paper frame the reference is the fingers' part ``r`` (hand frame) plus the arm's
offset ``o``::

    x*(t) = r(t) + o(t)

During a stroke ``o`` is constant (``z = -press``: the arm presses the pen into the
compliant sheet by ``press``) and ``r`` follows the stroke at constant speed (a
:class:`~.paths.Trajectory` of that stroke alone, ramps and corners as there). Between two
strokes, from ``(r_a, o_a)`` to ``(r_b, o_b)``, the pen is up for four phases, each a
raised cosine ``c(s) = (1 - cos(pi s)) / 2`` (at rest at both ends):

1. lift (``T_l``): ``o`` rises by the lift ``h`` (``z``);
2. the arm's move (``T_a``): ``o`` goes to ``o_b + h z``, the fingers still;
3. the fingers' travel (``T_f``): ``r`` goes to ``r_b``, the arm still (the estimator
   learns here: it is the fingers' motion);
4. lower (``T_l``): ``o`` comes down to ``o_b``;
5. settle (``settle_s``): pen down and still, before the pen writes again.

``T_l = max(T_min, pi h / (2 v_arm))``, ``T_a = max(T_min, pi |o_b - o_a| / (2 v_arm))``,
``T_f = max(T_min, pi |r_b - r_a| / (2 v))`` (0 where nothing moves): no phase moves
faster than the arm's speed ``v_arm`` or the writing speed ``v``. (``hand_lift``: the
fingers would lift the pen, ``h`` in ``r`` and ``o`` 0; not used yet, 0.) The run starts
with such a transition from the tip (pen up to the first stroke) and ends with a lift.

:meth:`arm_plan` lists the arm's moves (lift, travel, lower of every transition) as
``(t0, duration, target offset)``; :meth:`pen_down` says whether ``t`` lies in a stroke.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .paths import Piece, Stroke, Trajectory

T_MIN = 0.2  # s: the shortest lift, travel or lower


def _c(s: np.ndarray):
    s = np.clip(s, 0.0, 1.0)
    return (1 - np.cos(np.pi * s)) / 2, np.pi * np.sin(np.pi * s) / 2


@dataclass
class _Up:
    t0: float
    r_a: np.ndarray
    o_a: np.ndarray
    r_b: np.ndarray
    o_b: np.ndarray
    h_arm: float
    h_hand: float
    T_l: float
    T_a: float  # the arm's move in the plane
    T_f: float  # the fingers' travel, the arm still
    T_s: float

    @property
    def T_m(self) -> float:
        return self.T_a + self.T_f

    @property
    def duration(self) -> float:
        return 2 * self.T_l + self.T_m + self.T_s

    def sample(self, t: np.ndarray):
        """r, r', o, o' at times t (inside this section), (n, 3) each."""
        u = t - self.t0
        e = np.array([0.0, 0.0, 1.0])
        # lift, travel, lower: the lift height rises over [0, T_l], falls over the last
        c1, d1 = _c(u / self.T_l)
        c3, d3 = _c((u - self.T_l - self.T_m) / self.T_l)
        lift_a = (c1 - c3)[:, None]
        dlift_a = ((d1 - d3) / self.T_l)[:, None]
        ca, da = _c((u - self.T_l) / self.T_a)  # the arm first, then the fingers
        ca, da = ca[:, None], (da / self.T_a)[:, None]
        cf, df = _c((u - self.T_l - self.T_a) / self.T_f)
        cf, df = cf[:, None], (df / self.T_f)[:, None]
        r = self.r_a + cf * (self.r_b - self.r_a) + self.h_hand * lift_a * e
        dr = df * (self.r_b - self.r_a) + self.h_hand * dlift_a * e
        o = self.o_a + ca * (self.o_b - self.o_a) + self.h_arm * lift_a * e
        do = da * (self.o_b - self.o_a) + self.h_arm * dlift_a * e
        return r, dr, o, do

    def moves(self):
        """The arm's three moves of this transition."""
        up = np.array([0.0, 0.0, self.h_arm])
        out = []
        if self.h_arm > 0:
            out.append((self.t0, self.T_l, self.o_a + up))
        if np.linalg.norm(self.o_b - self.o_a) > 0:
            out.append((self.t0 + self.T_l, self.T_a, self.o_b + up))
        if self.h_arm > 0:
            out.append((self.t0 + self.T_l + self.T_m, self.T_l, self.o_b.copy()))
        return out


class LiftedTrajectory:
    """Strokes written pen down, each with its arm offset, joined by pen-up transitions.

    ``units``: ``(offset_xy, strokes)`` in drawing order, the strokes in the paper frame
    (m). ``x0``: the tip at the start (paper frame). ``lift``: the arm's lift (m) and
    ``hand_lift``: the fingers' (m; used when the arm does not lift). Same ``pieces``,
    ``reference``, ``sample``, ``drawing_mask`` and ``duration`` as a :class:`Trajectory`.
    """

    def __init__(self, units, x0, speed: float, ramp: float, corner: float, *,
                 arm_speed: float, lift: float, hand_lift: float, settle_s: float,
                 press: float = 0.0):
        x0 = np.asarray(x0, float)
        self.z, self.speed = float(x0[2]), float(speed)
        self.sections: list[tuple[float, float, object, np.ndarray | None, str | None]] = []
        self.pieces: list[Piece] = []
        r, o, t = x0.copy(), np.zeros(3), 0.0
        self.lift, self.hand_lift = float(lift), float(hand_lift if lift <= 0 else 0.0)
        self.arm_speed, self.settle_s = float(arm_speed), float(settle_s)
        for off, strokes in units:
            o_b = np.array([off[0], off[1], -float(press) if lift > 0 else 0.0], float)
            for st in strokes:
                r_b = np.array([*(st.start() - o_b[:2]), self.z])
                t = self._up(t, r, o, r_b, o_b)
                tr = Trajectory([st.transformed(1.0, -o_b[:2])], st.start() - o_b[:2],
                                self.z, speed, ramp, corner)
                self.sections.append((t, t + tr.duration, tr, o_b, st.label))
                self.pieces.append(Piece(True, st.label, 0.0, 0.0, t, t + tr.duration))
                t += tr.duration
                r, o = np.array([*(st.end() - o_b[:2]), self.z]), o_b
        t = self._up(t, r, o, r, o, settle=False)  # lift off at the end
        self.duration = t

    def _up(self, t, r_a, o_a, r_b, o_b, settle: bool = True) -> float:
        h = self.lift or self.hand_lift
        v_up = self.arm_speed if self.lift > 0 else self.speed
        T_l = max(T_MIN, math.pi * h / (2 * v_up)) if h > 0 else 0.0
        da, df = float(np.linalg.norm(o_b - o_a)), float(np.linalg.norm(r_b - r_a))
        T_a = max(T_MIN, math.pi * da / (2 * self.arm_speed)) if da > 1e-12 else 0.0
        T_f = max(T_MIN, math.pi * df / (2 * self.speed)) if df > 1e-12 else 0.0
        if not settle:  # the final lift: up only
            T_a = T_f = 0.0
        sec = _Up(t, r_a.copy(), o_a.copy(), r_b.copy(), o_b.copy(), self.lift,
                  self.hand_lift, T_l or 1e-9, T_a or 1e-9, T_f or 1e-9,
                  self.settle_s if settle else 0.0)
        if not settle:  # stay up: the lower phase never comes
            sec.T_l, dur = T_l or 1e-9, T_l
        else:
            dur = sec.duration
        self.sections.append((t, t + dur, sec, None, None))
        self.pieces.append(Piece(False, None, 0.0, 0.0, t, t + dur))
        return t + dur

    # ------------------------------------------------------------------ sampling
    def _parts(self, t: np.ndarray):
        """(r + o, r' + o', o, pen down) at times t: (n, 3), (n, 3), (n, 3), (n,)."""
        t = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.duration)
        starts = np.array([s[0] for s in self.sections])
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)
        x, xd, o = np.zeros((len(t), 3)), np.zeros((len(t), 3)), np.zeros((len(t), 3))
        down = np.zeros(len(t), bool)
        for i in np.unique(idx):
            m = idx == i
            t0, t1, sec, off, _ = self.sections[i]
            if isinstance(sec, _Up):
                r, dr, oo, do = sec.sample(np.minimum(t[m], t1))  # the final lift stays up
                x[m], xd[m], o[m] = r + oo, dr + do, oo
            else:
                p, v = sec.sample(t[m] - t0)
                x[m], xd[m], o[m] = p + off, v, off
                down[m] = True
        return x, xd, o, down

    def sample(self, t):
        x, xd, _, _ = self._parts(t)
        return x, xd

    def reference(self, t: float):
        x, xd = self.sample(np.array([t]))
        return x[0], xd[0]

    def arm_offset(self, t: float) -> np.ndarray:
        return self._parts(np.array([t]))[2][0]

    def pen_down(self, t: float) -> bool:
        return bool(self._parts(np.array([t]))[3][0])

    drawing_mask = Trajectory.drawing_mask  # the same rule over this timeline's pieces

    def arm_plan(self) -> list[tuple[float, float, np.ndarray]]:
        if self.lift <= 0 and not any(
                isinstance(s[2], _Up) and np.linalg.norm(s[2].o_b - s[2].o_a) > 0
                for s in self.sections):
            return []
        out = []
        for _, _, sec, _, _ in self.sections:
            if isinstance(sec, _Up):
                if sec.T_s == 0 and sec.T_m <= 3e-9:  # the final lift
                    if sec.h_arm > 0:
                        out.append((sec.t0, sec.T_l, sec.o_a + [0.0, 0.0, sec.h_arm]))
                    continue
                out += sec.moves()
        return out


def unit_offsets(units: list[list[Stroke]], centre_xy, bbox) -> list[np.ndarray]:
    """The arm offset of each unit: its bounding-box centre less the reach box's centre."""
    out = []
    for u in units:
        lo, hi = bbox(u)
        out.append((lo + hi) / 2 - np.asarray(centre_xy, float))
    return out
