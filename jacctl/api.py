"""Run a writing session by plugin names: what ``jacctl run`` and ``import jacctl`` use.

Configuration is merged per kind, later sources winning:

1. the plugin's ``Config`` defaults;
2. the hand's recommendations for the chosen plugins (``Hand.recommended``: gains
   that suit this embodiment, e.g. ``{"estimator.rls": {"p_init": 6e-5}}``);
3. the TOML run file (``[estimator] name = "rls"  r = 0.01``; ``[run] seed = 3``);
4. explicit arguments and ``--set kind.field=value``.

Every value is checked before the hand is opened.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import importlib.metadata
import json
import platform
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from . import config as cfgmod
from .errors import ConfigError, JacctlError
from .loop import PHASES, Loop, Outcome, RunConfig
from .metrics import tracking_metrics
from .page import write_run_page
from .plots import write_figures
from .plugins import DEFAULTS, KINDS, PluginManager, hookimpl
from .runlog import RunFolder, StepLog, block, read_steps, to_toml



@dataclass
class Plan:
    """A fully resolved run: plugin names and checked configs, nothing built yet."""

    names: dict[str, str]
    configs: dict[str, Any]  # kind -> Config instance
    run: RunConfig

    def tables(self) -> dict[str, dict[str, Any]]:
        out = {"run": dataclasses.asdict(self.run)}
        for kind in KINDS:
            out[kind] = {"name": self.names[kind], **dataclasses.asdict(self.configs[kind])}
        return out


def load_toml(path: str | Path) -> dict[str, dict[str, Any]]:
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"config file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {path} is not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"config file {path} is not a TOML text file (not UTF-8)") from None
    except OSError as exc:
        raise ConfigError(f"config file {path} cannot be read: {exc.strerror}") from None
    for key, value in data.items():
        if key not in (*KINDS, "run") or not isinstance(value, dict):
            raise ConfigError(
                f"config file {path}: unexpected entry {key!r}; use tables "
                f"[run], {', '.join(f'[{k}]' for k in KINDS)}"
            )
    return data


def plan(
    names: dict[str, str | None] | None = None,
    file: str | Path | None = None,
    sets: dict[str, dict[str, Any]] | None = None,
    manager: PluginManager | None = None,
) -> Plan:
    """Resolve names and configs from defaults, the hand, a TOML file and overrides."""
    pm = manager or PluginManager()
    layers = [load_toml(file) if file else {}, sets or {}]
    for layer in layers:
        for kind in layer:
            if kind not in (*KINDS, "run"):
                raise ConfigError(f"unknown kind {kind!r} in --set; use run, {', '.join(KINDS)}")
    chosen: dict[str, str] = {}
    for layer in layers:
        for kind in KINDS:
            if "name" in layer.get(kind, {}):
                chosen[kind] = str(layer[kind]["name"])
    for kind, name in (names or {}).items():
        if name is not None:
            chosen[kind] = name
    hand = pm.get("hand", chosen.get("hand", DEFAULTS["hand"])).factory
    if "sensor" not in chosen:  # the hand's own default: a camera on hardware
        chosen["sensor"] = getattr(hand, "default_sensor", DEFAULTS["sensor"])
        if chosen["sensor"] not in pm.all()["sensor"]:
            raise ConfigError(
                f"hand {chosen.get('hand', DEFAULTS['hand'])!r} uses sensor "
                f"{chosen['sensor']!r} by default, which is not installed; choose one with "
                f"--sensor (known: {', '.join(sorted(pm.all()['sensor']))})"
            )
    if "arm" not in chosen and "arm" in KINDS:  # the hand's own: a simulated arm in MuJoCo
        arm = getattr(hand, "default_arm", DEFAULTS["arm"])
        chosen["arm"] = arm if arm in pm.all()["arm"] else DEFAULTS["arm"]
    chosen = {kind: chosen.get(kind, DEFAULTS[kind]) for kind in KINDS}
    factories = {kind: pm.get(kind, chosen[kind]).factory for kind in KINDS}

    def merged(kind: str, recommended: dict[str, Any]) -> dict[str, Any]:
        values = dict(recommended)
        for layer in layers:
            values.update({k: v for k, v in layer.get(kind, {}).items() if k != "name"})
        return values

    hand_cfg = cfgmod.build(factories["hand"].Config, merged("hand", {}), "hand")
    rec = getattr(factories["hand"], "recommended", lambda cfg: {})(hand_cfg)
    configs = {"hand": hand_cfg}
    for kind in KINDS[1:]:
        values = merged(kind, rec.get(f"{kind}.{chosen[kind]}", {}))
        configs[kind] = cfgmod.build(factories[kind].Config, values, kind)
    run = cfgmod.build(RunConfig, merged("run", rec.get("run", {})), "run")
    return Plan(chosen, configs, run)


@dataclass
class Result:
    """What a finished (or stopped) run left: its folder, summary and the loop outcome."""

    path: Path
    summary: dict[str, Any]
    outcome: Outcome


def build(p: Plan, manager: PluginManager | None = None) -> dict[str, Any]:
    """Instantiate the plugins of plan ``p`` (nothing moves yet)."""
    pm = manager or PluginManager()
    return {kind: pm.get(kind, p.names[kind]).factory(p.configs[kind]) for kind in KINDS}


class _Callback:
    """A plain ``on_step(step, parts)`` function as a ``jacctl_step`` hook implementation."""

    def __init__(self, fn):
        self.fn = fn

    @hookimpl
    def jacctl_step(self, step, parts):
        self.fn(step, parts)


class _RunLog:
    """The run folder's ``steps.csv``, written through the ``jacctl_step`` hook (first)."""

    def __init__(self, path: Path, loop_: Loop):
        self.path, self.loop, self.log = path, loop_, None

    @hookimpl(tryfirst=True)
    def jacctl_step(self, step, parts):
        if self.log is None:
            info = self.loop.info
            self.log = StepLog(self.path, info.joints, info.task_axes)
        self.log.append(step)


