"""A run's output folder: whole runs only, a manifest of zerog's own files, one writer at a time.

The rules (README "Output folders"):

- **Manifest.** zerog records every file it puts in an output folder in
  ``.zerog-manifest.json`` there (name, size, SHA-256). A file that is not in
  the manifest, or whose content no longer matches it (edited since), is
  *foreign*: zerog never overwrites, moves or deletes it. A new run whose
  outputs would replace a foreign file is refused before anything is
  written (:class:`~zerog.errors.OutputError`).
- **Whole runs.** A new run is written into a staging folder beside the
  target (``.NAME.zerog-stage-XXXX``), then swapped in with one atomic rename
  exchange: a reader sees either the earlier complete run or the new complete
  run, never a mix; files of the earlier run that the new one does not write
  (a rig figure, a ``forward_partial.csv``) go with the earlier run. That is
  done where the folder is zerog's own: it does not exist yet, or it holds
  only files of zerog's manifest. A folder that also holds foreign files (or
  an existing folder zerog did not create, such as the current one) is
  written in place instead: the old manifest is removed first (the folder
  then marks no complete run), the new files are put in place one by one
  (each atomically), stale files of the earlier run are removed, and the new
  manifest is written last. Without a manifest there is no complete run.
- **One writer.** A lock (``fcntl.flock`` on ``.NAME.zerog-lock`` beside the
  folder, removed afterwards) keeps a second zerog run from writing into the
  same folder at the same time; the second one is refused, naming the first.
  Where the folder's parent cannot be written (``--out ~``, ``--out .`` in a
  folder whose parent is not yours), the lock is ``.zerog-lock`` inside the
  folder and the run is written in place (no staging folder can be made
  beside it).
- Links: a folder given through a symbolic link is followed (its real path
  is written); a symbolic link as an output *file* is refused (see
  :mod:`zerog.report.files`).
- Interrupted (SIGINT/SIGTERM) or failed while staging: the staging folder
  is removed and the target is as it was. Killed outright (SIGKILL, power):
  a leftover staging folder is removed by the next run into that folder.

Every command that writes files leaves through here, in one of two ways:

- **A whole run** (``zerog run``, ``zerog analyse``, ``zerog excite``):
  :func:`write_run` as above, staged and swapped where the folder is zerog's
  own, else in place.
- **Added files** (``write_run(..., whole=False)``: ``zerog export --out FILE``
  into the file's folder, a study folder): always in place under the manifest;
  the named files are added or replaced (each atomically, listed in the
  manifest before it is written), zerog's other files there are kept. A
  study folder is of this kind: its ``study.json``, results, summary and
  figures are files of the manifest, its ``chunks/`` a folder of the manifest
  whose files the study's own ledger (``chunks/ledger.jsonl``: ids, rows,
  schema, SHA-256 of each chunk) vouches for.

and every command first *claims* its folder (:func:`claim`): before anything
is computed it takes the lock and refuses the folder if a file zerog did not
write there matches one of the command's output names, so a measured log, a
user's ``results.csv`` or an edited figure is never replaced, and the command
ends with exit status 2 having computed nothing.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fnmatch
import hashlib
import json
import os
import shutil
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Union
import fcntl

from ..errors import OutputError
from .. import __version__
from .files import JOURNAL as _JOURNAL
from .files import check_target_file, check_writable_dir, existing, new_folder_mode, signals_held, write_bytes
from .files import fsync_dir as _fsync_dir

__all__ = ["MANIFEST", "FolderState", "inspect", "check_run_folder", "write_run", "add_output", "output_lock",
           "manifest_files", "claim", "adopt"]

#: The manifest's name inside an output folder.
MANIFEST = ".zerog-manifest.json"
_STAGE = ".zerog-stage-"
_OLD = ".zerog-old-"
_LOCK = ".zerog-lock"

Output = tuple[str, Union[bytes, Callable[[], bytes]]]


def _sha256(path: Path) -> str | None:
    h = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    except OSError:
        return None
    return h.hexdigest()


def manifest_files(folder: str | os.PathLike) -> dict[str, dict] | None:
    """The files zerog's manifest in ``folder`` lists (name -> {"bytes", "sha256"}); None if there is none."""
    path = Path(folder) / MANIFEST
    st = existing(path)
    if st is None or not stat.S_ISREG(st.st_mode):
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        files = data["files"]
        if not isinstance(files, dict):
            return None
        return {str(k): v for k, v in files.items() if isinstance(v, dict)}
    except (OSError, ValueError, KeyError, TypeError):
        return None


