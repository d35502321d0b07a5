"""What the command line prints: one rule for user text, tables that never cut a number, consoles for pipes.

- :func:`safe`: text from a file or a command line (a study's name, a parameter's name, an unknown key, a
  message quoting one) as the terminal may show it: control characters (escape sequences, carriage returns,
  NUL) shown as ``\\xNN``; newlines and tabs kept. Every console here applies it to every string it prints
  and every table to every cell and title, so no printer can forget it; :func:`safe` is the one function that
  does it.
- :class:`Table`: a rich table whose columns fold a value that does not fit onto the next line instead of
  eliding it (rich's default turns ``0.005123`` into ``0.005…`` when a table is wider than the terminal).
- :func:`console`: a rich console for stdout or stderr. On a terminal it wraps at the terminal's width;
  piped or redirected (``zerog run | tee log``, CI), it prints every table at its full width instead of
  squeezing it into 80 columns.

Only rich is imported here: the commands that compute nothing load this and nothing heavier.
"""

from __future__ import annotations

import os
import sys

from rich.console import Console
from rich.table import Table as _RichTable

__all__ = ["safe", "Table", "console", "PIPE_WIDTH"]

#: The width tables may take when the output is not a terminal (characters): wide enough for any table.
PIPE_WIDTH = 4000


def safe(text) -> str:
    """``text`` with every control character but newline and tab shown as ``\\xNN`` (C0, DEL, C1)."""
    s = str(text)
    if s.isprintable():
        return s
    return "".join(c if c in "\n\t" or (ord(c) >= 32 and not 0x7F <= ord(c) < 0xA0) else f"\\x{ord(c):02x}"
                   for c in s)


class Table(_RichTable):
    """A rich Table whose columns fold instead of eliding (``overflow="fold"``) and whose title and cells are
    passed through :func:`safe`."""

    def __init__(self, *headers, title=None, **kw):
        super().__init__(*headers, title=safe(title) if isinstance(title, str) else title, **kw)

    def add_column(self, header="", *args, overflow="fold", **kw):
        super().add_column(safe(header) if isinstance(header, str) else header, *args, overflow=overflow, **kw)

    def add_row(self, *cells, **kw):
        super().add_row(*(safe(c) if isinstance(c, str) else c for c in cells), **kw)


class _SafeConsole(Console):
    """A Console whose printed strings go through :func:`safe` first."""

    def print(self, *objects, **kw):  # noqa: A003 - rich's name
        super().print(*(safe(o) if isinstance(o, str) else o for o in objects), **kw)


def console(stderr: bool = False, **kw) -> Console:
    """A console for stdout (or stderr), full width when that stream is not a terminal (see the module)."""
    stream = sys.stderr if stderr else sys.stdout
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError):
        tty = False
    if not tty and "width" not in kw and not os.environ.get("COLUMNS"):
        kw["width"] = PIPE_WIDTH
    return _SafeConsole(stderr=stderr, **kw)
