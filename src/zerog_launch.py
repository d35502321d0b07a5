"""The ``zerog`` command's entry point, outside the zerog package so that it runs before zerog is imported.

Importing zerog (numpy, then typer and rich) takes a noticeable fraction of a
second. A Ctrl-C in that time used to print a traceback of the import (or,
caught inside numpy's C start-up, a misleading ImportError). Here SIGINT is
held back while zerog is imported; if one came, the command ends with the
one-line message and exit status 130 of every other interrupted zerog
command, before doing anything.
"""

import sys

import _signal  # the C module behind `signal`: built in, so importing it cannot itself be interrupted


def main() -> None:
    came = []
    try:
        previous = _signal.signal(_signal.SIGINT, lambda signum, frame: came.append(signum))
    except ValueError:  # not the main thread: nothing to hold
        previous = None
    try:
        from zerog.cli import end_of_process, main as cli_main
    finally:
        if previous is not None:
            _signal.signal(_signal.SIGINT, previous)
    if came:
        sys.stderr.write("interrupted by Ctrl-C (SIGINT) while starting: nothing was done.\n")
        raise SystemExit(130)
    try:
        cli_main()
    finally:
        end_of_process()  # the command is done: the interpreter's last collections are skipped (0.5 s of CPU)


if __name__ == "__main__":  # pragma: no cover
    main()
