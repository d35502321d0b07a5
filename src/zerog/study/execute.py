"""Running a study on Dask: chunks of scenarios as tasks, one Parquet file per completed chunk.

By default a :class:`dask.distributed.LocalCluster` of worker processes (one
thread each) on all cores, listening on 127.0.0.1 only, with TLS and
credentials made for this run alone (``Security.temporary()``: a CA, and a
key and certificate it signed, held in memory and handed to the workers): a
client must present them, so another local process cannot submit work to the
study's workers. It serves no dashboard or HTTP port unless ``dashboard=True``.
With ``scheduler = "tcp://HOST:PORT"`` (or ``tls://HOST:PORT`` and
``security``) the same tasks go to an existing cluster (``dask scheduler`` and
``dask worker``).

One run at a time per study folder: the folder's writer lock
(:func:`zerog.report.outdir.output_lock`, ``.NAME.zerog-lock`` beside it)
is held from the first check of the folder to the last file, and a second run
into the same folder is refused (:class:`~zerog.errors.OutputError` naming the
first's process). Chunk files are used only as the study's ledger records them
(:func:`zerog.study.results.check_chunk`); any other is recomputed, with a
:class:`~zerog.errors.StudyWarning` naming it. A task is :func:`zerog.study.engine.run_chunk`
over a chunk of consecutive scenario ids; its rows come back to this process,
which writes them atomically as ``chunks/chunk-NNNNNN.parquet``. A worker that
dies mid-task loses only that task, which the scheduler runs again elsewhere
(Dask retries a task whose worker died; ``retries`` covers a task that raised).
Every scenario's arithmetic depends on its own inputs only, so the table is the
same, row for row, whatever the workers, the chunking or the scheduler (the
``wall_time_s`` column aside).
"""

from __future__ import annotations

import contextlib
import fnmatch
import json
import math
import os
import re
import threading
import time
from pathlib import Path
import copy
import asyncio
import signal
import logging
import warnings
from importlib.metadata import PackageNotFoundError, version

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.text import Text

from ..errors import OutputError, StudyError, StudyWarning
from ..report.files import check_target_file, check_writable_dir
from ..report.outdir import check_run_folder, output_lock, write_run
from ..scenario import from_data
from ..report import outdir
from .results import (LEDGER, OUTPUT_PATTERNS, adopt_chunk, chunk_path, check_chunk, done_chunks, has_chunk_files,
                      read_chunks, read_ledger, read_record, results_outputs, write_chunk)
from .spec import Study, load_study
from .sampling import sample_values
from .engine import engine_for, objective_columns, run_chunk, structure
from .objectives import OBJECTIVES
from .analysis import bisection_runs, summarise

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
    vals = sample_values(st)
    return np.arange(len(vals)), vals


def _base_structure(st: Study):
    return structure(from_data(copy.deepcopy(st.base_data), file=st.base_file, base=st.base_dir))


def _record(st: Study, N: int, chunk: int, n: int, cables, columns) -> dict:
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


_ADDRESS = re.compile(r"(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.\-]+):(\d{1,5})")


def check_workers(workers) -> None:
    """``workers`` is None (every core) or a whole number ≥ 1; StudyError otherwise."""
    if workers is None:
        return
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise StudyError(f"workers = {workers!r}: expected a whole number of worker processes ≥ 1 (or None: one "
                         "per core)")


def check_scheduler(scheduler: str | None, security) -> None:
    """A scheduler address is ``tcp://HOST:PORT`` or ``tls://HOST:PORT``; ``security`` only with ``tls://``."""
    if scheduler is None:
        if security is not None:
            raise StudyError("TLS credentials (--tls-ca-file, --tls-cert, --tls-key) are for --scheduler "
                             "tls://HOST:PORT; the local cluster makes its own")
        return
    m = _ADDRESS.fullmatch(scheduler) if isinstance(scheduler, str) else None
    if not m or not 1 <= int(m.group(3)) <= 65535:
        raise StudyError(f"--scheduler {scheduler!r}: expected the address `dask scheduler` prints, tcp://HOST:PORT or "
                         "tls://HOST:PORT (PORT from 1 to 65535), e.g. tls://127.0.0.1:8786")
    if m.group(1) == "tcp" and security is not None:
        raise StudyError(f"--scheduler {scheduler}: TLS credentials were given, expected a tls://HOST:PORT address")


