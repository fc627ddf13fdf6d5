"""The true command Jacobian of a simulated hand at its grip, and a run with J held at it
(prints, asserts nothing): is a failure the estimator's or the plant's?

    python bench/command_jacobian.py --hand shadow --seed 300 --set hand.actuator=asset
    python bench/command_jacobian.py --hand shadow --seed 2203 --set hand.pen_mass=0.03 --run

The Jacobian is measured in the physics, as the grasp pipeline measures its own: from the
grip (``hand.open`` with the seed's start noise, then 2.5 s held), each command in turn is
stepped by +h and -h (0.01 rad) and held ``--settle`` s (1.5), the tip read, the command put
back and held as long; a column is the difference of the two settled tips over 2 h, each
measured from the mean of the rests either side (the grip creeps). It is the quasi-static
response: a loop at 50 Hz sees the joints' and the grip's faster part of it.

``--run``: the task then runs (``jacctl run`` with the same options) with J held at that
matrix from the first step to the last, no learning (the estimator's updates are ignored):
if the run still fails, the grip or the plant fails, not the estimate. The summary line
is the run's status and mean xy; the run folder is written under ``--out``.
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import dataclass

import numpy as np

import jacctl
from jacctl import Estimator, Plugin, PluginManager, build_config, hookimpl, parse_set


def measure(hand, info, h: float = 0.01, settle: float = 1.5) -> np.ndarray:
    """Settled finite differences of the tip (all three axes) per command (m/rad)."""
    q0 = info.q_grip.copy()

    def hold(q, s):
        hand.command(q)
        hand.advance(hand.time + s)
        return hand.true_tip().copy()

    rest = hold(q0, 2.5)
    J = np.zeros((3, info.n))
    for j in range(info.n):
        for sign in (1.0, -1.0):
            q = q0.copy()
            q[j] += sign * h
            moved = hold(q, settle)
            back = hold(q0, settle)
            J[:, j] += sign * (moved - 0.5 * (rest + back)) / (2 * h)
            rest = back
    return J


def held_estimator(J_full: np.ndarray, axes) -> type:
    """An estimator plugin whose J is ``J_full`` on ``axes`` from the start, never updated."""

    class HeldJ(Estimator):
        @dataclass(frozen=True)
        class Config:
            pass

        def __init__(self, config=None):
            self._J = J_full[list(axes)].copy()

        def reset(self, m, n):
            pass

        def update(self, qdot, xdot, qdot_meas) -> bool:
            return False

        @property
        def J(self):
            return self._J

    return HeldJ


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hand", default="shadow")
    ap.add_argument("--task", default="circle")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", dest="sets", action="append", default=[])
    ap.add_argument("--settle", type=float, default=1.5, help="hold per step (s)")
    ap.add_argument("--run", action="store_true", help="then run the task with J held at it")
    ap.add_argument("--out", default=None, help="run folder parent (default: a temp folder)")
    args = ap.parse_args()
    sets = parse_set(args.sets)
    pm = PluginManager()
    factory = pm.get("hand", args.hand).factory
    hand = factory(build_config(factory.Config, sets.get("hand", {}), "hand"))
    rng = np.random.default_rng(np.random.SeedSequence(args.seed).spawn(2)[0])  # as a run
    info = hand.open(rng)
    J = measure(hand, info, settle=args.settle)
    hand.close()
    np.set_printoptions(precision=1, suppress=True, linewidth=160)
    print(f"{args.hand}, seed {args.seed}: settled command Jacobian (mm/rad), joints "
          f"{', '.join(info.joints)}")
    print(1e3 * J)
    axes = list(info.axes)  # indices of the task axes
    print("singular values on the task axes (mm/rad):",
          np.round(1e3 * np.linalg.svd(J[axes], compute_uv=False), 2))
    if not args.run:
        return

    class Held:
        @hookimpl
        def jacctl_plugins(self):
            return [Plugin("estimator", "held-j", held_estimator(J, axes))]

    pm.register(Held())
    out = args.out or tempfile.mkdtemp(prefix="jacctl-heldJ-")
    r = jacctl.run(hand=args.hand, task=args.task, estimator="held-j", seed=args.seed,
                   set=sets, out=out, manager=pm, figures=False)
    s = r.summary
    print(f"J held at it: {s['status']} {s.get('reason', '')}, mean xy "
          f"{s['metrics'].get('mean_xy_mm', float('nan')):.3f} mm ({r.path})")


if __name__ == "__main__":
    main()
