"""Running a study on Dask: chunks of scenarios as tasks, one Parquet file per completed chunk.

By default a :class:`dask.distributed.LocalCluster` of worker processes (one
thread each) on all cores, listening on 127.0.0.1 only; with ``scheduler =
"tcp://HOST:PORT"`` the same tasks go to an existing cluster (``dask
scheduler`` and ``dask worker``). A task is :func:`zerog.study.engine.run_chunk`
over a chunk of consecutive scenario ids; its rows come back to this process,
which writes them atomically as ``chunks/chunk-NNNNNN.parquet``. A worker that
dies mid-task loses only that task, which the scheduler runs again elsewhere
(Dask retries a task whose worker died; ``retries`` covers a task that raised).
Every scenario's arithmetic depends on its own inputs only, so the table is the
same, row for row, whatever the workers, the chunking or the scheduler (the
``wall_time_s`` column aside).
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np

from ..errors import StudyError
from .results import chunk_path, done_chunks, read_chunks, read_record, write_chunk, write_results
from .spec import Study, load_study

__all__ = ["run", "StudyStopped", "default_out", "plan_table"]


class StudyStopped(KeyboardInterrupt):
    """The study was interrupted (Ctrl-C or SIGTERM); every completed chunk is kept.

    Attributes: ``done`` and ``total`` scenarios, ``out`` the folder.
    """

    def __init__(self, done: int, total: int, out: Path, signame: str = "Ctrl-C"):
        super().__init__(f"stopped by {signame}: {done} of {total} scenarios done, kept in {out}")
        self.done, self.total, self.out, self.signame = done, total, out, signame


def default_out(st: Study) -> Path:
    return Path("zerog-out") / "studies" / st.name


def plan_table(st: Study):
    """(ids, values (N, d)) of the study's plan."""
    from .sampling import sample_values

    vals = sample_values(st)
    return np.arange(len(vals)), vals


def _base_structure(st: Study):
    import copy

    from ..scenario import from_data
    from .engine import structure

    return structure(from_data(copy.deepcopy(st.base_data), file=st.base_file, base=st.base_dir))


def _record(st: Study, N: int, chunk: int, n: int, cables, columns) -> dict:
    from importlib.metadata import PackageNotFoundError, version

    from .engine import engine_for

    try:
        ver = version("zerog")
    except PackageNotFoundError:  # pragma: no cover
        ver = "unknown"
    rec = st.record()
    rec.update({"zerog_version": ver, "scenarios": N, "chunk": chunk, "joints": n,
                "cables": [k + 1 for k in cables], "objective_columns": columns,
                "engine": engine_for(st),
                "dt_s": st.dt, "engine_tolerance": st.engine_tolerance})
    return rec


class _Cluster:
    """A Dask client on a scheduler address, or on a LocalCluster of processes we own."""

    def __init__(self, workers: int | None, scheduler: str | None):
        import logging

        from dask.distributed import Client, LocalCluster

        self.cluster = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout=30)
            except (OSError, TimeoutError) as e:
                raise StudyError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({e}); expected "
                                 "the address `dask scheduler` prints, e.g. tcp://127.0.0.1:8786") from None
        else:
            n = workers or os.cpu_count() or 1
            for name in ("distributed", "distributed.nanny", "distributed.scheduler", "distributed.worker"):
                logging.getLogger(name).setLevel(logging.ERROR)
            self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)

    def nworkers(self) -> int:
        return max(1, len(self.client.scheduler_info().get("workers", {})))

    def close(self) -> None:
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


def _progress(enabled: bool, total: int, done: int):
    if not enabled:
        return None
    from rich.console import Console
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)

    class Rate(TextColumn):
        def render(self, task):  # scenarios per second since the start of this run
            from rich.text import Text

            s = task.finished_speed or task.speed
            return Text(f"{s:.3g} scenarios/s" if s else "… scenarios/s")

    p = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), Rate(""),
                 TextColumn("ETA"), TimeRemainingColumn(), TimeElapsedColumn(),
                 console=Console(stderr=True), transient=False)
    p.start()
    p.add_task("scenarios", total=total, completed=done)
    return p


def _submit_all(cl: _Cluster, st: Study, todo: dict, n: int, cables, on_done) -> None:
    """Submit every chunk ``k: (ids, values)`` of ``todo``; call on_done(k, cols) as each completes."""
    from dask.distributed import as_completed

    from .engine import run_chunk

    st_f = cl.client.scatter(st, broadcast=True)
    futs = {}
    for k, (ids, vals) in todo.items():
        f = cl.client.submit(run_chunk, st_f, ids.tolist(), vals.tolist(), n, tuple(cables), pure=False, retries=2,
                             key=f"zerog-study-{st.sha256[:12]}-{k}-{time.time_ns()}")
        futs[f] = k
    try:
        for f in as_completed(list(futs)):
            on_done(futs[f], f.result())
    except BaseException:
        for f in futs:
            f.cancel()
        raise