def security_from_files(ca_file, cert, key):
    """A :class:`distributed.security.Security` for a client of a ``dask scheduler --tls-ca-file CA --tls-cert
    CERT --tls-key KEY`` cluster (None if none is given); StudyError if only some are given or one is missing."""
    given = {"--tls-ca-file": ca_file, "--tls-cert": cert, "--tls-key": key}
    if all(v is None for v in given.values()):
        return None
    missing = [k for k, v in given.items() if v is None]
    if missing:
        raise StudyError(f"TLS needs all of --tls-ca-file, --tls-cert and --tls-key; missing {', '.join(missing)}")
    for k, v in given.items():
        if not Path(v).is_file():
            raise StudyError(f"{k} {v}: no such file; expected a PEM file")
    from distributed.security import Security

    return Security(tls_ca_file=str(ca_file), tls_client_cert=str(cert), tls_client_key=str(key),
                    require_encryption=True)


#: seconds to reach a --scheduler and hear it answer as a Dask scheduler (README "Limits")
CONNECT_TIMEOUT_S = 30.0


def probe_scheduler(scheduler: str, security=None, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Connect to ``scheduler`` and ask for its identity, all within ``timeout`` s; StudyError if nothing there
    answers as a Dask scheduler (a closed port, a server that says nothing or something else, a TLS mismatch).

    dask's Client waits past its own ``timeout`` on a server that accepts and stays silent: this bounds it."""
    from distributed.comm import connect

    async def ask():
        kw = security.get_connection_args("client") if security is not None else {}
        comm = await connect(scheduler, timeout=timeout, **kw)
        try:
            await comm.write({"op": "identity", "reply": True})
            reply = await comm.read()
        finally:
            await comm.close()
        return reply

    hint = ("expected the address `dask scheduler` prints, e.g. tcp://127.0.0.1:8786 (a TLS scheduler: "
            "tls://HOST:PORT with --tls-ca-file, --tls-cert and --tls-key)")
    try:
        reply = asyncio.run(asyncio.wait_for(ask(), timeout))
    except (asyncio.TimeoutError, TimeoutError):
        raise StudyError(f"--scheduler {scheduler}: no Dask scheduler answered within {timeout:g} s; {hint}") from None
    except Exception as e:  # distributed's comm raises OSError, CommClosedError, ssl and decoding errors
        raise StudyError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({type(e).__name__}: {e}); "
                         f"{hint}") from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise StudyError(f"--scheduler {scheduler}: the server there is not a Dask scheduler (it answered "
                         f"{str(reply)[:80]!r}); {hint}")


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored while the local cluster's processes start: they inherit it, so a Ctrl-C at the terminal (sent
    to the whole process group) stops only this process, which says so in one line and closes the cluster,
    instead of every worker printing its own KeyboardInterrupt traceback. Main thread only (elsewhere nothing
    is changed)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


class _Cluster:
    """A Dask client on a scheduler address, or on a LocalCluster of processes we own.

    The LocalCluster: TLS with temporary credentials (only this client and its workers hold them), on
    127.0.0.1, and no HTTP port (dashboard, /health, /metrics) unless ``dashboard``.
    """

    def __init__(self, workers: int | None, scheduler: str | None, security=None, dashboard: bool = False,
                 connect_timeout: float = CONNECT_TIMEOUT_S):
        import dask
        from dask.distributed import Client, LocalCluster
        from distributed.security import Security

        self.cluster = None
        self.dashboard_link = None
        if scheduler:
            probe_scheduler(scheduler, security, connect_timeout)
            try:
                self.client = Client(scheduler, timeout=connect_timeout, security=security)
            except (OSError, TimeoutError) as e:
                raise StudyError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({e}); expected "
                                 "the address `dask scheduler` prints, e.g. tcp://127.0.0.1:8786 (a TLS scheduler: "
                                 "tls://HOST:PORT with --tls-ca-file, --tls-cert and --tls-key)") from None
        else:
            n = workers or os.cpu_count() or 1
            for name in ("distributed", "distributed.nanny", "distributed.scheduler", "distributed.worker"):
                logging.getLogger(name).setLevel(logging.ERROR)
            sec = Security.temporary()
            routes = {} if dashboard else {"distributed.scheduler.http.routes": [],
                                           "distributed.worker.http.routes": []}
            with dask.config.set(routes), _sigint_ignored():  # the workers inherit it (see _sigint_ignored)
                self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                            protocol="tls://", security=sec,
                                            dashboard_address="127.0.0.1:8787" if dashboard else None,
                                            # Dask listens for HTTP in any case: a free port, closed below
                                            scheduler_kwargs=None if dashboard else {"dashboard_address":
                                                                                     "127.0.0.1:0"},
                                            silence_logs=logging.ERROR)
            self.client = Client(self.cluster, security=sec)
            if dashboard:
                self.dashboard_link = self.cluster.dashboard_link
            else:
                self._close_http()

    def _close_http(self) -> None:
        """Stop the HTTP listeners Dask starts in any case (the scheduler's on 8787, each worker's)."""
        def stop(dask_worker=None):
            if getattr(dask_worker, "http_server", None) is not None:
                dask_worker.http_server.stop()

        self.client.run(stop)
        self.client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.http_server.stop())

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

    class Rate(TextColumn):
        def render(self, task):  # scenarios per second since the start of this run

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


