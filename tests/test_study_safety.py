"""A study folder cannot be mixed or fed, and the local cluster is the study's alone.

- two `zerog study` runs into one folder: the second is refused (exit 2) naming the first's process;
- `--resume` uses a chunk file only as the study's ledger recorded it: a replaced or appended-to chunk
  is recomputed with a warning naming it, and chunks in a folder without a valid study.json are refused;
- `zerog study check` refuses a parameter named like a results column and a requirement on a column
  the study does not make (file:line);
- the local cluster speaks TLS with credentials made for the run: another local process cannot
  submit work to it (refused without them, accepted with them); it opens no HTTP port unless asked.

Every process a test starts is stopped by its own PID; nothing else is touched.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import HANG_S

from zerog.errors import StudyError, StudyWarning
from zerog.study import loads_study

STUDY = '''
base = "paper-rig"
objectives = ["peak_error_Nm", "budget_closure_Nm"]
[set]
"trajectory.duration" = 0.3
"trajectory.samples" = 16
[plan]
type = "random"
samples = {n}
seed = {seed}
chunk = 1
[[parameter]]
name = "delta"
keys = ["rig.suspension[1].unloading_error", "rig.suspension[2].unloading_error"]
distribution = {{ type = "uniform", low = -0.01, high = 0.0 }}
'''

HEAD = 'base = "paper-rig"\n[set]\n"trajectory.duration" = 0.3\n"trajectory.samples" = 16\n'


def _cmp(a, b):
    """Tables equal row for row, every column but the wall time."""
    assert a.column_names == b.column_names
    for c in a.column_names:
        if c != "wall_time_s":
            assert a.column(c).to_pylist() == b.column(c).to_pylist(), c


@pytest.fixture(scope="module")
def plain_cluster():
    """One worker process shared by the folder tests (the cluster's own security is tested below)."""
    from dask.distributed import LocalCluster

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


@pytest.fixture(scope="module")
def done_study(tmp_path_factory, plain_cluster):
    """A finished 4-scenario study (4 one-scenario chunks): (study file, folder, table)."""
    from zerog.study import run

    tmp = tmp_path_factory.mktemp("done")
    s = tmp / "a.toml"
    s.write_text(STUDY.format(n=4, seed=1))
    table = run(s, tmp / "out", scheduler=plain_cluster, analyse=False)
    return s, tmp / "out", table


# ---------------------------------------------------------------------------
# one writer per folder
# ---------------------------------------------------------------------------


def test_second_study_into_a_running_studys_folder_is_refused(tmp_path):
    """Study A runs (CLI); while it holds its folder (A is paused with SIGSTOP the moment its lock file
    appears, so the overlap does not depend on timing), study B into the same folder exits 2 naming A's
    process. A then finishes: its study.json, chunks and results are A's alone."""
    import pyarrow.parquet as pq

    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(STUDY.format(n=3, seed=1))
    b.write_text(STUDY.format(n=5, seed=2))
    out = tmp_path / "out"
    lock = tmp_path / ".out.zerog-lock"
    cli = [sys.executable, "-m", "zerog.cli", "study"]
    pa_ = subprocess.Popen(cli + [str(a), "--out", str(out), "--workers", "1"], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.time()
        while not (lock.is_file() and lock.read_text().strip() == str(pa_.pid)) and time.time() - t0 < HANG_S:
            assert pa_.poll() is None, pa_.communicate()
            time.sleep(0.01)
        os.kill(pa_.pid, signal.SIGSTOP)
        try:
            r = subprocess.run(cli + [str(b), "--out", str(out), "--workers", "1"], capture_output=True, text=True,
                               timeout=HANG_S)
        finally:
            os.kill(pa_.pid, signal.SIGCONT)
        assert r.returncode == 2, r.stderr
        assert f"being written by another zerog run (process {pa_.pid})" in r.stderr, r.stderr
        _, err = pa_.communicate(timeout=HANG_S)
    finally:
        if pa_.poll() is None:
            pa_.kill()
            pa_.wait(HANG_S)
    assert pa_.returncode == 0, err
    rec = json.loads((out / "study.json").read_text())
    assert rec["text"] == a.read_text() and rec["scenarios"] == 3
    assert pq.read_table(out / "results.parquet").column("id").to_pylist() == [0, 1, 2]
    assert not lock.exists()


def test_second_run_in_the_same_process_is_refused(tmp_path):
    """The folder's lock is re-entrant within a process (zerog.report.outdir): a run into a folder this
    process is writing (here: holds the lock of) is refused all the same, before any cluster starts."""
    from zerog.errors import OutputError
    from zerog.report.outdir import output_lock
    from zerog.study import run

    s = tmp_path / "a.toml"
    s.write_text(STUDY.format(n=2, seed=1))
    with output_lock(tmp_path / "out"):
        with pytest.raises(OutputError, match=f"being written by another zerog run \\(process {os.getpid()}"):
            run(s, tmp_path / "out", workers=1)
    assert not (tmp_path / "out").exists()


def test_a_study_folder_is_under_zerogs_manifest(done_study):
    """Issue #21 Deliver 1: a study folder is one case of the output module's: every file the study put there is
    in .zerog-manifest.json, and chunks/ is a folder of it (its files vouched for by the ledger)."""
    from zerog.report.outdir import MANIFEST, inspect

    _, out, _ = done_study
    files = json.loads((out / MANIFEST).read_text())["files"]
    assert files["chunks"] == {"folder": True}
    assert {"study.json", "results.csv", "results.parquet"} <= set(files)
    state = inspect(out)
    assert not state.foreign and state.ours == frozenset(p.name for p in out.iterdir()) - {MANIFEST}


# ---------------------------------------------------------------------------
# --resume trusts only the ledger
# ---------------------------------------------------------------------------


def test_tampered_chunks_are_recomputed_on_resume(tmp_path, done_study, plain_cluster):
    """Chunk 1 replaced by a same-schema table with other ids and 1000× values, chunk 2 with its rows
    appended twice (duplicated ids), a stray chunk 9 copied in: --resume names each, recomputes 1 and 2,
    ignores 9, and gives the uninterrupted run's table."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    from zerog.study import run

    s, ref_out, ref = done_study
    out = tmp_path / "out"
    shutil.copytree(ref_out, out)
    for f in ("results.parquet", "results.csv"):
        (out / f).unlink()
    ch = out / "chunks"
    t1 = pq.read_table(ch / "chunk-000001.parquet")
    cols = {c: (pc.multiply(t1.column(c), 1000.0) if c.startswith("peak_error") else t1.column(c))
            for c in t1.column_names}
    cols["id"] = pa.array([40], type=t1.schema.field("id").type)
    forged = pa.table(cols)
    assert forged.schema == t1.schema
    pq.write_table(forged, ch / "chunk-000001.parquet")
    t2 = pq.read_table(ch / "chunk-000002.parquet")
    pq.write_table(pa.concat_tables([t2, t2]), ch / "chunk-000002.parquet")
    shutil.copy(ch / "chunk-000003.parquet", ch / "chunk-000009.parquet")
    with pytest.warns(StudyWarning) as w:
        table = run(s, out, scheduler=plain_cluster, resume=True, analyse=False)
    said = " | ".join(str(x.message) for x in w)
    assert "chunk-000001.parquet" in said and "chunk-000002.parquet" in said and "recomputing" in said, said
    assert "chunk-000009.parquet" in said and "not used" in said, said
    assert "chunk-000000.parquet" not in said and "chunk-000003.parquet" not in said, said
    _cmp(table, ref)
    _cmp(pq.read_table(out / "results.parquet"), ref)


def test_a_folder_from_before_the_manifest_and_ledger_is_resumed(tmp_path, done_study, plain_cluster):
    """A study folder as zerog wrote it before it kept a manifest and a chunk ledger (commit 9013d14: study.json
    with the study's SHA-256 and chunk size, chunks/chunk-*.parquet, results; the same files as today's, less
    .zerog-manifest.json and chunks/ledger.jsonl), stopped before its last chunk, one chunk's parameter value
    edited since: --resume (it was refused: "not in zerog's manifest") warns that it adopts the folder, uses the
    chunks whose ids, columns and parameter values match the plan, recomputes the edited one and the missing one,
    and gives the uninterrupted run's table; the folder is zerog's again (a manifest, a ledger of 4 chunks)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from zerog.report.outdir import MANIFEST, inspect
    from zerog.study import run

    s, ref_out, ref = done_study
    out = tmp_path / "out"
    shutil.copytree(ref_out, out)
    (out / MANIFEST).unlink()
    (out / "chunks" / "ledger.jsonl").unlink()
    (out / "chunks" / "chunk-000003.parquet").unlink()  # stopped before the last chunk
    t1 = pq.read_table(out / "chunks" / "chunk-000001.parquet")
    edited = t1.set_column(t1.column_names.index("delta"), "delta", pa.array([t1.column("delta")[0].as_py() + 1e-3]))
    pq.write_table(edited, out / "chunks" / "chunk-000001.parquet")
    with pytest.warns(StudyWarning) as w:
        table = run(s, out, scheduler=plain_cluster, resume=True, analyse=False)
    said = " | ".join(str(x.message) for x in w)
    assert "kept no manifest or chunk ledger" in said and "2 chunk file(s)" in said, said
    assert "recomputing chunk-000001.parquet (its parameter column 'delta' is not the plan's values" in said, said
    _cmp(table, ref)
    _cmp(pq.read_table(out / "results.parquet"), ref)
    assert not inspect(out).foreign
    ledger = [json.loads(x) for x in (out / "chunks" / "ledger.jsonl").read_text().splitlines()]
    assert sorted({e["file"] for e in ledger}) == [f"chunk-00000{k}.parquet" for k in range(4)]


@pytest.mark.parametrize("record", ["missing", "invalid"])
def test_chunks_without_a_valid_study_json_are_not_adopted(tmp_path, done_study, plain_cluster, record):
    """A's chunks in a folder whose study.json is gone (or not JSON): study B, even with --resume, is
    refused before it runs, and the folder is left as it was."""
    from zerog.study import run

    _, ref_out, _ = done_study
    out = tmp_path / "out"
    shutil.copytree(ref_out, out)
    if record == "missing":
        (out / "study.json").unlink()
    else:
        (out / "study.json").write_text("{ not json")
    before = sorted(p.name for p in (out / "chunks").iterdir())
    b = tmp_path / "b.toml"
    b.write_text(STUDY.format(n=4, seed=2))
    with pytest.raises(StudyError, match="holds chunk files but no valid study.json"):
        run(b, out, scheduler=plain_cluster, resume=True, analyse=False)
    assert sorted(p.name for p in (out / "chunks").iterdir()) == before
    assert (out / "study.json").exists() == (record == "invalid")


def test_bad_workers_and_scheduler_addresses_are_refused(tmp_path):
    """Before any cluster starts: workers must be a whole number ≥ 1, a scheduler tcp:// or tls://HOST:PORT."""
    from zerog.study import run

    s = tmp_path / "a.toml"
    s.write_text(STUDY.format(n=2, seed=1))
    for w in (-1, 0, 1.5, True, "2"):
        with pytest.raises(StudyError, match="expected a whole number of worker processes"):
            run(s, tmp_path / "out", workers=w)
    for a in ("127.0.0.1:8786", "tcp://127.0.0.1", "tcp://127.0.0.1:99999", "http://127.0.0.1:8786",
              "tcp://127.0.0.1:8786/x"):
        with pytest.raises(StudyError, match="expected the address `dask scheduler` prints"):
            run(s, tmp_path / "out", scheduler=a)
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------
# study check: columns
# ---------------------------------------------------------------------------


def _err(text):
    with pytest.raises(StudyError) as e:
        loads_study(text, file="s.toml")
    return str(e.value)


@pytest.mark.parametrize("name", ["id", "status", "wall_time_s", "engine", "origin", "peak_error_fraction",
                                  "peak_error_Nm_j2", "max_cable_angle_deg_link2", "servo_limit_time_s_rotation"])
def test_parameter_named_like_a_results_column_is_refused(name):
    msg = _err(HEAD + f'[[parameter]]\nname = "{name}"\nkeys = ["rig.linear.bandwidth_hz"]\nvalues = [2.0]\n')
    assert msg.startswith(f's.toml:6: parameter[1].name = "{name}": expected a column name the results do not '
                          "use already"), msg


def test_requirement_on_a_column_the_study_does_not_make_is_refused(tmp_path):
    """paper-rig has 3 joints and cables to links 2 and 3 (its scenario file): j9 and link1 do not exist."""
    body = HEAD + '[[parameter]]\nkey = "rig.linear.bandwidth_hz"\nvalues = [2.0]\n'
    msg = _err('requirements = ["peak_error_fraction_j9 <= 0.1"]\n' + body)
    assert msg.startswith('s.toml:1: requirements[1] = "peak_error_fraction_j9 <= 0.1": expected a requirement on '
                          "a column the study makes (peak_error_fraction_j1, peak_error_fraction_j2, "
                          "peak_error_fraction_j3)"), msg
    msg = _err('requirements = ["max_cable_angle_deg_link1 <= 1"]\n' + body)
    assert "max_cable_angle_deg_link2, max_cable_angle_deg_link3" in msg, msg
    assert loads_study('requirements = ["peak_error_fraction_j3 <= 0.1"]\n' + body, file="s.toml").requirements
    p = tmp_path / "s.toml"
    p.write_text('requirements = ["peak_error_fraction_j9 <= 0.1"]\n' + body)
    r = subprocess.run([sys.executable, "-m", "zerog.cli", "study", "check", str(p)], capture_output=True, text=True,
                       timeout=HANG_S)
    assert r.returncode == 2 and f"{p}:1: requirements[1]" in r.stderr and "Traceback" not in r.stderr, r.stderr


# ---------------------------------------------------------------------------
# the local cluster is the study's alone
# ---------------------------------------------------------------------------

FOREIGN = r'''
import json, sys
from dask.distributed import Client
from distributed.security import Security
addr, files = sys.argv[1], json.loads(sys.argv[2])
host_port = addr.split("://", 1)[1]
tries = {"tcp, no credentials": ("tcp://" + host_port, None),
         "tls, no credentials": (addr, None),
         "tls, a CA and certificate of its own": (addr, Security.temporary())}
if files:
    tries = {"tls, the study's credentials": (addr, Security(tls_ca_file=files["ca"], tls_client_cert=files["cert"],
                                                             tls_client_key=files["key"], require_encryption=True))}
got = {}
for what, (a, sec) in tries.items():
    try:
        c = Client(a, timeout=5, security=sec)
    except Exception as e:
        got[what] = "refused: " + type(e).__name__
        continue
    got[what] = "ran: " + str(c.submit(sum, [40, 2], pure=False).result(timeout=60))
    c.close()
print(json.dumps(got))
'''


def _listening(proc) -> set[int]:
    return {c.laddr.port for c in proc.net_connections("inet") if c.status == "LISTEN"}


def _cluster_ports():
    """Listening ports of this process and of its child processes (pid -> ports)."""
    import psutil

    me = psutil.Process()
    return {p.pid: _listening(p) for p in [me, *me.children(recursive=True)] if p.is_running()}


def test_local_cluster_refuses_foreign_clients_and_opens_no_http_port(tmp_path):
    """The study's LocalCluster (zerog.study.execute._Cluster, as `zerog study` starts it): another local
    process cannot connect to its scheduler without the run's credentials (plain TCP, TLS without a
    certificate, TLS with another CA's) and so cannot submit work; with the credentials (written out here
    from the run's in-memory ones) the same process runs a task, so the refusals are the credentials'.
    Every port the cluster's processes listen on is one of its TLS comm addresses (no dashboard, no
    /metrics): the ports new in this process and its children, against those before."""
    from zerog.study.execute import _Cluster

    before = _cluster_ports()
    cl = _Cluster(1, None)
    try:
        addr = cl.cluster.scheduler_address
        assert addr.startswith("tls://127.0.0.1:")
        assert cl.client.submit(sum, [1, 2]).result() == 3  # the study's own client works
        comm = {addr, *(w.address for w in cl.cluster.workers.values()),
                *cl.client.scheduler_info()["workers"]}
        assert all(a.startswith("tls://127.0.0.1:") for a in comm), comm
        comm_ports = {int(a.rsplit(":", 1)[1]) for a in comm}
        new = set()
        for pid, ports in _cluster_ports().items():
            new |= ports - before.get(pid, set())
        assert new == comm_ports, (new, comm_ports)

        env = dict(os.environ)
        r = subprocess.run([sys.executable, "-c", FOREIGN, addr, "{}"], capture_output=True, text=True,
                           timeout=HANG_S, env=env)
        assert r.returncode == 0, r.stderr
        got = json.loads(r.stdout.strip().splitlines()[-1])
        assert len(got) == 3 and all(v.startswith("refused") for v in got.values()), got
        sec = cl.cluster.security
        files = {}
        for k, text in (("ca", sec.tls_ca_file), ("cert", sec.tls_client_cert), ("key", sec.tls_client_key)):
            files[k] = str(tmp_path / f"{k}.pem")
            Path(files[k]).write_text(text)
        r = subprocess.run([sys.executable, "-c", FOREIGN, addr, json.dumps(files)], capture_output=True, text=True,
                           timeout=HANG_S, env=env)
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout.strip().splitlines()[-1]) == {"tls, the study's credentials": "ran: 42"}
    finally:
        cl.close()


def test_dashboard_only_when_asked():
    """With dashboard=True the scheduler answers HTTP on 127.0.0.1 (Dask's /health route says "ok")."""
    import urllib.request

    from zerog.study.execute import _Cluster

    cl = _Cluster(1, None, dashboard=True)
    try:
        link = cl.dashboard_link
        assert link and "127.0.0.1" in link, link
        base = link.rsplit("/", 1)[0] if link.endswith("/status") else link.rstrip("/")
        with urllib.request.urlopen(base + "/health", timeout=30) as resp:
            assert resp.read().decode() == "ok"
    finally:
        cl.close()


def test_tls_options_must_come_together(tmp_path):
    from zerog.study.execute import check_scheduler, security_from_files

    with pytest.raises(StudyError, match="missing --tls-key"):
        security_from_files(tmp_path / "ca.pem", tmp_path / "c.pem", None)
    with pytest.raises(StudyError, match="no such file"):
        security_from_files(tmp_path / "ca.pem", tmp_path / "c.pem", tmp_path / "k.pem")
    with pytest.raises(StudyError, match="expected a tls://HOST:PORT address"):
        check_scheduler("tcp://127.0.0.1:8786", object())