def execute(p: Plan, out: str | Path | None = None, progress=None,
            manager: PluginManager | None = None, parts: dict[str, Any] | None = None,
            figures: bool = True, on_step=None, overwrite: bool = False,
            raise_interrupt: bool = True, command: list[str] | None = None,
            announce=None) -> Result:
    """Run the loop on plan ``p`` (built here unless ``parts`` is given); write the run folder
    (config, step log, summary, ``page.png`` where the paper reported contact and, unless
    ``figures`` is False, the figures).

    ``on_step(step, parts)`` is called after every logged step, as is every installed
    ``jacctl_step`` hook. A run that never started (nothing was opened) leaves no folder
    and its error goes on; ``announce(path)`` is called once the folder is ready, just
    before the hand opens. Once the hand is open the folder and an honest summary are
    always written; then Ctrl-C is re-raised (unless ``raise_interrupt`` is False, as the
    CLI does), a :class:`JacctlError` (a task's refusal, a full disk) ends the run
    "aborted" with its message, and any other exception (a bug) is re-raised.
    """
    pm = manager or PluginManager()
    parts = parts or build(p, pm)
    loop_ = Loop(parts["hand"], parts["sensor"], parts["estimator"], parts["controller"],
                 parts["task"], p.run, on_step=lambda step: pm.step(step, parts),
                 progress=progress, arm=parts.get("arm"))
    loop_.check()  # before any folder exists
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    folder = RunFolder.create(out, f"{stamp}-{p.names['hand']}-{p.names['task']}-s{p.run.seed}",
                              overwrite)
    path = folder.path
    try:
        folder.write_text("config.toml", to_toml(p.tables()))
    except BaseException:
        folder.discard()
        raise
    for part in parts.values():
        part.run_dir = path
    if announce is not None:
        announce(path)
    hooks = [_RunLog(path / "steps.csv", loop_)] + ([_Callback(on_step)] if on_step else [])
    for h in hooks:
        pm.register(h)
    wall0 = time.perf_counter()
    error: BaseException | None = None
    try:
        loop_.run()
    except BaseException as exc:  # the summary says why; what goes on is decided below
        error = exc
    finally:
        for h in hooks:
            pm.unregister(h)
    outcome = loop_.outcome
    try:
        if hooks[0].log is not None:
            hooks[0].log.close()
    except JacctlError as exc:  # the last rows could not be written
        error = error or exc
        if outcome.status == "completed":
            outcome.status, outcome.reason = "aborted", str(exc)
    if outcome.info is None:  # never started: nothing moved, leave nothing behind
        folder.discard()
        raise error if error is not None else JacctlError("the run did not start")
    try:
        summary = summarize(p, outcome, time.perf_counter() - wall0, parts["task"],
                            parts["hand"], parts["sensor"], path, command)
        summary.update(loop_.stage.summary())
        folder.write_text("summary.json", json.dumps(summary, indent=2) + "\n")
        try:
            if figures:
                write_figures(path)
            else:
                write_run_page(path)  # the written sheet is the run's output, not a figure
        except OSError as exc:  # a full disk: the summary is written, say so in one line
            raise JacctlError(f"cannot write the figures in {path}: {exc.strerror} "
                              f"(summary.json is written; status {outcome.status})") \
                from None
    finally:
        folder.release()
    if isinstance(error, KeyboardInterrupt):
        if raise_interrupt:
            raise error
    elif error is not None and not isinstance(error, JacctlError):
        raise error
    return Result(path, summary, outcome)


TRACK_COLUMNS = ("t", "x_ref_*", "x_x", "x_y", "x_z", "x_true_*")


