"""A sweep: one job per (condition, seed), run by worker processes or on Ray.

Every job is an ordinary ``jacctl.run(...)`` call (``figures=False``) into its own run
folder, so a row of the table is exactly what independent ``jacctl run`` calls with the
same options and seeds give. Jobs whose resolved configuration is identical (``speed-1x``
is ``full``) run once and are counted under each condition.
"""

from __future__ import annotations

import os
import sys
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from jacctl import JacctlError

RAY_HINT = "pip install 'jacctl[ray]'  (or: pip install ray)"


@dataclass
class Job:
    condition: str
    seed: int
    hand: str | None
    task: str | None
    duration: float | None
    sets: dict[str, dict[str, Any]]
    out: str
    also: list[str] = field(default_factory=list)  # other conditions with the same config

    def args(self) -> dict[str, Any]:
        return {"hand": self.hand, "task": self.task, "seed": self.seed,
                "duration": self.duration, "set": self.sets, "out": self.out}


def run_job(job: Job) -> dict[str, Any]:
    """The worker: one ``jacctl.run`` without figures; never raises."""
    import jacctl

    jacctl.use_offscreen_gl_if_headless()

    t0 = time.perf_counter()
    rec: dict[str, Any] = {"condition": job.condition, "seed": job.seed, "path": job.out,
                           "also": list(job.also)}
    try:
        result = jacctl.run(**job.args(), figures=False)
        rec["summary"] = result.summary
        rec["path"] = str(result.path)
    except KeyboardInterrupt:
        rec["error"] = "interrupted"
    except JacctlError as exc:
        rec["error"] = f"{exc}"
    except Exception as exc:  # noqa: BLE001  (a bug: keep it, do not lose the other runs)
        rec["error"] = f"{exc!r}"
        rec["traceback"] = traceback.format_exc()
    rec["worker_wall_s"] = round(time.perf_counter() - t0, 3)
    return rec


def run_local(jobs: list[Job], workers: int, on_done: Callable[[dict], None]) -> list[dict]:
    """Run ``jobs`` in ``workers`` processes (in this process when ``workers`` is 1)."""
    records: list[dict] = []
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            rec = run_job(job)
            records.append(rec)
            on_done(rec)
            if rec.get("error") == "interrupted":  # Ctrl-C stops the sweep, not just one run
                raise KeyboardInterrupt
        return records
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context("spawn")  # no inherited MuJoCo / GL state
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx) as pool:
        futures = [pool.submit(run_job, job) for job in jobs]
        try:
            for fut in as_completed(futures):
                rec = fut.result()
                records.append(rec)
                on_done(rec)
        except KeyboardInterrupt:
            for f in futures:
                f.cancel()
            raise
    return records


def _import_ray():
    try:
        import ray
    except ImportError:
        raise JacctlError(f"--backend ray needs Ray, which is not installed: {RAY_HINT}") from None
    return ray


def run_ray(jobs: list[Job], workers: int, on_done: Callable[[dict], None],
            address: str | None = None) -> list[dict]:
    """Run ``jobs`` as Ray tasks (one CPU each): a local instance with ``workers`` CPUs,
    or the cluster at ``address`` (``auto`` or ``ray://host:10001``). Run folders are
    written where the task runs; the summaries come back to this process either way."""
    ray = _import_ray()
    started = not ray.is_initialized()
    if started:
        kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                              "configure_logging": False}
        env = {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
        if address:
            kw["address"] = address
        else:
            kw["num_cpus"] = max(1, workers)
        try:
            ray.init(runtime_env={"env_vars": env}, **kw)
        except Exception as exc:  # noqa: BLE001  (connection refused, bad address)
            raise JacctlError(f"cannot start or reach Ray ({address or 'local'}): {exc}") from None
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_job)
        pending = [remote.remote(job) for job in jobs]
        records = []
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            rec = ray.get(done[0])
            records.append(rec)
            on_done(rec)
        return records
    finally:
        if started:
            ray.shutdown()


class Progress:
    """One line per finished run (a live line on a terminal): count, bar, last result."""

    def __init__(self, total: int, stream=None, quiet: bool = False):
        self.total, self.done, self.t0 = total, 0, time.perf_counter()
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.quiet = quiet

    def start(self, text: str) -> None:
        if not self.quiet:
            self.stream.write(text + "\n")
            self.stream.flush()

    def __call__(self, rec: dict) -> None:
        self.done += 1
        if self.quiet:
            return
        s = rec.get("summary") or {}
        mean = (s.get("metrics") or {}).get("mean_xy_mm")
        what = rec.get("error") or s.get("status", "?")
        err = f" mean {mean:.3f} mm" if mean is not None else ""
        frac = self.done / max(self.total, 1)
        bar = "#" * int(20 * frac) + "-" * (20 - int(20 * frac))
        el = time.perf_counter() - self.t0
        eta = el / self.done * (self.total - self.done)
        line = (f"[{bar}] {self.done}/{self.total} runs  {el:5.0f} s (~{eta:.0f} s left)  "
                f"{rec['condition']} s{rec['seed']}: {what}{err}")
        if self.tty:
            self.stream.write("\r\x1b[K" + line + ("\n" if self.done == self.total else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def make_jobs(conditions: Iterable, seeds: Iterable[int], base_sets: dict, hand, task,
              duration, out: Path) -> list[Job]:
    """Plan every (condition, seed) before anything runs: a bad option fails here, once.
    Jobs with the same resolved configuration are merged (see the module docstring)."""
    import jacctl
    from jacctl import to_toml

    from .conditions import resolve

    pm = jacctl.PluginManager()
    names = {"hand": hand, "task": task}
    base_run = {k: dict(v) for k, v in base_sets.items()}
    if duration is not None:
        base_run.setdefault("run", {})["duration"] = duration
    base = jacctl.plan(names, None, base_run, pm)
    speed = getattr(base.configs["task"], "speed", None)
    jobs: list[Job] = []
    seen: dict[str, Job] = {}
    for cond in conditions:
        sets = resolve(cond, base_sets, speed)
        for seed in seeds:
            full = {k: dict(v) for k, v in sets.items()}
            full.setdefault("run", {})["seed"] = seed
            if duration is not None:
                full["run"]["duration"] = duration
            key = to_toml(jacctl.plan(names, None, full, pm).tables())
            if key in seen:
                seen[key].also.append(cond.name)
                continue
            job = Job(cond.name, seed, hand, task, duration, sets,
                      str(out / cond.name / f"s{seed}"))
            seen[key] = job
            jobs.append(job)
    return jobs
