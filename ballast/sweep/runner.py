"""Running a sweep on Dask distributed: an embedded LocalCluster, or a scheduler's address.

Every point that is not finished becomes one task (`ballast.sweep.point.execute_point`); the
tasks write into the sweep's output folder, so on a real cluster that folder (and the base
scene's files, and the folders of ``python_path``) must be visible at the same path on every
worker, and ``ballast`` must be installed there.

>>> from ballast.sweep import read_sweep, run_sweep             # doctest: +SKIP
>>> result = run_sweep(read_sweep("sweep.toml"), workers=2)     # doctest: +SKIP
>>> result.dataset["rebound"].sel(seed=1)                       # doctest: +SKIP
"""
from __future__ import annotations

import copy
import json
import os
import sys
import time
from dataclasses import dataclass, field

from .point import PointTask, execute_point, write_atomic

__all__ = ["run_sweep", "SweepResult", "SchedulerError", "plan", "point_task"]


class SchedulerError(RuntimeError):
    """The Dask scheduler given by its address could not be reached."""


@dataclass
class SweepResult:
    """What `run_sweep` did: the gathered ``dataset``, where it was saved, and the points that
    ran, were skipped (already finished) or failed (``failures``: label -> message)."""
    dataset: object
    results_file: str
    figure_file: str | None
    ran: list = field(default_factory=list)
    outputs_only: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    failures: dict = field(default_factory=dict)

    @property
    def ok(self):
        return not self.failures


def points_dir(sweep):
    return os.path.join(sweep.output_dir, "points")


def point_task(sweep, point):
    """The `PointTask` of one point (file names in the sweep's ``points/`` folder)."""
    d = points_dir(sweep)
    stem = os.path.join(d, point.key)
    attrs = {"seed": point.seed, "label": point.label(),
             "values": json.dumps(point.values, default=str)}
    return PointTask(key=point.key, label=point.label(), scene_file=stem + ".toml",
                     run_file=stem + ".h5", run_marker=stem + ".run.json",
                     result_file=f"{stem}.out-{sweep.outputs_key}.nc",
                     error_file=stem + ".error.txt", outputs=list(sweep.outputs),
                     outputs_key=sweep.outputs_key, sweep_dims=sweep.dims, attrs=attrs,
                     python_path=list(sweep.python_path))


def plan(sweep):
    """``(finished, pending)``: tasks of the points whose result exists, and of the others."""
    done, todo = [], []
    for p in sweep.points:
        t = point_task(sweep, p)
        (done if os.path.exists(t.result_file) else todo).append(t)
    return done, todo


def point_scene_text(sweep, point):
    """The point's scene as TOML; file names made absolute so it runs from anywhere."""
    import tomli_w
    data = copy.deepcopy(point.scene)
    base = os.path.dirname(os.path.abspath(sweep.scene_path))
    for table in ("spheres", "walls"):
        for block in data.get(table, []):
            for key in ("file", "structure"):
                if isinstance(block.get(key), str):
                    block[key] = os.path.join(base, os.path.expanduser(block[key]))
    head = (f"# point of the sweep {os.path.abspath(sweep.path)}: {point.label()}\n"
            f"# run it alone with: ballast run {point.key}.toml -o run.h5\n")
    return head + tomli_w.dumps(data)


