"""Long runs: samples streamed to the file as they are made (memory flat), the same bytes as a
result written whole, an output interval, a size that is asked about before the run, and a
progress line that says where the run is."""

from __future__ import annotations

import io

import numpy as np
import pytest

import cosim.cli.run_commands as run_commands
from cosim.cli import main
from cosim.cli.progress import ProgressBar
from cosim.engine.master import Master
from cosim.engine.recorder import Recorder
from cosim.hopper.systems import prepare_system
from cosim.result import load_result


@pytest.fixture(autouse=True)
def build_dir(built_fmus, monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_a_streamed_run_is_byte_for_byte_the_run_written_whole(tmp_path, suffix):
    assert main(["run", "soft", "--controller", "predictive", "--sensors", "--stop-time", "6", "--output", str(tmp_path / f"s{suffix}")]) == 0
    whole = Master(prepare_system("soft", "predictive", sensors=True, stop_time=6.0)).run()
    assert (tmp_path / f"s{suffix}").read_bytes() == whole.save(tmp_path / f"whole{suffix}").read_bytes()


def test_the_table_of_a_long_run_stays_one_block(tmp_path, monkeypatch):
    """20,001 rows pass through a table of 4,096: memory does not grow with the run."""
    largest = []
    reserve = Recorder.reserve

    def watched(self, count):
        view = reserve(self, count)
        largest.append(len(self.table))
        return view
    monkeypatch.setattr(Recorder, "reserve", watched)
    assert main(["run", "drop", "--stop-time", "20", "--output", str(tmp_path / "long.npz")]) == 0
    assert max(largest) == 4096 and len(load_result(tmp_path / "long.npz").time) == 20001


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".mat"])
def test_an_output_interval_writes_every_kth_sample_and_the_last(tmp_path, suffix):
    assert main(["run", "drop", "--stop-time", "0.9975", "--output-interval", "5e-3", "--output", str(tmp_path / f"i{suffix}")]) == 0
    full = Master(prepare_system("drop", stop_time=0.9975)).run()
    got = load_result(tmp_path / f"i{suffix}")
    kept = list(range(0, len(full.time), 5)) + [len(full.time) - 1]  # sample 998 (t = 0.9975 s) is off the grid
    assert got.time.tolist() == full.time[kept].tolist() and got.time[-1] == 0.9975
    assert np.array_equal(got["plant.body_height"], full["plant.body_height"][kept])


def test_an_output_interval_off_the_step_grid_is_refused(tmp_path, capsys):
    assert main(["run", "drop", "--output-interval", "1.5e-3", "--output", str(tmp_path / "x.csv")]) == 2
    assert "--output-interval 0.0015: must be a whole number of communication steps of 0.001 s" in capsys.readouterr().err


def test_a_run_that_would_write_more_than_a_gigabyte_asks_first(tmp_path, capsys):
    assert main(["run", "drop", "--stop-time", "100000", "--output", str(tmp_path / "huge.csv")]) == 2
    err = capsys.readouterr().err
    assert "this run would write about 40.8 GB (100,000,002 rows of 34 columns" in err, err
    assert "--output-interval SECONDS" in err and "--force" in err
    assert list(tmp_path.iterdir()) == []  # nothing written, nothing started


def test_force_writes_past_the_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(run_commands, "LARGEST_OUTPUT", 1e4)
    assert main(["run", "drop", "--stop-time", "0.2", "--output", str(tmp_path / "a.csv")]) == 2
    assert main(["run", "drop", "--stop-time", "0.2", "--force", "--output", str(tmp_path / "a.csv")]) == 0


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_on_a_terminal_the_run_shows_its_simulated_time_speed_and_time_left(monkeypatch):
    clock = iter([100.0, 102.0, 104.0])
    monkeypatch.setattr("cosim.cli.progress.time.monotonic", lambda: next(clock))
    stream = Terminal()
    bar = ProgressBar("drop", stream, delay=1.0, span=(0.0, 600.0))
    bar(0.25)  # 2 s after the start: 150 s simulated
    bar(0.5)
    lines = stream.getvalue().split("\r")[1:]
    assert "25.0 % t = 150 of 600 s, 75.0 x real time, 6 s left" in lines[0]
    assert "50.0 % t = 300 of 600 s, 75.0 x real time, 4 s left" in lines[1]
