"""``state.csv``: the simulation state at every logged step, what ``jacctl replay`` needs.

steps.csv has the commanded and measured joints, which do not fix the scene: the pen is
a free body and the paper a mocap body. ``state.csv`` adds, per step, the step's time
``t`` (as in steps.csv), the simulation time, the whole ``qpos`` and the mocap bodies'
positions and orientations. Written only for hands with MuJoCo ``model`` and ``data``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

FILE = "state.csv"


class StateLog:
    """Per-step observer that appends the hand's MuJoCo state to ``state.csv``."""

    def __init__(self):
        self.f = None
        self.off = False

    def __call__(self, step, parts) -> None:
        if self.off:
            return
        hand = parts["hand"]
        model, data = getattr(hand, "model", None), getattr(hand, "data", None)
        if self.f is None:
            run_dir = getattr(hand, "run_dir", None)
            if model is None or data is None or run_dir is None or not hasattr(data, "qpos"):
                self.off = True
                return
            self.f = open(Path(run_dir) / FILE, "w")
            cols = (["t", "time"] + [f"qpos{i}" for i in range(model.nq)]
                    + [f"mocap{i}_{a}" for i in range(model.nmocap) for a in "xyz"]
                    + [f"mocap{i}_q{a}" for i in range(model.nmocap) for a in "wxyz"])
            self.f.write(",".join(cols) + "\n")
            self.fmt = ",".join(["%.9g"] * len(cols)) + "\n"
        row = np.concatenate([[step.t, data.time], data.qpos, data.mocap_pos.ravel(),
                              data.mocap_quat.ravel()])
        self.f.write(self.fmt % tuple(row))

    def close(self) -> None:
        if self.f is not None:
            self.f.close()
            self.f = None


def load_state(run_dir: str | Path, nq: int, nmocap: int):
    """``(t, qpos, mocap_pos, mocap_quat)`` arrays from a run folder's ``state.csv``; a torn
    last line (a run killed mid-write) is dropped."""
    path = Path(run_dir) / FILE
    rows = []
    with open(path) as f:
        header = f.readline().strip().split(",")
        if len(header) != 2 + nq + 7 * nmocap:
            raise ValueError(f"{path}: {len(header)} columns, the scene needs "
                             f"{2 + nq + 7 * nmocap} (another hand or model?)")
        for line in f:
            vals = line.strip().split(",")
            if len(vals) != len(header):
                break
            try:
                rows.append([float(v) for v in vals])
            except ValueError:
                break
    a = np.array(rows).reshape(-1, len(header))
    n = len(a)
    return (a[:, 0], a[:, 2:2 + nq], a[:, 2 + nq:2 + nq + 3 * nmocap].reshape(n, nmocap, 3),
            a[:, 2 + nq + 3 * nmocap:].reshape(n, nmocap, 4))
