"""The run folder: ``config.toml`` (resolved), ``steps.csv`` (appended live), ``summary.json``.

``steps.csv`` is written every ``flush_every`` rows and on close, always in whole rows:
a write that fails (a full disk) is cut back to the last whole row and stops the run,
so a killed or failed run keeps everything up to its last write. One row per control
step: ``t, phase, valid, updated, x_ref_{x,y,z}, x_{x,y,z}, x_true_{x,y,z}, q_<joint>...,
q_cmd_<joint>..., J_<row>_<col>..., contact, arm_{x,y,z}, pen`` (SI units; phase 0 settle,
1 excite, 2 track; ``contact`` 1 where the tip touched the paper, 0 not, empty where nobody
knows; ``arm_*`` the base's offset, ``pen`` the plan's pen, 1 down and 0 up).

A folder in use holds ``.lock`` (made with an exclusive create, holding the pid); a
second run on it refuses, and so does a run on a folder that already holds run data
(``config.toml``, ``steps.csv``, ``summary.json`` or a lock left by a killed run)
unless it is asked to overwrite.

:func:`load_run` is the one reader of run folders (the report, the figures, the tests).
"""

from __future__ import annotations

import errno
import json
import os
import socket
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from .errors import JacctlError
from .loop import Step
from .plugins import hookimpl

RUN_FILES = ("config.toml", "steps.csv", "summary.json")
LOCK = ".lock"
# what --overwrite removes besides RUN_FILES: the core's figures and the ink trace
OLD_OUTPUTS = ("path.png", "error.png", "letters.png", "ink.png", "ink.csv", "page.png")


def _plain(v: Any) -> Any:
    if isinstance(v, tuple | list):
        return [_plain(i) for i in v]
    if isinstance(v, dict):
        return {k: _plain(i) for k, i in v.items()}
    if isinstance(v, np.generic):
        return v.item()
    return v


def to_toml(tables: dict[str, dict[str, Any]]) -> str:
    """A TOML document of the run's tables (written by tomli-w: every string, NaN, inf and
    64-bit integer reads back as written)."""
    return tomli_w.dumps(_plain(tables))


class StepLog:
    """Appends :class:`Step` rows to a CSV file as the run goes, in whole rows."""

    def __init__(self, path: Path, joints: tuple[str, ...], axes: str, flush_every: int = 50):
        self.path, self.flush_every = Path(path), flush_every
        self.rows = 0  # rows on disk
        self._pending: list[str] = []
        cols = ["t", "phase", "valid", "updated"]
        cols += [f"{p}_{a}" for p in ("x_ref", "x", "x_true") for a in "xyz"]
        cols += [f"q_{j}" for j in joints] + [f"q_cmd_{j}" for j in joints]
        cols += [f"J_{a}_{j}" for a in axes for j in joints]
        cols += ["contact", "arm_x", "arm_y", "arm_z", "pen"]
        self.columns = tuple(cols)
        self._fmt = ",".join(["%.9g"] * len(cols)) + "\n"
        try:
            self._fd: int | None = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC,
                                           0o644)
        except OSError as exc:
            raise JacctlError(f"cannot write {self.path}: {exc.strerror}") from None
        self._good = 0  # bytes of whole rows on disk
        self._write(",".join(cols) + "\n")

    @hookimpl(tryfirst=True)
    def jacctl_step(self, step: Step, parts: dict) -> None:
        self.append(step)

    def append(self, s: Step) -> None:
        vals = np.concatenate([(s.t, s.phase, s.valid, s.updated), s.x_ref, s.x, s.x_true,
                               s.q, s.q_cmd, s.J.ravel(), (s.contact,), s.arm, (s.pen,)])
        self._pending.append(self._fmt % tuple(vals.tolist()))
        if len(self._pending) >= self.flush_every:
            self.flush()

    def flush(self) -> None:
        if self._pending and self._fd is not None:
            n = len(self._pending)
            self._write("".join(self._pending))
            self._pending.clear()
            self.rows += n

    def _write(self, text: str) -> None:
        data = memoryview(text.encode())
        try:
            while data:
                k = os.write(self._fd, data)
                data = data[k:]
        except OSError as exc:
            try:  # whole rows only: cut back what part of this write reached the disk
                os.ftruncate(self._fd, self._good)
            except OSError:
                pass
            self._pending.clear()
            os.close(self._fd)
            self._fd = None
            raise JacctlError(f"cannot write {self.path}: {exc.strerror}; the log keeps "
                              f"its first {self.rows} rows") from None
        self._good = os.lseek(self._fd, 0, os.SEEK_CUR)

    def close(self) -> None:
        if self._fd is not None:
            try:
                self.flush()
            finally:
                if self._fd is not None:
                    os.close(self._fd)
                    self._fd = None


