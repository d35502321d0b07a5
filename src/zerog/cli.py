"""The ``zerog`` command.

Degrees are accepted here (``--q-deg``) and converted once; everything below
works in SI units. ``zerog --help`` imports only typer, rich and numpy.
"""

from __future__ import annotations

import gc
import math
import os
import signal
import sys
import traceback
from pathlib import Path
from typing import NoReturn, Optional

import typer
from rich.markup import escape

from .report.terminal import Table, console as _console, safe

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
    from .arms import get_arm
    from .errors import ZerogError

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
    from .errors import ZerogError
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
    from .errors import OutputError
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


@app.command()
def check(
    scenario: str = typer.Argument(..., help="scenario file (.toml) or built-in name (see `zerog scenarios`)"),
    crosscheck: Optional[bool] = typer.Option(None, "--crosscheck/--no-crosscheck",
                                              help="check that MuJoCo accepts the arm (default: as the scenario says)"),
    allow_outside: bool = typer.Option(False, "--allow-outside", help=_ALLOW_OUTSIDE_HELP),
    debug: bool = typer.Option(False, "--debug", help="show the traceback of an error"),
    allow_large: bool = typer.Option(False, "--allow-large", help=ALLOW_LARGE_HELP),
) -> None:
    """Load and validate a scenario, and the arm it names, without running anything.

    Prints a one-line summary and exits 0, or says what to fix (file, line,
    key, value found, what was expected) and exits 2.
    """
    from .scenario import describe

    sc = _load_checked(scenario, crosscheck, debug, allow_large)
    if sc.out is not None:
        _inside_scenario_folder(sc, debug, allow_outside)
        _check_out(sc.out, False, debug)
    for note in sc.notes:
        err_console.print(f"[yellow]note:[/yellow] {escape(_sanitize(note))}")
    out_console.print(f"ok: {escape(_sanitize(describe(sc)))}")


class _RunState:
    """What `zerog run` is doing, for the message if it is interrupted."""

    def __init__(self) -> None:
        self.stage = "loading the scenario"
        self.folder: Path | None = None
        self.done: list[Path] | None = None  # files put in place so far (None: writing has not begun)


def _say_interrupted(state: _RunState, signame: str) -> None:
    folder = f"{state.folder}{os.sep}" if state.folder is not None else ""
    if state.done is None:
        rest = f"nothing was written; {folder} is as it was" if folder else "nothing was written"
        err_console.print(f"[red]interrupted[/red] by {signame} during {escape(state.stage)}: {escape(rest)}.")
        return
    from .report.outdir import MANIFEST

    written = [p.name for p in state.done if p.name != MANIFEST]
    if not written:  # staged: the folder still holds the earlier run (or does not exist)
        err_console.print(f"[red]interrupted[/red] by {signame} while writing to {escape(folder)}: nothing of this run "
                          f"was put in place; {escape(folder)} is as it was.")
        return
    err_console.print(  # written in place, among files zerog did not write (those are untouched)
        f"[red]interrupted[/red] by {signame} while writing to {escape(folder)}: wrote {escape(', '.join(written))} "
        f"(whole files); the folder marks no complete run ({MANIFEST} says incomplete); run again to finish."
    )


def _state_text(partial) -> str:
    rev = partial.arm.revolute
    q, qd = partial.q[-1], partial.qd[-1]
    fq = ", ".join(f"{math.degrees(v):.4g}°" if r else f"{v:.4g} m" for v, r in zip(q, rev))
    fv = ", ".join(f"{math.degrees(v):.4g}°/s" if r else f"{v:.4g} m/s" for v, r in zip(qd, rev))
    return f"t = {partial.t[-1]:.6g} s, q = ({fq}), q̇ = ({fv})"