def run(study: Study | str | Path, out: str | Path | None = None, *, workers: int | None = None,
        scheduler: str | None = None, resume: bool = False, progress: bool = False, analyse: bool = True,
        say=None):
    """Run ``study`` (a :class:`Study`, a study file or a built-in name); return the results as a pyarrow Table.

    Parameters
    ----------
    out : the study folder (default ``zerog-out/studies/NAME``)
    workers : worker processes of the LocalCluster (default: every core); ignored with ``scheduler``
    scheduler : ``tcp://HOST:PORT`` of a running Dask scheduler
    resume : run only the chunks the folder has no file for (the study file must be the same)
    progress : show a progress bar on stderr (scenarios done, rate, ETA)
    analyse : write summary.json and the figures at the end (:mod:`zerog.study.analysis`)

    Raises
    ------
    StudyError : a bad study, a folder holding another study, an unreachable scheduler
    StudyStopped : Ctrl-C or SIGTERM; every completed chunk is kept (run again with resume=True)
    """
    st = study if isinstance(study, Study) else load_study(study)
    out = Path(out) if out is not None else default_out(st)
    ids, vals = plan_table(st)
    N = len(ids)
    n, cables = _base_structure(st)
    from .engine import objective_columns

    cols = objective_columns(st, n, cables)
    rec_old = read_record(out)
    if rec_old is not None and rec_old.get("sha256") != st.sha256:
        raise StudyError(f"{out}: holds the results of another study ({rec_old.get('name')!r}, a different study "
                         "file); expected an empty folder or this study's, choose another with --out DIR")
    if rec_old is not None and not resume and done_chunks(out):
        raise StudyError(f"{out}: holds {len(done_chunks(out))} completed chunk(s) of this study; expected "
                         "--resume to finish it (nothing is recomputed), or another --out DIR")
    from ..report.files import check_writable_dir

    check_writable_dir(out)
    state = {"done": 0}
    try:
        return _run_in(st, out, workers, scheduler, rec_old, ids, vals, N, n, cables, cols, progress, analyse, say,
                       state)
    except StudyStopped:
        raise
    except KeyboardInterrupt as e:  # running, assembling or analysing: every completed chunk is kept
        raise StudyStopped(state["done"], N, out, getattr(e, "signame", "Ctrl-C")) from None


def _run_in(st, out, workers, scheduler, rec_old, ids, vals, N, n, cables, cols, progress, analyse, say, state):
    """The body of :func:`run` once the folder is checked; ``state["done"]`` counts the completed scenarios."""
    from ..report.files import write_json

    cl = _Cluster(workers, scheduler)
    try:
        chunk = int(rec_old["chunk"]) if rec_old is not None and "chunk" in rec_old else (
            st.chunk or max(1, min(64, math.ceil(N / (4 * cl.nworkers())))))
        out.mkdir(parents=True, exist_ok=True)
        if rec_old is None:
            write_json(out / "study.json", _record(st, N, chunk, n, cables, cols))
        nchunks = math.ceil(N / chunk)
        have = done_chunks(out)
        todo = {k: (ids[k * chunk:(k + 1) * chunk], vals[k * chunk:(k + 1) * chunk])
                for k in range(nchunks) if k not in have}
        done = N - sum(len(v[0]) for v in todo.values())
        bar = _progress(progress, N, done)
        state["done"] = done

        def on_done(k, cols_k):
            write_chunk(out, k, cols_k)
            state["done"] += len(cols_k["id"])
            if bar is not None:
                bar.update(bar.task_ids[0], completed=state["done"])

        try:
            if todo:
                _submit_all(cl, st, todo, n, cables, on_done)
        finally:
            if bar is not None:
                bar.stop()
        table = read_chunks(out)
        extra = None
        if analyse:
            from .analysis import bisection_runs

            extra = bisection_runs(st, table, lambda pts, r: _run_extra(cl, st, out, pts, r, n, cables, N), say)
    finally:
        cl.close()
    import pyarrow as pa

    full = read_chunks(out, ("chunk", "extra"))
    origin = np.where(np.asarray(full.column("id")) < N, "plan", "bisection")
    full = full.append_column("origin", pa.array(origin.tolist()))
    write_results(out, full)
    if analyse:
        from .analysis import analyse as do_analysis

        summary = do_analysis(st, table, extra, out, cols)
        write_json(out / "summary.json", summary)
    return full


def _run_extra(cl: _Cluster, st: Study, out: Path, points: np.ndarray, rnd: int, n, cables, N: int):
    """Run extra scenarios (bisection round ``rnd``): ids N + 1000·rnd + i; kept as chunks/extra-RRRRRR.parquet."""
    import pyarrow.parquet as pq

    p = chunk_path(out, rnd, "extra")
    if p.is_file():
        return pq.read_table(p)
    ids = np.arange(len(points)) + N + 1000 * rnd
    got = {}
    _submit_all(cl, st, {rnd: (ids, np.asarray(points, dtype=float))}, n, cables, lambda k, c: got.update(c))
    write_chunk(out, rnd, got, "extra")
    return pq.read_table(p)


def dumps(obj) -> str:  # pragma: no cover - debugging aid
    return json.dumps(obj, indent=2, default=float)
