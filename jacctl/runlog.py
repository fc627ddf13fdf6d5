"""The run folder: ``config.toml`` (resolved), ``steps.csv`` (appended live), ``summary.json``.

``steps.csv`` is flushed every ``flush_every`` rows and on close, so a run that is
killed keeps everything up to its last flush. One row per control step:
``t, phase, valid, updated, x_ref_{x,y,z}, x_{x,y,z}, x_true_{x,y,z}, q_<joint>...,
q_cmd_<joint>..., J_<row>_<col>...`` (SI units; phase 0 settle, 1 excite, 2 track).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .errors import JacctlError
from .loop import Step


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v) if np.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(i) for i in v) + "]"
    return json.dumps(str(v))


def to_toml(tables: dict[str, dict[str, Any]]) -> str:
    """A TOML document of flat tables (the resolved run configuration)."""
    lines = []
    for name, table in tables.items():
        lines.append(f"[{name}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
        lines.append("")
    return "\n".join(lines)


class StepLog:
    """Appends :class:`Step` rows to a CSV file as the run goes."""

    def __init__(self, path: Path, joints: tuple[str, ...], axes: str, flush_every: int = 50):
        self.path, self.flush_every, self._n = path, flush_every, 0
        self._f = open(path, "w", buffering=1 << 16)
        xyz = "xyz"
        cols = ["t", "phase", "valid", "updated"]
        cols += [f"{p}_{a}" for p in ("x_ref", "x", "x_true") for a in xyz]
        cols += [f"q_{j}" for j in joints] + [f"q_cmd_{j}" for j in joints]
        cols += [f"J_{a}_{j}" for a in axes for j in joints]
        self._f.write(",".join(cols) + "\n")

    def append(self, s: Step) -> None:
        vals = np.concatenate(
            [[s.t, s.phase, s.valid, s.updated], s.x_ref, s.x, s.x_true, s.q, s.q_cmd, s.J.ravel()]
        )
        self._f.write(",".join(f"{v:.9g}" for v in vals) + "\n")
        self._n += 1
        if self._n % self.flush_every == 0:
            self._f.flush()

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()


def make_run_dir(out: str | Path | None, name: str) -> Path:
    """``out`` if given (created), else ``runs/<name>`` (made unique)."""
    if out is not None:
        path = Path(out)
    else:
        path = Path("runs") / name
        i = 1
        while path.exists():
            i += 1
            path = Path("runs") / f"{name}-{i}"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise JacctlError(f"cannot create run folder {path}: {exc.strerror}") from None
    if (path / "summary.json").exists():
        raise JacctlError(f"{path} already holds a run (summary.json); choose another --out")
    return path


def load_steps(path: str | Path) -> dict[str, np.ndarray]:
    """Read a ``steps.csv`` back as columns (for analysis and tests)."""
    path = Path(path)
    if path.is_dir():
        path = path / "steps.csv"
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}
