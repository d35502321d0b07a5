"""Issue #21 items 9-11, studies: study files read only as regular files of a bounded size, ranges bounded before
their points are made and finite, names and bases checked, a silent --scheduler ends in a clear error, output
targets that are links refused before anything is computed, a FIFO chunk never read.

Everything runs in the test's own tmp folder; the one server started is a plain TCP socket on 127.0.0.1, closed
by the test."""

import os
import socket
import threading

import pytest
from test_harden_logs import fifo_with_writer

from zerog.errors import OutputError, StudyError
from zerog.study import load_study, loads_study
from zerog.study.spec import MAX_SCENARIOS

STUDY = '''{head}
base = "{base}"
[set]
"trajectory.duration" = 0.3
"trajectory.samples" = 16
[[parameter]]
key = "rig.linear.bandwidth_hz"
{values}
'''


def _text(values='values = [2.0, 4.0]', head='', base="paper-rig"):
    return STUDY.format(values=values, head=head, base=base)


def test_fifo_study_file_is_not_no_such_file(tmp_path):
    """Item 11 (and 9: it was never read, so it cannot block): a FIFO is said to be one."""
    with fifo_with_writer(tmp_path / "s.toml", _text().encode()) as p:
        with pytest.raises(StudyError, match=r"s.toml: is a named pipe \(FIFO\), not a regular file") as e:
            load_study(p)
    assert "no such file" not in str(e.value)


def test_large_study_file_is_refused_by_size(tmp_path):
    """A study file over MAX_STUDY_BYTES (a sparse file: nothing written) is refused before it is parsed."""
    from zerog.study.spec import MAX_STUDY_BYTES

    p = tmp_path / "big.toml"
    with open(p, "wb") as fh:
        fh.truncate(100 * 1024 * 1024)
    with pytest.raises(StudyError, match=r"big.toml: is 100 MiB, more than the 1 MiB zerog reads"):
        load_study(p)
    assert MAX_STUDY_BYTES == 1024 * 1024  # the README's figure


def test_range_points_are_bounded_before_they_are_made():
    """n = 2e6 points (over MAX_SCENARIOS) is refused at the range's own key, not after building the points."""
    with pytest.raises(StudyError) as e:
        loads_study(_text(f'range = {{ from = 1.0, to = 8.0, n = {2 * MAX_SCENARIOS} }}'))
    assert e.value.key == "parameter[1].range.n", e.value
    assert f"≤ {MAX_SCENARIOS}" in str(e.value)


@pytest.mark.parametrize("rng", ['{ from = -1.7e308, to = 1.7e308, n = 3 }',
                                 '{ from = 1.7e308, to = -1.7e308, n = 2 }'])
def test_ranges_whose_points_overflow_are_refused(rng):
    """±1.7e308: the span overflows (it gave NaN and inf values)."""
    with pytest.raises(StudyError, match="floating-point range"):
        loads_study(_text(f"range = {rng}"))


def test_distribution_overflow_is_refused():
    text = _text('distribution = { type = "uniform", low = -1.7e308, high = 1.7e308 }') + \
        '[plan]\ntype = "random"\nsamples = 2\n'
    with pytest.raises(StudyError, match="floating-point range"):
        loads_study(text)


@pytest.mark.parametrize("name", ["a\x00b", "bell\x07", "esc\x1b]0;x"])
def test_control_characters_in_a_study_name_are_refused(name):
    """A NUL (or any control character) in the name is refused by study check (loads_study)."""
    toml_name = name.encode("unicode_escape").decode().replace("\\x", "\\u00")
    with pytest.raises(StudyError, match="control characters"):
        loads_study(_text(head=f'name = "{toml_name}"'))


def test_base_outside_the_study_folder_is_refused(tmp_path):
    """Like run.out: a base path leading out of the study's folder (.., absolute) is refused unless allow_outside."""
    from zerog.scenario import builtin_path

    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "rig.toml").write_text(builtin_path("paper-rig").read_text(encoding="utf-8"))
    folder = tmp_path / "studies"
    folder.mkdir()
    for base in ("../elsewhere/rig.toml", str(outside / "rig.toml")):
        s = folder / "s.toml"
        s.write_text(_text(base=base))
        with pytest.raises(StudyError, match=r"base = .*: expected a built-in scenario or a scenario file inside the "
                                             r"study's folder"):
            load_study(s)
        assert load_study(s, allow_outside=True).base_file == str(folder / base) if not base.startswith("/") \
            else load_study(s, allow_outside=True).base_file == base


def test_symlinked_results_csv_is_refused_before_anything_is_computed(tmp_path):
    """A results.csv that is a link to a user's file: refused before the cluster starts; no chunk, no study.json
    is written and the user's file is unchanged."""
    from zerog.study import run

    s = tmp_path / "s.toml"
    s.write_text(_text())
    out = tmp_path / "out"
    out.mkdir()
    mine = tmp_path / "mine.csv"
    mine.write_text("precious\n")
    (out / "results.csv").symlink_to(mine)
    with pytest.raises(OutputError, match=r"results.csv exists and is a symbolic link"):
        run(s, out, workers=1)
    assert sorted(p.name for p in out.iterdir()) == ["results.csv"]
    assert mine.read_text() == "precious\n"


def test_silent_scheduler_ends_in_a_study_error(tmp_path):
    """--scheduler at a TCP server that accepts and says nothing: a StudyError within the connect timeout (dask's
    Client waited past its own timeout there)."""
    from zerog.study import run

    s = tmp_path / "s.toml"
    s.write_text(_text())
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    srv.settimeout(0.2)  # so that the thread sees the stop flag
    held, stop = [], threading.Event()

    def accept():
        while not stop.is_set():
            try:
                held.append(srv.accept()[0])
            except socket.timeout:
                continue
            except OSError:
                return

    th = threading.Thread(target=accept, daemon=True)
    th.start()
    try:
        with pytest.raises(StudyError, match=r"no Dask scheduler answered within 2 s"):
            run(s, tmp_path / "out", scheduler=f"tcp://127.0.0.1:{srv.getsockname()[1]}", connect_timeout=2)
    finally:
        stop.set()
        th.join()
        srv.close()
        for c in held:
            c.close()
    assert held, "the client never connected"
    assert not (tmp_path / "out" / "chunks").exists()


def test_fifo_chunk_is_not_read(tmp_path):
    """A chunk file replaced by a FIFO is a reason to recompute (it was read, and blocked)."""
    from zerog.study.results import check_chunk

    entry = {"ids": [0, 0], "rows": 1, "sha256": "0" * 64, "schema": []}
    with fifo_with_writer(tmp_path / "chunk-000000.parquet", b"PAR1") as p:
        why = check_chunk(p, entry, 0, 0)
    assert why is not None and "named pipe" in why, why
    assert os.path.exists(p)