@dataclass(frozen=True)
class FolderState:
    """What is in an output folder, as zerog sees it.

    real : the folder's real path (links resolved)
    exists : whether it exists (as a folder)
    ours : files listed in zerog's manifest that still match it
    foreign : every other entry, except the manifest (never touched)
    managed : the folder holds a manifest (zerog made it)
    """

    real: Path
    exists: bool
    ours: frozenset
    foreign: frozenset
    managed: bool


def _real(folder: str | os.PathLike) -> Path:
    return Path(os.path.realpath(os.fspath(folder)))


def inspect(folder: str | os.PathLike) -> FolderState:
    """Read an output folder: which entries are zerog's (by its manifest) and which are foreign."""
    check_writable_dir(folder)
    real = _real(folder)
    if existing(real) is None:
        return FolderState(real, False, frozenset(), frozenset(), False)
    listed = manifest_files(real)
    ours, foreign = set(), set()
    try:
        names = os.listdir(real)
    except OSError as e:
        raise OutputError(f"output folder {folder} cannot be read: {e.strerror or e}", path=str(folder)) from None
    for name in names:
        if name in (MANIFEST, _LOCK):  # zerog's own bookkeeping
            continue
        entry = listed.get(name) if listed else None
        st = existing(real / name)
        if entry is not None and st is not None and _matches(real / name, st, entry):
            ours.add(name)
        else:
            foreign.add(name)
    return FolderState(real, True, frozenset(ours), frozenset(foreign), listed is not None)


def _collisions(state: FolderState, names: Iterable[str], patterns: bool) -> list[str]:
    names = list(names)
    if patterns:
        return sorted(f for f in state.foreign if any(fnmatch.fnmatchcase(f, pat) for pat in names))
    return sorted(set(names) & state.foreign)


def _refuse_collisions(folder, state: FolderState, clash: list[str]) -> None:
    if not clash:
        return
    shown = ", ".join(clash[:5]) + (f" and {len(clash) - 5} more" if len(clash) > 5 else "")
    one = len(clash) == 1
    why = (f"{'it is' if one else 'they are'} not in zerog's manifest there (or {'was' if one else 'were'} changed since "
           f"zerog wrote {'it' if one else 'them'})")
    raise OutputError(f"output folder {folder} holds {shown}, which this run would replace, but {why}: zerog never "
                      f"overwrites a file it did not write; move {'it' if one else 'them'} away or choose another output "
                      "folder", path=str(folder))


def check_run_folder(folder: str | os.PathLike, patterns: Iterable[str]) -> FolderState:
    """Before computing: the folder can be written, and no foreign file there matches an output name pattern."""
    state = inspect(folder)
    _refuse_collisions(folder, state, _collisions(state, patterns, True))
    return state


# ---------------------------------------------------------------------------
# the lock
# ---------------------------------------------------------------------------

_HELD: dict[Path, int] = {}  # real folder -> lock fd held by this process


def _parent_writable(real: Path) -> bool:
    """Whether files can be made beside ``real`` (staging folder, lock)."""
    return os.access(real.parent, os.W_OK | os.X_OK)


def _lock_path(real: Path) -> Path:
    if not _parent_writable(real) and existing(real) is not None:
        return real / _LOCK  # the parent is not ours: lock inside the folder (written in place then)
    return real.parent / f".{real.name}{_LOCK}"


