"""The ``zerog`` command's app and what its commands share: the Typer app, the consoles, the failure helpers
(exit statuses), loading and checking a scenario, checking an output folder.

The commands are in :mod:`zerog.cli_run` (``check``, ``run``) and :mod:`zerog.cli_tools` (the others);
:mod:`zerog.cli` puts them together and holds the entry point.
"""

from __future__ import annotations

import math
import os
import sys
import traceback
from pathlib import Path
from typing import NoReturn, Optional

import typer
from rich.markup import escape

from .report.terminal import Table, console as _console, safe
from .errors import OutputError, ZerogError


app = typer.Typer(
    help="zerog: space manipulators on orbit, on a gravity-offload suspension rig, and in 1 g.",
    no_args_is_help=True,
    add_completion=False,
)
console = _console()  # tables at full width when piped; every string through safe() (zerog.report.terminal)
#: one-line results (zerog check) go to stdout; errors, notes and interrupt messages to stderr, never wrapped
out_console = _console(soft_wrap=True, highlight=False)
err_console = _console(stderr=True, soft_wrap=True, highlight=False)

#: The posture `zerog run` shows when none is given (D-H angles, degrees).
DEFAULT_POSTURE_DEG = {"paper": (0.0, 30.0, -60.0)}


def _arm_or_exit(name: str):
    from .arms import get_arm  # lazy: not loaded by zerog --help, listings

    try:
        return get_arm(name)
    except ZerogError as err:
        err_console.print(f"[red]error:[/red] {escape(str(err))}")
        raise typer.Exit(2) from None


def _dh_table(arm) -> Table:
    left = "a(i-1)" if arm.convention == "modified" else "a"
    alpha = "α(i-1)" if arm.convention == "modified" else "α"
    t = Table(title=f"{arm.name or 'arm'}: {arm.convention} D-H, {arm.n} joints (q adds to θ or d)")
    for col in ("link", "joint", f"{left} [m]", f"{alpha} [°]", "d [m]", "θ [°]", "mass [kg]", "limits"):
        t.add_column(escape(col), justify="right")
    for i, lk in enumerate(arm.links, start=1):
        if lk.revolute:
            lim = f"{math.degrees(lk.limits[0]):.0f}° … {math.degrees(lk.limits[1]):.0f}°"
        else:
            lim = f"{lk.limits[0]:.3g} … {lk.limits[1]:.3g} m"
        t.add_row(
            f"{i} {lk.name}".strip(), lk.joint, f"{lk.a:.5g}", f"{math.degrees(lk.alpha):.5g}",
            f"{lk.d:.5g}", f"{math.degrees(lk.theta):.5g}", f"{lk.mass:.5g}", lim,
        )
    return t


class _Terminated(KeyboardInterrupt):
    """Raised in the main thread by the SIGTERM handler of `zerog run`."""


def _fail(err: BaseException, debug: bool, code: int = 2) -> NoReturn:
    """Say what went wrong in one or two lines on stderr (the traceback too with --debug), exit ``code``.

    Call it inside the ``except`` block, so --debug can show the traceback.
    """
    if debug:
        traceback.print_exc(file=sys.stderr)
    err_console.print(f"[red]error:[/red] {escape(str(err))}")
    raise typer.Exit(code)


def _internal(err: BaseException, debug: bool) -> NoReturn:
    """An exception zerog did not raise on purpose: a bug. One line, the traceback with --debug; exit 1."""
    if debug:
        traceback.print_exc(file=sys.stderr)
    hint = "" if debug else "; run again with --debug to see the traceback"
    err_console.print(f"[red]internal error:[/red] {escape(type(err).__name__)}: {escape(str(err))} "
                      f"(a bug in zerog, please report it{hint})")
    raise typer.Exit(1)


ALLOW_LARGE_HELP = ("run it even if its estimated memory, forward-check steps, rig loop intervals or derivation pass "
                    "the documented limits (README, Limits)")


def _load_checked(scenario: str, crosscheck: Optional[bool], debug: bool, allow_large: bool = False):
    """Load and validate ``scenario`` (zerog check and zerog run): exit 2 with the message if it is bad
    or if running it would pass the documented limits (unless ``allow_large``)."""
    # lazy: not loaded by zerog --help, listings
    from .scenario import load, preflight
    from .scenario.limits import check_limits

    try:
        sc = load(scenario)
        preflight(sc, crosscheck=crosscheck)
        check_limits(sc, crosscheck=crosscheck, allow_large=allow_large)
    except ZerogError as err:
        _fail(err, debug, 2)
    except Exception as err:  # noqa: BLE001 - a bug: say so in one line
        _internal(err, debug)
    return sc


def _check_out(folder: Path, from_option: bool, debug: bool, patterns=None) -> None:
    """The output folder can be written (and, for a run, holds no foreign file an output would replace): else exit 2."""
    # lazy: not loaded by zerog --help, listings, check
    from .report.files import check_writable_dir
    from .report.outdir import check_run_folder

    try:
        if patterns is None:
            check_writable_dir(folder)
        else:
            check_run_folder(folder, patterns)
    except OutputError as err:
        where = ("choose another with --out DIR" if from_option else
                 "set by run.out in the scenario, or choose another with --out DIR")
        if debug:
            traceback.print_exc(file=sys.stderr)
        err_console.print(f"[red]error:[/red] {escape(str(err))} ({where})")
        raise typer.Exit(2) from None


def _scenario_folder(sc) -> Path:
    """The folder a scenario's relative paths start from: its file's folder (the current one for a built-in)."""
    src = str(sc.source)
    if src.startswith("builtin:") or src.startswith("<"):
        return Path.cwd()
    return Path(src).parent


def _inside_scenario_folder(sc, debug: bool, allowed: bool) -> None:
    """run.out must stay in the scenario's folder unless the command line allows otherwise: else exit 2."""
    if sc.out is None or allowed:
        return
    base = Path(os.path.realpath(_scenario_folder(sc)))
    target = Path(os.path.realpath(sc.out))
    if target == base or base in target.parents:
        return
    line = sc.lines.get("run.out") if isinstance(sc.lines, dict) else None
    where = f"{sc.source}:{line}" if line else str(sc.source)
    err_console.print(f"[red]error:[/red] {escape(_sanitize(where))}: run.out leads to {escape(_sanitize(str(target)))}, "
                      f"outside the scenario's folder {escape(_sanitize(str(base)))}: zerog writes outside it only when "
                      "the command line says so; expected a folder inside it (or run with --out DIR, or with "
                      "--allow-outside to accept run.out)")
    raise typer.Exit(2)


#: Text from a scenario file as the terminal may print it (zerog.report.terminal.safe: the one rule).
_sanitize = safe


_ALLOW_OUTSIDE_HELP = "let the scenario's run.out write outside the scenario's folder (absolute, ~ or ..)"
