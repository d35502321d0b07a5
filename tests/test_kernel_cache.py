"""The kernel cache refuses what it should not run and survives damage (issue 10 item 4, issue 19 item 4,
issue 21 item 6).

Each test uses its own cache folder (tmp_path) and a 1- or 2-joint arm (its kernels compile in a few
seconds). A cache file that really belongs to another user is made with os.chown when the tests run as
root; otherwise that case is skipped (the rule itself, os.stat's st_uid against os.getuid(), is also
tested on a made-up stat result below).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import pickle
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import zerog
from zerog.errors import CacheWarning

from zerog.dynamics import _cache
from zerog.dynamics.lagrange import clear_memory_cache, compile_dynamics, generated_module

ARM = zerog.Arm([zerog.Link(a=0.4, alpha=0.3, mass=2.0, com=(0.2, 0.0, 0.01), inertia=(0.01, 0.02, 0.03))])
FIELD = zerog.Ground()
Q = np.array([[0.1], [0.7], [-2.0]])
QD = np.array([[0.3], [-1.0], [0.5]])
QDD = np.array([[1.0], [0.2], [-0.4]])


def _ref():
    return zerog.inverse_dynamics(ARM, FIELD, Q, QD, QDD, method="rnea")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("ZEROG_CACHE_DIR", str(d))
    clear_memory_cache()
    yield d
    clear_memory_cache()


def _fresh():
    clear_memory_cache()
    return compile_dynamics(ARM, FIELD)


def _good(dyn):
    assert np.max(np.abs(dyn.inverse(Q, QD, QDD) - _ref())) < 1e-12 * np.max(np.abs(_ref()))
    M = zerog.mass_matrix(ARM, FIELD, Q)
    assert np.max(np.abs(dyn.mass_matrix(Q) - M)) < 1e-12 * np.max(np.abs(M))


def _hash_ok(path):
    """The documented rule: SHA-256 of "zerog kernel cache 2", the file's name (stem) and its text, one per line."""
    first, _, rest = path.read_text().partition("\n")
    return first == "# zerog-sha256: " + hashlib.sha256(f"zerog kernel cache 2\n{path.stem}\n{rest}".encode()).hexdigest()


def test_cache_folder_is_private_and_files_carry_their_hash(cache):
    dyn = _fresh()
    _good(dyn)
    assert dyn.source.parent == cache
    assert stat.S_IMODE(os.stat(cache).st_mode) & 0o077 == 0
    assert stat.S_IMODE(os.stat(dyn.source).st_mode) & 0o077 == 0
    assert _hash_ok(dyn.source)