def check_targets(out: Path, st: Study) -> None:
    """Refuse, before anything is computed, a study folder whose output files (study.json, results.parquet,
    results.csv, summary.json, the figures, chunks/ and its files) exist as anything but regular files (a symbolic
    link, a FIFO, a folder, a device): OutputError naming the first (:func:`zerog.report.files.check_target_file`)."""
    out = Path(out)
    if not out.is_dir():
        return
    names = ["study.json", "results.parquet", "results.csv", "summary.json", "admissible_map.png"]
    names += [f"objective_{o}.png" for o in st.objectives] + [f"sobol_{o}.png" for o in OBJECTIVES]
    for nm in names:
        check_target_file(out / nm, what="study output file")
    d = out / "chunks"
    if d.is_symlink() or (d.exists() and not d.is_dir()):
        raise OutputError(f"study chunk folder {d} exists and is not a folder (or is a symbolic link); expected a "
                          "folder zerog writes its chunks in (zerog leaves it alone)", path=str(d))
    if d.is_dir():
        for f in sorted(d.iterdir()):
            if f.name.endswith((".parquet", ".jsonl")):
                check_target_file(f, what="study chunk file")


def run(study: Study | str | Path, out: str | Path | None = None, *, workers: int | None = None,
        scheduler: str | None = None, resume: bool = False, progress: bool = False, analyse: bool = True,
        say=None, security=None, dashboard: bool = False, connect_timeout: float = CONNECT_TIMEOUT_S):
    """Run ``study`` (a :class:`Study`, a study file or a built-in name); return the results as a pyarrow Table.

    Parameters
    ----------
    out : the study folder (default ``zerog-out/studies/NAME``)
    workers : worker processes of the LocalCluster (default: every core); ignored with ``scheduler``
    scheduler : ``tcp://HOST:PORT`` (or ``tls://HOST:PORT``) of a running Dask scheduler
    resume : run only the chunks the folder has no valid file for (the study file must be the same)
    progress : show a progress bar on stderr (scenarios done, rate, ETA)
    analyse : write summary.json and the figures at the end (:mod:`zerog.study.analysis`)
    say : where messages go (a callable taking a text); default: a :class:`~zerog.errors.StudyWarning`
    security : a :class:`distributed.security.Security` for a ``tls://`` scheduler
        (:func:`security_from_files`); the local cluster makes its own
    dashboard : serve the local cluster's dashboard on 127.0.0.1 (port 8787, or another if taken)
    connect_timeout : s to reach ``scheduler`` and hear it answer as a Dask scheduler (:func:`probe_scheduler`)

    Raises
    ------
    StudyError : a bad study or option, a folder holding another study (or chunks without a study.json), an
        unreachable scheduler
    OutputError : the folder is being written by another run (the message names its process)
    StudyStopped : Ctrl-C or SIGTERM; every completed chunk is kept (run again with resume=True)
    """
    check_workers(workers)
    check_scheduler(scheduler, security)
    if isinstance(connect_timeout, bool) or not isinstance(connect_timeout, (int, float)) or not (
            math.isfinite(connect_timeout) and connect_timeout > 0):
        raise StudyError(f"connect_timeout = {connect_timeout!r}: expected a time > 0 s")
    if scheduler is not None:  # before the study is built: a scheduler that does not answer costs connect_timeout
        probe_scheduler(scheduler, security, connect_timeout)
    st = study if isinstance(study, Study) else load_study(study)
    out = Path(out) if out is not None else default_out(st)
    ids, vals = plan_table(st)
    N = len(ids)
    n, cables = _base_structure(st)

    cols = objective_columns(st, n, cables)
    check_writable_dir(out)  # before a lock file is made
    check_targets(out, st)
    with _one_run_per_folder_here(out), output_lock(out):
        rec_old = read_record(out)
        if rec_old is None and has_chunk_files(out):
            raise StudyError(f"{out}: holds chunk files but no valid study.json (missing or unreadable): they cannot "
                             "be told to be this study's, and are not used; expected an empty folder or a study's "
                             "folder, choose another with --out DIR")
        if rec_old is not None and rec_old.get("sha256") != st.sha256:
            raise StudyError(f"{out}: holds the results of another study ({rec_old.get('name')!r}, a different study "
                             "file); expected an empty folder or this study's, choose another with --out DIR")
        if rec_old is not None and not resume and done_chunks(out):
            raise StudyError(f"{out}: holds {len(done_chunks(out))} completed chunk(s) of this study; expected "
                             "--resume to finish it (nothing is recomputed), or another --out DIR")
        if rec_old is not None and outdir.manifest_files(out) is None and not (out / LEDGER).exists():
            _adopt_legacy(out, st, rec_old, ids, vals, cols, say)
        # zerog.report.outdir.claim's rule, after the study's own checks (whose messages say more): a file zerog did
        # not write that an output would replace (a user's results.csv) is refused before anything runs
        check_run_folder(out, OUTPUT_PATTERNS)
        state = {"done": 0}
        try:
            return _run_in(st, out, workers, scheduler, rec_old, ids, vals, N, n, cables, cols, progress, analyse,
                           say, state, security, dashboard, connect_timeout)
        except StudyStopped:
            raise
        except KeyboardInterrupt as e:  # running, assembling or analysing: every completed chunk is kept
            raise StudyStopped(state["done"], N, out, getattr(e, "signame", "Ctrl-C")) from None


