"""The ``jacctl`` command line: ``jacctl run``, ``jacctl plugins``.

User errors (:class:`jacctl.JacctlError`: bad input, an unusable folder or disk, a run
that could not start) print one line to stderr and exit 2, leaving no run folder for a
run that never started; a run that ends as "diverged" or "aborted" (Ctrl-C and SIGTERM
included) exits 1 after writing its folder and summary.
"""

from __future__ import annotations

import signal
import sys
import warnings

import click
import numpy as np

from . import __version__, api
from .check import check
from .config import describe, parse_set
from .errors import ConfigError, JacctlError
from .metrics import NAMES
from .plugins import KIND_TABLE, KINDS, PluginManager
from .runlog import to_toml


class _Progress:
    """A one-line live display: phase, simulated time, tracking error."""

    def __init__(self, stream):
        self.stream, self.last, self.tty = stream, -1.0, stream.isatty()
        self.pending: tuple | None = None  # the latest state, drawn at close if skipped

    def __call__(self, t: float, total: float, phase: str, err_mm: float) -> None:
        step = 0.2 if self.tty else 10.0
        self.pending = (t, total, phase, err_mm)
        if t - self.last < step and t < total:
            return
        self.pending = None
        self.last = t
        frac = min(t / total, 1.0) if total > 0 else 1.0
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        err = f"  error {err_mm:6.3f} mm" if phase == "track" else ""
        line = f"[{bar}] {t:6.1f}/{total:.0f} s  {phase:<6}{err}"
        if self.tty:
            self.stream.write("\r" + line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.pending is not None:  # the final state, so the bar ends where the run did
            self.last = -np.inf
            self(*self.pending)
        if self.tty and self.last >= 0:
            self.stream.write("\n")


def parse_disturb(spec: str) -> dict[str, dict[str, str]]:
    """``--disturb`` shorthand -> config overrides (hand.push_*, sensor.outliers/dropouts)."""
    kind, _, rest = spec.partition(":")
    parts = rest.split(":") if rest else []
    usage = {"push": "push:T:FX,FY,FZ[:DUR]", "outliers": "outliers:FRACTION[:SIZE_M]",
             "dropouts": "dropouts:FRACTION"}
    if kind not in usage:
        raise ConfigError(f"--disturb {spec!r}: unknown kind {kind!r}; use "
                          + ", ".join(usage.values()))
    n_ok = {"push": (2, 3), "outliers": (1, 2), "dropouts": (1, 1)}[kind]
    if not n_ok[0] <= len(parts) <= n_ok[1]:
        raise ConfigError(f"--disturb {spec!r}: expected {usage[kind]}")
    if kind == "push":
        out = {"push_at": parts[0], "push_force": parts[1]}
        if len(parts) == 3:
            out["push_s"] = parts[2]
        return {"hand": out}
    if kind == "outliers":
        return {"sensor": {"outliers": parts[0], **({"outlier_size": parts[1]}
                                                    if len(parts) == 2 else {})}}
    return {"sensor": {"dropouts": parts[0]}}


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="jacctl")
def cli():
    """Make a robot hand write with a grasped pen by learning its task Jacobian online."""


def kind_options(command):
    """``--hand``, ``--sensor``, ... : one option per plugin kind (jacctl.plugins.KIND_TABLE)."""
    for kind in reversed(KIND_TABLE):
        command = click.option(f"--{kind.name}",
                               help=f"{kind.name} plugin (default {kind.default})")(command)
    return command


@cli.command()
@kind_options
@click.option("--seed", type=int, help="random seed (default 0)")
@click.option("--duration", type=float, help="tracking time in seconds (default: the task's)")
@click.option("--out", type=click.Path(file_okay=False), help="run folder (default runs/<...>)")
@click.option("--overwrite", is_flag=True,
              help="reuse an --out folder that holds an earlier (or killed) run's data")
@click.option("--config", "config_file", type=click.Path(dir_okay=False),
              help="TOML run file with [run], [hand], [estimator], ... tables")
@click.option("--set", "sets", multiple=True, metavar="KIND.FIELD=VALUE",
              help="override one config field, e.g. --set sensor.noise=5e-5 (repeatable)")
