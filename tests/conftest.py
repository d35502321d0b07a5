import fcntl
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import zerog


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


from helpers import random_q  # noqa: E402,F401  (kept importable from conftest)


CATALOGUE_ARMS = sorted(zerog.CATALOGUE)


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory):
    """One `zerog run` of the default scenario, in a subprocess, from a folder outside the repo: (out, stdout)."""
    from helpers import HANG_S

    cwd = tmp_path_factory.mktemp("run")
    out = cwd / "out"
    proc = subprocess.run([sys.executable, "-m", "zerog.cli", "run", "--out", str(out)], cwd=cwd,
                          capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out, proc.stdout


def _paper_rig_once(folder):
    """`zerog run paper-rig --report` as shipped (20 s, 2001 samples, its MuJoCo cross-check on) into
    ``folder / "out"`` unless a finished run is already there: (out, returncode, stdout + stderr, stdout)."""
    from helpers import HANG_S

    out, done = folder / "out", folder / "done.json"
    if not done.exists():
        proc = subprocess.run([sys.executable, "-m", "zerog.cli", "run", "paper-rig", "--out", str(out), "--report"],
                              cwd=folder, capture_output=True, text=True, timeout=HANG_S)
        done.write_text(json.dumps({"returncode": proc.returncode, "stdout": proc.stdout, "stderr": proc.stderr}),
                        encoding="utf-8")
    d = json.loads(done.read_text(encoding="utf-8"))
    return out, d["returncode"], d["stdout"] + d["stderr"], d["stdout"]


@pytest.fixture(scope="session")
def paper_rig_run(tmp_path_factory):
    """One `zerog run paper-rig --report` of the shipped scenario per test session, in a subprocess, from a folder
    outside the repo: (out, stdout). Used by tests/test_rig.py (the end-to-end checks) and tests/test_report.py
    (the rig report, in Chromium too) -- read-only, never written to by a test.

    Under pytest-xdist each worker has its own session, so the run goes in the folder all workers of this session
    share (the parent of each worker's basetemp, as pytest-xdist's documentation suggests), behind a lock: the
    first worker that asks runs it, the others wait for it and read its folder. Without xdist it is this
    session's own tmp folder."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        folder = tmp_path_factory.getbasetemp().parent / "paper-rig-run"
        folder.mkdir(exist_ok=True)
        with open(folder.parent / "paper-rig-run.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                out, code, output, stdout = _paper_rig_once(folder)
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)
    else:
        out, code, output, stdout = _paper_rig_once(tmp_path_factory.mktemp("paper-rig-run"))
    assert code == 0, output
    return out, stdout