@contextlib.contextmanager
def output_lock(folder: str | os.PathLike):
    """Hold the writer's lock of output folder ``folder`` (re-entrant within a process).

    Raises
    ------
    OutputError
        Another process holds it (the message names its process id).
    """
    real = _real(folder)
    if real in _HELD:
        yield real
        return
    try:
        real.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"cannot create the folder {real.parent}: {e.strerror or e}", path=str(real.parent)) from None
    path = _lock_path(real)
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
        except OSError as e:
            raise OutputError(f"cannot create the lock {path}: {e.strerror or e}", path=str(path)) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            except OSError:
                holder = "unknown"
            os.close(fd)
            raise OutputError(f"output folder {folder} is being written by another zerog run (process {holder}); wait "
                              "for it to finish or choose another output folder", path=str(folder)) from None
        try:  # the lock file may have been removed and re-created between open and flock: then retry
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    _HELD[real] = fd
    try:
        yield real
    finally:
        del _HELD[real]
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(fd)


# ---------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False where the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP if hasattr(errno, "EOPNOTSUPP") else errno.EINVAL):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _clean_leftovers(real: Path) -> None:
    """Remove staging folders of an earlier killed run; put back an earlier run cut off mid-swap."""
    prefix = f".{real.name}"
    try:
        names = os.listdir(real.parent)
    except OSError:
        return
    for name in names:
        p = real.parent / name
        if name.startswith(prefix + _OLD) and existing(real) is None and p.is_dir() and not p.is_symlink():
            with contextlib.suppress(OSError):
                os.rename(p, real)  # the earlier run, complete, back in place
        elif (name.startswith(prefix + _STAGE) or name.startswith(prefix + _OLD)) and p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)


def _manifest_bytes(files: dict, complete: bool = True) -> bytes:
    return (json.dumps({"written_by": f"zerog {__version__}", "complete": complete, "files": files}, indent=2,
                       sort_keys=True) + "\n").encode("utf-8")


def _matches(path: Path, st: os.stat_result, entry: dict) -> bool:
    """Whether the file at ``path`` is the one (or one of those) the manifest entry describes.

    A folder entry (``{"folder": true}``, a study's ``chunks/``) matches a real folder (not a link); its files are
    vouched for by their own ledger.
    """
    if entry.get("folder") is True:
        return stat.S_ISDIR(st.st_mode)
    if not stat.S_ISREG(st.st_mode):
        return False
    if "bytes" in entry and st.st_size != entry["bytes"]:
        return False
    want = entry.get("sha256")
    want = [want] if isinstance(want, str) else list(want or ())
    return bool(want) and _sha256(path) in want


def _entry(data: bytes) -> dict:
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def write_run(folder: str | os.PathLike, outputs: Iterable[Output], *, whole: bool = True,
              folders: Iterable[str] = ()) -> list[Path]:
    """Write a run's ``outputs`` (name, bytes or a callable giving them) into ``folder`` as one whole.

    Returns the paths of the files written (as under ``folder``), in order.

    ``whole=False``: add (or replace) these files in place, keeping zerog's other files there (the module's
    "added files"); ``folders``: names of sub-folders zerog owns there (created if missing, listed in the
    manifest as folders; only with ``whole=False``).

    Raises
    ------
    OutputError
        The folder is unusable, busy (another run holds its lock), or holds a
        foreign file that an output would replace; nothing is changed then.
    """
    outputs = list(outputs)
    folders = list(folders)
    names = [n for n, _ in outputs]
    if len(set(names + folders)) != len(names + folders) or MANIFEST in names + folders or (folders and whole):
        raise OutputError(f"output names {names + folders} repeat or use {MANIFEST} (or name folders of a whole "
                          "run); expected distinct names", path=str(folder))
    with output_lock(folder) as real:
        _clean_leftovers(real)
        state = inspect(folder)
        _refuse_collisions(folder, state, _collisions(state, names + folders, False))
        if not whole:
            _added(folder, real, state, outputs, folders)
        elif (not state.exists or (state.managed and not state.foreign)) and _parent_writable(real):
            _staged(folder, real, state, outputs)
        else:
            _in_place(folder, real, state, outputs)
    done = [Path(folder) / n for n in names]
    journal = _JOURNAL.get()
    if journal is not None:
        journal.extend(p for p in done if p not in journal)
    return done


def _bytes(value) -> bytes:
    return value() if callable(value) else value


