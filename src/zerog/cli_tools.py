"""The ``zerog`` commands beside check and run: schema, scenarios, show, arms, export, rig size, report, analyse,
excite."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Optional
import stat

import typer
from rich.markup import escape

from .report.terminal import Table
from .errors import OptionError, OutputError, ZerogError
from .cli_app import (DEFAULT_POSTURE_DEG, _arm_or_exit, _dh_table, _fail, _sanitize, app, console, err_console,
                      out_console)


@app.command()
def schema(reference: bool = typer.Option(False, "--reference",
                                          help="print the Markdown key reference instead of the JSON Schema")) -> None:
    """Print the JSON Schema of scenario files (for editors: taplo, Even Better TOML), or the key reference.

    Both come from the one declaration every scenario is checked against; the
    repository keeps them as docs/scenario.schema.json and
    docs/scenario-reference.md (python -m zerog.scenario.docs rewrites them).
    """
    from .scenario import docs  # lazy: not loaded by zerog --help, listings, check, run paper

    sys.stdout.write(docs.reference() if reference else docs.schema_text())


@app.command()
def scenarios() -> None:
    """List the scenarios shipped with zerog."""
    from .scenario.builtin import builtin_descriptions  # lazy: not loaded by zerog --help, listings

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
    import numpy as np  # lazy: not loaded by zerog --help, listings

    from .kinematics import fk  # lazy: not loaded by zerog --help, listings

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
    from .arms import CATALOGUE  # lazy: not loaded by zerog --help, listings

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
    from .export import export as do_export  # lazy: not loaded by zerog --help, listings, check, run paper

    model = _arm_or_exit(arm)
    options = {}
    if field is not None:
        if format.lower() != "mjcf":
            err_console.print(f"[red]error:[/red] --field {escape(field)} applies to --format mjcf only; URDF carries "
                              "no gravity (leave --field out, or use --format mjcf)")
            raise typer.Exit(2)
        from .fields import Ground, Offload, Orbit  # lazy: not loaded by zerog --help, listings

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

    # lazy: not loaded by zerog --help, listings, check, run paper; not loaded by zerog --help, listings, check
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
    from .validate import number  # lazy: not loaded by zerog --help, listings

    try:
        number(max_cable_angle_deg, "--max-cable-angle-deg", error=OptionError, unit="°", lo=0, lo_open=True, hi=90,
               hi_open=True)
        number(torque_fraction, "--torque-fraction", error=OptionError, lo=0, lo_open=True, hi=1,
               expected="a finite number > 0 and ≤ 1 (0.01 is 1 % of each joint's orbit peak torque)")
    except ZerogError as err:
        _fail(err, debug)
    try:
        # lazy: loads numba; not loaded by zerog --help, listings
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
    from .report import html as report_html  # lazy: not loaded by zerog --help, listings, check, run paper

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
    from .groundtest.commands import analyse_command  # lazy: not loaded by zerog --help, listings, check, run paper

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
    from .groundtest.commands import excite_command  # lazy: not loaded by zerog --help, listings, check, run paper

    raise typer.Exit(excite_command(scenario, out, harmonics, period, rate_hz, max_cable_angle_deg, seed, out_console,
                                    err_console, starts, max_joint_speed=max_joint_speed, max_joint_acc=max_joint_acc,
                                    max_excursion_deg=max_excursion_deg, ramp=ramp, cycles=cycles))
