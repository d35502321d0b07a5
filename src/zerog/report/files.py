"""Atomic file output: every file is written to a temporary name beside it, then renamed.

A reader (or an interrupted run) never sees half a file: either the old file
or the complete new one is there.

- The temporary file is ``.NAME.XXXXXXXX.part`` in the target's folder, so the
  final :func:`os.replace` is a rename within one file system (atomic on POSIX
  and Windows). It is removed again if anything goes wrong, Ctrl-C included.
- SIGINT and SIGTERM are held back (not lost) from creating the temporary file
  to renaming it, so an interrupt cannot leave a stray ``.part`` file behind;
  it takes effect as soon as the file is in place (main thread only: Python
  runs signal handlers there).
- A new file gets the usual permissions (0666 less the umask), a replaced one
  keeps its own.
- :func:`journal` records, in order, every file written while it is open:
  the command line uses it to say what an interrupted run did write.
- An :class:`OSError` (no permission, disk full, ...) becomes an
  :class:`~zerog.errors.OutputError` naming the file.

What zerog replaces (the same rule for every writer: run outputs, ``zerog
export --out``, partial results):

- a target that does not exist yet is created;
- an existing **regular file** is replaced (atomically, as above);
- anything else that exists at the target is refused with an
  :class:`~zerog.errors.OutputError` and left alone: a folder, a character
  or block device (``/dev/null``), a FIFO, a socket — and a **symbolic link**,
  whatever it points to: zerog never writes through a link nor replaces one
  (give the real path instead). Links among the *folders* of a path are
  followed as usual.
- A path the system cannot use (a name longer than the file system allows,
  a part of it that is a file) is an :class:`~zerog.errors.OutputError` too.
"""

from __future__ import annotations

import contextlib
import contextvars
import csv
import io
import json
import os
import signal
import stat
import tempfile
import threading
from pathlib import Path

from ..errors import OutputError

__all__ = ["write_bytes", "write_text", "write_json", "write_csv", "csv_bytes", "journal", "check_writable_dir",
           "check_target_file", "existing", "signals_held", "new_folder_mode", "fsync_dir", "JOURNAL"]

_JOURNAL: contextvars.ContextVar[list[Path] | None] = contextvars.ContextVar("zerog_journal", default=None)
#: The journal of files put in place (see :func:`journal`); None outside a ``with journal()`` block.
JOURNAL = _JOURNAL
_UMASK: int | None = None
_HELD = tuple(s for s in (getattr(signal, "SIGINT", None), getattr(signal, "SIGTERM", None)) if s is not None)


def _umask() -> int:
    global _UMASK
    if _UMASK is None:  # read once: os.umask can only be read by setting it
        _UMASK = os.umask(0o022)
        os.umask(_UMASK)
    return _UMASK


def _new_file_mode() -> int:
    return 0o666 & ~_umask()


def new_folder_mode() -> int:
    """The permissions a new folder gets: 0777 less the umask."""
    return 0o777 & ~_umask()


def _long_name_hint(path: Path) -> str:
    longest = max((len(os.fsencode(part)) for part in path.parts), default=0)
    return (f" (a name in it is {longest} bytes long; file systems allow at most 255 bytes per name)"
            if longest > 255 else "")


def existing(path: str | os.PathLike, *, what: str = "output") -> os.stat_result | None:
    """``os.lstat(path)``, None if nothing is there; an OutputError if the path itself is unusable.

    Unusable: a name too long for the file system, a part of the path that
    is a file, a loop of links, no permission to look.
    """
    p = Path(path)
    try:
        return os.lstat(p)
    except FileNotFoundError:
        return None
    except NotADirectoryError:
        blocker = next((a for a in reversed(p.parents) if a.is_file()), None)
        raise OutputError(f"{what} {p} cannot be created: {blocker if blocker else 'a part of its path'} is a file, "
                          "not a folder", path=str(p)) from None
    except OSError as e:
        raise OutputError(f"{what} {str(p)[:300]!s} is not a usable path: {e.strerror or e}{_long_name_hint(p)}; "
                          "expected a path this file system can hold", path=str(p)) from None


def _kind(st: os.stat_result) -> str:
    m = st.st_mode
    for test, name in ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISREG, "a file")):
        if test(m):
            return name
    return "not a regular file"


def check_target_file(path: str | os.PathLike, *, what: str = "output file") -> Path:
    """Refuse a target that exists and is not a regular file (a link, device, FIFO, folder, ...); see the module rule.

    Raises
    ------
    OutputError
        Naming the path and what is there; nothing is touched.
    """
    p = Path(path)
    st = existing(p, what=what)
    if st is not None and not stat.S_ISREG(st.st_mode):
        kind = _kind(st)
        extra = (" (zerog never writes through a link nor replaces one: give the real path)"
                 if stat.S_ISLNK(st.st_mode) else "")
        raise OutputError(f"{what} {p} exists and is {kind}{extra}; expected a regular file to replace or a new name "
                          "(zerog leaves it alone)", path=str(p))
    return p


@contextlib.contextmanager
def signals_held():
    """Hold SIGINT/SIGTERM back for the duration (see :func:`_signals_held`)."""
    with _signals_held():
        yield