def _staged(folder, real: Path, state: FolderState, outputs: list[Output]) -> None:
    stage = None
    token = _JOURNAL.set(None)  # nothing in the staging folder is visible yet
    try:
        stage = Path(tempfile.mkdtemp(prefix=f".{real.name}{_STAGE}", dir=real.parent))
        mode = stat.S_IMODE(os.stat(real).st_mode) if state.exists else new_folder_mode()
        os.chmod(stage, mode)
        files = {}
        for name, value in outputs:
            data = _bytes(value)
            write_bytes(stage / name, data)
            files[name] = _entry(data)
        write_bytes(stage / MANIFEST, _manifest_bytes(files))
        with signals_held():
            if not state.exists:
                os.rename(stage, real)
                stage = None
            elif _exchange(stage, real):
                pass  # stage now holds the earlier run: removed below
            else:
                old = Path(tempfile.mkdtemp(prefix=f".{real.name}{_OLD}", dir=real.parent))
                os.rmdir(old)
                os.rename(real, old)
                os.rename(stage, real)
                stage = old
            _fsync_dir(real.parent)
    except OSError as e:
        if isinstance(e, OutputError):
            raise
        raise OutputError(f"cannot write the output folder {folder}: {e.strerror or e}", path=str(folder)) from e
    finally:
        _JOURNAL.reset(token)
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)


def _in_place(folder, real: Path, state: FolderState, outputs: list[Output]) -> None:
    """Write among foreign files: the manifest, rewritten before each step, always lists every file of zerog's there."""
    manifest = real / MANIFEST
    check_target_file(manifest)
    old = manifest_files(real) or {}
    known = {n: old[n] for n in state.ours}  # zerog's files there now (each matches its entry)
    try:
        write_bytes(manifest, _manifest_bytes(known, complete=False))  # from here: no complete run marked
        new = {}
        for name, value in outputs:
            data = _bytes(value)
            entry = _entry(data)
            before = known.get(name)
            # listed before it is written, with the old content's hash too: ours whatever moment a kill comes at
            known[name] = {"sha256": ([before["sha256"]] if before and isinstance(before.get("sha256"), str) else [])
                           + [entry["sha256"]]}
            write_bytes(manifest, _manifest_bytes(known, complete=False))
            write_bytes(real / name, data)
            known[name] = new[name] = entry
        for name in sorted(state.ours - set(new)):  # stale outputs of the earlier run, zerog's own
            with contextlib.suppress(FileNotFoundError):
                os.unlink(real / name)
            known.pop(name, None)
        write_bytes(manifest, _manifest_bytes(new, complete=True))
    except OSError as e:
        if isinstance(e, OutputError):
            raise
        raise OutputError(f"cannot write the output folder {folder}: {e.strerror or e}", path=str(folder)) from e


def adopt(folder: str | os.PathLike, names: Iterable[str], folders: Iterable[str] = ()) -> list[str]:
    """List as zerog's, in a new manifest, the regular files ``names`` (and the folders ``folders``) of a folder
    zerog wrote before it kept a manifest (a study folder of an earlier zerog, whose study.json the caller has
    matched): they may then be replaced like any file of zerog's. Names that are missing, links or not regular
    files are left out. Returns the names listed. Refused (OutputError) where a manifest exists already.
    """
    with output_lock(folder) as real:
        if (real / MANIFEST).exists() or (real / MANIFEST).is_symlink():
            raise OutputError(f"output folder {folder} has a manifest already; nothing to adopt", path=str(folder))
        files: dict[str, dict] = {}
        for name in names:
            p = real / name
            try:
                st = os.lstat(p)
            except OSError:
                continue
            if stat.S_ISREG(st.st_mode):
                files[name] = {"bytes": st.st_size, "sha256": _sha256(p)}
        for name in folders:
            p = real / name
            if p.is_dir() and not p.is_symlink():
                files[name] = {"folder": True}
        try:
            write_bytes(real / MANIFEST, _manifest_bytes(files, complete=False))
        except OSError as e:
            raise OutputError(f"cannot write the output folder {folder}: {e.strerror or e}", path=str(folder)) from e
        return sorted(files)