@click.option("--text", help="what to write (tasks with a text field: letters); = --set task.text=")
@click.option("--file", "svg_file", type=click.Path(dir_okay=False),
              help="drawing to trace (svg task); = --set task.file=")
@click.option("--path-id", help="which SVG path to draw (svg task); = --set task.path_id=")
@click.option("--surface", type=click.Choice(["air", "paper"]),
              help="write in the air or on paper (simulated hands); = --set hand.surface=")
@click.option("--disturb", "disturbs", multiple=True, metavar="SPEC",
              help="push:T:FX,FY,FZ[:DUR] (a force on the pen, N, at T s), "
                   "outliers:FRACTION[:SIZE_M], dropouts:FRACTION (repeatable)")
@click.option("--no-figures", is_flag=True,
              help="skip the PNG figures in the run folder (page.png, the sheet, is kept)")
@click.option("--quiet", is_flag=True, help="no progress display")
@click.option("--video", type=click.Path(dir_okay=False),
              help="record an H.264 mp4 of the hand writing (MuJoCo hands)")
@click.option("--video-fps", type=float, help="video frames per simulated second (default 30)")
@click.option("--video-size", metavar="WxH", help="video size in pixels (default 640x480)")
@click.option("--viewer", is_flag=True, help="watch in MuJoCo's viewer (needs a display)")
@click.option("--speed", type=float, help="viewer pace: K times real time (default 1)")
@click.option("--dry-run", is_flag=True,
              help="print the resolved config and the plan; do not open the hand")
def run(hand, task, sensor, estimator, controller, arm, seed, duration, out, overwrite,
        config_file, sets, text, svg_file, path_id, surface, disturbs, no_figures, quiet,
        video, video_fps, video_size, viewer, speed, dry_run):
    """Run the loop: grip, excitation, tracking; write a run folder with its summary."""
    overrides = parse_set(sets)
    for kind, field, value in (("task", "text", text), ("task", "file", svg_file),
                               ("task", "path_id", path_id), ("hand", "surface", surface)):
        if value is not None:
            overrides.setdefault(kind, {})[field] = value
    if seed is not None:
        overrides.setdefault("run", {})["seed"] = seed
    if duration is not None:
        overrides.setdefault("run", {})["duration"] = duration
    for spec in disturbs:
        for kind, values in parse_disturb(spec).items():
            overrides.setdefault(kind, {}).update(values)
    names = dict(hand=hand, task=task, sensor=sensor, estimator=estimator, controller=controller,
                 arm=arm)
    pm = PluginManager()
    p = api.plan(names, config_file, overrides, pm)
    if dry_run:
        click.echo(plan_text(p, pm))
        return
    on_step, observers = _observers(pm, dict(video=video, fps=video_fps, size=video_size,
                                             viewer=viewer, speed=speed,
                                             track_s=p.run.duration))
    parts = api.build(p, pm)
    for obs in observers:  # before the hand opens: can this observer serve these parts?
        getattr(obs, "check", lambda parts: None)(parts)

    def announce(path):  # only once the run can start: a refusal stays one line
        click.echo(
            f"jacctl run: hand={p.names['hand']} task={p.names['task']} "
            f"sensor={p.names['sensor']} estimator={p.names['estimator']} "
            f"controller={p.names['controller']} arm={p.names['arm']} seed={p.run.seed}",
            err=True)

    progress = None if quiet else _Progress(sys.stderr)
    try:
        result = api.execute(p, out, progress, pm, parts=parts, figures=not no_figures,
                             overwrite=overwrite, raise_interrupt=False, announce=announce,
                             on_step=on_step)
    finally:
        if progress:
            progress.close()
        for obs in observers:
            getattr(obs, "close", lambda: None)()
    s = result.summary
    click.echo(f"\nstatus     {s['status']}" + (f"  ({s['reason']})" if s["reason"] else ""))
    click.echo(f"tracking   {s['tracking_s']:.1f} s after {s['excitation_s']:.1f} s excitation, "
               f"{s['steps']} steps, {s['wall_s']:.1f} s wall")
    click.echo(f"metrics    against the {s['metrics_source']}:")
    for name in NAMES:
        v = s["metrics"][name]
        click.echo(f"  {name:<12} {'-' if v is None else f'{v:8.4f}'}")
    click.echo(f"run folder {result.path}")
    if s["status"] != "completed":
        sys.exit(1)