@app.command()
def run(
    scenario: str = typer.Argument("paper", help="scenario file (.toml) or built-in name (see `zerog scenarios`)"),
    out: Optional[str] = typer.Option(None, "--out", help="output folder (default: run.out of the scenario, "
                                                           "else zerog-out/<scenario name>)"),
    crosscheck: Optional[bool] = typer.Option(None, "--crosscheck/--no-crosscheck",
                                              help="run MuJoCo beside the model (default: as the scenario says)"),
    allow_outside: bool = typer.Option(False, "--allow-outside", help=_ALLOW_OUTSIDE_HELP),
    debug: bool = typer.Option(False, "--debug", help="show the traceback of an error"),
    allow_large: bool = typer.Option(False, "--allow-large", help=ALLOW_LARGE_HELP),
    report: bool = typer.Option(False, "--report", help="also write report.html, the offline HTML report (see "
                                                        "`zerog report`), as one of the run's files"),
) -> None:
    """Run a scenario: torques by the model and by MuJoCo, and beside them on orbit and in 1 g.

    Writes timeseries.csv, summary.json and PNG figures into the output folder
    and prints a table. Without SCENARIO it runs the seed paper's experiment.
    The scenario and the output folder are checked before anything is
    computed (exit status 2 if either is bad). The folder then holds either
    its earlier complete run or this one, never a mix; files zerog did not
    write there are never touched. A scenario's run.out may not point outside
    the scenario's folder unless --out or --allow-outside says so. Exit
    status: 0 done, 1 the run failed (what was computed is kept), 2 bad
    input, 3 a cross-check failed (beyond its tolerance; the outputs say
    which), 130 / 143 interrupted by Ctrl-C / SIGTERM.
    """
    state = _RunState()

    def on_term(signum, frame):
        raise _Terminated()

    import threading

    main = threading.current_thread() is threading.main_thread()  # only there can handlers be set
    old_int = signal.getsignal(signal.SIGINT)
    old = signal.signal(signal.SIGTERM, on_term) if main else None
    # One run is one bounded job whose cyclic garbage (its figures) is small, while each pass of the cyclic
    # collector walks every object numba, matplotlib and scipy made when imported (a quarter of a million;
    # 0.4 s of CPU over a paper run): the collector waits until the run is over. Freed by reference count as ever.
    collecting = gc.isenabled()
    gc.disable()
    try:
        _run(scenario, out, crosscheck, debug, state, allow_outside, allow_large, report)
    except KeyboardInterrupt as e:
        if main:  # a second Ctrl-C must not cut the message short
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
        sigterm = isinstance(e, _Terminated)
        _say_interrupted(state, "SIGTERM" if sigterm else "Ctrl-C (SIGINT)")
        raise typer.Exit(143 if sigterm else 130) from None
    finally:
        if collecting:
            gc.enable()
        if main:
            signal.signal(signal.SIGTERM, old)
            if old_int is not None:
                signal.signal(signal.SIGINT, old_int)


def _run(scenario: str, out: Optional[str], crosscheck: Optional[bool], debug: bool, state: _RunState,
         allow_outside: bool = False, allow_large: bool = False, report: bool = False) -> None:
    import contextlib
    import time

    from . import job
    from .errors import OutputError, ZerogError
    from .report.files import journal
    from .report.outdir import output_lock

    t0 = time.perf_counter()
    if out is not None and not out.strip():
        err_console.print(f"[red]error:[/red] --out {escape(repr(out))} is empty; expected a folder name, e.g. --out results")
        raise typer.Exit(2)
    sc = _load_checked(scenario, crosscheck, debug, allow_large)
    state.stage = "checking the output folder"
    if out is None:
        _inside_scenario_folder(sc, debug, allow_outside)
    folder = Path(out) if out else (sc.out if sc.out is not None else Path("zerog-out") / sc.name)
    _check_out(folder, out is not None, debug, patterns=job.OUTPUT_PATTERNS + (("report.html",) if report else ()))
    for note in sc.notes:
        err_console.print(f"[yellow]note:[/yellow] {escape(_sanitize(note))}")
    state.folder = folder
    failure = None
    lock = contextlib.ExitStack()
    try:
        lock.enter_context(output_lock(folder))  # before computing: a second run into this folder stops here
    except OutputError as err:
        _fail(err, debug, 2)
    try:
        with lock, console.status("working") as status:
            def progress(msg: str) -> None:
                state.stage = msg
                status.update(msg)

            # a forward run that fails keeps the torques and says what broke (zerog.job.compute_keeping)
            jr, failure = job.compute_keeping(sc, crosscheck=crosscheck, progress=progress,
                                              on_failure=(lambda err: traceback.print_exc(file=sys.stderr))
                                              if debug else None)
            state.stage = "writing files"
            status.update("writing files")
            summ = job.summary(jr)  # once: written to summary.json and printed below
            with journal() as done:
                state.done = done
                written = job.write(jr, folder, extra=job.failure_outputs(failure), report=report, summary_dict=summ)
    except ZerogError as err:
        if state.done is not None:  # the outputs could not be written: say what became of the folder
            from .report.outdir import MANIFEST

            wrote = [p.name for p in state.done if p.name != MANIFEST]
            if debug:
                traceback.print_exc(file=sys.stderr)
            err_console.print(f"[red]error:[/red] {escape(str(err))}")
            if wrote:
                err_console.print(f"wrote {escape(', '.join(wrote))} to {escape(str(folder))}{os.sep} before that "
                                  f"(whole files); the folder marks no complete run ({MANIFEST} says incomplete)")
            else:
                err_console.print(f"nothing of this run was put in place; {escape(str(folder))}{os.sep} is as it was")
            raise typer.Exit(1) from None
        _fail(err, debug, 1)
    except (KeyboardInterrupt, typer.Exit):
        raise
    except Exception as err:  # noqa: BLE001 - a bug: say so in one line
        _internal(err, debug)
    _print_run(sc, summ, folder, written, time.perf_counter() - t0)
    if failure is None:
        from .checks import confirm
        from .errors import CrosscheckFailure

        try:
            confirm(summ)
        except CrosscheckFailure as err:
            for sentence in str(err).split("; "):
                err_console.print(f"[red]error:[/red] cross-check failed: {escape(sentence)}")
            err_console.print("the results are not confirmed; every output is written and summary.json lists the "
                              "failed checks under checks.failed (exit status 3)")
            raise typer.Exit(3) from None
    if failure is not None:
        err_console.print(f"[red]error:[/red] the forward check under the model torques failed: {escape(str(failure))}")
        partial = getattr(failure, "partial", None)
        if partial is not None:
            err_console.print(f"last state reached: {escape(_state_text(partial))}; the partial forward run is in "
                              f"{escape(str(folder / 'forward_partial.csv'))}, the torques above are complete")
        else:
            err_console.print("the torques above are complete; summary.json has no forward-check figures")
        raise typer.Exit(1)


