"""Arm ``sim``: a simulated arm for every MuJoCo hand, moving the hand's mount.

Before the hand opens, the arm asks for the mount joints (:mod:`.mount`: three slides under
the hand's root, prescribed, stiff against the grip's forces); once open, ``move`` starts a
raised-cosine move of the mount in simulated time and ``where`` reports the mount's offset
now. The grip is not helped: friction at the finger pads carries the pen, as a real arm's
motion does. Between moves the mount is held at rest where the last move left it. The sheet
(``--surface paper``) comes up under the pen when the arm first sets it down, not under the
tip where the excitation left it (that touch left a mark before the text). The arm sets
the pen down for every stroke, so its press (``arm.press``, 0.75 mm) absorbs one stroke's
height drift, not a whole run's as the sheet's own 3 mm press without an arm does: on the
twin's "hello" (orca-sim through the camera at the paper's sensing) 1 mm wrote the word
10-30 % closer (mean xy) than 3 mm in each of 8 judged seeds both completed, and 0.75 mm
with the height servo below completed 60 of 60 fresh texts on three hands where 1 mm
without it completed 56 (docs/results.md, "The press and the servo as defaults").

Each lowering is guarded, as a real arm's is with a force sensor or the camera's height:
when the hand does not control the height (xy on paper) the arm goes down until the pen
touches and then ``press`` further, wherever the uncontrolled height has taken the tip
relative to the hand since the last stroke (the simulation reads that from the tip's true
height and the sheet's; the lifts and travel after it keep the same correction). Without
it, a run's height drift moved the tip off the sheet or 2 mm into it within a word.

While the pen is down the arm holds it there (``follow_s``, 0.1 s; 0 turns it off): a
height servo moves the mount up or down so that the tip stays ``press`` into the sheet
however the fingers' uncontrolled height moves it, as an arm under force control keeps a
pen on the page (the simulation servos on the tip's true height; a real arm would on its
force sensor or the camera's tip height). It moves the hand vertically only, so the tip's
path in the plane stays the fingers' (``in_hand_share`` is over the plane), and it is not a
move: the estimator keeps learning through it. Measured (docs/results.md, "The arm holds
the pen on the page"): set down once per stroke and held, the tip leaves the sheet for
0-21 % of a Wuji text's written path and the page loses that ink; with the servo none.
At the former 1 mm press the servo pushed too hard on a soft grip (orca-sim on the XC330
servos, one contact point per fingertip: the pen turned in its grip as the servo pressed
the hand down to bring a tip back, and two of three A-Z runs diverged); at 0.75 mm the
twin's XC330 alphabet completes more often with it than without it (docs/results.md).
A force-limited servo would tell a finger raising the tip from a pen turning in the grip;
this one does not.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from jacctl import Arm, ArmInfo, JacctlError, Plugin, hookimpl, param


class SimArm(Arm):
    """Simulated arm (MuJoCo hands): moves the hand's mount between letters and lifts the pen."""

    plugin_name = "sim"

    @dataclass(frozen=True)
    class Config:
        speed: float = param(0.01, "largest speed of a move (m/s)", "(0, 0.5]")
        lift: float = param(0.006, "how far a lift raises the pen between strokes (m); 0 = "
                            "the arm never lifts", "[0, 0.05]")
        settle_s: float = param(0.3, "rest after each move, pen down, before writing resumes "
                                "(s); the estimator learns through it", "[0, 10]")
        reach: float = param(0.06, "largest offset from the start in each axis (m)",
                             "(0, 0.5]")
        press: float = param(0.00075, "how far the arm presses the pen into the sheet each "
                             "time it sets it down (m); without an arm the sheet is pressed "
                             "by hand.paper_press once, for the whole run", "[0, 0.01]")
        follow_s: float = param(0.1, "time constant of the arm's height servo while the pen "
                                "is down (s): it keeps the tip pressed by "
                                "`press` however the uncontrolled height moves it; 0 = off, "
                                "the pen set down once per stroke and held there", "[0, 10]")

    def __init__(self, config: Config = Config()):
        self.config = c = config
        self.info = ArmInfo(moves=True, lift=c.lift, speed=c.speed, settle_s=c.settle_s,
                            reach=c.reach)
        self.hand = None
        self._dz = 0.0  # the height correction of the last lowering (m)
        self._down = None  # the mount's height where the last lowering left it (m)
        self._z = 0.0  # the height the plan asked of the last move (m, before corrections)

    def attach(self, hand) -> None:
        from .hand import MujocoHand

        if not isinstance(hand, MujocoHand):
            raise JacctlError(f"arm sim moves MuJoCo hands only, not {type(hand).__name__}; "
                              "use --arm none (or an arm plugin for your hardware)")
        hand.mount_joints = True

    def open(self, hand) -> None:
        self.hand = hand
        if hand.mount is None:
            raise JacctlError("arm sim: the hand opened without its mount joints")
        self._dz, self._down, self._z = 0.0, None, 0.0
        if hand.paper_geom >= 0:  # the arm, not the sheet coming up, presses the pen down
            self.info = dataclasses.replace(self.info, press=float(self.config.press))

    def move(self, offset, duration) -> None:
        o = np.asarray(offset, float)
        if o.shape != (3,) or not np.all(np.isfinite(o)):
            raise JacctlError(f"arm sim: offset {o} is not three finite numbers")
        hand = self.hand
        if self._down is not None:  # the height servo's correction since the lowering stays
            self._dz += float(self.where()[2]) - self._down
            self._down = None
        follow = False
        # setting the pen down: lower than the plan's last height (not than where the mount
        # is: the corrections can take it below the plan's writing height)
        lowering, self._z = o[2] < self._z, float(o[2])
        if self.config.lift == 0 or lowering:
            hand.raise_sheet()  # the sheet was kept away while the pen was up
            top = hand.sheet_top()
            down = float(o[2]) < self.config.lift / 2 - self.info.press  # to writing height
            if top is not None and down and "z" not in hand.axes:
                # a guarded lowering: down until the pen touches, then ``press`` further,
                # wherever the uncontrolled height has taken the tip relative to the hand
                h = float(hand.true_tip()[2]) - float(self.where()[2])
                self._dz = (top - self.info.press - h) - float(o[2])
                follow = self.config.follow_s > 0
        o = o + np.array([0.0, 0.0, self._dz])
        if np.any(np.abs(o) > self.config.reach + 1e-9):
            raise JacctlError(f"arm sim: offset {np.round(1e3 * o, 2)} mm is beyond its reach "
                              f"of {1e3 * self.config.reach:g} mm (arm.reach)")
        hand.mount.move(hand.time, o, max(float(duration), 1e-3))
        if follow:  # once down: hold the tip `press` into the sheet (the true tip's height)
            target = top - self.info.press
            tip = hand.tip_id
            hand.mount.hold_height(lambda d: float(d.site_xpos[tip][2]) - target,
                                   self.config.follow_s, self.config.speed)
            self._down = float(o[2])

    def where(self) -> np.ndarray:
        return self.hand.mount.offset(self.hand.time) if self.hand is not None else np.zeros(3)

    def moving(self) -> bool:
        return self.hand is not None and self.hand.mount.moving(self.hand.time)


@hookimpl
def jacctl_plugins():
    return [Plugin("arm", SimArm)]
