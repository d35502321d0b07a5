"""``zerog study`` and ``zerog studies`` (registered on the main app by :mod:`zerog.cli`).

Exit status: 0 done; 1 the study ran but a cross-check failed or no scenario
succeeded; 2 bad input (study file, option, output folder); 130/143 stopped by
Ctrl-C/SIGTERM, every completed chunk kept (run again with ``--resume``).
"""

from __future__ import annotations

import signal
import sys
import traceback
from typing import Optional
import json
from pathlib import Path

import typer
from rich.markup import escape

from ..report.terminal import Table, console
from ..errors import ZerogError
from . import check, check as check_study

out_console = console(soft_wrap=True, highlight=False)
err_console = console(stderr=True, soft_wrap=True, highlight=False)


def _fail(err: BaseException, debug: bool, code: int = 2):
    if debug:
        traceback.print_exc(file=sys.stderr)
    err_console.print(f"[red]error:[/red] {escape(str(err))}")
    raise typer.Exit(code)


class _Term(KeyboardInterrupt):
    signame = "SIGTERM"


def study(
    target: str = typer.Argument(..., metavar="STUDY", help="study file (.toml) or built-in name (see `zerog studies`); "
                                 "or `check STUDY` to validate one without running it"),
    check_target: Optional[str] = typer.Argument(None, hidden=True),
    out: Optional[str] = typer.Option(None, "--out", help="study folder (default zerog-out/studies/NAME)"),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, help="worker processes of the local cluster "
                                          "(default: every core)"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="run on an existing Dask cluster: the "
                                            "scheduler's address, tcp://HOST:PORT or tls://HOST:PORT"),
    tls_ca_file: Optional[str] = typer.Option(None, "--tls-ca-file", help="with --scheduler tls://...: the CA "
                                              "certificate (PEM) the cluster's certificates are signed by"),
    tls_cert: Optional[str] = typer.Option(None, "--tls-cert", help="with --scheduler tls://...: this client's "
                                           "certificate (PEM)"),
    tls_key: Optional[str] = typer.Option(None, "--tls-key", help="with --scheduler tls://...: this client's "
                                          "private key (PEM)"),
    dashboard: bool = typer.Option(False, "--dashboard", help="serve the local cluster's Dask dashboard on "
                                   "127.0.0.1 (default: no HTTP port at all)"),
    resume: bool = typer.Option(False, "--resume", help="run only the scenarios the folder has no result for"),
    debug: bool = typer.Option(False, "--debug", help="show the traceback of an error"),
    report: bool = typer.Option(False, "--report", help="also write report.html (see `zerog report`) into the folder"),
) -> None:
    """Run a study: many scenarios from one file, on Dask; results.parquet, results.csv, summary.json, figures.

    `zerog study check STUDY` validates the study and every scenario it makes, without running any; a run
    checks the first before it starts, and an invalid one among the rest is a row with its message.
    """
    if target == "check":
        if check_target is None:
            err_console.print("[red]error:[/red] zerog study check STUDY: expected a study file or built-in name")
            raise typer.Exit(2)

        try:
            st, n = check(check_target)
        except ZerogError as err:
            _fail(err, debug, 2)
        out_console.print(f"ok: {st.name} — {n} scenarios ({st.plan} over {', '.join(p.name for p in st.parameters)}) "
                          f"of {st.base_file}; {len(st.objectives)} objectives, "
                          f"{len(st.requirements)} requirement(s)")
        return
    if check_target is not None:
        err_console.print(f"[red]error:[/red] unexpected argument {escape(check_target)!r}; expected "
                          "zerog study STUDY [options] or zerog study check STUDY")
        raise typer.Exit(2)
    # lazy: not loaded by zerog --help, listings, check, run paper
    from .execute import StudyStopped, check_scheduler, default_out, run, security_from_files

    try:
        security = security_from_files(tls_ca_file, tls_cert, tls_key)
        check_scheduler(scheduler, security)
        st, n = check_study(target, first_only=True)
    except ZerogError as err:
        _fail(err, debug, 2)

    came: list[str] = []  # every interrupt, even one a library swallowed: the study then does not end with 0

    def on_term(signum, frame):
        came.append("SIGTERM")
        raise _Term()

    def on_int(signum, frame):
        came.append("Ctrl-C")
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, on_term)
    old_int = signal.signal(signal.SIGINT, on_int)
    try:
        table = run(st, out, workers=workers, scheduler=scheduler, resume=resume, progress=True,
                    say=lambda m: err_console.print(escape(m)), security=security, dashboard=dashboard)
        if came:  # it came while the study was finishing and was swallowed on the way: not a clean end
            raise StudyStopped(0, 0, out if out is not None else default_out(st), came[0])
    except StudyStopped as e:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the message short
        done = f"{e.done} of {e.total} scenarios done" if e.total else "while finishing"
        err_console.print(f"[red]interrupted[/red] by {e.signame}: {done}; every completed chunk is kept in "
                          f"{escape(str(e.out))}"
                          f"{'/chunks' if e.done or not e.total else ''}. Run again with --resume to finish.")
        raise typer.Exit(143 if e.signame == "SIGTERM" else 130) from None
    except KeyboardInterrupt as e:
        name = getattr(e, "signame", "Ctrl-C")
        err_console.print(f"[red]interrupted[/red] by {name} before any scenario completed")
        raise typer.Exit(143 if name == "SIGTERM" else 130) from None
    except ZerogError as err:
        _fail(err, debug, 2)
    finally:
        signal.signal(signal.SIGTERM, old)
        signal.signal(signal.SIGINT, old_int)
    _print(st, table, out, report, debug)


