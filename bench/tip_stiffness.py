"""How stiffly a simulated hand's grip holds the pen tip, and what the sheet pushes with
(prints, asserts nothing): is a failure on paper the grip's give or the writing motion?

    python bench/tip_stiffness.py --hand wuji --seed 1
    python bench/tip_stiffness.py --hand orca-sim --seed 1 --set hand.paper_press=0.001

From the grip (``hand.open`` with the seed's start noise, then ``--hold`` s held, 8 by
default: the grip creeps at first), a force F along x, then y, is applied at the tip
(``xfrc_applied`` on the pen: F and the moment that puts it at the tip) for 1.5 s with the
commands held, and the tip's displacement from just before is read: k = F / d per axis,
for F of 1, 3, 10 and 30 mN. Then the hand's sheet (``--surface paper``, the hand's
``paper_press``; no arm) comes up as at tracking start and the contact force on the tip is
read every 0.5 s: normal and tangential (N).
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

from jacctl import PluginManager, build_config, parse_set


def open_hand(name: str, seed: int, sets: dict):
    factory = PluginManager().get("hand", name).factory
    hand = factory(build_config(factory.Config, sets, "hand"))
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[0])  # as a run
    return hand, hand.open(rng)


def stiffness(hand, forces=(0.001, 0.003, 0.01, 0.03)) -> list[tuple[int, float, np.ndarray]]:
    """(axis, F, tip displacement) for each lateral force at the tip, commands held."""
    d, pen = hand.data, hand.pen_body
    out = []
    for ax in (0, 1):
        for F in forces:
            tip = hand.true_tip().copy()
            f = np.zeros(3)
            f[ax] = F
            d.xfrc_applied[pen, :3] = f
            d.xfrc_applied[pen, 3:] = np.cross(tip - d.xipos[pen], f)
            hand.advance(hand.time + 1.5)
            out.append((ax, F, hand.true_tip() - tip))
            d.xfrc_applied[pen] = 0.0
            hand.advance(hand.time + 1.5)
    return out


def sheet_force(hand, reads: int = 4) -> list[tuple[float, float, float]]:
    """(time, normal, tangential) contact force of the sheet on the tip (N), every 0.5 s."""
    m, d = hand.model, hand.data
    hand.on_phase("track")
    f6, out = np.zeros(6), []
    for _ in range(reads):
        hand.advance(hand.time + 0.5)
        n = t = 0.0
        for i in range(d.ncon):
            c = d.contact[i]
            if hand.paper_geom in (c.geom1, c.geom2):
                mujoco.mj_contactForce(m, d, i, f6)
                n, t = n + abs(f6[0]), t + float(np.hypot(f6[1], f6[2]))
        out.append((hand.time, n, t))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hand", default="shadow")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--hold", type=float, default=8.0, help="grip held before (s)")
    ap.add_argument("--set", dest="sets", action="append", default=[])
    args = ap.parse_args()
    sets = parse_set(args.sets).get("hand", {})
    hand, info = open_hand(args.hand, args.seed, sets)
    hand.command(info.q_grip)
    hand.advance(hand.time + args.hold)
    print(f"{args.hand}, seed {args.seed}: tip stiffness in the grip, commands held")
    for ax, F, dx in stiffness(hand):
        k = F / max(abs(float(dx[ax])), 1e-9)
        print(f"  F {1e3 * F:4.0f} mN along {'xy'[ax]}: tip moves {np.round(1e3 * dx, 4)} mm, "
              f"k {k:.0f} N/m")
    hand.close()
    hand, info = open_hand(args.hand, args.seed, {**sets, "surface": "paper"})
    hand.command(info.q_grip)
    hand.advance(hand.time + args.hold)
    for when, n, t in sheet_force(hand):
        print(f"  sheet on the tip at {when:.1f} s: normal {n:.4f} N, tangential {t:.4f} N")
    hand.close()


if __name__ == "__main__":
    main()