def tracking_rows(run_dir: str | Path) -> tuple[dict[str, np.ndarray], int]:
    """The tracking rows of a run folder's ``steps.csv`` as (T,) and (T, 3) arrays
    (``t``, ``x_ref``, ``x``, ``x_true``), and the number of rows of the whole log."""
    steps, rows, _ = read_steps(Path(run_dir) / "steps.csv", TRACK_COLUMNS, phase=2)
    out = {"t": steps.get("t", np.zeros(0))}
    for k in ("x_ref", "x", "x_true"):  # views of the one array read (no copies)
        out[k] = block(steps, [f"{k}_{a}" for a in "xyz"]) if "t" in steps \
            else np.zeros((0, 3))
    return out, rows


def provenance(command: list[str] | None = None) -> dict[str, Any]:
    """Versions, the command line and the git revision of a checkout (for summary.json)."""
    versions = {"jacctl": __version__, "python": platform.python_version()}
    for dist in ("mujoco", "numpy"):
        try:
            versions[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            versions[dist] = None
    return {"versions": versions, "command": list(sys.argv if command is None else command),
            "git_revision": git_revision(Path(__file__).resolve().parent.parent)}


def git_revision(root: Path) -> str | None:
    """HEAD of the git checkout whose top level is ``root`` (``-dirty`` when tracked files
    changed), or None: jacctl installed from a wheel, or no git."""
    def git(*args):
        r = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                           timeout=5)
        return r.stdout.strip() if r.returncode == 0 else None

    try:
        top = git("rev-parse", "--show-toplevel")
        if top is None or Path(top).resolve() != root.resolve():
            return None  # not jacctl's own checkout (a venv inside another repository)
        rev = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
        return None if rev is None else rev + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def summarize(p: Plan, outcome: Outcome, wall_s: float, task=None, hand=None,
              sensor=None, run_dir: str | Path | None = None,
              command: list[str] | None = None) -> dict[str, Any]:
    """summary.json of a run, its metrics computed from the rows ``steps.csv`` holds."""
    tr, rows = tracking_rows(run_dir) if run_dir is not None and \
        (Path(run_dir) / "steps.csv").is_file() else ({"t": np.zeros(0)}, 0)
    n = len(tr["t"])
    x_ref, x_true, x_meas = (tr.get(k, np.zeros((0, 3))) for k in ("x_ref", "x_true", "x"))
    truth_known = n > 0 and np.isfinite(x_true).all()
    x_best = x_true if truth_known else x_meas
    extra = {}
    if task is not None and n:
        t = tr["t"]
        extra = task.summary(t - t[0], x_ref, x_best)
        if hand is not None:
            extra.update(hand.summary(t, x_ref, x_best))
    return {
        "status": outcome.status,
        "reason": outcome.reason,
        **{k: p.names[k] for k in ("hand", "task", "sensor", "estimator", "controller", "arm")
           if k in p.names},
        "seed": p.run.seed,
        "task_axes": outcome.info.task_axes if outcome.info else None,
        "excitation_s": p.run.excitation_s,
        "tracking_s": round(outcome.tracking_s, 6),
        "wall_s": round(wall_s, 3),
        "steps": rows,
        "phases": list(PHASES),  # steps.csv's phase column: an index into these names
        "metrics_source": "true tip" if truth_known else "sensor",
        "metrics": tracking_metrics(x_ref, x_best),
        "sensor_metrics": tracking_metrics(x_ref, x_meas),
        # the sensor's own counts, and its timing as the loop measured it from timestamps
        "sensor_stats": {**(sensor.summary() if sensor is not None else {}), **outcome.timing},
        **extra,
        "jacctl_version": __version__,
        **provenance(command),
    }


def run(
    hand: str | None = None,
    task: str | None = None,
    sensor: str | None = None,
    estimator: str | None = None,
    controller: str | None = None,
    arm: str | None = None,
    seed: int | None = None,
    duration: float | None = None,
    config: str | Path | None = None,
    set: dict[str, dict[str, Any]] | None = None,
    out: str | Path | None = None,
    progress=None,
    manager: PluginManager | None = None,
    figures: bool = True,
    on_step=None,
    overwrite: bool = False,
) -> Result:
    """Run one session: ``jacctl.run(hand="shadow", task="circle", seed=1)``.

    ``on_step(step, parts)`` is called after every logged step (``step`` a
    :class:`jacctl.Step`, ``parts`` ``{kind: plugin instance}``). Ctrl-C stops the run,
    writes its folder and summary (status "aborted"), then raises KeyboardInterrupt.
    """
    sets = {k: dict(v) for k, v in (set or {}).items()}
    if seed is not None:
        sets.setdefault("run", {})["seed"] = seed
    if duration is not None:
        sets.setdefault("run", {})["duration"] = duration
    names = dict(hand=hand, task=task, sensor=sensor, estimator=estimator, controller=controller,
                 arm=arm)
    pm = manager or PluginManager()
    return execute(plan(names, config, sets, pm), out, progress, pm, figures=figures,
                   on_step=on_step, overwrite=overwrite)