@contextlib.contextmanager
def _signals_held():
    """Hold SIGINT/SIGTERM back for the duration; on exit, restore the handlers and re-raise what came.

    Done with Python-level handlers (not the thread's signal mask), since any
    thread of the process may receive a signal while Python always runs its
    handlers in the main thread. Elsewhere than in the main thread: nothing held.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def hold(signum, frame):
        pending.append(signum)

    old = {}
    for sig in _HELD:
        prev = signal.getsignal(sig)
        if prev is None:  # installed outside Python: leave it alone
            continue
        old[sig] = signal.signal(sig, hold)
    try:
        yield
    finally:
        for sig, prev in old.items():
            signal.signal(sig, prev)
        for sig in dict.fromkeys(pending):
            signal.raise_signal(sig)


@contextlib.contextmanager
def journal():
    """Record the files written inside the ``with`` block: ``with journal() as done: ...``.

    ``done`` is a list of the :class:`~pathlib.Path` of every file put in place
    so far, in order; it stays valid after an exception leaves the block.
    """
    done: list[Path] = []
    token = _JOURNAL.set(done)
    try:
        yield done
    finally:
        _JOURNAL.reset(token)


def fsync_dir(folder: Path) -> None:
    """Flush a folder's entries (a rename in it) to disk, where the system allows it."""
    _fsync_dir(folder)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. Windows: folders cannot be opened
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some file systems refuse it
        pass
    finally:
        os.close(fd)


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same folder + os.replace).

    Raises
    ------
    OutputError
        The folder cannot be created or the file cannot be written; an
        earlier version of the file is then left as it was.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"cannot create the folder {path.parent}: {e.strerror or e}{_long_name_hint(path.parent)}",
                          path=str(path.parent)) from e
    st = existing(check_target_file(path))
    mode = stat.S_IMODE(st.st_mode) if st is not None else _new_file_mode()
    with _signals_held():
        tmp = None
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
            with os.fdopen(fd, "wb") as fh:
                if hasattr(os, "fchmod"):
                    os.fchmod(fh.fileno(), mode)
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            check_target_file(path)  # again, just before: nothing but a regular file is ever replaced
            os.replace(tmp, path)
            tmp = None
        except OSError as e:
            raise OutputError(f"cannot write {path}: {e.strerror or e}{_long_name_hint(path)}", path=str(path)) from e
        finally:
            if tmp is not None:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
        _fsync_dir(path.parent)
        done = _JOURNAL.get()
        if done is not None:
            done.append(path)
    return path


def write_text(path, text: str) -> Path:
    """Write ``text`` as UTF-8, atomically."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path, obj) -> Path:
    """Write ``obj`` as indented JSON, atomically."""
    return write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def csv_bytes(header: list[str], rows) -> bytes:
    """One header row, then one row per sample (numbers written with repr precision), as UTF-8."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    if getattr(rows, "ndim", None) == 2 and str(getattr(rows, "dtype", "")) == "float64":  # a numpy table
        # the same text, faster: a float's repr needs no quoting, so the rows are joined as the writer would
        buf.write("".join(",".join(map(repr, row)) + "\n" for row in rows.tolist()))
    else:
        for row in rows:
            w.writerow([repr(float(x)) for x in row])
    return buf.getvalue().encode("utf-8")


def write_csv(path, header: list[str], rows) -> Path:
    """Write :func:`csv_bytes` atomically."""
    return write_bytes(path, csv_bytes(header, rows))


def check_writable_dir(path: str | os.PathLike, *, what: str = "output folder") -> Path:
    """Check that files can be written in folder ``path`` (existing or not yet); create nothing.

    An existing folder is probed by creating and removing a hidden temporary
    file in it; a folder that does not exist yet is probed in its nearest
    existing parent, which must be a folder.

    Raises
    ------
    OutputError
        With a message that names the folder and what is wrong.
    """
    if str(path) == "" or "\x00" in str(path):
        raise OutputError(f"{what} {str(path)!r} is not a usable path; expected a folder name", path=str(path))
    p = Path(path)
    st = existing(p, what=what)
    if st is not None and stat.S_ISLNK(st.st_mode):  # a link to a folder is followed
        try:
            st = os.stat(p)
        except OSError:
            raise OutputError(f"{what} {p} is a symbolic link that leads nowhere; expected a folder", path=str(p)) from None
    if st is not None:
        if not stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{what} {p} exists and is not a folder; "
                              "expected a folder, or a path that does not exist yet", path=str(p))
        probe_in = p
    else:
        probe_in = p.parent
        while existing(probe_in, what=what) is None:
            if probe_in == probe_in.parent:
                break
            probe_in = probe_in.parent
        if probe_in.exists() and not probe_in.is_dir():
            raise OutputError(f"{what} {p} cannot be created: {probe_in} is a file, not a folder", path=str(p))
        if _long_name_hint(p):
            raise OutputError(f"{what} {str(p)[:300]} cannot be created{_long_name_hint(p)}; expected shorter names",
                              path=str(p))
    with _signals_held():
        try:
            fd, tmp = tempfile.mkstemp(prefix=".zerog-probe-", suffix=".part", dir=probe_in)
        except OSError as e:
            where = "in it" if probe_in == p else f"in {probe_in}"
            raise OutputError(f"{what} {p} is not writable: cannot create a file {where} ({e.strerror or e}); "
                              "expected a folder you can write to", path=str(p)) from None
        os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
    return p
