"""The kernel cache refuses what it should not run and survives damage (issue 10, item 4).

Each test uses its own cache folder (tmp_path) and a 1-joint arm (its kernels
compile in about a second). Not tested here, because it needs a second user
account or root: a cache file or folder that really belongs to another user
(the check is os.stat's st_uid against os.getuid(), tested on a made-up stat
result below).
"""

from __future__ import annotations

import hashlib
import os
import stat

import numpy as np
import pytest

import zerog
from zerog.errors import CacheWarning

from zerog.dynamics import _cache
from zerog.dynamics.lagrange import clear_memory_cache, compile_dynamics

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
    first, _, rest = path.read_text().partition("\n")
    return first == _cache.HASH_PREFIX + hashlib.sha256(rest.encode()).hexdigest()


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
    with pytest.warns(CacheWarning, match="numba's cache files"):
        _good(dyn)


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
