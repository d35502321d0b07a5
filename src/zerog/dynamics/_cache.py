"""The on-disk cache of generated kernel modules, and how it refuses what it should not run.

A generated module is imported (executed) from the cache folder, and numba
loads pickled machine code from its ``__pycache__``: both are code. So:

- the folder (and its ``__pycache__``) must be a directory owned by the
  current user and not writable by group or others; a file likewise, and a
  regular file. Anything else is not used: a notice (a :class:`CacheWarning`)
  names the folder and the kernels are compiled in memory instead (numba's
  disk cache off, nothing written);
- every module's first line holds the SHA-256 of the rest; it is checked
  before the module is imported. A mismatch (a truncated or edited file)
  regenerates the module, with a notice;
- a folder that is missing and cannot be made, or is read-only, degrades to
  compiling in memory (a valid module already there is still used, from
  memory);
- if numba's own cache files (``.nbi``/``.nbc``) for a module cannot be read,
  they are removed and that module is compiled again in memory
  (:func:`purge_numba_cache`).

Folder: ``$ZEROG_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/zerog`` or
``~/.cache/zerog``; created with mode 0700.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import stat
import sys
import tempfile
import threading
import types
import warnings
from pathlib import Path

from ..errors import CacheWarning

__all__ = ["cache_dir", "load_module", "purge_numba_cache", "in_memory", "HASH_PREFIX"]

HASH_PREFIX = "# zerog-sha256: "

_LOCK = threading.Lock()
_NOTICED: set = set()


def cache_dir() -> Path:
    """Where generated modules live: $ZEROG_CACHE_DIR, else $XDG_CACHE_HOME/zerog, else ~/.cache/zerog."""
    env = os.environ.get("ZEROG_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "zerog"


def _notice(msg: str) -> None:
    if msg in _NOTICED:
        return
    _NOTICED.add(msg)
    warnings.warn(msg, CacheWarning, stacklevel=4)


def _unsafe(st: os.stat_result, what: str) -> str | None:
    """Why a stat result is not safe to load code from (None if it is)."""
    uid = os.getuid() if hasattr(os, "getuid") else None
    if uid is not None and st.st_uid != uid:
        return f"{what} is owned by user id {st.st_uid}, not by you ({uid})"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"{what} is writable by group or others (mode {stat.S_IMODE(st.st_mode):o})"
    return None


def _folder_state(folder: Path) -> tuple[bool, bool, str | None]:
    """(readable, writable, reason) of the cache folder; creates it (0700) when missing."""
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as e:
        return False, False, f"cannot be created ({e.strerror or e})"
    try:
        st = os.stat(folder)
    except OSError as e:
        return False, False, f"cannot be read ({e.strerror or e})"
    if not stat.S_ISDIR(st.st_mode):
        return False, False, "is not a folder"
    why = _unsafe(st, "it")
    if why:
        return False, False, why
    pyc = folder / "__pycache__"
    if pyc.exists():
        why = _unsafe(os.stat(pyc), "its __pycache__")
        if why:
            return True, False, why
    writable = os.access(folder, os.W_OK | os.X_OK)
    return True, writable, None if writable else "is read-only"


def _read_verified(path: Path, name: str) -> str | None:
    """The module source at ``path`` if it is a safe regular file whose content hash matches; else None (with a notice)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    except OSError as e:
        _notice(f"zerog: cache file {path} cannot be read ({e.strerror or e}); regenerating {name}")
        return None
    if not stat.S_ISREG(st.st_mode):
        _notice(f"zerog: cache file {path} is not a regular file; not used, regenerating {name}")
        return None
    why = _unsafe(st, "it")
    if why:
        _notice(f"zerog: cache file {path} not used: {why}; regenerating {name}")
        return None
    try:
        text = path.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as e:
        _notice(f"zerog: cache file {path} cannot be read ({e}); regenerating {name}")
        return None
    first, _, rest = text.partition("\n")
    if not first.startswith(HASH_PREFIX) or first[len(HASH_PREFIX):].strip() != hashlib.sha256(rest.encode()).hexdigest():
        _notice(f"zerog: cache file {path} is damaged or was changed (content hash mismatch); regenerating {name}")
        return None
    return rest


def with_hash(source: str) -> str:
    return HASH_PREFIX + hashlib.sha256(source.encode()).hexdigest() + "\n" + source


def in_memory(source: str, modname: str) -> types.ModuleType:
    """Load a generated module's source with numba's disk cache off, leaving nothing behind.

    The source goes to a private temporary folder (mode 0700, a fresh name),
    is imported from there and removed at once; the module lives on in memory.
    """
    src = source.replace("\n_CACHE = True", "\n_CACHE = False", 1)
    folder = tempfile.mkdtemp(prefix="zerog-kernels-")
    path = Path(folder) / f"{modname}.py"
    try:
        path.write_text(src, encoding="utf-8")
        return _import(path, modname)
    finally:
        try:
            path.unlink()
        except OSError:
            pass
        os.rmdir(folder)


def _import(path: Path, modname: str) -> types.ModuleType:
    spec = importlib.util.spec_from_file_location(modname, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod  # numba's cache locates functions through their module
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        sys.modules.pop(modname, None)
        raise
    return mod


def load_module(stem: str, make_source, *, check=None) -> tuple[types.ModuleType, Path | None]:
    """The module ``<stem>.py`` of the cache folder, generated by ``make_source()`` when missing or damaged.

    ``check(module)`` may reject an imported module (a hash collision): it is then regenerated.
    Returns (module, path); path is None when the module lives in memory only.
    """
    folder = cache_dir()
    path = folder / f"{stem}.py"
    modname = f"zerog_gen_{stem}"
    with _LOCK:
        readable, writable, why = _folder_state(folder)
        if why and not writable:
            _notice(f"zerog: kernel cache folder {folder} not used for writing: {why}; compiling in memory")
        src = _read_verified(path, stem) if readable else None
        if src is not None and writable:
            mod = _import(path, modname)
            if check is None or check(mod):
                return mod, path
            src = None
        if src is not None:
            mod = in_memory(src, f"zerog_mem_{stem}")
            if check is None or check(mod):
                return mod, None
        src = make_source()
        if not writable:
            return in_memory(src, f"zerog_mem_{stem}"), None
        fd, tmp = tempfile.mkstemp(prefix=f".{stem}.", suffix=".tmp", dir=folder)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(with_hash(src))
            os.chmod(tmp, 0o600)
            os.replace(tmp, path)
        except OSError as e:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            _notice(f"zerog: cannot write to the kernel cache folder {folder} ({e.strerror or e}); compiling in memory")
            return in_memory(src, f"zerog_mem_{stem}"), None
        purge_numba_cache(path)  # machine code of an earlier, different file of this name
        return _import(path, modname), path


def purge_numba_cache(path: Path) -> int:
    """Remove numba's cache files (.nbi, .nbc) of the generated module at ``path``; returns how many."""
    pyc = path.parent / "__pycache__"
    k = 0
    if not pyc.is_dir():
        return 0
    for f in pyc.glob(f"{path.stem}.*"):
        if f.suffix in (".nbi", ".nbc"):
            try:
                f.unlink()
                k += 1
            except OSError:
                pass
    return k
