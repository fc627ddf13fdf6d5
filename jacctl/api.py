"""Run a writing session by plugin names: what ``jacctl run`` and ``import jacctl`` use.

Configuration is merged per kind, later sources winning:

1. the plugin's ``Config`` defaults;
2. the hand's recommendations for the chosen plugins (``Hand.recommended``: gains
   that suit this embodiment, e.g. ``{"estimator.rls": {"r": 0.01}}``);
3. the TOML run file (``[estimator] name = "rls"  r = 0.01``; ``[run] seed = 3``);
4. explicit arguments and ``--set kind.field=value``.

Every value is checked before the hand is opened.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from . import config as cfgmod
from .errors import ConfigError
from .loop import Loop, Outcome, RunConfig
from .metrics import tracking_metrics
from .plots import write_figures
from .plugins import KINDS, PluginManager
from .runlog import StepLog, make_run_dir, to_toml

DEFAULTS = {
    "hand": "shadow",
    "sensor": "ground-truth",
    "estimator": "rls",
    "controller": "damped-pinv",
    "task": "circle",
}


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
    for key, value in data.items():
        if key not in (*KINDS, "run") or not isinstance(value, dict):
            raise ConfigError(
                f"config file {path}: unexpected entry {key!r}; use tables "
                f"[run], [hand], [sensor], [estimator], [controller], [task]"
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


def execute(p: Plan, out: str | Path | None = None, progress=None,
            manager: PluginManager | None = None, parts: dict[str, Any] | None = None,
            figures: bool = True, on_step=None) -> Result:
    """Run the loop on plan ``p`` (built here unless ``parts`` is given); write the run folder
    (config, step log, summary and, unless ``figures`` is False, the figures).
    ``on_step(step, parts)`` is called after each logged step."""
    parts = parts or build(p, manager)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    path = make_run_dir(out, f"{stamp}-{p.names['hand']}-{p.names['task']}-s{p.run.seed}")
    (path / "config.toml").write_text(to_toml(p.tables()))
    for part in parts.values():
        part.run_dir = path
    log: StepLog | None = None

    def log_step(step):
        nonlocal log
        if log is None:
            info = loop_.info
            log = StepLog(path / "steps.csv", info.joints, info.task_axes)
        log.append(step)
        if on_step is not None:
            on_step(step, parts)

    loop_ = Loop(parts["hand"], parts["sensor"], parts["estimator"], parts["controller"],
                 parts["task"], p.run, on_step=log_step, progress=progress)
    wall0 = time.perf_counter()
    outcome = Outcome(status="aborted", reason="did not start")
    try:
        outcome = loop_.run()
    except BaseException as exc:  # the summary says why, then the error goes on to the caller
        outcome.reason = outcome.reason if outcome.steps else f"did not start: {exc}"
        raise
    finally:
        if log is not None:
            log.close()
        summary = summarize(p, outcome, time.perf_counter() - wall0, parts["task"],
                            parts["hand"], parts["sensor"])
        (path / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        if figures:
            write_figures(path)
    return Result(path, summary, outcome)


def summarize(p: Plan, outcome: Outcome, wall_s: float, task=None, hand=None,
              sensor=None) -> dict[str, Any]:
    rows = [r for r in outcome.rows if r.phase == 2]
    x_ref = np.array([r.x_ref for r in rows]).reshape(-1, 3)
    x_true = np.array([r.x_true for r in rows]).reshape(-1, 3)
    x_meas = np.array([r.x for r in rows]).reshape(-1, 3)
    truth_known = len(rows) > 0 and np.isfinite(x_true).all()
    x_best = x_true if truth_known else x_meas
    extra = {}
    if task is not None and rows:
        t = np.array([r.t for r in rows])
        extra = task.summary(t - t[0], x_ref, x_best)
        if hand is not None:
            extra.update(hand.summary(t, x_ref, x_best))
    return {
        "status": outcome.status,
        "reason": outcome.reason,
        **{k: p.names[k] for k in ("hand", "task", "sensor", "estimator", "controller")},
        "seed": p.run.seed,
        "task_axes": outcome.info.task_axes if outcome.info else None,
        "excitation_s": p.run.excitation_s,
        "tracking_s": round(outcome.tracking_s, 6),
        "wall_s": round(wall_s, 3),
        "steps": outcome.steps,
        "metrics_source": "true tip" if truth_known else "sensor",
        "metrics": tracking_metrics(x_ref, x_best),
        "sensor_metrics": tracking_metrics(x_ref, x_meas),
        "sensor_stats": sensor.summary() if sensor is not None else {},
        **extra,
        "jacctl_version": __version__,
    }


def run(
    hand: str | None = None,
    task: str | None = None,
    sensor: str | None = None,
    estimator: str | None = None,
    controller: str | None = None,
    seed: int | None = None,
    duration: float | None = None,
    config: str | Path | None = None,
    set: dict[str, dict[str, Any]] | None = None,
    out: str | Path | None = None,
    progress=None,
    manager: PluginManager | None = None,
    figures: bool = True,
) -> Result:
    """Run one session: ``jacctl.run(hand="shadow", task="circle", seed=1)``."""
    sets = {k: dict(v) for k, v in (set or {}).items()}
    if seed is not None:
        sets.setdefault("run", {})["seed"] = seed
    if duration is not None:
        sets.setdefault("run", {})["duration"] = duration
    names = dict(hand=hand, task=task, sensor=sensor, estimator=estimator, controller=controller)
    pm = manager or PluginManager()
    return execute(plan(names, config, sets, pm), out, progress, pm, figures=figures)
