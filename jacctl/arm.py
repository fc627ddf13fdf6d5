"""The arm's part of the loop: the task's planned moves, the hand frame, what a move does to J.

The paper's arm "moved the hand between letters and did nothing else" while "the Jacobian
estimate persisted across the repositioning". :class:`ArmStage` is that, as one object
the loop calls:

* **Moves.** At tracking start the task is told what the arm can do
  (:meth:`Task.use_arm`) and plans its pen lifts and letter-to-letter moves
  (:meth:`Task.arm_plan`: ``(t0, duration, offset)`` in tracking time); :meth:`act`
  starts each move on the arm when its ``t0`` comes.
* **The hand frame.** With the base at offset ``o`` (:meth:`Arm.where`, measured) and the
  plan's offset ``o*(t)`` (:meth:`Task.arm_offset`), the fingers see::

      x_h  = x  - o        # the tip relative to the base: what the fingers move
      x*_h = x* - o*(t)    # the fingers' part of the reference

  so J (fingers -> tip) is the same before and after a move (a rigid translation of the
  base does not change it); the controller and the estimator work on ``x_h``.
* **Busy.** While a move runs (:meth:`busy`) the estimator does not learn (the tip's
  motion then is the arm's, not the fingers'), the outlier gate is off and the divergence
  timer does not count: an arm move is never "divergence". The rest of ``settle_s`` after a
  move, pen down, is not busy: there the estimator learns what the paper's contact does
  to J (with the settle frozen too, fingers-only Shadow in xyz lost the pen on the first
  stroke after touching down, seed 0; learning through it, it completed).
* **What a move changes in J.** J is held through the move, so what it changes shows up
  as what the estimator relearns after it. Per move, over ``window_s`` of writing::

      dJ_after  = ||J(t_w + w) - J(t_w)||_F / ||J(t_w)||_F   # t_w: writing again
      dJ_before = ||J(t_0) - J(t_0 - w)||_F / ||J(t_0)||_F   # the same span before the move

  ``dJ_before`` is the estimator's own drift while writing, the scale ``dJ_after`` is read
  against (``summary.json`` ``arm.moves``).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from .interfaces import Arm, ArmInfo, Task


def _rel(a: np.ndarray, b: np.ndarray) -> float | None:
    n = float(np.linalg.norm(b))
    return None if n == 0 else round(float(np.linalg.norm(a - b)) / n, 5)


class ArmStage:
    """Runs the task's arm plan on ``arm`` (None: no arm) and keeps the hand frame."""

    def __init__(self, arm: Arm | None, window_s: float = 2.0):
        self.arm, self.window = arm, float(window_s)
        self.info: ArmInfo = arm.info if arm is not None else ArmInfo()
        self.plan: list[tuple[float, float, np.ndarray]] = []
        self.task: Task | None = None
        self._next = 0
        self._hist: deque[tuple[float, np.ndarray]] = deque()
        self.moves: list[dict] = []
        self._open: list[dict] = []  # moves still waiting for their J after
        self._down_seen = True  # the pen wrote since the last move began

    def tell(self, task: Task) -> None:
        """Before the task is reset: what the arm can do (as it says once open)."""
        if self.arm is not None:
            self.info = self.arm.info
        if hasattr(task, "use_arm"):
            task.use_arm(self.info)

    def start(self, task: Task) -> None:
        """After the task is reset: take its plan of moves."""
        self.task = task
        self.plan = list(task.arm_plan()) if self.arm is not None and \
            hasattr(task, "arm_plan") else []
        self._next = 0

    def offset(self) -> np.ndarray:
        """The base offset as the arm measures it now (zeros with no arm)."""
        return np.zeros(3) if self.arm is None else np.asarray(self.arm.where(), float)

    def planned(self, ts: float) -> np.ndarray:
        """The plan's offset at tracking time ``ts`` (zeros before tracking or with no plan)."""
        if self.task is None or not self.plan:
            return np.zeros(3)
        return np.asarray(self.task.arm_offset(ts), float)

    def planned_velocity(self, ts: float, h: float = 1e-3) -> np.ndarray:
        """The plan's offset velocity at ``ts`` (central difference over ``h`` s): the part of
        the reference velocity the arm, not the fingers, makes."""
        if self.task is None or not self.plan:
            return np.zeros(3)
        return (self.planned(ts + h) - self.planned(max(ts - h, 0.0))) / (ts + h - max(ts - h,
                                                                                         0.0))

    def fingers(self, ts: float, x_ref: np.ndarray, xdot_ref: np.ndarray):
        """The fingers' part of a reference at ``ts``: ``x* - o*(ts)``, ``xdot* - o*'(ts)``."""
        if self.task is None or not self.plan:
            return x_ref, xdot_ref
        return x_ref - self.planned(ts), xdot_ref - self.planned_velocity(ts)

    def busy(self, ts: float | None) -> bool:
        """A move is under way or settling at tracking time ``ts`` (None: before tracking)."""
        if self.arm is None or ts is None:
            return False
        if self.arm.moving():
            return True
        return any(t0 - 1e-9 <= ts <= t0 + d for t0, d, _ in self.plan)

    def act(self, ts: float, J: np.ndarray) -> None:
        """Start the moves due at tracking time ``ts``; keep J for the per-move record."""
        self._hist.append((ts, J.copy()))
        if self.task is not None and self.task.pen_down(ts):
            self._down_seen = True
        while len(self._hist) > 2 and ts - self._hist[1][0] >= self.window:
            self._hist.popleft()
        while self._next < len(self.plan) and ts >= self.plan[self._next][0] - 1e-9:
            t0, d, target = self.plan[self._next]
            self.arm.move(np.asarray(target, float), d)
            self._next += 1
            # one record per pen-up transition (lift, move, lower: no writing between)
            if self.moves and not self._down_seen:
                self.moves[-1]["_t_w"] = t0 + d
                self.moves[-1]["offset_mm"] = [round(1e3 * float(v), 3) for v in target]
                continue
            old_t, old_J = self._hist[0]
            rec = {"t_start_s": round(t0, 3), "offset_mm": [round(1e3 * float(v), 3)
                                                            for v in target],
                   "dJ_before": _rel(J, old_J) if ts - old_t >= 0.5 * self.window else None,
                   "dJ_after": None, "_J0": J.copy(), "_t_w": t0 + d}
            self.moves.append(rec)
            self._open.append(rec)
            self._down_seen = False
        for rec in list(self._open):
            if "_Jw" not in rec and ts >= rec["_t_w"] and self.task.pen_down(ts):
                rec["_Jw"], rec["_tw_seen"] = J.copy(), ts
            if "_Jw" in rec and ts >= rec["_tw_seen"] + self.window:
                rec["dJ_after"] = _rel(J, rec["_Jw"])
                rec["dJ_move"] = _rel(rec["_Jw"], rec["_J0"])  # 0: J held through the move
                self._open.remove(rec)

    def summary(self) -> dict:
        """``summary.json`` ``arm``: its info and every transition with its J record."""
        if self.arm is None:
            return {}
        moves = [{k: v for k, v in m.items() if not k.startswith("_")} for m in self.moves]
        after = [m["dJ_after"] for m in moves if m.get("dJ_after") is not None]
        before = [m["dJ_before"] for m in moves if m.get("dJ_before") is not None]
        return {"arm": {
            "moves": len(self.plan), "transitions": moves,
            "window_s": self.window,
            "dJ_after_median": float(np.median(after)) if after else None,
            "dJ_before_median": float(np.median(before)) if before else None,
        }}