def _print_run(sc, summ: dict, folder, written, elapsed: float) -> None:
    key = summ["scenario"]["field"]
    rig = "ground_test" in summ  # a rig run: the ground test is the rig in the loop
    console.print(f"[bold]{escape(_sanitize(sc.name))}[/bold]"
                  + (f": {escape(_sanitize(sc.description))}" if sc.description else ""))
    t = Table(title=escape(f"joint torques over {summ['scenario']['t_end_s'] - summ['scenario']['t_start_s']:g} s "
                           f"({summ['scenario']['samples']} samples), peak |τ| [N·m]"))
    t.add_column("joint", justify="left")
    if rig:
        t.add_column(escape(f"ground test ({summ['ground_test']['is']})"), justify="right")
        t.add_column(escape(summ["paper_model"]["is"]), justify="right")
    else:
        t.add_column(escape(f"ground test ({key})"), justify="right")
    if "crosscheck" in summ:
        t.add_column("MuJoCo rel. error" + (" (rig run)" if rig else ""), justify="right")
    scaled = "scale_Nm" in summ.get("crosscheck", {})  # the relative error's stated scale, per joint
    if scaled:
        t.add_column("its scale", justify="right")
    if "orbit" in summ:
        t.add_column("orbit", justify="right")
    if "ground" in summ and key != "ground":
        t.add_column("plain 1 g", justify="right")
    if "ground_vs_orbit" in summ:
        t.add_column("test − orbit, max", justify="right")
        if rig:
            t.add_column("model − orbit, max", justify="right")
    target = summ.get("ground_vs_target")  # a test that stands for the Moon, Mars, ...: how far from there
    if target:
        t.add_column(escape(f"{target['target']} ({target['g_m_s2']:g} m/s²)"), justify="right")
        t.add_column(escape(f"test − {target['target']}, max"), justify="right")
    verdict = {c["name"]: c for c in summ.get("checks", {}).get("items", [])}
    inv = verdict.get("rig_torque_vs_mujoco" if rig else "inverse_vs_mujoco", {})
    inv_tol = inv.get("tolerance", math.inf)
    for j, lk in enumerate(sc.arm.links):
        name = escape(_sanitize(lk.name))
        if rig:
            row = [f"{j + 1} {name}", f"{summ['ground_test']['peak_torque_Nm'][j]:.4g}",
                   f"{summ['paper_model']['peak_torque_Nm'][j]:.4g}"]
        else:
            row = [f"{j + 1} {name}", f"{summ[key]['peak_torque_Nm'][j]:.4g}"]
        if "crosscheck" in summ:
            v = summ['crosscheck']['max_torque_rel_diff' if rig else 'max_rel_error'][j]
            row.append(f"{v:.1e}" + ("" if v <= inv_tol else " [red]FAILED[/red]"))
        if scaled:
            row.append(f"{summ['crosscheck']['scale_Nm'][j]:.4g}")
        if "orbit" in summ:
            row.append(f"{summ['orbit']['peak_torque_Nm'][j]:.4g}")
        if "ground" in summ and key != "ground":
            row.append(f"{summ['ground']['peak_torque_Nm'][j]:.4g}")
        if "ground_vs_orbit" in summ:
            row.append(f"{summ['ground_vs_orbit']['max_abs_diff_Nm'][j]:.4g}")
            if rig:
                row.append(f"{summ['ground_vs_orbit']['paper_model_max_abs_diff_Nm'][j]:.4g}")
        if target:
            row.append(f"{summ['target']['peak_torque_Nm'][j]:.4g}")
            row.append(f"{target['max_abs_diff_Nm'][j]:.4g}")
        t.add_row(*row)
    console.print(t)
    if "crosscheck" in summ:
        cc = summ["crosscheck"]
        if "relative_to" in cc:
            console.print(escape(f"MuJoCo rel. error: max |difference| / {cc['relative_to']}."))
        if "scale_is" in cc:
            console.print(escape(f"Its scale [N·m]: {cc['scale_is']}."))
        if "max_cable_angle_diff_rad" in cc:
            console.print(escape(f"MuJoCo rig run: max cable-angle difference {max(cc['max_cable_angle_diff_rad']):.1e} rad "
                                 f"(tolerance {cc['tolerance']['cable_angle_rad']:g} rad), torques within "
                                 f"{max(cc['max_torque_rel_diff']):.1e} of their scale (tolerance {cc['tolerance']['torque_rel']:g}): ")
                          + ("within tolerance" if cc.get("passed") else "[red]BEYOND TOLERANCE, FAILED[/red]"))
    integ = summ.get("model_forward", {}).get("integrator", "solve_ivp")
    zf = "zerog forward run (compiled RK4, step doubling)" if integ == "rk4" else "zerog forward run (solve_ivp)"
    for name, what in (("forward_mujoco_vs_motion", "MuJoCo forward run (RK4)"), ("forward_model_vs_motion", zf)):
        c = verdict.get(name)
        if c is None:
            continue
        if c["passed"]:
            console.print(f"{what} under the model torques stays within {c['value']:.1e} rad of the motion "
                          f"(tolerance {c['tolerance']:g} rad).")
        else:
            console.print(f"{what} under the model torques drifts {c['value']:.3g} rad from the motion (joint "
                          f"{c['joint']}): beyond its tolerance {c['tolerance']:g} rad, [red]FAILED[/red].")
    if rig:
        console.print(escape(f"ground test = {summ['ground_test']['what']}; {summ['paper_model']['is']} = "
                             f"{summ['paper_model']['what']}."))
    if "budget" in summ:
        _print_budget(sc, summ)
    console.print(f"wrote {len(written)} files to {escape(str(folder))}/ in {elapsed:.1f} s")


