"""Size and write time of zerog's HTML reports beside issue 23's targets.

Run:  .venv/bin/python benchmarks/report.py [RUN_FOLDER [STUDY_FOLDER]]

1. The paper run's report (< 10 MB, written in < 2 s). Without RUN_FOLDER the paper scenario is run first
   (``zerog.job.compute`` + ``write``, into a temporary folder). Then, in this process: the first report
   (``zerog.report.html.build``: reading and checking the folder, figures, 3-D scene, template; it also reads
   plotly.js and compiles the template once) and the least of 5 later ones; then a fresh process running
   ``zerog report FOLDER --out FILE`` (start-up and imports included), its wall time and its CPU time (user +
   system, from ``resource.getrusage(RUSAGE_CHILDREN)``: on a machine shared with other work the wall time
   counts the waits for a core, the CPU time does not).
2. A study of 10,000 rows (< 20 MB): a real study's folder (STUDY_FOLDER, or a 6-row grid of paper-rig run
   here with ``zerog study``) whose results.csv is grown to 10,000 rows by repeating its rows with new ids
   (the figures stay the study's own PNGs; the tables are shown in full, never thinned), its report's size.
"""

from __future__ import annotations

import csv
import io
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_MB = 10.0
TARGET_S = 2.0
STUDY_ROWS = 10_000
STUDY_TARGET_MB = 20.0

STUDY = '''
name = "bench-report-grid"
base = "paper-rig"
objectives = ["peak_error_Nm", "peak_error_fraction", "rms_error_Nm", "max_cable_angle_deg", "max_tracking_error_deg",
              "residual_gravity_peak_fraction", "added_inertia_peak_fraction", "cable_angle_peak_fraction",
              "budget_closure_Nm"]
requirements = ["peak_error_fraction <= 2.5"]
[set]
"trajectory.duration" = 0.6
"trajectory.samples" = 31
[plan]
type = "grid"
[[parameter]]
name = "delta"
keys = ["rig.suspension[1].unloading_error", "rig.suspension[2].unloading_error"]
range = { from = -0.005, to = 0.0, n = 3 }
[[parameter]]
key = "rig.linear.bandwidth_hz"
values = [3.0, 6.0]
'''


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def paper(folder: Path | None, tmp: Path) -> None:
    from zerog import job
    from zerog.report import html as report_html
    from zerog.scenario import load

    if folder is None:
        folder = tmp / "paper"
        t0 = time.perf_counter()
        job.write(job.compute(load("paper")), folder)
        print(f"paper run (computed and written here): {time.perf_counter() - t0:.1f} s")
    t0 = time.perf_counter()
    page = report_html.build(folder)
    first = time.perf_counter() - t0
    later = []
    for _ in range(5):
        t0 = time.perf_counter()
        again = report_html.build(folder)
        later.append(time.perf_counter() - t0)
        assert again == page, "the report is not deterministic"
    out = tmp / "report.html"
    walls, cpus = [], []
    for _ in range(3):
        c0, t0 = _cpu_children(), time.perf_counter()
        subprocess.run([sys.executable, "-c", "from zerog.cli import main; main()", "report", str(folder), "--out",
                        str(out)], check=True, capture_output=True)
        walls.append(time.perf_counter() - t0)
        cpus.append(_cpu_children() - c0)
    assert out.read_bytes() == page
    js, _ = report_html._plotly_js()
    mb = len(page) / 1e6
    print(f"paper report size: {mb:.2f} MB (plotly.js {len(js) / 1e6:.2f} MB of it)   target < {TARGET_MB:g} MB   "
          f"{'OK' if mb < TARGET_MB else 'OVER'}")
    print(f"paper report written in process, first: {first:.2f} s   later (least of 5): {min(later):.2f} s   "
          f"target < {TARGET_S:g} s   {'OK' if min(later) < TARGET_S else 'OVER'}")
    print(f"`zerog report` as a fresh process (imports included), least of 3: wall {min(walls):.2f} s, "
          f"CPU {min(cpus):.2f} s   target < {TARGET_S:g} s   wall {'OK' if min(walls) < TARGET_S else 'OVER'}, "
          f"CPU {'OK' if min(cpus) < TARGET_S else 'OVER'}")


def study(folder: Path | None, tmp: Path) -> None:
    from zerog.report import html as report_html

    if folder is None:
        (tmp / "s.toml").write_text(STUDY, encoding="utf-8")
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "from zerog.cli import main; main()", "study", str(tmp / "s.toml"),
                        "--out", str(tmp / "study"), "--workers", "1"], check=True, capture_output=True)
        print(f"study of 6 rows (run here): {time.perf_counter() - t0:.1f} s")
        folder = tmp / "study"
    big = tmp / "study-10k"
    big.mkdir()
    for p in folder.iterdir():  # a folder without zerog's manifest: the report reads its regular files
        if p.is_file() and not p.name.startswith(".") and p.name not in ("report.html", "results.csv",
                                                                          "results.parquet"):
            shutil.copy(p, big / p.name)
    rows = list(csv.reader(io.StringIO((folder / "results.csv").read_text(encoding="utf-8"))))
    header, body = rows[0], rows[1:]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for i in range(STUDY_ROWS):
        r = list(body[i % len(body)])
        r[header.index("id")] = str(i)
        w.writerow(r)
    (big / "results.csv").write_text(buf.getvalue(), encoding="utf-8")
    t0 = time.perf_counter()
    page = report_html.build(big)
    dt = time.perf_counter() - t0
    mb = len(page) / 1e6
    shown = page.count(b"<tr><td>") >= STUDY_ROWS
    print(f"study report, {STUDY_ROWS} rows x {len(header)} columns (results.csv {len(buf.getvalue()) / 1e6:.2f} MB, "
          f"every row shown: {shown}): {mb:.2f} MB in {dt:.2f} s   target < {STUDY_TARGET_MB:g} MB   "
          f"{'OK' if mb < STUDY_TARGET_MB else 'OVER'}")


def main() -> None:
    tmp = Path(tempfile.mkdtemp(prefix="zerog-bench-report-"))
    run_folder = Path(sys.argv[1]) if len(sys.argv) > 1 else None
    study_folder = Path(sys.argv[2]) if len(sys.argv) > 2 else None
    paper(run_folder, tmp)
    study(study_folder, tmp)


if __name__ == "__main__":
    main()