def run_sweep(sweep, client=None, scheduler=None, workers=None, progress=True, figure=True,
              log=None, listen="127.0.0.1"):
    """Run every unfinished point of ``sweep`` and gather all the results.

    Parameters
    ----------
    sweep : ballast.sweep.Sweep
    client : distributed.Client or None
        Use this client; else connect to ``scheduler``, else start a LocalCluster.
    scheduler : str or None
        Address of a running Dask scheduler (``tcp://host:8786``).
    workers : int or None
        Workers of the embedded LocalCluster (one process each, one thread); default the
        number of CPUs, at most the number of points to run.
    progress : bool
        A progress bar over the points on a terminal (``log``); in a log file, a line when
        the points start and one when they end (`ballast.runfile.progress`).
    figure : bool
        Write the summary figure ``sweep.png`` next to ``sweep.nc``.
    listen : str
        Interface the embedded LocalCluster's scheduler, workers and dashboard bind to:
        ``127.0.0.1`` (default), so nothing on the network can reach them (a scheduler runs
        whatever task it is sent, without authentication; docs/security.md).

    Returns
    -------
    SweepResult
    """
    from ..runfile.progress import bar as progress_bar
    from .gather import gather, save

    log = sys.stderr if log is None else log
    os.makedirs(points_dir(sweep), exist_ok=True)
    done, todo = plan(sweep)
    by_key = {p.key: p for p in sweep.points}
    result = SweepResult(dataset=None, results_file=os.path.join(sweep.output_dir, "sweep.nc"),
                         figure_file=None, skipped=[t.label for t in done])
    for t in todo:
        text = point_scene_text(sweep, by_key[t.key])
        if _read(t.scene_file) != text:
            write_atomic(t.scene_file, lambda p, s=text: _write(p, s))
    if done:
        print(f"ballast sweep: {len(done)} of {len(sweep.points)} points already finished "
              f"(skipped)", file=log)
    if todo:
        _run_tasks(todo, result, client, scheduler, workers, progress, log, progress_bar,
                   listen)
    ds = gather(sweep)
    result.dataset = ds
    save(ds, result.results_file)
    if figure:
        from .figure import summary_figure
        fig_path = os.path.join(sweep.output_dir, "sweep.png")
        summary_figure(ds, sweep, fig_path)
        result.figure_file = fig_path
    for label, msg in result.failures.items():
        print(f"ballast sweep: FAILED {label}: {msg}", file=log)
    n_ok = int((ds["status"] == "ok").sum())
    print(f"ballast sweep: {n_ok} of {len(sweep.points)} points finished, "
          f"{len(result.failures)} failed -> {result.results_file}", file=log)
    return result


def _run_tasks(todo, result, client, scheduler, workers, progress, log, progress_bar,
               listen="127.0.0.1"):
    from ..runfile.extras import require
    require("sweep", "distributed")       # the message names the extra when it is missing
    from distributed import Client, LocalCluster, as_completed

    cluster = own_client = None
    if client is None:
        if scheduler:
            try:
                client = own_client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise SchedulerError(f"cannot reach the Dask scheduler at {scheduler}: "
                                     f"{exc}") from None
        else:
            n = workers or min(os.cpu_count() or 1, len(todo))
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   host=listen, dashboard_address=f"{listen}:0")
            client = own_client = Client(cluster)
    try:
        run_id = f"{time.time_ns():x}"
        futures = {client.submit(execute_point, t, key=f"ballast-point-{t.key}-{run_id}",
                                 pure=False, retries=0): t for t in todo}
        bar = progress_bar(len(todo), "point", desc="sweep", file=log, enabled=bool(progress))
        try:
            for fut in as_completed(futures):
                t = futures[fut]
                if fut.status == "error":          # the worker died, or the task was lost
                    exc = fut.exception()
                    out = {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                           "ran": False}
                else:
                    out = fut.result()
                if out["status"] == "ok":
                    (result.ran if out["ran"] else result.outputs_only).append(t.label)
                else:
                    result.failures[t.label] = out["error"]
                    bar.write(f"ballast sweep: point {t.label} failed: {out['error']}")
                bar.update(1)
                bar.set_postfix(ok=len(result.ran) + len(result.outputs_only),
                                failed=len(result.failures))
        finally:
            bar.close()
    except KeyboardInterrupt:
        print("\nballast sweep: interrupted; finished points are kept, rerun to continue",
              file=log)
        raise
    finally:
        if own_client is not None:
            own_client.close()
        if cluster is not None:
            cluster.close()


def _read(path):
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read()
    except OSError:
        return None


def _write(path, text):
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