def _print_budget(sc, summ: dict) -> None:
    """The rig run: ground test − orbit per joint, split by cause (peak |part|), for the rig in the loop, the
    paper's model of this rig, and their difference part by part; and the cable angles."""
    short = {"residual_gravity": "resid. g", "added_inertia": "added M", "cable_angle": "cable",
             "friction": "friction", "remainder": "tracking"}
    b = summ["budget"]
    t = Table(title=escape(f"ground test − {b.get('against', 'orbit')}, peak |part| per cause [N·m]: rig in the loop, the paper's model "
                           "of this rig, and rig − model part by part"))
    t.add_column("joint", justify="left")
    t.add_column("", justify="left")
    for key in b["parts"]:
        t.add_column(escape(short.get(key, key)), justify="right")
    t.add_column("total", justify="right")
    sets = [("rig", "parts", "total_peak_Nm")]
    if "model_parts" in b:
        sets += [("model", "model_parts", "model_total_peak_Nm"), ("rig − model", "difference_parts",
                                                                    "difference_total_peak_Nm")]
    for j, lk in enumerate(sc.arm.links):
        for i, (label, pk, tk) in enumerate(sets):
            t.add_row(f"{j + 1} {lk.name}" if i == 0 else "", label, *(f"{v[j]:.3g}" for v in b[pk].values()),
                      f"{b[tk][j]:.3g}", end_section=i == len(sets) - 1)
    console.print(t)
    rig = summ["rig"]
    angles = ", ".join(f"{c} {a:.3g}°" for c, a in zip(rig["cables"], rig["max_cable_angle_deg"]))
    console.print(escape(f"max cable angle: {angles}; the parts add up to the total within {b['closure_error_Nm']:.1e} N·m "
                         f"(model: {b.get('model_closure_error_Nm', 0.0):.1e} N·m)."))
    noisy = [short.get(p, p) for p, flags in b.get("noise_driven", {}).items() if any(flags)]
    if noisy:
        console.print(escape(f"driven by the measurement noise (through the servo commands): {', '.join(noisy)}."))