def add_output(folder: str | os.PathLike, name: str, data: bytes) -> Path:
    """Add one file (or replace zerog's own file ``name``) in a complete run folder, and list it in the manifest.

    For a file made from a finished run (``report.html``, :mod:`zerog.report.html`): the rest of the folder is
    left as it is. Under the folder's lock; the manifest lists the file, with its old content's hash beside the
    new one, before the file is written, then the new content only, so the file is zerog's at every moment.

    Raises
    ------
    OutputError
        The folder holds no complete run (no manifest, or one marked incomplete), ``name`` is a foreign
        file there, or the folder cannot be written.
    """
    if name == MANIFEST or "/" in name or os.sep in name:
        raise OutputError(f"output name {name!r}: expected a plain file name other than {MANIFEST}", path=str(folder))
    with output_lock(folder) as real:
        state = inspect(folder)
        manifest = real / MANIFEST
        try:
            whole = json.loads(manifest.read_text(encoding="utf-8")) if state.managed else None
        except (OSError, ValueError):
            whole = None
        if not state.managed or not isinstance(whole, dict) or not whole.get("complete", False):
            raise OutputError(f"output folder {folder} holds no complete zerog run (no manifest {MANIFEST}, or one "
                              "marked incomplete); expected the folder of a finished run", path=str(folder))
        _refuse_collisions(folder, state, _collisions(state, [name], False))
        old = manifest_files(real) or {}
        known = {n: old[n] for n in state.ours}
        entry = _entry(data)
        before = known.get(name)
        try:
            known[name] = {"sha256": ([before["sha256"]] if before and isinstance(before.get("sha256"), str) else [])
                           + [entry["sha256"]]}
            write_bytes(manifest, _manifest_bytes(known, complete=True))
            write_bytes(real / name, data)
            known[name] = entry
            write_bytes(manifest, _manifest_bytes(known, complete=True))
        except OSError as e:
            if isinstance(e, OutputError):
                raise
            raise OutputError(f"cannot write {name} into {folder}: {e.strerror or e}", path=str(folder)) from e
    return Path(folder) / name


def _added(folder, real: Path, state: FolderState, outputs: list[Output], folders: list[str]) -> None:
    """Add files (and owned sub-folders) in place; zerog's other files there stay listed and untouched."""
    manifest = real / MANIFEST
    try:
        real.mkdir(parents=True, exist_ok=True)
        check_target_file(manifest)
        old = manifest_files(real) or {}
        known = {n: old[n] for n in state.ours}
        for name in folders:
            (real / name).mkdir(exist_ok=True)
            known[name] = {"folder": True}
        if folders:
            write_bytes(manifest, _manifest_bytes(known))
        for name, value in outputs:
            data = _bytes(value)
            entry = _entry(data)
            before = known.get(name)
            known[name] = {"sha256": ([before["sha256"]] if before and isinstance(before.get("sha256"), str) else [])
                           + [entry["sha256"]]}  # ours whatever moment a kill comes at
            write_bytes(manifest, _manifest_bytes(known))
            write_bytes(real / name, data)
            known[name] = entry
        write_bytes(manifest, _manifest_bytes(known))
    except OSError as e:
        if isinstance(e, OutputError):
            raise
        raise OutputError(f"cannot write the output folder {folder}: {e.strerror or e}", path=str(folder)) from e


@contextlib.contextmanager
def claim(folder: str | os.PathLike, patterns: Iterable[str]):
    """Claim output folder ``folder`` for a command, before it computes anything: ``with claim(out, PATTERNS):``.

    Checks that the folder can be written and that no file zerog did not write there matches one of the
    command's output name ``patterns`` (``fnmatch``: ``"*.png"``), then holds the folder's lock for the block
    (re-entrant: :func:`write_run` inside it takes the same lock). Yields the folder's state.

    Raises
    ------
    OutputError
        The folder is unusable, busy (another zerog process holds its lock, named), or holds a foreign file an
        output would replace; nothing is created then but the folder's parent.
    """
    patterns = list(patterns)
    check_run_folder(folder, patterns)  # the common refusals first, before a lock file is made
    with output_lock(folder):
        yield check_run_folder(folder, patterns)  # again under the lock: what a writer then finds
