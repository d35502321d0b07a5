"""Reading input files safely: only regular files, never more than a stated number of bytes.

A named pipe (FIFO) opened for reading blocks until a writer comes, a device
such as ``/dev/zero`` never ends, and a socket cannot be opened at all: each
is refused before it is read, with a message that says what is there. The
file is opened non-blocking (``O_NONBLOCK``, which changes nothing for a
regular file) and checked again on the open descriptor, so a file swapped for
a FIFO between the check and the open is refused too. The read stops past the
cap whatever size the file reported.

Every function takes the error class to raise (a :class:`~zerog.errors.ZerogError`
subclass that accepts ``file=``), so a study file gives a ``StudyError`` and a
test log a ``LogError``.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["kind_of", "check_regular", "open_regular", "read_regular", "size_text"]

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def kind_of(mode: int) -> str:
    """What a file of st_mode ``mode`` is, in words ("a named pipe (FIFO)", ...); "a regular file" for one."""
    if stat.S_ISREG(mode):
        return "a regular file"
    return next((k for test, k in _KINDS if test(mode)), "not a regular file")


def size_text(n: float) -> str:
    """``n`` bytes in words: "1 GiB", "512 KiB", "300 bytes"."""
    for unit, f in (("GiB", 1024**3), ("MiB", 1024**2), ("KiB", 1024)):
        if n >= f:
            return f"{n / f:.4g} {unit}"
    return f"{int(n)} bytes"


def _refuse(p, mode: int, expected: str, error):
    if not stat.S_ISREG(mode):
        raise error(f"{p}: is {kind_of(mode)}, not a regular file; expected {expected}", file=str(p))


def check_regular(path, *, expected: str, error, max_bytes: int | None = None, missing: str = "no such file") -> int:
    """Refuse ``path`` unless it is a regular file (a symlink is followed) of at most ``max_bytes``; its size.

    ``missing``: the words for a path that does not exist (the message is ``PATH: MISSING; expected EXPECTED``).
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise error(f"{p}: {missing}; expected {expected}", file=str(p)) from None
    except OSError as e:
        raise error(f"{p}: cannot be read ({e.strerror or e}); expected {expected}", file=str(p)) from None
    _refuse(p, st.st_mode, expected, error)
    if max_bytes is not None and st.st_size > max_bytes:
        raise error(f"{p}: is {size_text(st.st_size)}, more than the {size_text(max_bytes)} zerog reads; expected "
                    f"{expected} of at most {size_text(max_bytes)}", file=str(p))
    return int(st.st_size)


def open_regular(path, *, expected: str, error, max_bytes: int | None = None, missing: str = "no such file"):
    """A binary file object of the regular file ``path`` (checked as :func:`check_regular`, again once open)."""
    p = Path(path)
    check_regular(p, expected=expected, error=error, max_bytes=max_bytes, missing=missing)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as e:
        raise error(f"{p}: cannot be opened ({e.strerror or e}); expected {expected}", file=str(p)) from None
    try:
        _refuse(p, os.fstat(fd).st_mode, expected, error)  # swapped for something else since the stat
    except BaseException:
        os.close(fd)
        raise
    return os.fdopen(fd, "rb")


def read_regular(path, *, max_bytes: int, expected: str, error, missing: str = "no such file") -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them (more is an ``error``)."""
    p = Path(path)
    with open_regular(p, expected=expected, error=error, max_bytes=max_bytes, missing=missing) as fh:
        data = fh.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise error(f"{p}: holds more than the {size_text(max_bytes)} zerog reads; expected {expected} of at most "
                    f"{size_text(max_bytes)}", file=str(p))
    return data
