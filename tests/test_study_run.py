"""Studies on real Dask clusters on 127.0.0.1: a killed worker loses no row, an external
scheduler (TLS) gives the same table, SIGTERM then --resume gives the same table as one run.

Every process a test starts (cluster workers, `dask scheduler`, `dask worker`, `zerog study`)
is stopped by its own PID; nothing else is touched.
"""

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import HANG_S
from tls_certs import make_tls

STUDY = '''
base = "paper-rig"
objectives = ["peak_error_Nm", "peak_error_fraction", "max_cable_angle_deg", "budget_closure_Nm"]
requirements = ["peak_error_fraction <= 0.5"]
[set]
"trajectory.duration" = 0.6
"trajectory.samples" = 31
[plan]
type = "latin-hypercube"
samples = {n}
seed = 3
chunk = 1
[[parameter]]
name = "delta"
keys = ["rig.suspension[1].unloading_error", "rig.suspension[2].unloading_error"]
distribution = {{ type = "uniform", low = -0.01, high = 0.0 }}
[[parameter]]
key = "rig.linear.bandwidth_hz"
range = {{ from = 2.0, to = 6.0, n = 2 }}
'''


def _study(tmp_path, n=8):
    p = tmp_path / "s.toml"
    p.write_text(STUDY.format(n=n))
    return p


def _cmp(a, b):
    """Tables equal row for row, every column but the wall time."""
    assert a.column_names == b.column_names
    for c in a.column_names:
        if c == "wall_time_s":
            continue
        x, y = a.column(c).to_pylist(), b.column(c).to_pylist()
        assert x == y, c


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def reference_table(tmp_path_factory):
    """The study on `dask scheduler` + one `dask worker`, started here as separate processes, secured with
    TLS (a CA and a certificate made in the test's folder; the README's command lines)."""
    from zerog.study import run
    from zerog.study.execute import security_from_files

    tmp = tmp_path_factory.mktemp("ext")
    tls = make_tls(tmp)
    creds = ["--tls-ca-file", str(tls["ca"]), "--tls-cert", str(tls["cert"]), "--tls-key", str(tls["key"])]
    port = _free_port()
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    sched = subprocess.Popen(dask + ["--host", "127.0.0.1", "--port", str(port), "--protocol", "tls", "--no-dashboard",
                                     "--dashboard-address", "127.0.0.1:0"] + creds,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", f"tls://127.0.0.1:{port}",
                               "--nworkers", "1", "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"] + creds,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp)
    try:
        table = run(_study(tmp), tmp / "out", scheduler=f"tls://127.0.0.1:{port}",
                    security=security_from_files(tls["ca"], tls["cert"], tls["key"]))
    finally:
        for p in (worker, sched):
            p.terminate()
        for p in (worker, sched):
            try:
                p.wait(HANG_S)
            except subprocess.TimeoutExpired:
                p.kill()
    return table


def test_external_scheduler_table_is_complete(reference_table):
    t = reference_table
    assert t.column("id").to_pylist() == list(range(8))
    assert set(t.column("status").to_pylist()) == {"ok"}
    # the budget closes (sum of parts = total) on every row
    assert max(t.column("budget_closure_Nm").to_pylist()) < 1e-9
    # δ's columns are in the file's units and within the distribution's support
    d = np.array(t.column("delta").to_pylist())
    assert d.min() >= -0.01 and d.max() <= 0.0


def test_killed_worker_loses_no_row(tmp_path, reference_table):
    from dask.distributed import Client, LocalCluster

    from zerog.study import run

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None)
    client = Client(cluster)
    try:
        pids = list(client.run(os.getpid).values())
        box = {}
        th = threading.Thread(target=lambda: box.update(t=run(_study(tmp_path), tmp_path / "out",
                                                              scheduler=cluster.scheduler_address)))
        th.start()
        chunks = tmp_path / "out" / "chunks"
        t0 = time.time()
        while not (chunks.is_dir() and any(chunks.iterdir())) and time.time() - t0 < HANG_S:
            time.sleep(0.05)
        os.kill(pids[0], signal.SIGKILL)  # a worker process this test's cluster started
        th.join(300)
        assert not th.is_alive()
        _cmp(box["t"], reference_table)
    finally:
        client.close()
        cluster.close()


def test_sigterm_then_resume_gives_the_same_table(tmp_path):
    """48 one-scenario chunks on one worker: the signal lands while chunks are still running."""
    import pyarrow.parquet as pq

    from zerog.study import run

    s = _study(tmp_path, n=48)
    reference = run(s, tmp_path / "ref", workers=1, analyse=False)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "zerog.cli", "study", str(s), "--out", str(out), "--workers", "1"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    chunks = out / "chunks"
    t0 = time.time()
    while not (chunks.is_dir() and len(list(chunks.glob("*.parquet"))) >= 2) and time.time() - t0 < HANG_S:
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=HANG_S)
    assert p.returncode == 143, err
    assert "Run again with --resume" in err
    kept = len(list(chunks.glob("*.parquet")))
    assert 2 <= kept < 48 and not (out / "results.parquet").exists(), (kept, err)
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=HANG_S)
    assert r.returncode == 0, r.stderr
    _cmp(pq.read_table(out / "results.parquet"), reference)
    # without --resume a folder holding this study's chunks is refused, nothing lost
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=HANG_S)
    assert r.returncode == 2 and "--resume" in r.stderr
