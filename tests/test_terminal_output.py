"""Output a terminal or a pipe can use (issue #21 item 12, Deliver 6-7).

- Piped, the CLI's tables are printed at full width: no number is cut (rich squeezed a wide table into 80
  columns and printed ``0.005…``), and in a narrow terminal a value folds onto the next line, never elided.
- Control characters in user text (a study's name, a parameter's name) are shown as ``\\xNN`` by every
  printer: they pass through one function, zerog.report.terminal.safe.
- Ctrl-C during a study (the signal to the whole process group, as a terminal sends it): one line on stderr,
  exit status 130, no worker tracebacks.
"""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import time

from typer.testing import CliRunner

from helpers import HANG_S
from zerog.cli import app

NUMBERS = [f"{0.005123456789 * (k + 1):.10g}" for k in range(12)]


def _wide_table(Table):
    t = Table(title="twelve numbers")
    for k in range(12):
        t.add_column(f"column {k + 1}", justify="right")
    t.add_row(*NUMBERS)
    return t


def test_piped_tables_keep_every_digit():
    """The CLI's console, writing to a pipe (here a StringIO, not a terminal): a 12-column table of
    10-digit numbers comes out whole."""
    from zerog import cli

    buf = io.StringIO()
    cli.console.file = buf
    try:
        cli.console.print(_wide_table(cli.Table))
    finally:
        # back to no file of its own: rich then writes to whatever sys.stdout is at each print (a CliRunner's,
        # pytest's capture); restoring the stream read above would pin it to this test's capture for good
        cli.console.file = None
    text = buf.getvalue()
    assert "…" not in text
    for x in NUMBERS:
        assert x in text, (x, text)


def test_a_narrow_terminal_folds_values_instead_of_eliding_them():
    from rich.console import Console

    from zerog.report.terminal import Table

    buf = io.StringIO()
    Console(file=buf, width=60, force_terminal=False).print(_wide_table(Table))
    text = buf.getvalue()
    assert "…" not in text
    header = "".join(f"column {k + 1}" for k in range(12))
    for d in "0123456789":  # every digit of every number is printed (folded over lines, column by column)
        want = sum(x.count(d) for x in NUMBERS) + header.count(d)
        assert text.count(d) >= want, (d, text)


def test_control_characters_in_a_study_are_shown_escaped(tmp_path):
    """A study name with control characters is refused (issue #21 item 11), and the refusal shows it escaped;
    a parameter name with them passes `study check` and is printed escaped."""
    s = tmp_path / "evil.toml"
    s.write_text('name = "evil\\u001b]0;pwned\\u0007"\nbase = "paper-rig"\n[plan]\ntype = "grid"\n'
                 '[[parameter]]\nname = "d"\nkey = "rig.suspension[1].unloading_error"\n'
                 'values = [-0.01, 0.0]\n', encoding="utf-8")
    r = CliRunner().invoke(app, ["study", "check", str(s)])
    assert r.exit_code == 2, r.output
    assert "\x1b" not in r.output and "\x07" not in r.output
    assert "evil\\u001b]0;pwned\\u0007" in r.output or "evil\\x1b]0;pwned\\x07" in r.output
    s.write_text('name = "evil"\nbase = "paper-rig"\n[plan]\ntype = "grid"\n'
                 '[[parameter]]\nname = "d\\u001b[2J"\nkey = "rig.suspension[1].unloading_error"\n'
                 'values = [-0.01, 0.0]\n', encoding="utf-8")
    r = CliRunner().invoke(app, ["study", "check", str(s)])
    assert r.exit_code == 0, r.output
    assert "\x1b" not in r.output
    assert "d\\x1b[2J" in r.output


STUDY = '''
base = "paper-rig"
objectives = ["peak_error_Nm"]
[set]
"trajectory.duration" = 0.3
"trajectory.samples" = 16
[plan]
type = "random"
samples = 400
seed = 3
chunk = 1
[[parameter]]
name = "delta"
keys = ["rig.suspension[1].unloading_error"]
distribution = { type = "uniform", low = -0.01, high = 0.0 }
'''


def test_ctrl_c_during_a_study_is_one_clean_line_and_exit_130(tmp_path):
    """SIGINT to the study's process group (the CLI and its Dask workers, as a terminal's Ctrl-C) once two
    chunks are written: exit 130, the interrupt said in one line, no traceback from any process."""
    s = tmp_path / "s.toml"
    s.write_text(STUDY)
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "zerog.cli", "study", str(s), "--out", str(out), "--workers", "1"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        chunks = out / "chunks"
        t0 = time.time()
        while not (chunks.is_dir() and len(list(chunks.glob("*.parquet"))) >= 2) and time.time() - t0 < HANG_S:
            assert p.poll() is None, p.communicate()
            time.sleep(0.05)
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=HANG_S)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(HANG_S)
    assert p.returncode == 130, err
    lines = [ln for ln in err.splitlines() if ln.strip() and "scenarios" not in ln.split("interrupted")[0][-30:]]
    said = [ln for ln in lines if "interrupted" in ln]
    assert len(said) == 1 and "--resume" in said[0], err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err and "8787" not in err, err
