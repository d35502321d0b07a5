"""Issue 21 item 9's figure beside its target: the time and peak memory of reading a 2·10⁶-row CSV log of a 3-joint arm
(it took 84 s and 2.3 GB with the csv module and a float() per cell).

Run:  .venv/bin/python benchmarks/log_read.py [--rows 2000000] [--folder /tmp]

The log (t_s, q1..q3_rad, tau1..tau3_Nm at 1 kHz, repr'd floats, about 230 MB) is written once with numpy into the
folder, then read by ``zerog.groundtest.read_log`` in a fresh process whose peak resident memory (ru_maxrss) is
reported; the file is removed afterwards. Target: well under 84 s and 2.3 GB.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from zerog.groundtest import read_log
t1 = time.perf_counter()
log = read_log(sys.argv[1], n=3)
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "read_s": t2 - t1, "samples": int(log.t.size),
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=2_000_000)
    ap.add_argument("--folder", default=tempfile.gettempdir())
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    t = np.arange(a.rows) / 1000.0
    data = np.column_stack([t, 0.3 * np.sin(t[:, None] + np.arange(3)) + 1e-5 * rng.standard_normal((a.rows, 3)),
                            2.0 * np.cos(t[:, None] + np.arange(3)) + 1e-3 * rng.standard_normal((a.rows, 3))])
    fd, name = tempfile.mkstemp(suffix=".csv", dir=a.folder)
    os.close(fd)
    p = Path(name)
    try:
        header = "t_s,q1_rad,q2_rad,q3_rad,tau1_Nm,tau2_Nm,tau3_Nm"
        np.savetxt(p, data, delimiter=",", header=header, comments="", fmt="%.17g")
        size = p.stat().st_size
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", CHILD, str(p)], capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t0
        r = json.loads(out.stdout.strip().splitlines()[-1])
    finally:
        p.unlink(missing_ok=True)
    print(f"CSV log of {a.rows} rows, {size / 1e6:.0f} MB: read_log {r['read_s']:.1f} s (target: well under the "
          f"84 s of the csv-module reader), peak resident memory {r['peak_rss_mb']:.0f} MB (target: well under "
          f"2.3 GB); {r['samples']} samples; zerog import {r['import_s']:.1f} s; process wall time {wall:.1f} s")


if __name__ == "__main__":
    main()