@app.command()
def schema(reference: bool = typer.Option(False, "--reference",
                                          help="print the Markdown key reference instead of the JSON Schema")) -> None:
    """Print the JSON Schema of scenario files (for editors: taplo, Even Better TOML), or the key reference.

    Both come from the one declaration every scenario is checked against; the
    repository keeps them as docs/scenario.schema.json and
    docs/scenario-reference.md (python -m zerog.scenario.docs rewrites them).
    """
    from .scenario import docs

    sys.stdout.write(docs.reference() if reference else docs.schema_text())


@app.command()
def scenarios() -> None:
    """List the scenarios shipped with zerog."""
    from .scenario.builtin import builtin_descriptions

    t = Table(title="built-in scenarios (zerog run NAME)")
    t.add_column("name")
    t.add_column("description")
    for name, text, ok in builtin_descriptions():
        t.add_row(escape(_sanitize(name)), escape(_sanitize(text if ok else f"(does not load: {text})")))
    console.print(t)


@app.command()
def show(
    arm: str = typer.Argument("paper", help="catalogue arm (see `zerog arms`)"),
    q_deg: Optional[str] = typer.Option(
        None, "--q-deg", help="posture as comma-separated joint values in degrees (m for prismatic joints)"
    ),
) -> None:
    """Show an arm's D-H table and its end-effector pose at a posture."""
    import numpy as np

    from .kinematics import fk

    model = _arm_or_exit(arm)
    if q_deg is None:
        values = DEFAULT_POSTURE_DEG.get(arm, (0.0,) * model.n)
    else:
        example = ",".join(["0"] * model.n)
        try:
            values = tuple(float(v) for v in q_deg.split(","))
        except ValueError:
            err_console.print(f"[red]error:[/red] --q-deg {escape(repr(q_deg))} is not a list of numbers; expected "
                              f"{model.n} numbers separated by commas, e.g. --q-deg {example}")
            raise typer.Exit(2) from None
        if len(values) != model.n:
            err_console.print(f"[red]error:[/red] --q-deg has {len(values)} value(s); expected {model.n}, one per "
                              f"joint of {escape(model.name)}, e.g. --q-deg {example}")
            raise typer.Exit(2)
        if not all(math.isfinite(v) for v in values):
            err_console.print(f"[red]error:[/red] --q-deg {escape(q_deg)} holds nan or inf; expected finite numbers")
            raise typer.Exit(2)
    q = np.array([math.radians(v) if lk.revolute else v for v, lk in zip(values, model.links)])
    console.print(_dh_table(model))
    T = fk(model, q)
    T = np.where(np.abs(T) < 5e-13, 0.0, T)  # no "-0.000000" in the table
    pose = Table(title=escape("end-effector pose 0Tn at q = (" + ", ".join(f"{v:g}" for v in values) + ") [° or m]"))
    for col in ("", "n", "o", "a", "p [m]"):
        pose.add_column(escape(col), justify="right")
    for r, axis in enumerate("xyz"):
        pose.add_row(axis, *(f"{T[r, c]: .6f}" for c in range(4)))
    console.print(pose)


@app.command()
def arms() -> None:
    """List the arms in the catalogue."""
    from .arms import CATALOGUE

    t = Table(title="zerog catalogue")
    t.add_column("name")
    t.add_column("description")
    for name, (_, text) in CATALOGUE.items():
        t.add_row(name, text)
    console.print(t)


