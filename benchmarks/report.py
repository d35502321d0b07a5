"""Size and write time of the paper run's HTML report beside issue 23's targets (< 10 MB, < 2 s).

Run:  .venv/bin/python benchmarks/report.py [RUN_FOLDER]

Without RUN_FOLDER the paper scenario is run first (``zerog.job.compute`` + ``write``, into a temporary
folder). Then, in this process:

- the first report (``zerog.report.html.build``: reading and checking the folder, figures, 3-D scene,
  template), which also reads plotly.js and compiles the template once;
- the least of 5 later reports;
- the same for a fresh process running ``zerog report FOLDER --out FILE`` (start-up and imports included);
- the report's size, and the share of it that is plotly.js.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_MB = 10.0
TARGET_S = 2.0


def main() -> None:
    from zerog import job
    from zerog.report import html as report_html
    from zerog.scenario import load

    tmp = Path(tempfile.mkdtemp(prefix="zerog-bench-report-"))
    if len(sys.argv) > 1:
        folder = Path(sys.argv[1])
    else:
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
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "from zerog.cli import main; main()", "report", str(folder), "--out",
                    str(out)], check=True, capture_output=True)
    process = time.perf_counter() - t0
    assert out.read_bytes() == page
    js, _ = report_html._plotly_js()
    mb = len(page) / 1e6
    print(f"report size: {mb:.2f} MB (plotly.js {len(js) / 1e6:.2f} MB of it)   target < {TARGET_MB:g} MB   "
          f"{'OK' if mb < TARGET_MB else 'OVER'}")
    print(f"report written in process, first: {first:.2f} s   later (least of 5): {min(later):.2f} s   "
          f"target < {TARGET_S:g} s   {'OK' if min(later) < TARGET_S else 'OVER'}")
    print(f"`zerog report` as a fresh process (imports included): {process:.2f} s   target < {TARGET_S:g} s   "
          f"{'OK' if process < TARGET_S else 'OVER'}")


if __name__ == "__main__":
    main()
