"""The click commands ``jacctl ablate`` and ``jacctl report`` (see docs/evaluation.md)."""

from __future__ import annotations

import datetime as _dt
import json
import sys
from pathlib import Path

import click

from jacctl import JacctlError
from jacctl import parse_set

from . import table as tablemod
from .conditions import CONDITIONS, select
from .expand import expand_records
from .sweep import Progress, make_jobs, run_local, run_ray


def _seeds(seeds: int, first: int) -> list[int]:
    if seeds < 1:
        raise JacctlError(f"--seeds {seeds}: need at least 1")
    return list(range(first, first + seeds))


@click.command()
@click.option("--hand", help="hand plugin (default shadow)")
@click.option("--task", help="task plugin (default circle)")
@click.option("--seeds", type=int, default=5, show_default=True, help="seeds per condition")
@click.option("--first-seed", type=int, default=0, show_default=True, help="first seed")
@click.option("--jobs", "-j", type=int, default=2, show_default=True,
              help="runs at a time (worker processes or Ray CPUs)")
@click.option("--backend", type=click.Choice(["local", "ray"]), default="local",
              show_default=True, help="local worker processes, or Ray")
@click.option("--address", help="Ray cluster address (ray backend; default: a local instance)")
@click.option("--out", type=click.Path(file_okay=False),
              help="sweep folder (default runs/ablate-<time>-<hand>-<task>)")
@click.option("--duration", type=float, help="tracking time per run (s; default the task's)")
@click.option("--conditions", help="comma list of conditions (default all: "
              + ",".join(c.name for c in CONDITIONS) + ")")
@click.option("--set", "sets", multiple=True, metavar="KIND.FIELD=VALUE",
              help="override for every run, e.g. --set sensor.noise=5e-5 (repeatable)")
@click.option("--degraded-factor", type=float, default=tablemod.DEFAULT_FACTOR,
              show_default=True, help="degraded: mean above this times the full median")
@click.option("--degraded-mm", type=float, help="degraded: mean above this (mm), absolute")
@click.option("--quiet", is_flag=True, help="no progress display")
def ablate(hand, task, seeds, first_seed, jobs, backend, address, out, duration, conditions,
           sets, degraded_factor, degraded_mm, quiet):
    """Run the paper's ablations over seeds and write the table (Markdown, CSV, JSON)."""
    if jobs < 1:
        raise JacctlError(f"--jobs {jobs}: need at least 1")
    if degraded_factor <= 0 or (degraded_mm is not None and degraded_mm <= 0):
        raise JacctlError("--degraded-factor and --degraded-mm must be positive")
    if address and backend != "ray":
        raise JacctlError("--address is for --backend ray")
    if backend == "ray":
        from .sweep import _import_ray

        _import_ray()  # fail before planning anything
    conds = select(conditions)
    seed_list = _seeds(seeds, first_seed)
    base = parse_set(sets)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    default = f"ablate-{stamp}-{hand or 'shadow'}-{task or 'circle'}"
    folder = Path(out) if out else Path("runs") / default
    if (folder / "ablate.json").exists():
        raise JacctlError(f"{folder} already holds a sweep (ablate.json); choose another --out")
    job_list = make_jobs(conds, seed_list, base, hand, task, duration, folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise JacctlError(f"cannot create {folder}: {exc.strerror}") from None
    meta = {"hand": hand or "shadow", "task": task or "circle", "seeds": seed_list,
            "duration": duration, "sets": base, "backend": backend, "workers": jobs,
            "conditions": [[c.name, c.label] for c in conds],
            "degraded_factor": degraded_factor, "degraded_mm_option": degraded_mm,
            "command": "jacctl " + " ".join(sys.argv[1:]) if sys.argv else "",
            "jobs": [{"condition": j.condition, "seed": j.seed, "also": j.also,
                      "dir": str(Path(j.out).relative_to(folder))} for j in job_list]}
    (folder / "ablate.json").write_text(json.dumps(meta, indent=2) + "\n")
    progress = Progress(len(job_list), quiet=quiet)
    progress.start(f"jacctl ablate: {len(conds)} conditions x {len(seed_list)} seeds = "
                   f"{len(job_list)} runs, {jobs} at a time ({backend}), into {folder}")
    if backend == "ray":
        records = run_ray(job_list, jobs, progress, address)
    else:
        records = run_local(job_list, jobs, progress)
    records = expand_records(records)
    tab = tablemod.build(records, [(c.name, c.label) for c in conds], degraded_factor,
                         degraded_mm, meta={k: meta[k] for k in ("hand", "task", "seeds",
                                                                 "duration", "sets", "backend")})
    files = tablemod.write(tab, folder)
    click.echo(tablemod.markdown(tab))
    errors = [r for r in records if r.get("error")]
    for r in errors:
        click.echo(f"run {r['condition']} s{r['seed']} failed: {r['error']}", err=True)
    click.echo("wrote " + ", ".join(str(f) for f in files))
    if errors:
        sys.exit(1)


@click.command()
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path(file_okay=False))
@click.option("--out", type=click.Path(file_okay=False),
              help="report folder (default RUN_DIR/report, or ./report for several runs)")
@click.option("--windows", type=int, default=6, show_default=True,
              help="equal time windows of one run")
@click.option("--degraded-factor", type=float, default=tablemod.DEFAULT_FACTOR,
              show_default=True, help="several runs: degraded above this times the reference")
@click.option("--degraded-mm", type=float, help="several runs: degraded above this (mm)")
def report(run_dirs, out, windows, degraded_factor, degraded_mm):
    """Tables and figures of one run folder, several, or an ``ablate`` folder."""
    from . import report as rep

    if windows < 1:
        raise JacctlError(f"--windows {windows}: need at least 1")
    dirs = [Path(d) for d in run_dirs]
    for d in dirs:
        if not d.is_dir():
            raise JacctlError(f"{d} is not a folder")
    if len(dirs) == 1 and (dirs[0] / "ablate.json").is_file():
        meta, records = rep.ablate_records(dirs[0])
        records = expand_records(records)
        conds = [tuple(c) for c in meta["conditions"]]
        tab = tablemod.build(records, conds, degraded_factor,
                             degraded_mm, meta={k: meta.get(k) for k in
                                                ("hand", "task", "seeds", "duration", "sets")})
        dest = Path(out) if out else dirs[0] / "report"
        files = tablemod.write(tab, dest)
        click.echo(tablemod.markdown(tab))
        click.echo("wrote " + ", ".join(str(f) for f in files))
        return
    if len(dirs) == 1 and (dirs[0] / "summary.json").is_file():
        dest = Path(out) if out else dirs[0] / "report"
        data = rep.report_run(dirs[0], dest, windows)
        click.echo((dest / "report.md").read_text())
        click.echo("wrote " + ", ".join(data["files"]))
        return
    runs = []
    for d in dirs:
        runs += [d] if (d / "summary.json").is_file() else rep.find_runs(d)
    if not runs:
        raise JacctlError(f"no run folders (with summary.json) in {', '.join(map(str, dirs))}")
    records, conds = rep.group_runs(runs)
    tab = tablemod.build(records, conds, degraded_factor, degraded_mm,
                         meta={"runs": [str(r) for r in runs]})
    dest = Path(out) if out else Path("report")
    files = tablemod.write(tab, dest)
    click.echo(tablemod.markdown(tab))
    click.echo("wrote " + ", ".join(str(f) for f in files))


