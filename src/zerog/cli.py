"""The ``zerog`` command.

Degrees are accepted here (``--q-deg``) and converted once; everything below
works in SI units. ``zerog --help`` imports only typer, rich and numpy.

The app and what the commands share are in :mod:`zerog.cli_app`; ``check`` and ``run`` in
:mod:`zerog.cli_run`; the other commands in :mod:`zerog.cli_tools`, ``study`` and ``studies`` in
:mod:`zerog.study.cli`. Importing this module registers them all (in the order ``zerog --help`` lists them);
every name these modules define is importable from here as well.
"""

from __future__ import annotations

from .errors import CrosscheckFailure, OptionError, OutputError, ZerogError  # noqa: F401  (as before the split)
from .report.terminal import Table, safe  # noqa: F401  (as before the split)
from .cli_app import (app, console, out_console, err_console, DEFAULT_POSTURE_DEG, _arm_or_exit, _dh_table,
                      _Terminated, _fail, _internal, ALLOW_LARGE_HELP, _load_checked, _check_out, _scenario_folder,
                      _inside_scenario_folder, _sanitize, _ALLOW_OUTSIDE_HELP)  # noqa: F401
from .cli_run import (check, _RunState, _say_interrupted, _state_text, run, _run, _print_run,
                      _print_budget)
from .cli_tools import (schema, scenarios, show, arms, export, rig_app, size, report_cmd, analyse, excite)  # noqa: F401
from .study.cli import studies as _studies_cmd, study as _study_cmd  # typer and rich only

__all__ = ["app", "console", "out_console", "err_console", "DEFAULT_POSTURE_DEG", "ALLOW_LARGE_HELP", "check", "run",
           "schema", "scenarios", "show", "arms", "export", "rig_app", "size", "report_cmd", "analyse", "excite", "main"]

app.command("study")(_study_cmd)
app.command("studies")(_studies_cmd)


def main() -> None:  # console-script entry point (through zerog_launch, which catches a Ctrl-C while importing)
    try:
        app()
    except KeyboardInterrupt:  # a command without its own handler (run has one), or typer itself
        err_console.print("[red]interrupted[/red] by Ctrl-C (SIGINT): nothing was written.")
        raise SystemExit(130) from None


if __name__ == "__main__":  # pragma: no cover
    main()
