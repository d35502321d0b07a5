"""The README's examples run as written: every ```python block is executed (in order, in one namespace, in a
temporary folder), and every other block is either run or named here as excluded, with the reason."""

import re
import subprocess
import sys
from pathlib import Path

from helpers import HANG_S

README = Path(__file__).resolve().parents[1] / "README.md"
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)

#: the first line of each block that is not run, and why
EXCLUDED = {
    "make run": "installs a virtual environment and runs the test suite: CI runs exactly these (.ci/run)",
    'TLS="--tls-ca-file': "needs certificates and a Dask scheduler on other machines",
    "zerog analyse ground.csv": "needs a measured log; tests/test_groundtest_truth.py runs `zerog analyse` on a "
                                "synthetic one and the ground-test tutorial runs it in the docs build",
    "scenarios/x.toml:12:": "not commands: the messages zerog prints (tests/test_validation.py checks them)",
}


def _blocks():
    return FENCE.findall(README.read_text(encoding="utf-8"))


def test_readme_python_examples_run(tmp_path, monkeypatch):
    blocks = [code for lang, code in _blocks() if lang == "python"]
    assert len(blocks) >= 2, "README has lost its python examples"
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for code in blocks:
        exec(compile(code, str(README), "exec"), namespace)  # the README's own code, not data  # noqa: S102
    # what the examples show, not the physics (checked in the tests of each part): the shapes they promise
    assert namespace["T"].shape == (2, 4, 4) and namespace["tau"].shape == (2, 3) and namespace["tau_l"].shape == (2, 3)
    assert namespace["run"].budget.parts["cable_angle"].shape == (51, 3)
    df, ds = namespace["df"], namespace["ds"]
    assert df.index.name == "t_s" and "tau2_offload_model_Nm" in df.columns and len(df) == 2001
    assert dict(ds["tau_offload_parts"].sizes) == {"time": 2001, "joint": 3, "part": 4}
    assert namespace["peak2"] == float(df["tau2_orbit_model_Nm"].abs().max())


def test_every_other_block_is_run_or_excluded():
    """A shell block of cheap `zerog` commands would be run here; every block that is not is named in EXCLUDED."""
    for lang, code in _blocks():
        if lang == "python":
            continue
        first = code.strip().splitlines()[0]
        if any(first.startswith(k) for k in EXCLUDED):
            continue
        lines = [ln for ln in code.strip().splitlines() if ln.strip() and not ln.startswith("#")]
        assert all(ln.startswith("zerog ") for ln in lines), f"README block not run and not excluded: {first!r}"
        for ln in lines:
            proc = subprocess.run([sys.executable, "-m", "zerog.cli", *ln.split()[1:]], capture_output=True,
                                  text=True, timeout=HANG_S)
            assert proc.returncode == 0, (ln, proc.stderr)
    firsts = [c.strip().splitlines()[0] for _, c in _blocks()]
    stale = [k for k in EXCLUDED if not any(f.startswith(k) for f in firsts)]
    assert not stale, f"EXCLUDED names blocks the README no longer has: {stale}"


def test_readme_names_the_two_setup_commands():
    text = README.read_text(encoding="utf-8")
    assert "make run" in text and "make test" in text
