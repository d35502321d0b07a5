"""Marks of checks a scenario passed, kept in the kernel cache folder so a later process need not load the engines.

``zerog check`` and every load of a scenario check that the mass matrix is positive definite along the motion
(the compiled kernels, numba) and, with the cross-check on, that MuJoCo accepts the arm or rig. Both verdicts
depend only on their inputs, so once passed they are recorded as an empty file
``$ZEROG_CACHE_DIR/checks/<kind>-<SHA-256>.ok`` whose name is the hash of the inputs (every field of the arm,
field or rig dataclasses, arrays by their bytes, floats exactly: :func:`_canonical`), zerog's version,
the versions of the engines and the source bytes of the modules that compute the check: any change to one of
them gives another name. A mark is only ever tested for existence (never read). A mark planted
by hand skips the early check only: the run itself still meets the same condition and says so (a singular mass
matrix stops the forward runs naming the joint; MuJoCo refuses the model).
"""

from __future__ import annotations

import dataclasses
import hashlib
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from .. import __version__
from ..dynamics.lagrange import cache_dir

__all__ = ["mark", "passed", "record"]

_ROOT = Path(__file__).resolve().parent.parent  # the zerog package


def mark(kind: str, inputs, sources, engines=()) -> Path | None:
    """The mark's path for check ``kind`` on ``inputs`` (dataclasses, arrays, numbers), computed by the zerog modules ``sources``
    (paths relative to the package) with the installed distributions ``engines``; None if there can be none."""
    try:
        h = hashlib.sha256()
        if not _canonical(inputs, h.update):
            return None
        h.update(f"\nzerog {__version__}\n".encode())
        for name in engines:
            try:
                h.update(f"{name} {version(name)}\n".encode())
            except PackageNotFoundError:
                h.update(f"{name} absent\n".encode())
        for rel in sources:
            h.update((_ROOT / rel).read_bytes())
    except OSError:  # a missing source file: no mark, check every time
        return None
    return cache_dir() / "checks" / f"{kind}-{h.hexdigest()[:40]}.ok"


def _canonical(obj, put, depth: int = 0) -> bool:
    """Feed an exact, unambiguous spelling of ``obj`` to ``put`` (bytes): dataclasses field by field, arrays by
    dtype, shape and bytes, floats by ``float.hex``. False if ``obj`` holds anything else (no mark then)."""
    if depth > 20:
        return False
    if obj is None or isinstance(obj, (bool, int, str)):
        put(f"{type(obj).__name__}:{obj!r};".encode())
        return True
    if isinstance(obj, float):
        put(f"f:{obj.hex()};".encode())
        return True
    if hasattr(obj, "dtype") and hasattr(obj, "tobytes") and hasattr(obj, "shape"):
        if obj.dtype.hasobject:
            return False
        put(f"a:{obj.dtype.str}:{tuple(obj.shape)}:".encode())
        put(obj.tobytes())
        put(b";")
        return True
    if isinstance(obj, (tuple, list)):
        put(f"{type(obj).__name__}[{len(obj)}](".encode())
        ok = all(_canonical(x, put, depth + 1) for x in obj)
        put(b")")
        return ok
    if isinstance(obj, (set, frozenset)):
        put(f"s[{len(obj)}](".encode())
        ok = all(_canonical(x, put, depth + 1) for x in sorted(obj, key=repr))
        put(b")")
        return ok
    if isinstance(obj, dict):
        put(f"d[{len(obj)}](".encode())
        ok = all(_canonical(k, put, depth + 1) and _canonical(obj[k], put, depth + 1) for k in sorted(obj, key=repr))
        put(b")")
        return ok
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        put(f"{type(obj).__module__}.{type(obj).__qualname__}(".encode())
        ok = True
        for f in dataclasses.fields(obj):
            put(f"{f.name}=".encode())
            ok = ok and _canonical(getattr(obj, f.name), put, depth + 1)
        put(b")")
        return ok
    return False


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
