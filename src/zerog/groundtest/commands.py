"""The work behind ``zerog analyse`` and ``zerog excite`` (the CLI in :mod:`zerog.cli` only parses options).

Exit statuses, as for ``zerog run``: 0 done; 1 the computation failed; 2 bad input (log, scenario, options,
output folder, a time base implausible for seconds), nothing written. ``zerog analyse`` also: 4 the files are
written but a quantity it is asked for cannot be given from this log: the unloading error δ of a suspension is not
identifiable (held at design; the message says why and points to ``zerog excite``), or the residual diagnostics
refuse the orbit prediction (the model does not explain the log).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from rich.markup import escape
from .readers import ColumnMap, read_column_map_file, read_log
from ..report.terminal import Table
from ..errors import OutputError, ZerogError
from ..report.outdir import claim
from ..scenario import load
from .outputs import OUTPUT_PATTERNS, write_analysis
from .excitation import OUTPUT_PATTERNS as EXCITE_PATTERNS, design_excitation, write_excitation
from .prediction import analyse
from .identification import COND_LIMIT
from ..report.html import write_report

#: ``zerog analyse``'s exit status when a quantity asked for cannot be given from the log
EXIT_NOT_IDENTIFIABLE = 4

__all__ = ["analyse_command", "excite_command", "read_column_map"]


def read_column_map(text: str | None, n: int):
    """``--columns``: a map text (``q1=enc1[deg], ...``) or ``@FILE`` naming a text file holding one."""
    if not text:
        return None
    if text.startswith("@"):
        return read_column_map_file(text[1:], n)  # a regular UTF-8 file only (a FIFO would block)
    return ColumnMap.parse(text, n, where="--columns")


def _error(err_console, err: Exception | str, status: int) -> int:
    err_console.print(f"[red]error:[/red] {escape(str(err))}")
    return status


def _compute_and_write(scenario: str, folder_of, patterns, compute, write, err_console):
    """The steps ``zerog analyse`` and ``zerog excite`` share: load the scenario, claim the output folder (before
    anything is read or computed: a file zerog did not write that an output would replace is refused, and a second
    writer into the folder is kept out until this one is done), ``compute(sc, folder)``, ``write(result, folder)``.

    Returns ``(sc, folder, result, written)``, or the exit status after printing the error: 2 for bad input or a
    failed computation (nothing written), 1 when the files could not be written."""
    with contextlib.ExitStack() as held:
        try:
            sc = load(scenario)
            folder = folder_of(sc)
            held.enter_context(claim(folder, patterns))
            result = compute(sc, folder)
        except ZerogError as e:
            return _error(err_console, e, 2)
        try:
            written = write(result, folder)
        except OutputError as e:
            return _error(err_console, e, 1)
    return sc, folder, result, written


def analyse_command(log_path: str, scenario: str, out: str | None, columns: str | None, rate_hz: float | None,
                    cutoff_hz: float | None, console, err_console, inertial: bool = False, report: bool = False) -> int:
    """Run the analysis, write the files, print the tables; return the exit status.

    ``report``: also write ``report.html`` into the folder (:func:`zerog.report.html.write_report`) after its files.
    """
    def compute(sc, folder):
        cmap = read_column_map(columns, sc.arm.n) if columns else sc.columns  # --columns, else the scenario's [log]
        log = read_log(log_path, arm=sc.arm, columns=cmap, rate_hz=rate_hz)
        return log, analyse(log, sc, cutoff_hz=cutoff_hz, inertial=inertial)

    default = Path("zerog-out") / f"analyse-{Path(log_path).stem}"
    done = _compute_and_write(scenario, lambda sc: Path(out) if out else default, OUTPUT_PATTERNS, compute,
                              lambda la, folder: write_analysis(la[1], folder), err_console)
    if isinstance(done, int):
        return done
    sc, folder, (log, a), written = done
    idf = a.identification
    d = a.derivatives
    console.print(f"{escape(log.file)}: {log.t.size} samples at {log.rate_hz:.6g} Hz ({log.format}); "
                  f"q̇, q̈ by Savitzky–Golay, {d.window} samples, cut-off {d.cutoff_hz:.3g} Hz; "
                  f"{a.used_samples} samples used; rank {idf.rank}/{len(idf.parameters)}, condition {idf.condition:.3g}")
    for note in a.notes:
        console.print(f"note: {escape(note)}")
    t = Table(title=f"Suspensions of {escape(sc.name)}: designed and identified (95 % interval)")
    for col in ("suspension", "link", "δ designed", "δ identified", "hook kg (design)", "reflected kg (design)"):
        t.add_column(col, justify="right")

    def est(e, scale=1.0, fmt="{:.4g}"):
        if not e.get("identified"):
            return "not identifiable"
        lo, hi = e["ci95"]
        return f"{fmt.format(e['value'] * scale)} [{fmt.format(lo * scale)}, {fmt.format(hi * scale)}]"

    for s in idf.suspensions(a.arm):
        t.add_row(str(s["suspension"]), str(s["link"]), f"{100 * s['unloading_error_design']:.3g} %",
                  est(s["unloading_error"], 100, "{:.3g}") + " %",
                  f"{est(s['hook_mass_kg'])} ({s['hook_mass_design_kg']:.3g})",
                  f"{est(s['reflected_mass_kg'])} ({s['reflected_mass_design_kg']:.3g})")
    console.print(t)
    if idf.refinement is not None:
        console.print(f"rig model: {escape(idf.refinement.method)}; held at design: "
                      f"{escape(', '.join(idf.refinement.held))} (least-squares result in summary.json)")
    for p in idf.parameters:
        if p.key[0] == "r" and p.key[2].endswith("_lag"):
            val = f"{1e3 * p.value:.4g} ms ± {1e3 * p.std:.2g}" if p.identified else "not identifiable"
            console.print(f"{escape(p.name)} (servo lag 2ζ/ω): {val} (design {1e3 * p.design:.3g} ms)")
        elif p.key[0] == "r":
            val = f"{p.value:.5g} ± {p.std:.2g} {p.unit}" if p.identified else "not identifiable"
            console.print(f"{escape(p.name)}: {val} (design {p.design:.4g} {p.unit})")
    st = a.ground.stats()
    inside = a.orbit.inside()
    t2 = Table(title="Joints: friction, ground residuals, orbit prediction")
    for col in ("joint", "viscous N·m·s/rad", "Coulomb N·m", "offset N·m", "RMS meas−designed", "RMS meas−identified",
                "NRMS identified", "orbit: model in 95 % band"):
        t2.add_column(col, justify="right")
    for j in range(a.arm.n):
        cells = []
        for name in ("viscous", "coulomb", "offset"):
            p = idf[("j", j, name)]
            cells.append(f"{p.value:.4g} ± {p.std:.2g}" if p.identified else "not identifiable")
        t2.add_row(str(j + 1), *cells, f"{st['designed']['rms'][j]:.3g}", f"{st['identified']['rms'][j]:.3g}",
                   f"{100 * st['identified']['nrms'][j]:.2g} %", "refused" if a.orbit.refused else f"{100 * inside[j]:.0f} %")
    console.print(t2)
    o = a.orbit
    if o.target_g > 0:  # the scenario's [target]: the torques the motion needs there (target_torques.csv)
        v = o.valid
        console.print(f"target environment ({o.target_g:g} m/s²): peak torque from the test "
                      + ", ".join(f"{abs(o.tau_target[v, j]).max():.4g}" for j in range(a.arm.n))
                      + " (zerog's model " + ", ".join(f"{abs(o.tau_target_model[v, j]).max():.4g}"
                                                        for j in range(a.arm.n)) + ") N·m, joints 1…n")

    if idf.condition_all > COND_LIMIT:
        console.print(f"[yellow]warning:[/yellow] with every parameter free the regressor's condition number is "
                      f"{idf.condition_all:.3g} (limit {COND_LIMIT:g}): this motion does not separate "
                      + "; ".join(escape(x) for x in idf.weak_text()) + f"; the parameters it cannot give are held at "
                      f"design (below); the fit kept has condition {idf.condition:.3g}")
    bad = [p for p in idf.parameters if not p.identified]
    if bad:
        console.print("not identified from this log (held at design):")
        for p in bad:
            console.print(f"  {escape(p.name)}: {escape(p.reason)}")
    for p in idf.parameters:
        if p.identified and p.bound:
            console.print(f"bound: {escape(p.name)}: {escape(p.bound)}")
        if p.identified and p.far_from_design:
            console.print(f"[yellow]implausible:[/yellow] {escape(p.name)}: {escape(p.far_from_design)}")
    for s in idf.suspensions(a.arm):
        far = s["unloading_error"].get("far_from_design")
        if far:
            console.print(f"[yellow]implausible:[/yellow] suspension {s['suspension']}: {escape(far)}")
    dg = idf.diagnostics
    if dg is not None:
        console.print("residuals: RMS / the noise the log implies " + ", ".join(f"{x:.3g}" for x in dg.ratio)
                      + "; model error " + ", ".join(f"{x:.3g}" for x in dg.model_error) + " N·m; whiteness p "
                      + ", ".join(f"{x:.2g}" for x in dg.whiteness_p) + " (joints 1..n)")
        if not dg.explains:
            console.print("[yellow]warning:[/yellow] the residual diagnostics say the model does not explain this "
                          "log (unmodelled rig dynamics, or a rig or arm other than the scenario's): the intervals "
                          "carry the residual's correlation (Newey–West), the model error is stated above")
    if a.inertial is not None:
        console.print(f"links' inertial parameters with the rig: rank {a.inertial.rank} of {len(a.inertial.parameters)}, "
                      f"condition {a.inertial.condition:.3g} (base parameters in summary.json)")
    if a.physical is not None:
        console.print(f"physically consistent inertial fit (every link's pseudo-inertia ⪰ 0, SDP): solver "
                      f"{escape(a.physical.status)}, residual +{100 * a.physical.rss_increase:.3g} % over unconstrained")
        for text in a.physical.active:
            console.print(f"  active constraint: {escape(text)}")
    if a.orbit.refused:
        console.print(f"[red]orbit prediction refused:[/red] {escape(a.orbit.refused)}")
    elif not all(inside >= 0.90):
        console.print("[yellow]warning:[/yellow] zerog's orbit model leaves the test's 95 % band on more than 10 % of "
                      "the samples of a joint: the arm's masses or inertias differ from the scenario's")
    console.print(f"wrote {len(written)} files to {escape(str(folder))}")
    if report:
        try:
            console.print(f"wrote {escape(str(write_report(folder)))}")
        except ZerogError as e:
            return _error(err_console, f"the report: {e}", 1)
    missing = [s for s in idf.suspensions(a.arm) if not s["unloading_error"]["identified"]]
    for s in missing:
        err_console.print(f"[red]not identifiable:[/red] suspension {s['suspension']} (link {s['link']})'s unloading "
                          f"error δ cannot be given from this log: {escape(s['unloading_error']['reason'])}. A motion "
                          f"that separates it: `zerog excite --scenario {escape(scenario)}`, run on the rig and "
                          f"analysed again")
    if missing or a.orbit.refused:
        return EXIT_NOT_IDENTIFIABLE
    return 0


def excite_command(scenario: str, out: str | None, harmonics: int, period: float, rate_hz: float,
                   max_cable_angle_deg: float, seed: int, console, err_console, starts: int = 2, *,
                   max_joint_speed: float | None = 1.0, max_joint_acc: float | None = 2.0,
                   max_excursion_deg: float = 45.0, ramp: float | None = None, cycles: int = 1) -> int:
    """Design an excitation trajectory for the scenario's arm and rig, write it, print its figures of merit.

    Every limit it keeps is printed with its name, unit and where it came from (the scenario key or the option).
    """
    def compute(sc, folder):
        return design_excitation(sc, harmonics=harmonics, period=period, rate_hz=rate_hz,
                                 max_cable_angle_deg=max_cable_angle_deg, seed=seed, starts=starts,
                                 max_joint_speed=max_joint_speed, max_joint_acc=max_joint_acc,
                                 span_deg=max_excursion_deg, ramp=ramp, cycles=cycles)

    done = _compute_and_write(scenario, lambda sc: Path(out) if out else Path("zerog-out") / f"excite-{sc.name}",
                              EXCITE_PATTERNS, compute, write_excitation, err_console)
    if isinstance(done, int):
        return done
    sc, folder, ex, written = done
    tr = ex.trajectory
    console.print(f"excitation for {escape(sc.name)}: {harmonics} harmonics of {1 / period:.4g} Hz, period {period:g} s; "
                  f"regressor condition number {ex.condition:.4g} (the scenario's own motion: {ex.reference_condition:.4g})")
    console.print(f"from rest at the start posture: ramp in {tr.ramp:g} s (C³ blend), {tr.cycles} period"
                  f"{'s' if tr.cycles != 1 else ''}, ramp out {tr.ramp:g} s back to rest there: {tr.t_end:g} s in all")
    console.print("limits along the whole motion (the extreme reached, the limit, where the limit comes from):")
    for lim in ex.limits.values():
        console.print(f"  {escape(lim.text())}")
    ok = ex.within_limits
    if not ok:
        err_console.print("[red]error:[/red] the best trajectory found breaks a limit (see above); not usable as is")
        return 1
    console.print(f"wrote {len(written)} files to {escape(str(folder))} (trajectory.csv replays as "
                  '\\[trajectory] type = "table")')
    return 0
