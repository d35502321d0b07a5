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