def _observers(pm: PluginManager, options: dict):
    """Per-step observers from plugins (``jacctl_observers``) and one callback for them all;
    an option no installed plugin serves is a one-line error."""
    observers = pm.observers(options)
    for name in ("video", "viewer"):
        if options[name] and not any(name in getattr(o, "serves", ()) for o in observers):
            raise ConfigError(f"--{name} needs the jacctl_watch plugin (it ships with jacctl; "
                              f"reinstall it: pip install -e .)")

    def on_step(step, parts):
        for obs in observers:
            obs(step, parts)

    return (on_step if observers else None), observers


def plan_text(p: api.Plan, pm: PluginManager) -> str:
    """The resolved config.toml and the run's phases, durations and limits (``--dry-run``)."""
    r = p.run
    track = r.duration or pm.get("task", p.names["task"]).factory(p.configs["task"]).duration
    period = pm.get("sensor", p.names["sensor"]).factory(p.configs["sensor"]).period
    t1, t2 = r.settle_s, r.settle_s + r.sweep_s
    t3 = t2 + r.excite_settle_s
    hc = p.configs["hand"]
    lines = [to_toml(p.tables()).rstrip(), "", "# plan (simulated or wall-clock seconds)",
             f"settle   {0:7.1f} - {t1:7.1f} s  hold the grip",
             f"excite   {t1:7.1f} - {t2:7.1f} s  sweep through the grip poses, estimator on",
             f"rest     {t2:7.1f} - {t3:7.1f} s  hold q0, estimator on",
             f"track    {t3:7.1f} - {t3 + track:7.1f} s  task {p.names['task']} "
             f"({track:g} s)",
             f"limits   diverged: error above {r.diverge_mm:g} mm for {r.diverge_s:g} s; "
             f"aborted: {r.stale_periods} sensor periods ({r.stale_periods * period:.3f} s) "
             f"without a valid measurement",
             f"sensor   {p.names['sensor']}: one step per {period * 1e3:.1f} ms"]
    if hasattr(hc, "max_rate"):
        lines.append(f"hand     {p.names['hand']}: joint rate limit {hc.max_rate:g} rad/s"
                     + (f", task axes {hc.task}" if hasattr(hc, "task") else ""))
    lines.append("nothing was opened or moved (--dry-run)")
    return "\n".join(lines)


@cli.command()
@click.option("--kind", type=click.Choice(KINDS), help="only this kind")
@click.option("-v", "--verbose", is_flag=True, help="also list each plugin's config fields")
def plugins(kind, verbose):
    """List every registered hand, sensor, estimator, controller and task."""
    pm = PluginManager()
    table = pm.all()
    for k in [kind] if kind else KINDS:
        for name, plugin in sorted(table[k].items()):
            click.echo(f"{k:<10} {name:<14} {plugin.description}")
            if verbose:
                for field, default, text in describe(plugin.factory.Config):
                    click.echo(f"{'':<26}{field} = {default!r}  {text}")
    for name, why in sorted(pm.broken.items()):
        click.echo(f"{'(broken)':<10} {name:<14} {why}")


cli.add_command(check)


def _add_plugin_commands() -> None:
    """Commands contributed by plugins through the ``jacctl_commands`` hook."""
    for command in PluginManager().commands():
        if command.name not in cli.commands:
            cli.add_command(command)


def main(argv=None) -> None:
    """Console entry point: user errors become one line and exit code 2."""
    from .gl import use_offscreen_gl_if_headless

    use_offscreen_gl_if_headless()
    # a package still on a name that moved is told where it went (Python hides these)
    warnings.filterwarnings("default", message="jacctl", category=DeprecationWarning)

    def _term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _term)
    try:
        _add_plugin_commands()
        cli.main(args=argv, prog_name="jacctl", standalone_mode=False)
    except JacctlError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(1)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)


if __name__ == "__main__":
    main()
