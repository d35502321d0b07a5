"""Test-session set-up shared by tests/ and the doctests in src/zerog.

The compiled Lagrange dynamics cache their generated code on disk; during a
test session that cache lives in a temporary folder, so tests never write to
the user's cache and always exercise the first-use path once.
"""

import os
import tempfile


def pytest_configure(config):
    if os.environ.get("PYTEST_XDIST_WORKER"):
        # pytest-xdist starts its workers with COLUMNS=80 and LINES=24 of their own: the CLI's consoles would take
        # them for a terminal's size. A worker's output is a pipe, as in a serial run: no size is set there.
        for k in ("COLUMNS", "LINES"):
            os.environ.pop(k, None)
    if "ZEROG_CACHE_DIR" not in os.environ:
        os.environ["ZEROG_CACHE_DIR"] = tempfile.mkdtemp(prefix="zerog-test-cache-")
