"""The on-disk cache of generated kernel modules, and how it refuses what it should not run.

A generated module is executed from the cache folder, and numba loads pickled
machine code from its ``__pycache__``: both are code. So zerog runs only
bytes it has checked:

- the folder (and its ``__pycache__``) must be a directory owned by the
  current user and not writable by group or others; a file likewise, and a
  regular file (not a symlink). Anything else is not used: a notice (a
  :class:`CacheWarning`) names it; an unsafe folder makes zerog compile in
  memory (numba's disk cache off, nothing written);
- a module's first line holds the SHA-256 of its *name* and the rest of the
  file (:func:`content_hash`). It is checked before the module runs, and the
  module is executed from exactly the bytes that were checked: no
  ``__pycache__/*.pyc`` is read or written for it (Python would otherwise run
  a ``.pyc`` whose recorded size and mtime match the ``.py``, whatever it was
  compiled from). A mismatch (a truncated or edited file, or a file copied in
  under another module's name) regenerates the module, with a notice. Its
  bytecode is kept in zerog's own ``__pycache__/<name>.<tag>.zpyc``, used only
  if its hash line matches its name, the module's path and checked text, the
  Python version and its bytes (compiling a large module takes seconds; it is
  written even under ``PYTHONDONTWRITEBYTECODE``, like numba's cache files);
- numba's index (``.nbi``) and data (``.nbc``) files of a module are held to
  the same rules before numba unpickles them: zerog writes them (through
  numba's own cache, :func:`_guard_numba_cache`) with a first line holding the
  SHA-256 of the file's name and its bytes, mode 0600, and reads them back
  only as regular files of the user's, not writable by group or others, whose
  hash matches. Any other such file is removed with a notice and that kernel
  compiled again (and re-cached);
- a folder that is missing and cannot be made, or is read-only, degrades to
  compiling in memory (a valid module already there is still used, from
  memory).

Names: a caller passes a ``stem`` that already identifies what the module is
(:mod:`zerog.dynamics.lagrange` hashes its generator's sources, numba's,
Python's and zerog's versions and the structure key into it; the batched rig
module is named by the hash of its own source).

Folder: ``$ZEROG_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/zerog`` or
``~/.cache/zerog``; created with mode 0700.
"""

from __future__ import annotations

import hashlib
import importlib.abc
import importlib.util
import marshal
import os
import stat
import sys
import tempfile
import threading
import types
import warnings
from pathlib import Path
import pickle

from ..errors import CacheWarning

__all__ = ["cache_dir", "load_module", "purge_numba_cache", "in_memory", "content_hash", "with_hash",
           "HASH_PREFIX", "NUMBA_HASH_PREFIX"]

#: First line of a cache module: this prefix, then :func:`content_hash` of its name and the rest.
HASH_PREFIX = "# zerog-sha256: "
#: First line of a numba cache file written through zerog: this prefix, its hash, a newline (bytes).
NUMBA_HASH_PREFIX = b"zerog-sha256 "
_HASH_TAG = "zerog kernel cache 2"  # bumped when the hashing rule changes

_LOCK = threading.Lock()
_NOTICED: set = set()
_O_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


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
    try:
        pst = os.lstat(pyc)
    except FileNotFoundError:
        pst = None
    if pst is not None:
        if not stat.S_ISDIR(pst.st_mode):
            return True, False, "its __pycache__ is not a folder"
        why = _unsafe(pst, "its __pycache__")
        if why:
            return True, False, why
    writable = os.access(folder, os.W_OK | os.X_OK)
    return True, writable, None if writable else "is read-only"


