"""Result files: deterministic bytes, atomic writes, nothing half-written under the final name."""

import math
import os
import re
import signal
import subprocess
import time

import numpy as np
import pytest
from support.commands import console

from cosim.cli import main


@pytest.fixture
def env(built_fmus, monkeypatch):
    folder = str(next(iter(built_fmus.values())).parent)
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", folder)
    return {**os.environ, "HOPPER_COSIM_BUILD_DIR": folder}


def test_the_same_run_gives_byte_identical_csv(tmp_path, env):
    for name in ("a.csv", "b.csv"):
        assert main(["run", "drop", "--controller", "force", "--stop-time", "0.6", "--output", str(tmp_path / name)]) == 0
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    for name in ("ra.csv", "rb.csv"):
        assert main(["reference", "soft", "--stop-time", "0.5", "--output", str(tmp_path / name)]) == 0
    assert (tmp_path / "ra.csv").read_bytes() == (tmp_path / "rb.csv").read_bytes()


def long_run(tmp_path, env):
    return subprocess.Popen(
        [console(), "run", "undisturbed", "--stop-time", "500", "--step-size", "1e-4", "--force", "--output", "long.csv"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


# A SIGKILL test that killed a 500 s run after 3 s could not fail (no file exists then). The
# mechanism a kill relies on, the write to a temporary name and the rename, is tested
# deterministically by test_csv_writer_replaces_atomically, which interrupts halfway.


def test_an_interrupted_run_keeps_its_samples_marked_incomplete(tmp_path, env):
    process = long_run(tmp_path, env)
    time.sleep(3.0)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert not (tmp_path / "long.csv").exists()
    partial = (tmp_path / "long.incomplete.csv").read_text().splitlines()
    assert partial[0].startswith("# INCOMPLETE") and partial[1].startswith("time,")
    assert len(partial) > 10
    assert not list(tmp_path.glob("*.part"))
    # A time is printed as a number, the one of the last sample kept.
    kept = re.search(r"samples up to t = ([0-9.e-]+) s kept in", err)
    assert kept and "np.float64" not in err, err
    assert float(kept.group(1)) == float(partial[-1].split(",")[0])


def test_csv_writer_replaces_atomically(tmp_path, monkeypatch):
    import builtins

    import cosim.files as result_module
    import toolchain.atomic as atomic_module

    target = tmp_path / "r.csv"
    target.write_text("old, whole content\n")
    writes = []

    class Interrupted:
        """The temporary file, interrupted at its second write (as a Ctrl-C halfway through)."""

        def __init__(self, stream):
            self.stream = stream

        def write(self, data):
            writes.append(data)
            if len(writes) > 1:
                raise KeyboardInterrupt
            return self.stream.write(data)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.stream.close()

    monkeypatch.setattr(atomic_module, "open", lambda *a, **k: Interrupted(builtins.open(*a, **k)), raising=False)
    with pytest.raises(KeyboardInterrupt):
        result_module.write_csv_atomically(target, ["a"], [np.arange(100.0)])
    assert len(writes) == 2  # the header went to the temporary file, then the interrupt
    assert target.read_text() == "old, whole content\n"  # the old file is untouched
    assert not list(tmp_path.glob("*.part")) and not list(tmp_path.glob(".r.csv.*"))


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_result_files_get_the_users_umask(tmp_path, env, umask):
    """Written through a temporary file, a result still gets 0666 less the umask (not 0600)."""
    previous = os.umask(umask)
    try:
        assert main(["run", "drop", "--stop-time", "0.05", "--output", str(tmp_path / "r.csv")]) == 0
        assert main(["reference", "drop", "--stop-time", "0.05", "--output", str(tmp_path / "ref.csv")]) == 0
    finally:
        os.umask(previous)
    for name in ("r.csv", "ref.csv"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o666 & ~umask, name


def test_npz_and_mat_results_read_back_to_exactly_the_csv_values(tmp_path, env):
    import csv

    import numpy as np
    from scipy.io import loadmat

    for name in ("r.csv", "r.npz", "r.mat"):
        assert main(["run", "soft", "--stop-time", "0.3", "--output", str(tmp_path / name)]) == 0
    with open(tmp_path / "r.csv", newline="") as stream:
        rows = list(csv.DictReader(stream))
    columns = list(rows[0])
    from_csv = {name: np.array([float(row[name]) for row in rows]) for name in columns}
    with np.load(tmp_path / "r.npz") as archive:
        assert [k for k in archive.files if k != "__complete__"] == columns and bool(archive["__complete__"])
        for name in columns:
            assert np.array_equal(archive[name].astype(float), from_csv[name]), name
    mat = loadmat(tmp_path / "r.mat", simplify_cells=True)
    assert np.array_equal(mat["time"], from_csv["time"]) and mat["complete"]
    assert list(mat["columns"]) == columns[1:]
    for column, place in zip(mat["columns"], mat["fields"]):
        instance, field = place.split(".")
        assert np.array_equal(np.asarray(mat[instance][field], dtype=float), from_csv[column]), column
    assert np.array_equal(mat["plant"]["body_height"], from_csv["plant.body_height"])


def test_text_and_array_columns_in_binary_results(tmp_path):
    import numpy as np
    from scipy.io import loadmat

    from cosim.result import SimulationResult, matlab_field

    result = SimulationResult(np.array([0.0, 0.1]), {"m.v[1,2]": np.array([1.5, 2.5]),
                                                      "m.label": np.array(['a,"b"', "c"], dtype=object)})
    result.save(tmp_path / "t.npz")
    result.save(tmp_path / "t.mat")
    with np.load(tmp_path / "t.npz") as archive:  # no pickles: text is a unicode array
        assert archive["m.label"].tolist() == ['a,"b"', "c"] and archive["m.v[1,2]"].tolist() == [1.5, 2.5]
    mat = loadmat(tmp_path / "t.mat", simplify_cells=True)
    assert matlab_field("v[1,2]") == "v_1_2" and list(mat["m"]["v_1_2"]) == [1.5, 2.5]
    assert list(mat["m"]["label"]) == ['a,"b"', "c"]
    with pytest.raises(ValueError, match=r"results are written as .csv, .npz, .mat, not '.txt'"):
        result.save(tmp_path / "t.txt")


def _cell_as_written_before(value: float) -> bytes:
    """The CSV cell rule, one Python call per value: an integral value up to 2^53 as an
    integer, any other as its shortest round-trip repr."""
    if math.isfinite(value) and value == int(value) and abs(value) <= 2**53:
        return str(int(value)).encode()
    return repr(value).encode()


def test_csv_cells_are_repr_or_integers_on_millions_of_values():
    """The fast cell formatter (orjson's digits, Python's layout) against the rule it implements:
    random bit patterns (every exponent, NaNs, subnormals), physical magnitudes 1e-12 to 1e18,
    short decimals, integers beyond 2^53, and the edges of each special case."""
    from cosim.files import _column_cells

    rng = np.random.default_rng(17)
    n = 300_000
    values = np.concatenate([
        rng.integers(0, 2**63, n, dtype=np.int64).view(np.float64),
        rng.standard_normal(n) * 10.0 ** rng.integers(-12, 18, n),
        rng.integers(-10**6, 10**6, n) / 1000.0,
        rng.integers(-2**54, 2**54, 1000).astype(float),
        [0.0, -0.0, math.nan, -math.nan, math.inf, -math.inf, 2.0**53, 2.0**53 + 2, -(2.0**53) - 2, 9.1e15, 1e16,
         1e-4, np.nextafter(1e-4, 0), 9.99e-5, 1e-5, 1.5e-7, 5e-324, 1.7976931348623157e308, 0.1, 1.0, -1.0],
    ])
    cells = _column_cells(values)
    expected = [_cell_as_written_before(v) for v in values.tolist()]
    wrong = [(v, got, want) for v, got, want in zip(values.tolist(), cells, expected) if got != want]
    assert not wrong, wrong[:10]


def test_a_csv_table_is_the_cell_rule_row_by_row(tmp_path):
    """The whole-table writer against the rule, cell by cell: special values in every column and
    at the first and last cell of rows, integral values at row ends (where a ``.0`` ends a row)."""
    from cosim.files import write_csv_atomically

    rng = np.random.default_rng(5)
    special = [0.0, -0.0, math.nan, math.inf, -math.inf, 3.0, -7.0, 2.0**53 + 2, 1.5e-7, 1e-5, 0.1, 1e16, 12.5]
    columns = [rng.choice(special + list(rng.standard_normal(20)), size=400) for _ in range(6)]
    target = write_csv_atomically(tmp_path / "t.csv", [f"c{i}" for i in range(6)], columns)
    rows = target.read_bytes().split(b"\n")
    assert rows[0] == b"c0,c1,c2,c3,c4,c5" and rows[-1] == b"" and len(rows) == 402
    for r, row in enumerate(rows[1:-1]):
        assert row.split(b",") == [_cell_as_written_before(float(c[r])) for c in columns], r