def _adopt_legacy(out: Path, st: Study, rec: dict, ids, vals, cols, say) -> None:
    """A folder an earlier zerog wrote before it kept a manifest and a chunk ledger, whose study.json is this
    study's (same SHA-256): its outputs become zerog's again (a manifest listing them), and each chunk file is
    checked against the plan as far as it can be (:func:`zerog.study.results.adopt_chunk`) and recorded in the
    ledger if it passes; a warning says so, and names each chunk that is recomputed instead."""
    chunk = rec.get("chunk")
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise StudyError(f"{out}/study.json: chunk = {chunk!r}, expected a whole number ≥ 1 (a study.json of an "
                         "earlier zerog that cannot be resumed: run the study into another --out DIR)")
    names = [p.name for p in out.iterdir() if any(fnmatch.fnmatchcase(p.name, pat) for pat in OUTPUT_PATTERNS)
             and p.name != "chunks"]
    adopted = outdir.adopt(out, names, folders=("chunks",) if (out / "chunks").is_dir() else ())
    nchunks = math.ceil(len(ids) / chunk)
    kept, redo = 0, []
    for k in sorted(done_chunks(out)):
        if k >= nchunks:
            continue  # _usable_chunks names it
        part = slice(k * chunk, (k + 1) * chunk)
        values = {p.name: vals[part, i] for i, p in enumerate(st.parameters)}
        why = adopt_chunk(out, chunk_path(out, k), st.sha256, ids[part], values, cols)
        if why is None:
            kept += 1
        else:
            redo.append(f"{chunk_path(out, k).name} ({why})")
    _warn(say, f"{out}: a study folder from a zerog that kept no manifest or chunk ledger; its study.json is this "
               f"study's, so its files ({', '.join(adopted)}) are taken as zerog's, and {kept} chunk file(s) whose ids, "
               "columns and parameter values match the plan are used (their objective values were recorded "
               "nowhere and are not checked: delete chunks/ to recompute everything)"
               + (f"; recomputing {', '.join(redo)}" if redo else ""))


_ACTIVE: set = set()  # real paths of the study folders run in this process
_ACTIVE_GUARD = threading.Lock()


@contextlib.contextmanager
def _one_run_per_folder_here(out: Path):
    """The folder lock is re-entrant within a process: two runs in threads of one process are kept apart here."""
    real = Path(os.path.realpath(out))
    with _ACTIVE_GUARD:
        if real in _ACTIVE or real in outdir._HELD:
            raise OutputError(f"output folder {out} is being written by another zerog run (process {os.getpid()}, "
                              "this one); wait for it to finish or choose another output folder", path=str(out))
        _ACTIVE.add(real)
    try:
        yield
    finally:
        with _ACTIVE_GUARD:
            _ACTIVE.discard(real)


def _warn(say, msg: str) -> None:
    if say is not None:
        say(f"warning: {msg}")
    else:
        warnings.warn(msg, StudyWarning, stacklevel=3)