# ----------------------------------------------------------------------------- the folder

def _pid_alive(pid: int, host: str) -> bool:
    """Whether the lock's owner may still run (True where that cannot be told)."""
    if os.name != "posix" or host != socket.gethostname() or pid <= 0:
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


class RunFolder:
    """A run folder, locked while this process writes it. See the module docstring."""

    def __init__(self, path: Path, created: bool):
        self.path, self.created = path, created
        self.lock = path / LOCK
        self._locked = False

    @classmethod
    def create(cls, out: str | Path | None, name: str, overwrite: bool = False) -> RunFolder:
        """``out`` if given (created if missing), else a new ``runs/<name>[-k]``."""
        if out is None:
            base, k = Path("runs") / name, 1
            while True:
                path = base if k == 1 else base.with_name(f"{name}-{k}")
                try:
                    path.mkdir(parents=True)
                    break
                except FileExistsError:
                    k += 1
                except OSError as exc:
                    raise JacctlError(f"cannot create run folder {path}: {exc.strerror}") \
                        from None
            folder = cls(path, created=True)
        else:
            path = Path(out)
            if path.exists() and not path.is_dir():
                raise JacctlError(f"--out {path} is a file, not a folder")
            created = not path.exists()
            try:
                path.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise JacctlError(f"cannot create run folder {path}: {exc.strerror}") from None
            folder = cls(path, created)
        folder._acquire(overwrite)
        return folder

    def _acquire(self, overwrite: bool) -> None:
        if self.lock.exists():
            pid, host = self._owner()
            if _pid_alive(pid, host):
                raise JacctlError(f"run folder {self.path} is in use by another run (pid {pid} "
                                  f"on {host}; lock file {self.lock})")
            if not overwrite:
                raise JacctlError(f"run folder {self.path} holds a run that was killed "
                                  f"(stale {LOCK}); choose another --out or pass --overwrite")
        elif not overwrite:
            held = [f for f in RUN_FILES if (self.path / f).exists()]
            if held:
                raise JacctlError(f"run folder {self.path} already holds run data "
                                  f"({', '.join(held)}); choose another --out or pass "
                                  "--overwrite")
        if overwrite:
            try:
                self.lock.unlink(missing_ok=True)  # only a stale one reaches here
            except OSError:
                pass
        try:
            fd = os.open(self.lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            raise JacctlError(f"run folder {self.path} is in use by another run "
                              f"(lock file {self.lock})") from None
        except OSError as exc:
            raise JacctlError(f"cannot write to run folder {self.path}: {exc.strerror}") \
                from None
        try:
            os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
        finally:
            os.close(fd)
        self._locked = True
        if overwrite:
            for f in RUN_FILES + OLD_OUTPUTS:
                (self.path / f).unlink(missing_ok=True)

    def _owner(self) -> tuple[int, str]:
        try:
            pid, _, host = self.lock.read_text().strip().partition(" ")
            return int(pid), host
        except (OSError, ValueError):
            return -1, "?"

    def write_text(self, name: str, text: str) -> Path:
        """Write ``name`` in the folder (UTF-8); a failure is one JacctlError line."""
        p = self.path / name
        try:
            p.write_text(text, encoding="utf-8")
        except UnicodeEncodeError as exc:
            raise JacctlError(f"cannot write {p}: a value is not valid text ({exc.reason} "
                              f"in {exc.object[max(0, exc.start - 20):exc.end + 20]!r})") \
                from None
        except OSError as exc:
            if exc.errno == errno.ENOSPC:
                try:
                    p.unlink(missing_ok=True)  # never a half file
                except OSError:
                    pass
            raise JacctlError(f"cannot write {p}: {exc.strerror}") from None
        return p

    def release(self) -> None:
        if self._locked:
            self.lock.unlink(missing_ok=True)
            self._locked = False

    def discard(self) -> None:
        """Remove what this run wrote (for a run that never started)."""
        for f in RUN_FILES:
            (self.path / f).unlink(missing_ok=True)
        self.release()
        if self.created:
            try:
                self.path.rmdir()
            except OSError:
                pass


# ----------------------------------------------------------------------------- reading

@dataclass
class RunData:
    """A run folder read back: ``summary`` (summary.json, {} if absent), ``config``
    (config.toml as tables, {} if absent), ``steps`` (columns of steps.csv as arrays),
    ``rows`` (whole rows in steps.csv, before any phase filter)."""

    path: Path
    summary: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    steps: dict[str, np.ndarray] = field(default_factory=dict)
    rows: int = 0
    columns: tuple[str, ...] = ()


def _want(name: str, columns) -> bool:
    if columns is None:
        return True
    return any(name == c or (c.endswith("*") and name.startswith(c[:-1])) for c in columns)


def read_steps(path: str | Path, columns=None, phase: int | None = None,
               chunk: int = 5000) -> tuple[dict[str, np.ndarray], int, tuple[str, ...]]:
    """Columns of ``steps.csv`` (names; ``"J_*"`` takes a prefix; None: all), only the rows
    of ``phase`` if given, read in chunks so that only the kept values are held.

    A last line without its newline (a run killed mid-write) is skipped; any other row
    with the wrong number of fields raises :class:`JacctlError`. Returns (columns, the
    number of whole rows in the file, the header).
    """
    path = Path(path)
    if path.is_dir():
        path = path / "steps.csv"
    try:
        f = open(path, encoding="utf-8")
    except FileNotFoundError:
        raise JacctlError(f"{path} does not exist: not a run folder") from None
    with f:
        header = tuple(f.readline().rstrip("\n").split(","))
        keep = [i for i, c in enumerate(header) if _want(c, columns)]
        names = [header[i] for i in keep]
        if phase is not None and "phase" not in header:
            raise JacctlError(f"{path} has no phase column")
        ip = header.index("phase") if phase is not None else -1
        ncomma, rows, lineno = len(header) - 1, 0, 1
        for line in f:  # first pass: check and count the whole rows
            lineno += 1
            if not line.endswith("\n"):
                break  # torn last line
            if line.count(",") != ncomma:
                raise JacctlError(f"{path} line {lineno}: {line.count(',') + 1} fields, "
                                  f"expected {len(header)}")
            rows += 1
        # second pass: parse chunks into one array allocated once (no stacked copy)
        data, n, buf = np.empty((rows, len(keep))), 0, []
        f.seek(0)
        f.readline()

        def parse(lines):
            nonlocal n
            part = np.loadtxt(lines, delimiter=",", ndmin=2,
                              usecols=keep if ip < 0 else keep + [ip])
            if ip >= 0:
                part = part[part[:, -1] == phase][:, :-1]
            data[n:n + len(part)] = part
            n += len(part)

        for _, line in zip(range(rows), f):
            buf.append(line)
            if len(buf) >= chunk:
                parse(buf)
                buf = []
        if buf:
            parse(buf)
    data.resize((n, len(keep)), refcheck=False)  # in place: no view of it exists yet
    # views of one (rows, columns) array in header order: neighbouring columns such as
    # x_ref_x, x_ref_y, x_ref_z can be taken together as a view with :func:`block`
    return {c: data[:, i] for i, c in enumerate(names)}, rows, header


def block(steps: dict[str, np.ndarray], names: list[str]) -> np.ndarray:
    """Columns ``names`` of a :func:`read_steps` result as one (T, k) array: a view of the
    array read when they are neighbours in the file (no copy), else stacked."""
    keys = list(steps)
    idx = [keys.index(n) for n in names]
    base = steps[names[0]].base
    if base is not None and base.shape == (len(steps[names[0]]), len(keys)) and \
            idx == list(range(idx[0], idx[0] + len(idx))):
        return base[:, idx[0]:idx[0] + len(idx)]
    return np.column_stack([steps[n] for n in names])


def load_run(path: str | Path, columns=None, phase: int | None = None,
             steps: bool = True) -> RunData:
    """Read a run folder: summary, config and (unless ``steps`` is False) the columns of
    steps.csv (see :func:`read_steps`)::

        run = jacctl.load_run("runs/c3", columns=["t", "phase", "x_true_*"])
        run.summary["metrics"], run.config["estimator"], run.steps["x_true_x"]
    """
    path = Path(path)
    if not path.is_dir():
        raise JacctlError(f"{path} is not a run folder")
    run = RunData(path)
    sp = path / "summary.json"
    if sp.is_file():
        try:
            run.summary = json.loads(sp.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise JacctlError(f"{sp} is not valid JSON: {exc}") from None
    cp = path / "config.toml"
    if cp.is_file():
        try:
            with open(cp, "rb") as f:
                run.config = tomllib.load(f)
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise JacctlError(f"{cp} is not valid TOML: {exc}") from None
    if steps and (path / "steps.csv").is_file():
        run.steps, run.rows, run.columns = read_steps(path / "steps.csv", columns, phase)
    return run


def load_steps(path: str | Path) -> dict[str, np.ndarray]:
    """Every column of a ``steps.csv`` (or a run folder's) as arrays."""
    return read_steps(path)[0]