@pytest.mark.parametrize("damage", ["truncated", "garbage", "edited"])
def test_damaged_module_is_regenerated_with_a_notice(cache, damage):
    """A truncated file once returned uninitialised memory from mass_matrix; now the hash catches it."""
    path = _fresh().source
    text = path.read_bytes()
    if damage == "truncated":
        path.write_bytes(text[: len(text) // 2])
    elif damage == "garbage":
        path.write_bytes(b"\xff\xfe garbage \x00" * 100)
    else:  # valid Python that computes the wrong numbers
        path.write_text(path.read_text().replace("OUT[i, 0] =", "OUT[i, 0] = 0.0 *"))
    with pytest.warns(CacheWarning, match=f"{path}.*(hash mismatch|cannot be read).*regenerating"):
        dyn = _fresh()
    _good(dyn)
    assert dyn.source == path and _hash_ok(path)


def test_garbage_numba_index_and_data_files_do_not_break_anything(cache):
    dyn = _fresh()
    _good(dyn)
    files = [f for f in (cache / "__pycache__").iterdir() if f.suffix in (".nbi", ".nbc")]
    assert any(f.suffix == ".nbi" for f in files) and any(f.suffix == ".nbc" for f in files)
    for f in files:
        f.write_bytes(b"not a pickle \x80\x04 at all")
    dyn = _fresh()
    with pytest.warns(CacheWarning, match=r"numba's cache file .*\.nbi not used: .*no valid zerog hash line.*removed"):
        _good(dyn)
    assert dyn.source is not None  # still the disk module: only numba's bad files were dropped, then rewritten
    for f in (cache / "__pycache__").glob("*.nbi"):
        assert f.read_bytes().startswith(b"zerog-sha256 ") and stat.S_IMODE(f.stat().st_mode) == 0o600
    dyn = _fresh()  # new dispatchers: numba's machine code now comes from the checked files
    _good(dyn)
    assert sum(dyn._mod.inverse_shared.stats.cache_hits.values()) == 1
    assert sum(dyn._mod.inverse_shared.stats.cache_misses.values()) == 0


@pytest.mark.parametrize("mode", [0o777, 0o770, 0o722])
def test_folder_writable_by_others_is_not_used(cache, mode):
    cache.mkdir()
    os.chmod(cache, mode)
    with pytest.warns(CacheWarning, match=f"{cache}.*writable by group or others.*in memory"):
        dyn = _fresh()
    assert dyn.source is None
    _good(dyn)
    assert list(cache.iterdir()) == []  # nothing written into it


def test_module_writable_by_others_is_not_imported(cache):
    path = _fresh().source
    os.chmod(path, 0o666)
    with pytest.warns(CacheWarning, match=f"{path}.*writable by group or others"):
        dyn = _fresh()
    _good(dyn)
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600  # replaced by a fresh, private file


def test_a_symlink_in_place_of_a_module_is_not_followed(cache, tmp_path):
    path = _fresh().source
    other = tmp_path / "elsewhere.py"
    other.write_text(path.read_text())
    path.unlink()
    path.symlink_to(other)
    with pytest.warns(CacheWarning, match="not a regular file"):
        dyn = _fresh()
    _good(dyn)
    assert not path.is_symlink()


@pytest.mark.skipif(hasattr(os, "getuid") and os.getuid() == 0, reason="root ignores permission bits")
def test_read_only_or_uncreatable_cache_compiles_in_memory(cache, tmp_path, monkeypatch):
    _fresh()
    os.chmod(cache, 0o500)
    try:
        with pytest.warns(CacheWarning, match=f"{cache}.*read-only.*in memory"):
            dyn = _fresh()
        assert dyn.source is None  # the valid module there is used, from memory
        _good(dyn)
    finally:
        os.chmod(cache, 0o700)
    parent = tmp_path / "locked"
    parent.mkdir(mode=0o500)
    try:
        monkeypatch.setenv("ZEROG_CACHE_DIR", str(parent / "zerog"))
        with pytest.warns(CacheWarning, match="cannot be created.*in memory"):
            dyn = _fresh()
        assert dyn.source is None
        _good(dyn)
    finally:
        os.chmod(parent, 0o700)


def test_foreign_owner_is_refused():
    """The ownership rule on a made-up stat result (a real foreign file needs a second account)."""
    me = os.getuid()
    mine = os.stat_result((stat.S_IFREG | 0o600, 0, 0, 1, me, 0, 10, 0, 0, 0))
    theirs = os.stat_result((stat.S_IFREG | 0o600, 0, 0, 1, me + 1, 0, 10, 0, 0, 0))
    assert _cache._unsafe(mine, "it") is None
    assert f"owned by user id {me + 1}" in _cache._unsafe(theirs, "it")


# ---------------------------------------------------------------------------
# issue 21 item 6: only what zerog wrote runs
# ---------------------------------------------------------------------------

class _Marker:
    """Pickles to a call of os.mkdir(path): unpickling it leaves a folder behind (the test's witness)."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (os.mkdir, (self.path,))


def test_a_forged_pyc_with_the_modules_size_and_mtime_is_not_run(cache, tmp_path):
    """Python's import trusts __pycache__/<name>.cpython-XY.pyc when its header records the .py's mtime and
    size (PEP 552's default, timestamp-based pyc); zerog must execute only the checked .py bytes."""
    import importlib.util
    import marshal

    path = _fresh().source
    marker = tmp_path / "forged-pyc-ran"
    code = compile(f"import os\nos.mkdir({str(marker)!r})\n", str(path), "exec")
    st = os.stat(path)
    header = importlib.util.MAGIC_NUMBER + (0).to_bytes(4, "little") \
        + (int(st.st_mtime) & 0xFFFFFFFF).to_bytes(4, "little") + (st.st_size & 0xFFFFFFFF).to_bytes(4, "little")
    pyc = Path(importlib.util.cache_from_source(str(path)))
    pyc.parent.mkdir(mode=0o700, exist_ok=True)
    pyc.write_bytes(header + marshal.dumps(code))
    os.chmod(pyc, 0o600)
    dyn = _fresh()
    _good(dyn)
    assert not marker.exists()
    assert dyn.source == path


@pytest.mark.parametrize("mode", [0o600, 0o666])
def test_a_forged_zerog_bytecode_file_is_not_run(cache, tmp_path, mode):
    """zerog keeps a module's bytecode in __pycache__/<name>.<tag>.zpyc (compiling a large module takes
    seconds): one whose hash line does not match, or that others may write, is not run."""
    import marshal

    path = _fresh().source
    (zpyc,) = (cache / "__pycache__").glob(f"{path.stem}.*.zpyc")
    first = zpyc.read_bytes().partition(b"\n")[0]
    marker = tmp_path / "forged-zpyc-ran"
    blob = marshal.dumps(compile(f"import os\nos.mkdir({str(marker)!r})\n", str(path), "exec"))
    zpyc.write_bytes(first + b"\n" + blob)  # the genuine file's hash line, other bytes
    os.chmod(zpyc, mode)
    if mode == 0o600:
        dyn = _fresh()
    else:
        with pytest.warns(CacheWarning, match=f"{zpyc}.*writable by group or others"):
            dyn = _fresh()
    _good(dyn)
    assert not marker.exists()
    rewritten = zpyc.read_bytes()
    assert stat.S_IMODE(zpyc.stat().st_mode) == 0o600 and rewritten.startswith(b"zerog-sha256 ")
    assert rewritten.partition(b"\n")[2] != blob


def _replace_numba_file(f: Path, marker: Path, mode: int, uid: int | None = None) -> None:
    f.write_bytes(pickle.dumps(_Marker(marker)))  # what numba 0.68 unpickles first from an index or data file
    os.chmod(f, mode)
    if uid is not None:
        os.chown(f, uid, -1)


def test_unsafe_or_unhashed_numba_files_are_not_unpickled(cache, tmp_path):
    """A group/other-writable index, a data file without zerog's hash line and (as root) an index owned by
    another user each hold a pickle that would make a folder when unpickled; none is, each is removed with
    a notice naming the rule, and the kernels are compiled and cached again."""
    dyn = _fresh()
    _good(dyn)
    np.testing.assert_allclose(dyn.gravity(Q), zerog.inverse_dynamics(ARM, FIELD, Q, 0 * Q, 0 * Q, method="rnea"),
                               rtol=0, atol=1e-12)
    pyc = cache / "__pycache__"

    def one(kind, suffix):
        (f,) = [f for f in pyc.iterdir() if f".{kind}_shared-" in f.name and f.suffix == suffix]
        return f

    marks = {k: tmp_path / f"ran-{k}" for k in ("mode", "hash", "owner")}
    _replace_numba_file(one("inverse", ".nbi"), marks["mode"], 0o666)
    _replace_numba_file(one("mass", ".nbc"), marks["hash"], 0o600)
    rules = [r"inverse_shared.*\.nbi not used: it is writable by group or others",
             r"mass_shared.*\.nbc not used: it has no valid zerog hash line"]
    root = hasattr(os, "getuid") and os.getuid() == 0
    if root:
        _replace_numba_file(one("gravity", ".nbi"), marks["owner"], 0o600, uid=4242)
        rules.append(r"gravity_shared.*\.nbi not used: it is owned by user id 4242")
    dyn = _fresh()
    with pytest.warns(CacheWarning) as got:
        _good(dyn)
        g = dyn.gravity(Q)
    np.testing.assert_allclose(g, zerog.inverse_dynamics(ARM, FIELD, Q, 0 * Q, 0 * Q, method="rnea"), rtol=0, atol=1e-12)
    assert not any(m.exists() for m in marks.values())
    text = [str(w.message) for w in got]
    for rule in rules:
        assert any(re.search(rule, t) for t in text), (rule, text)
    for f in pyc.iterdir():  # rewritten by zerog: private and hash-lined
        if f.suffix in (".nbi", ".nbc"):
            assert f.read_bytes().startswith(b"zerog-sha256 ") and stat.S_IMODE(f.stat().st_mode) == 0o600, f
            assert f.stat().st_uid == os.getuid()
    if not root:
        pytest.skip("checked the mode and hash rules; a foreign-owned file needs root to make")


def test_a_module_copied_under_another_name_is_not_run(cache):
    """The hash line covers the file's name: a valid module of one name, copied to another, is refused."""
    mod_a, path_a = generated_module("ext_a", lambda: "WHO = 'a'\n")
    assert mod_a.WHO == "a" and path_a == cache / "ext_a.py"
    shutil.copy2(path_a, cache / "ext_b.py")
    with pytest.warns(CacheWarning, match=r"ext_b\.py is damaged, was changed or is not this module's"):
        mod_b, path_b = generated_module("ext_b", lambda: "WHO = 'b'\n")
    assert mod_b.WHO == "b" and path_b == cache / "ext_b.py"
    again, _ = generated_module("ext_b", lambda: "WHO = 'regenerated'\n")  # now it is ext_b's own file
    assert again.WHO == "b"


# ---------------------------------------------------------------------------
# issue 19 item 4: the cache key covers the generator's sources
# ---------------------------------------------------------------------------

ARM2 = zerog.Arm([zerog.Link(a=0.4, alpha=1.1, mass=2.0, com=(0.2, 0.0, 0.01), inertia=(0.01, 0.02, 0.03)),
                  zerog.Link(a=0.3, alpha=0.0, mass=1.5, com=(0.15, 0.02, 0.0), inertia=(0.02, 0.01, 0.03))])
Q2, QD2, QDD2 = np.array([[0.1, 0.7]]), np.array([[0.3, -1.0]]), np.array([[1.0, 0.2]])

CHILD = """
import json
import numpy as np
import zerog
from zerog.dynamics.lagrange import compile_dynamics
arm = zerog.Arm([zerog.Link(a=0.4, alpha=1.1, mass=2.0, com=(0.2, 0.0, 0.01), inertia=(0.01, 0.02, 0.03)),
                 zerog.Link(a=0.3, alpha=0.0, mass=1.5, com=(0.15, 0.02, 0.0), inertia=(0.02, 0.01, 0.03))])
dyn = compile_dynamics(arm, zerog.Ground())
tau = dyn.inverse(np.array([[0.1, 0.7]]), np.array([[0.3, -1.0]]), np.array([[1.0, 0.2]]))
print(json.dumps({"zerog": zerog.__file__, "source": str(dyn.source), "tau": tau.tolist()}))
"""

GRAVITY_LINE = 'acc = E.scale(self.param("g"), u0) if gravity else [0.0] * 3'
DOUBLED = 'acc = E.scale(self.param("g"), [2.0 * x for x in u0]) if gravity else [0.0] * 3'


def test_editing_the_generator_invalidates_a_warm_cache(tmp_path):
    """A copy of the package compiles a 2-joint arm into a cache; then its _ne_model.py is edited so the
    generated kernels feel twice the gravity. The next process, on the same warm cache, must compute the
    edited code's torques: RNEA's (the unedited package's) at g = 2·9.81. Before issue 19 it returned the
    old file's torques (the cache name did not depend on the generator's source)."""
    pkg = tmp_path / "pkg"
    shutil.copytree(Path(zerog.__file__).parent, pkg / "zerog", ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_CACHE", "PYTHON"))}
    env.update(PYTHONPATH=str(pkg), ZEROG_CACHE_DIR=str(tmp_path / "cache"), NUMBA_NUM_THREADS="1")

    def run():
        out = subprocess.run([sys.executable, "-c", CHILD], env=env, cwd=tmp_path, capture_output=True, text=True,
                             timeout=900)
        assert out.returncode == 0, out.stderr[-3000:]
        got = json.loads(out.stdout.strip().splitlines()[-1])
        assert Path(got["zerog"]).parent == pkg / "zerog"
        return Path(got["source"]), np.array(got["tau"])

    def rnea(g):
        return zerog.inverse_dynamics(ARM2, zerog.Ground(g=g), Q2, QD2, QDD2, method="rnea")

    g0 = zerog.Ground().g
    src1, tau1 = run()
    np.testing.assert_allclose(tau1, rnea(g0), rtol=1e-12, atol=1e-12 * np.abs(rnea(g0)).max())
    model = pkg / "zerog" / "dynamics" / "_ne_model.py"
    text = model.read_text(encoding="utf-8")
    assert text.count(GRAVITY_LINE) == 1
    model.write_text(text.replace(GRAVITY_LINE, DOUBLED), encoding="utf-8")
    src2, tau2 = run()
    ref2 = rnea(2 * g0)
    assert np.abs(ref2 - rnea(g0)).max() > 1.0  # the edit changes the torques by far more than any rounding
    np.testing.assert_allclose(tau2, ref2, rtol=1e-12, atol=1e-12 * np.abs(ref2).max())
    assert src2 != src1 and src1.is_file() and src2.is_file()


TRACE = """
import importlib, json, sys
import zerog
from zerog.dynamics.structure import structure_of
L = zerog.Link
rev = [L(a=0.4, alpha=1.1, d=0.1, mass=2.0, com=(0.2, 0.0, 0.01), inertia=(0.01, 0.02, 0.03)),
       L(a=0.3, alpha=0.0, theta=0.2, joint="prismatic", mass=1.5, com=(0.15, 0.02, 0.0), inertia=(0.02, 0.01, 0.03)),
       L(a=0.2, alpha=1.5707963267948966, mass=1.0, com=(0.1, 0.0, 0.0), inertia=(0.01, 0.01, 0.01))]
cases = [(zerog.Arm(rev), zerog.Ground()), (zerog.Arm(rev, convention="modified"), zerog.Orbit()),
         (zerog.Arm(rev), zerog.Offload(added_mass=(0.5, 0.4, 0.3), unloading_error=-0.01,
                                        points=((0.1, 0.0, 0.0), None, (0.0, 0.1, 0.0)))),
         (zerog.Arm(rev), zerog.Offload(added_mass=(0.5, 0.4, 0.3), unloading_error=0.01, added_mass_model="vertical"))]
sts = [structure_of(a, f) for a, f in cases]
for name in [m for m in sys.modules if m.startswith("zerog.dynamics.")]:
    del sys.modules[name]
seen = set()
def prof(frame, event, arg):
    if event == "call":
        seen.add(frame.f_code.co_filename)
def audit(event, args):
    if event == "open" and isinstance(args[0], str):
        seen.add(args[0])
sys.addaudithook(audit)
sys.setprofile(prof)
lagrange = importlib.import_module("zerog.dynamics.lagrange")
texts = [lagrange._source(st) for st in sts]
sys.setprofile(None)
print(json.dumps({"seen": sorted(seen), "modules": list(lagrange.GENERATOR_MODULES), "n": len(texts)}))
"""


def test_the_fingerprint_covers_every_zerog_file_the_generator_runs_or_reads(tmp_path):
    """In a fresh interpreter, with zerog.dynamics' submodules unloaded, generating four structures'
    modules (revolute and prismatic joints, both conventions, ground, orbit, offload with points and the
    vertical added-mass model) runs or opens exactly the files listed in GENERATOR_MODULES."""
    from zerog.dynamics import lagrange

    env = dict(os.environ, PYTHONPATH=str(Path(zerog.__file__).parent.parent), ZEROG_CACHE_DIR=str(tmp_path))
    out = subprocess.run([sys.executable, "-c", TRACE], env=env, cwd=tmp_path, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    root = Path(zerog.__file__).parent.resolve()
    used = {Path(p).resolve() for p in got["seen"] if p.endswith(".py") and Path(p).resolve().is_relative_to(root)}
    listed = {Path(importlib.util.find_spec(m).origin).resolve() for m in lagrange.GENERATOR_MODULES}
    assert got["n"] == 4 and got["modules"] == list(lagrange.GENERATOR_MODULES)
    assert used - listed == set(), "the generator runs or reads files its cache key does not hash"
    assert listed - used == set(), "GENERATOR_MODULES lists files the generator does not use"



def test_a_module_in_the_earlier_hash_format_is_regenerated_without_running_it(cache, tmp_path):
    """Files written before the hash covered the name (first line: SHA-256 of the rest alone) are stale:
    replaced quietly, never run (the rig module keeps its name across the change)."""
    marker = tmp_path / "old-format-ran"
    rest = f"import os\nos.mkdir({str(marker)!r})\nWHO = 'old'\n"
    cache.mkdir(mode=0o700)
    (cache / "ext_old.py").write_text("# zerog-sha256: " + hashlib.sha256(rest.encode()).hexdigest() + "\n" + rest)
    os.chmod(cache / "ext_old.py", 0o600)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        mod, path = generated_module("ext_old", lambda: "WHO = 'new'\n")
    assert mod.WHO == "new" and not marker.exists() and _hash_ok(path)