@app.command()
def export(
    arm: str = typer.Argument(..., help="catalogue arm (see `zerog arms`)"),
    format: str = typer.Option("urdf", "--format", help="urdf or mjcf"),
    out: Optional[str] = typer.Option(None, "--out", help="file to write (default: print to the terminal)"),
    field: Optional[str] = typer.Option(
        None, "--field",
        help="mjcf only, the model's gravity: orbit (default, no gravity), ground (1 g) or offload (the paper's "
             "compound field: 1 g, links 2..n suspended with an added mass equal to their own, unloading error -0.5%)"),
    debug: bool = typer.Option(False, "--debug", help="show the traceback of an error"),
) -> None:
    """Write a catalogue arm as URDF or MJCF (link frames are its D-H frames; MJCF with visual geometry)."""
    from .errors import ZerogError
    from .export import export as do_export

    model = _arm_or_exit(arm)
    options = {}
    if field is not None:
        if format.lower() != "mjcf":
            err_console.print(f"[red]error:[/red] --field {escape(field)} applies to --format mjcf only; URDF carries "
                              "no gravity (leave --field out, or use --format mjcf)")
            raise typer.Exit(2)
        from .fields import Ground, Offload, Orbit

        fields = {"orbit": lambda: Orbit(), "ground": lambda: Ground(), "offload": lambda: Offload.paper(model)}
        if field.lower() not in fields:
            err_console.print(f"[red]error:[/red] --field {escape(repr(field))}; expected orbit, ground or offload")
            raise typer.Exit(2)
        options["field"] = fields[field.lower()]()
    if out is None:
        try:
            text = do_export(model, format, **options)
        except ZerogError as err:
            _fail(err, debug, 2)
        typer.echo(text)
        return
    if not out.strip():
        err_console.print(f"[red]error:[/red] --out {escape(repr(out))} is empty; expected a file name, "
                          f"e.g. --out {escape(arm + '.' + format)}")
        raise typer.Exit(2)
    import stat

    from .errors import OutputError
    from .export import export_file
    from .report.files import existing

    try:
        st = existing(out, what="--out")
    except OutputError as err:
        _fail(err, debug, 2)
    if st is not None and stat.S_ISDIR(st.st_mode):
        err_console.print(f"[red]error:[/red] --out {escape(out)} is a folder; expected a file name, "
                          f"e.g. --out {escape(str(Path(out) / (arm + '.' + format)))}")
        raise typer.Exit(2)
    try:
        export_file(model, format, out, **options)
    except OutputError as err:  # refused before anything was computed (or could not be written)
        _fail(err, debug, 1 if getattr(err, "while_writing", False) else 2)
    except ZerogError as err:
        _fail(err, debug, 2)
    console.print(f"wrote {escape(out)} ({format}, {model.n} joints)")


rig_app = typer.Typer(help="The suspension rig: sizing its servos and unloaders.", no_args_is_help=True,
                      add_completion=False)
app.add_typer(rig_app, name="rig")


@rig_app.command("size")
def size(
    scenario: str = typer.Argument("paper-rig", help="scenario file (.toml) or built-in name; its \\[rig] is the starting point"),
    max_cable_angle_deg: float = typer.Option(..., "--max-cable-angle-deg", help="largest cable angle from vertical allowed, degrees"),
    torque_fraction: float = typer.Option(0.01, "--torque-fraction",
                                          help="residual gravity allowed, as a fraction of each joint's orbit peak torque"),
    debug: bool = typer.Option(False, "--debug", help="show the traceback of an error"),
) -> None:
    """What each servo must do to keep every cable within an angle, and the unloading accuracy |δ| needed.

    Works from the scenario's trajectory; with no \\[rig] in the scenario, the
    paper's rig (links 2..n on balance beams) on its arm is assumed.
    """
    from .errors import OptionError, ZerogError
    from .validate import number

    try:
        number(max_cable_angle_deg, "--max-cable-angle-deg", error=OptionError, unit="°", lo=0, lo_open=True, hi=90,
               hi_open=True)
        number(torque_fraction, "--torque-fraction", error=OptionError, lo=0, lo_open=True, hi=1,
               expected="a finite number > 0 and ≤ 1 (0.01 is 1 % of each joint's orbit peak torque)")
    except ZerogError as err:
        _fail(err, debug)
    try:
        from .rig.sizing import size_scenario
        from .scenario import load

        sc = load(scenario)
        s = size_scenario(sc, max_cable_angle_deg=max_cable_angle_deg, torque_fraction=torque_fraction)
    except ZerogError as err:
        _fail(err, debug)
    t = Table(title=escape(f"{_sanitize(sc.name)}: servos to keep every cable within {max_cable_angle_deg:g}° "
                           f"(second-order loops, ζ = {s.damping:g})"))
    noisy = any(need.noise_accel > 0 for need in s.servos)
    cols = ["servo", "bandwidth [Hz]", "max speed", "max accel (motion)"] + (["accel from noise, about"] if noisy else [])
    for col in cols:
        t.add_column(escape(col), justify="right")
    for need in s.servos:
        if need.unit == "rad":
            sp, ac, an = (f"{math.degrees(need.max_speed):.4g} °/s", f"{math.degrees(need.max_accel):.4g} °/s²",
                          f"{math.degrees(need.noise_accel):.4g} °/s²")
        else:
            sp, ac, an = f"{need.max_speed:.4g} m/s", f"{need.max_accel:.4g} m/s²", f"{need.noise_accel:.4g} m/s²"
        t.add_row(escape(need.name), f"≥ {s.bandwidth_hz:.3g}", sp, ac, *([an] if noisy else []))
    console.print(t)
    if noisy:
        console.print(escape("the motion's own accelerations are those of the noise-free commands; the sampled, noisy "
                             "measurement makes each command jump at every sample, so a run (zerog run) shows servo "
                             "accelerations of about the last column (ω²·3√2·σ of the command, up to a_max)"))
    for msg in s.messages(sc.arm):
        console.print(f"[yellow]warning:[/yellow] {escape(msg)}")
    if s.limiting_joint >= 0:
        lk = sc.arm.links[s.limiting_joint]
        left_out = (f" (joints {', '.join(str(j + 1) for j in s.unfixable_joints)} left out: unloaded gravity)"
                    if s.unfixable_joints else "")
        console.print(escape(f"unloading accuracy: |δ| ≤ {s.max_abs_delta:.3g} keeps residual gravity under "
                             f"{100 * torque_fraction:g} % of the orbit peak torque on every joint the cables load"
                             f"{left_out} (joint {s.limiting_joint + 1}, {lk.name}, sets it)"))
    else:
        console.print(escape("unloading accuracy: no joint carries the weight of a suspended link; δ does not matter"))
    console.print("(estimate from the loops' error series; check it with `zerog run` on a scenario with those servos)")