def _read_safe(path: Path | str) -> tuple[bytes | None, str | None]:
    """(bytes, None) of a regular file of the user's not writable by group or others; (None, None) if it
    does not exist; (None, why) otherwise. Opened without following a symlink and checked on the open file,
    so the bytes returned are the bytes that were checked."""
    try:
        fd = os.open(path, os.O_RDONLY | _O_NOFOLLOW | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        return None, None
    except OSError as e:
        if os.path.islink(path):
            return None, "it is not a regular file (a symlink)"
        return None, f"it cannot be read ({e.strerror or e})"
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            return None, "it is not a regular file"
        why = _unsafe(st, "it")
        if why:
            return None, why
        chunks = []
        while True:
            b = os.read(fd, 1 << 20)
            if not b:
                break
            chunks.append(b)
        return b"".join(chunks), None
    except OSError as e:
        return None, f"it cannot be read ({e.strerror or e})"
    finally:
        os.close(fd)


def content_hash(stem: str, source: str) -> str:
    """SHA-256 (hex) of a cache module's name ``stem`` and its source text (what follows the first line)."""
    return hashlib.sha256(f"{_HASH_TAG}\n{stem}\n{source}".encode("utf-8")).hexdigest()


def with_hash(stem: str, source: str) -> str:
    """The text of the cache file ``<stem>.py``: the hash line, then ``source``."""
    return HASH_PREFIX + content_hash(stem, source) + "\n" + source


def _read_verified(path: Path, stem: str) -> str | None:
    """The module source at ``path`` if it is a safe regular file whose hash line matches its name and
    content; else None (with a notice)."""
    data, why = _read_safe(path)
    if why:
        _notice(f"zerog: cache file {path} not used: {why}; regenerating {stem}")
        return None
    if data is None:
        return None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        _notice(f"zerog: cache file {path} cannot be read ({e}); regenerating {stem}")
        return None
    first, _, rest = text.partition("\n")
    got = first[len(HASH_PREFIX):].strip() if first.startswith(HASH_PREFIX) else None
    if got == hashlib.sha256(rest.encode("utf-8")).hexdigest():
        return None  # written by an earlier zerog (hash of the content alone): regenerated, not run, no notice
    if got != content_hash(stem, rest):
        _notice(f"zerog: cache file {path} is damaged, was changed or is not this module's (content hash "
                f"mismatch); regenerating {stem}")
        return None
    return rest


class _SourceLoader(importlib.abc.InspectLoader):
    """Executes one module from source text already in memory, or from its code object compiled from that
    text (Python's own bytecode files are neither read nor written)."""

    def __init__(self, source: str, filename: str, code=None):
        self._source = source
        self._filename = filename
        self._code = code

    def get_source(self, fullname: str) -> str:
        return self._source

    def get_code(self, fullname: str):
        if self._code is not None:
            return self._code
        return compile(self._source, self._filename, "exec", dont_inherit=True)

    def exec_module(self, module: types.ModuleType) -> None:
        exec(self.get_code(module.__name__), module.__dict__)


def _exec(source: str, modname: str, filename: str, *, on_disk: bool, code=None) -> types.ModuleType:
    """A module named ``modname`` executed from ``source`` (or ``code``, compiled from it); its functions'
    file name is ``filename`` (the verified file itself when ``on_disk``: numba's cache locator hashes that
    file and caches beside it)."""
    spec = importlib.util.spec_from_loader(modname, _SourceLoader(source, filename, code), origin=filename)
    spec.has_location = on_disk
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod  # numba's cache locates functions through their module
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        sys.modules.pop(modname, None)
        raise
    return mod


def _on_disk(source: str, stem: str, path: Path) -> tuple[types.ModuleType, Path | None]:
    """(module, path) of the verified ``source`` of ``path``, its numba kernels caching through zerog's checks;
    in memory instead if this numba's cache objects are not the ones zerog knows how to check."""
    modname = f"zerog_gen_{stem}"
    text = with_hash(stem, source)  # the file's bytes: line numbers as in the file
    mod = _exec(text, modname, str(path), on_disk=True, code=_code_for(text, stem, path))
    if _guard_numba_cache(mod):
        return mod, path
    sys.modules.pop(modname, None)
    _notice(f"zerog: this numba's cache objects are not the ones zerog checks before numba unpickles them; "
            f"compiling {stem} in memory")
    return in_memory(source, f"zerog_mem_{stem}"), None


def _bytecode_path(path: Path) -> Path:
    return path.parent / "__pycache__" / f"{path.stem}.{sys.implementation.cache_tag or 'py'}.zpyc"


def _bytecode_hash(zpyc: Path, path: Path, text: str, blob: bytes) -> bytes:
    h = hashlib.sha256(f"{_HASH_TAG}\nbytecode\n{zpyc.name}\n{path}\n{sys.version}\n".encode("utf-8"))
    h.update(hashlib.sha256(text.encode("utf-8")).digest())
    h.update(blob)
    return h.hexdigest().encode("ascii")


def _code_for(text: str, stem: str, path: Path) -> types.CodeType:
    """The code object of the verified module text ``text`` of ``path``: from zerog's own bytecode file
    ``__pycache__/<stem>.<cache tag>.zpyc`` if that is a safe file whose hash line matches its name, the
    module's path and text, this Python and its bytes; else compiled now (a large module takes seconds) and
    written there (0600). An unsafe file is replaced with a notice; a stale one (another text or path) silently."""
    zpyc = _bytecode_path(path)
    data, why = _read_safe(zpyc)
    if why:
        _notice(f"zerog: bytecode file {zpyc} not used: {why}; compiling {stem} from its checked source")
    elif data is not None:
        first, nl, blob = data.partition(b"\n")
        if nl and first == NUMBA_HASH_PREFIX + _bytecode_hash(zpyc, path, text, blob):
            try:
                code = marshal.loads(blob)
            except (EOFError, ValueError, TypeError):
                code = None
            if isinstance(code, types.CodeType) and code.co_filename == str(path):
                return code
    code = compile(text, str(path), "exec", dont_inherit=True)
    blob = marshal.dumps(code)
    try:
        zpyc.parent.mkdir(mode=0o700, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{zpyc.name}.", suffix=".tmp", dir=zpyc.parent)
    except OSError:
        return code
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(NUMBA_HASH_PREFIX + _bytecode_hash(zpyc, path, text, blob) + b"\n" + blob)
        os.chmod(tmp, 0o600)
        os.replace(tmp, zpyc)
    except OSError:
        try:
            os.unlink(tmp)
        except OSError:
            pass
    return code


def in_memory(source: str, modname: str) -> types.ModuleType:
    """Load a generated module's source with numba's disk cache off, leaving nothing behind."""
    src = source.replace("\n_CACHE = True", "\n_CACHE = False", 1)
    return _exec(src, modname, f"<zerog generated module {modname}>", on_disk=False)


def load_module(stem: str, make_source, *, check=None) -> tuple[types.ModuleType, Path | None]:
    """The module ``<stem>.py`` of the cache folder, generated by ``make_source()`` when missing or damaged.

    ``stem`` must name what the module is (a hash of what generates it); the file's hash line covers the
    name, so a file copied in under another name is not run. ``check(module)`` may reject an imported
    module (a hash collision): it is then regenerated. Returns (module, path); path is None when the module
    lives in memory only.
    """
    folder = cache_dir()
    path = folder / f"{stem}.py"
    with _LOCK:
        readable, writable, why = _folder_state(folder)
        if why and not writable:
            _notice(f"zerog: kernel cache folder {folder} not used for writing: {why}; compiling in memory")
        src = _read_verified(path, stem) if readable else None
        if src is not None and writable:
            mod, where = _on_disk(src, stem, path)
            if check is None or check(mod):
                return mod, where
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
                fh.write(with_hash(stem, src))
            os.chmod(tmp, 0o600)
            os.replace(tmp, path)
        except OSError as e:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            _notice(f"zerog: cannot write to the kernel cache folder {folder} ({e.strerror or e}); compiling in memory")
            return in_memory(src, f"zerog_mem_{stem}"), None
        purge_numba_cache(path)  # machine code (and any bytecode) of an earlier, different file of this name
        return _on_disk(src, stem, path)


def purge_numba_cache(path: Path) -> int:
    """Remove numba's cache files (.nbi, .nbc) and any bytecode (.pyc, zerog's .zpyc) of the generated module
    at ``path``; returns how many."""
    pyc = path.parent / "__pycache__"
    k = 0
    if not pyc.is_dir():
        return 0
    for f in pyc.glob(f"{path.stem}.*"):
        if f.suffix in (".nbi", ".nbc", ".pyc", ".zpyc"):
            try:
                f.unlink()
                k += 1
            except OSError:
                pass
    return k


# ---------------------------------------------------------------------------
# numba's cache files, checked before they are unpickled
# ---------------------------------------------------------------------------

def _numba_hash(name: str, payload: bytes) -> bytes:
    h = hashlib.sha256(f"{_HASH_TAG}\nnumba\n{name}\n".encode("utf-8"))
    h.update(payload)
    return h.hexdigest().encode("ascii")


def _numba_read(path: str) -> bytes | None:
    """numba's bytes of the cache file ``path`` if it is safe and its hash line matches its name and bytes;
    None if it is missing or refused (a refused file is removed, with a notice)."""
    data, why = _read_safe(path)
    if why is None and data is not None:
        first, nl, payload = data.partition(b"\n")
        if nl and first.startswith(NUMBA_HASH_PREFIX) and \
                first[len(NUMBA_HASH_PREFIX):] == _numba_hash(os.path.basename(path), payload):
            return payload
        why = "it has no valid zerog hash line (damaged, changed, or not written through zerog)"
    if why is None:
        return None
    try:
        os.unlink(path)
        done = "removed"
    except OSError:
        done = "left in place, unused"
    _notice(f"zerog: numba's cache file {path} not used: {why}; {done}, "
            "compiling that kernel again")
    return None


def _checked_file_class():
    """A subclass of numba's IndexDataCacheFile whose files carry zerog's hash line and are checked before
    numba unpickles them (numba.core.caching, 0.5x–0.6x: ``_load_index``, ``_save_index``, ``_load_data``,
    ``_save_data``, ``_open_for_write``)."""
    from numba.core.caching import IndexDataCacheFile

    class CheckedIndexDataCacheFile(IndexDataCacheFile):
        def _write(self, path, payload: bytes) -> None:
            with self._open_for_write(path) as f:
                if hasattr(os, "fchmod"):
                    os.fchmod(f.fileno(), 0o600)
                f.write(NUMBA_HASH_PREFIX + _numba_hash(os.path.basename(path), payload) + b"\n" + payload)

        def _load_index(self):
            payload = _numba_read(self._index_path)
            if payload is None:
                return {}
            version_len = len(pickle.dumps(self._version, protocol=-1))
            if payload[:version_len] != pickle.dumps(self._version, protocol=-1):
                return {}  # another numba version's index
            stamp, overloads = pickle.loads(payload[version_len:])
            return overloads if stamp == self._source_stamp else {}

        def _save_index(self, overloads):
            self._write(self._index_path, pickle.dumps(self._version, protocol=-1)
                        + self._dump((self._source_stamp, overloads)))

        def _load_data(self, name):
            payload = _numba_read(self._data_path(name))
            if payload is None:
                raise FileNotFoundError(self._data_path(name))  # numba then compiles the kernel again
            return pickle.loads(payload)

        def _save_data(self, name, data):
            self._write(self._data_path(name), self._dump(data))

    return CheckedIndexDataCacheFile


_CHECKED = None


def _guard_numba_cache(mod: types.ModuleType) -> bool:
    """Make every numba kernel of ``mod`` that caches on disk read and write its cache files through
    :func:`_checked_file_class` (before any of them compiles). False if numba's cache objects are not the
    expected ones (then nothing of numba's cache may be trusted)."""
    global _CHECKED
    kernels = [v for v in vars(mod).values() if hasattr(v, "py_func") and hasattr(v, "_cache")]
    if not kernels:
        return True
    from numba.core.caching import IndexDataCacheFile, NullCache

    if _CHECKED is None:
        _CHECKED = _checked_file_class()
    for d in kernels:
        c = d._cache
        if isinstance(c, NullCache):
            continue
        cf = getattr(c, "_cache_file", None)
        if type(cf) is IndexDataCacheFile:
            cf.__class__ = _CHECKED
        elif type(cf) is not _CHECKED:
            return False
    return True
