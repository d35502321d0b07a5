"""``zerog check`` and ``zerog run``: a scenario checked, run, its outputs written and its results printed."""

from __future__ import annotations

import math
import os
import signal
import sys
import traceback
from pathlib import Path
from typing import Optional
import threading
import contextlib
import time

import typer
from rich.markup import escape

from .report.terminal import Table
from .errors import CrosscheckFailure, OutputError, ZerogError
from .cli_app import (ALLOW_LARGE_HELP, _ALLOW_OUTSIDE_HELP, _Terminated, _check_out, _fail, _inside_scenario_folder,
                      _internal, _load_checked, _sanitize, app, console, err_console, out_console)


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
    from .scenario import describe  # lazy: not loaded by zerog --help, listings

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
    from .report.outdir import MANIFEST  # lazy: not loaded by zerog --help, listings, check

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

    main = threading.current_thread() is threading.main_thread()  # only there can handlers be set
    old_int = signal.getsignal(signal.SIGINT)
    old = signal.signal(signal.SIGTERM, on_term) if main else None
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
        if main:
            signal.signal(signal.SIGTERM, old)
            if old_int is not None:
                signal.signal(signal.SIGINT, old_int)


def _run(scenario: str, out: Optional[str], crosscheck: Optional[bool], debug: bool, state: _RunState,
         allow_outside: bool = False, allow_large: bool = False, report: bool = False) -> None:
    from . import job  # lazy: not loaded by zerog --help, listings, check
    # lazy: not loaded by zerog --help, listings, check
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
            with journal() as done:
                state.done = done
                written = job.write(jr, folder, extra=job.failure_outputs(failure), report=report)
    except ZerogError as err:
        if state.done is not None:  # the outputs could not be written: say what became of the folder
            from .report.outdir import MANIFEST  # lazy: not loaded by zerog --help, listings, check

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
    summ = job.summary(jr)
    _print_run(sc, summ, folder, written, time.perf_counter() - t0)
    if failure is None:
        from .checks import confirm  # lazy: not loaded by zerog --help, listings, check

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
    if "free_floating" in summ:  # [orbit] base = "free-floating": the base, the end effector, the three torques
        from .report.floating import terminal_tables  # lazy: not loaded by zerog --help, listings, check

        for table in terminal_tables(summ, [_sanitize(lk.name) for lk in sc.arm.links]):
            console.print(table)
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