@app.command("report")
def report_cmd(
    folder: str = typer.Argument(..., help="the output folder of a `zerog run`"),
    out: Optional[str] = typer.Option(None, "--out", help="the report file (default: report.html in the folder, "
                                                          "listed in its manifest)"),
    verify: Optional[str] = typer.Option(None, "--verify", help="a report file: say whether FOLDER still holds the "
                                                                "files it states, byte for byte"),
    debug: bool = typer.Option(False, "--debug", help="show the traceback of an error"),
) -> None:
    """Write a run's report: one offline HTML file (answer, evidence, figures, 3-D view, provenance), or verify one.

    The same folder always gives the same bytes. With --verify REPORT, nothing is written: exit status 0 when
    the folder matches the report, 1 when a file differs (each difference is printed). Exit status 2: bad
    input (not a complete run folder, a file changed since zerog wrote it, not a report).
    """
    from .errors import ZerogError
    from .report import html as report_html

    try:
        if verify is not None:
            v = report_html.verify(verify, folder)
            for problem in v.problems:
                err_console.print(f"[red]differs:[/red] {escape(_sanitize(problem))}")
            if not v.matches:
                err_console.print(f"{escape(folder)} does not match {escape(verify)} ({len(v.problems)} differences)")
                raise typer.Exit(1)
            out_console.print(f"{escape(folder)} matches {escape(verify)}: {v.checked} files, byte for byte")
            return
        path = report_html.write_report(folder, out)
    except ZerogError as err:
        _fail(err, debug, 2)
    out_console.print(f"wrote {escape(str(path))} ({path.stat().st_size / 1e6:.2f} MB)")


@app.command()
def analyse(
    log: str = typer.Argument(..., help="the test log: .csv, .tdms, or a ROS 2 bag folder (sqlite3 or MCAP)"),
    scenario: str = typer.Option(..., "--scenario", "-s", help="the rig as designed: a built-in scenario name or a file"),
    out: Optional[str] = typer.Option(None, "--out", help="output folder (default zerog-out/analyse-<log name>)"),
    columns: Optional[str] = typer.Option(None, "--columns",
                                          help="column map, e.g. 't=time\\[ms], q1=enc1\\[deg], tau1=trq1\\[N*m]', or @FILE "
                                               "(default columns t_s, q<k>_rad, tau<k>_Nm)"),
    rate_hz: Optional[float] = typer.Option(None, "--rate-hz", help="resample to this rate (default: the log's own)"),
    cutoff_hz: Optional[float] = typer.Option(None, "--cutoff-hz",
                                              help="differentiator cut-off (default min(rate/25, 10 Hz))"),
    inertial: bool = typer.Option(False, "--inertial",
                                  help="also identify the links' inertial parameters (base set by QR)"),
    report: bool = typer.Option(False, "--report", help="also write report.html (see `zerog report`) into the folder"),
) -> None:
    """Analyse a ground-test log: identify the rig and the joints, predict the orbit torques with their band.

    Writes summary.json, parameters.csv, ground_torques.csv, orbit_torques.csv and figures. Exit status 4: written,
    but a suspension's unloading error cannot be given from this log (or the orbit prediction is refused).
    """
    from .groundtest.commands import analyse_command

    raise typer.Exit(analyse_command(log, scenario, out, columns, rate_hz, cutoff_hz, out_console, err_console,
                                     inertial, report))