def _print(st, table, out, report: bool = False, debug: bool = False) -> None:
    from .execute import default_out  # lazy: not loaded by zerog --help, listings, check, run paper

    folder = Path(out) if out is not None else default_out(st)
    summ = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    sc = summ["scenarios"]
    t = Table(title=escape(f"{st.name}: {sc['ok']} of {sc['total']} scenarios ok"))
    for c in ("objective", "min", "max", "p50", "p95", "p99"):
        t.add_column(c, justify="right")
    for c, e in summ["objectives"].items():
        t.add_row(escape(c), *(f"{e[k]:.4g}" if k in e else "" for k in ("min", "max", "p50", "p95", "p99")))
    out_console.print(t)
    for f in sc.get("first_failures", []):
        err_console.print(f"failed: {escape(f)}")
    if "admissible" in summ:
        a = summ["admissible"]
        out_console.print(f"{a['scenarios']} of {a['of']} scenarios meet {escape('; '.join(a['requirements']))}")
    req = summ.get("requirement")
    if req:
        for name, e in req["parameters"].items():
            if "threshold" in e:
                at = ", ".join(f"{k} = {v:.4g}" for k, v in e["at"].items())
                extra = (f"; by bisection {e['threshold_bisection']:.6g} (± {e['bisection_tolerance']:.2g})"
                         if "threshold_bisection" in e else "")
                out_console.print(f"requirement: {escape(name)} {e['admissible']} {e['threshold']:.6g}"
                                  f"{' (at ' + escape(at) + ')' if at else ''}{escape(extra)}")
            else:
                out_console.print(f"requirement: {escape(name)}: {escape(e.get('note', ''))}")
    for c, per in summ.get("sobol", {}).get("indices", {}).items():
        top = max(per, key=lambda k: per[k]["ST"])
        out_console.print(f"sobol: {escape(c)} is driven most by {escape(top)} (ST = {per[top]['ST']:.3g} ± "
                          f"{per[top]['ST_conf']:.2g})")
    out_console.print(f"wrote {escape(str(folder))}: results.parquet, results.csv, summary.json, "
                      f"{len(summ.get('figures', []))} figures")
    if report:
        from ..report.html import write_report  # lazy: not loaded by zerog --help, listings, check, run paper

        try:
            out_console.print(f"wrote {escape(str(write_report(folder)))}")
        except ZerogError as err:
            _fail(err, debug, 1)
    if sc["ok"] == 0:
        raise typer.Exit(1)


def studies() -> None:
    """List the studies shipped with zerog."""
    from .spec import builtin_studies, load_study  # lazy: not loaded by zerog --help, listings, check, run paper

    t = Table(title="built-in studies (zerog study NAME)")
    t.add_column("name")
    t.add_column("scenarios", justify="right")
    t.add_column("description")
    for name in builtin_studies():
        try:
            from .sampling import plan_size  # lazy: not loaded by zerog --help, listings, check, run paper

            st = load_study(name, check_base=False)  # shipped studies: their bases are checked by the test suite
            t.add_row(name, str(plan_size(st)), escape(st.description))
        except ZerogError as err:
            t.add_row(name, "", escape(f"(does not load: {err})"))
    out_console.print(t)