def _usable_chunks(out: Path, st: Study, ids: np.ndarray, chunk: int, nchunks: int, say) -> set[int]:
    """The chunks whose file the ledger vouches for; a warning names every other chunk file (recomputed or not
    read)."""
    ledger = read_ledger(out, st.sha256)
    good = set()
    for k in sorted(done_chunks(out)):
        p = chunk_path(out, k)
        if k >= nchunks:
            _warn(say, f"{p}: not a chunk of this study's plan ({nchunks} chunks); not used")
            continue
        part = ids[k * chunk:(k + 1) * chunk]
        why = check_chunk(p, ledger.get(p.name), int(part[0]), int(part[-1]))
        if why is None:
            good.add(k)
        else:
            _warn(say, f"{p}: {why}; recomputing it")
    return good


def _run_in(st, out, workers, scheduler, rec_old, ids, vals, N, n, cables, cols, progress, analyse, say, state,
            security=None, dashboard=False, connect_timeout=CONNECT_TIMEOUT_S):
    """The body of :func:`run` once the folder is checked; ``state["done"]`` counts the completed scenarios."""
    cl = _Cluster(workers, scheduler, security, dashboard, connect_timeout)
    if cl.dashboard_link and say is not None:
        say(f"dashboard: {cl.dashboard_link}")
    extras: list = []
    try:
        chunk = int(rec_old["chunk"]) if rec_old is not None and "chunk" in rec_old else (
            st.chunk or max(1, min(64, math.ceil(N / (4 * cl.nworkers())))))
        record = [] if rec_old is not None else [("study.json", _json_bytes(_record(st, N, chunk, n, cables, cols)))]
        write_run(out, record, whole=False, folders=("chunks",))  # the folder under zerog's manifest, chunks/ its own
        nchunks = math.ceil(N / chunk)
        have = _usable_chunks(out, st, ids, chunk, nchunks, say)
        todo = {k: (ids[k * chunk:(k + 1) * chunk], vals[k * chunk:(k + 1) * chunk])
                for k in range(nchunks) if k not in have}
        done = N - sum(len(v[0]) for v in todo.values())
        bar = _progress(progress, N, done)
        state["done"] = done

        def on_done(k, cols_k):
            write_chunk(out, k, cols_k, study_sha256=st.sha256)
            state["done"] += len(cols_k["id"])
            if bar is not None:
                bar.update(bar.task_ids[0], completed=state["done"])

        try:
            if todo:
                _submit_all(cl, st, todo, n, cables, on_done)
        finally:
            if bar is not None:
                bar.stop()
        plan_files = [chunk_path(out, k) for k in range(nchunks)]
        table = read_chunks(out, files=plan_files)
        extra = None
        if analyse:
            extra = bisection_runs(st, table, lambda pts, r: _run_extra(cl, st, out, pts, r, n, cables, N, say,
                                                                        extras), say)
    finally:
        cl.close()
    import pyarrow as pa

    full = read_chunks(out, files=plan_files + extras)
    origin = np.where(np.asarray(full.column("id")) < N, "plan", "bisection")
    full = full.append_column("origin", pa.array(origin.tolist()))
    outputs = results_outputs(full)
    if analyse:
        summary, figs = summarise(st, table, extra, cols)
        outputs += figs + [("summary.json", _json_bytes(summary))]
    write_run(out, outputs, whole=False)
    return full


def _json_bytes(obj) -> bytes:
    return (json.dumps(obj, indent=2, sort_keys=False) + "\n").encode("utf-8")


def _run_extra(cl: _Cluster, st: Study, out: Path, points: np.ndarray, rnd: int, n, cables, N: int, say=None,
               used: list | None = None):
    """Run extra scenarios (bisection round ``rnd``): ids N + 1000·rnd + i; kept as chunks/extra-RRRRRR.parquet
    (reused on --resume if the ledger vouches for it). ``used`` collects the files the results take."""
    import pyarrow.parquet as pq

    p = chunk_path(out, rnd, "extra")
    ids = np.arange(len(points)) + N + 1000 * rnd
    if used is not None:
        used.append(p)
    if p.is_file():
        why = check_chunk(p, read_ledger(out, st.sha256).get(p.name), int(ids[0]), int(ids[-1]))
        if why is None:
            return pq.read_table(p)
        _warn(say, f"{p}: {why}; recomputing it")
    got = {}
    _submit_all(cl, st, {rnd: (ids, np.asarray(points, dtype=float))}, n, cables, lambda k, c: got.update(c))
    write_chunk(out, rnd, got, "extra", study_sha256=st.sha256)
    return pq.read_table(p)


def dumps(obj) -> str:  # pragma: no cover - debugging aid
    return json.dumps(obj, indent=2, default=float)