@app.command()
def excite(
    scenario: str = typer.Option(..., "--scenario", "-s", help="the arm and rig: a built-in scenario name or a file"),
    out: Optional[str] = typer.Option(None, "--out", help="output folder (default zerog-out/excite-<scenario name>)"),
    harmonics: int = typer.Option(3, "--harmonics", help="harmonics of the Fourier series per joint"),
    period: float = typer.Option(10.0, "--period", help="period of the motion, s"),
    ramp: Optional[float] = typer.Option(None, "--ramp", help="length of the ramp in from rest and of the ramp out "
                                         "to rest, s (default: one period)"),
    cycles: int = typer.Option(1, "--cycles", help="whole periods between the ramps"),
    rate_hz: float = typer.Option(100.0, "--rate-hz", help="sample rate of the written trajectory, Hz"),
    max_joint_speed: float = typer.Option(1.0, "--max-joint-speed",
                                          help="|q̇| limit, rad/s (m/s), of joints without velocity_limit in the "
                                               "scenario"),
    max_joint_acc: float = typer.Option(2.0, "--max-joint-acc",
                                        help="|q̈| limit, rad/s² (m/s²), of joints without acceleration_limit in the "
                                             "scenario"),
    max_excursion_deg: float = typer.Option(45.0, "--max-excursion-deg",
                                            help="largest excursion of a revolute joint from the start posture, deg"),
    max_cable_angle_deg: float = typer.Option(1.0, "--max-cable-angle-deg", help="largest cable angle from vertical, deg"),
    seed: int = typer.Option(0, "--seed", help="seed of the optimiser's starting points"),
    starts: int = typer.Option(2, "--starts", help="optimiser starts (more: slower, often better)"),
) -> None:
    """Propose a periodic excitation motion (finite Fourier series) that keeps every limit and minimises the
    identification regressor's condition number, ramped in from rest at the start posture and back.

    Limits: the scenario's joint limits, velocity_limit, acceleration_limit and servo limits, else the options.

    Writes trajectory.csv (replays as \\[trajectory] type = "table"), motion.png and summary.json.
    """
    from .groundtest.commands import excite_command

    raise typer.Exit(excite_command(scenario, out, harmonics, period, rate_hz, max_cable_angle_deg, seed, out_console,
                                    err_console, starts, max_joint_speed=max_joint_speed, max_joint_acc=max_joint_acc,
                                    max_excursion_deg=max_excursion_deg, ramp=ramp, cycles=cycles))


from .study.cli import studies as _studies_cmd, study as _study_cmd  # noqa: E402  (typer and rich only)

app.command("study")(_study_cmd)
app.command("studies")(_studies_cmd)


def main() -> None:  # console-script entry point (through zerog_launch, which catches a Ctrl-C while importing)
    # No zerog command renders with MuJoCo: without this, importing mujoco loads an OpenGL back-end (GLFW), about
    # 0.1 s of CPU for nothing. A user's own MUJOCO_GL is kept.
    os.environ.setdefault("MUJOCO_GL", "disable")
    try:
        app()
    except KeyboardInterrupt:  # a command without its own handler (run has one), or typer itself
        err_console.print("[red]interrupted[/red] by Ctrl-C (SIGINT): nothing was written.")
        raise SystemExit(130) from None


def end_of_process() -> None:
    """Before the interpreter exits: leave every object to the OS. Its last collections would walk all of them
    (numba's, matplotlib's, scipy's: half a second of CPU after a `zerog run`) only to free memory that the
    process gives back anyway; objects with finalizers that matter (files, locks) are closed by then."""
    gc.freeze()


if __name__ == "__main__":  # pragma: no cover
    try:
        main()
    finally:
        end_of_process()
