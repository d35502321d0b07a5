"""Marks of checks a scenario passed, kept in the kernel cache folder so a later process need not load the engines.

``zerog check`` and every load of a scenario check that the mass matrix is positive definite along the motion
(the compiled kernels, numba) and, with the cross-check on, that MuJoCo accepts the arm or rig. Both verdicts
depend only on their inputs, so once passed they are recorded as an empty file
``$ZEROG_CACHE_DIR/checks/<kind>-<SHA-256>.ok`` whose name is the hash of the pickled inputs, zerog's version,
the versions of the engines and the source bytes of the modules that compute the check: any change to one of
them gives another name. A mark is only ever tested for existence (never read, never unpickled). A mark planted
by hand skips the early check only: the run itself still meets the same condition and says so (a singular mass
matrix stops the forward runs naming the joint; MuJoCo refuses the model).
"""

from __future__ import annotations

import hashlib
import pickle
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

__all__ = ["mark", "passed", "record"]

_ROOT = Path(__file__).resolve().parent.parent  # the zerog package


def mark(kind: str, inputs, sources, engines=()) -> Path | None:
    """The mark's path for check ``kind`` on ``inputs`` (picklable), computed by the zerog modules ``sources``
    (paths relative to the package) with the installed distributions ``engines``; None if there can be none."""
    from .. import __version__
    from ..dynamics._cache import cache_dir

    try:
        h = hashlib.sha256(pickle.dumps(inputs, protocol=4))
        h.update(f"\nzerog {__version__}\n".encode())
        for name in engines:
            try:
                h.update(f"{name} {version(name)}\n".encode())
            except PackageNotFoundError:
                h.update(f"{name} absent\n".encode())
        for rel in sources:
            h.update((_ROOT / rel).read_bytes())
    except Exception:  # noqa: BLE001 - inputs that do not pickle, a missing source file: no mark, check every time
        return None
    return cache_dir() / "checks" / f"{kind}-{h.hexdigest()[:40]}.ok"


def passed(path: Path | None) -> bool:
    """Whether the check of mark ``path`` was passed before."""
    return path is not None and path.is_file()


def record(path: Path | None) -> None:
    """Record that the check of mark ``path`` passed (nothing if the cache folder cannot be written)."""
    if path is None:
        return
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        path.touch(mode=0o600, exist_ok=True)
    except OSError:
        pass
