"""A result streamed in blocks is the file written whole, byte for byte; the physical checks fed
in blocks say what they say of the whole result; the recorder with a sink keeps one block."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.analysis.physical import PhysicalWatch, physical_warnings
from cosim.engine.recorder import Recorder
from cosim.files import INCOMPLETE_COMMENT
from cosim.result import SimulationResult, load_result
from cosim.result_stream import CsvStream, NpzStream, incomplete_name, open_stream

NAMES = ["time", "plant.body_height", "plant.in_contact", "controller.torque", "plant.spring_bottomed",
         "plant.stance_peak_force", "plant.actuator_out_of_travel", "plant.actuator_length", "plant.motor_angle"]


def table(rows: int, seed: int = 0) -> np.ndarray:
    """Rows of every kind of cell a result has: smooth values, integers, flags in episodes, tiny
    and huge numbers, zeros of both signs, NaN and infinities."""
    rng = np.random.default_rng(seed)
    data = np.empty((rows, len(NAMES)))
    data[:, 0] = np.arange(rows) * 1e-3
    data[:, 1] = 0.3 + 0.05 * np.sin(data[:, 0] * 17.0)
    data[:, 2] = (np.sin(data[:, 0] * 9.0) > 0).astype(float)
    data[:, 3] = rng.normal(0.0, 3.0, rows) * 10.0 ** rng.integers(-9, 18, rows)
    data[:, 4] = (rng.random(rows) < 0.02).astype(float)
    data[:, 5] = rng.integers(0, 2000, rows).astype(float)
    data[:, 6] = ((data[:, 0] % 0.05) < 0.004).astype(float)
    data[:, 7] = rng.random(rows)
    data[:, 8] = rng.choice([0.0, -0.0, np.nan, np.inf, -np.inf, 1e-5, 1.5e-7, 2.0**60], rows)
    return data


def whole(data: np.ndarray, complete: bool = True, warnings=None) -> SimulationResult:
    return SimulationResult(data[:, 0].copy(), {name: data[:, j].copy() for j, name in enumerate(NAMES) if j},
                            [], complete, {"warnings": list(warnings)} if warnings else {})


def streamed(stream, data: np.ndarray, blocks: list[int]):
    start = 0
    for size in blocks:
        stream.write(data[start:start + size])
        start += size
    stream.write(data[start:])
    return stream


@pytest.mark.parametrize("blocks", [[], [1], [7, 1, 300], [4096]], ids=["one", "row-first", "odd", "big"])
@pytest.mark.parametrize("complete", [True, False])
def test_a_streamed_csv_is_the_csv_written_whole(tmp_path, blocks, complete):
    data = table(1000)
    stream = streamed(CsvStream(tmp_path / "s.csv", NAMES), data, blocks)
    path = stream.finish(complete)
    reference = whole(data, complete).save(tmp_path / "whole.csv")
    assert path == (tmp_path / "s.csv" if complete else tmp_path / "s.incomplete.csv")
    assert path.read_bytes() == reference.read_bytes()
    assert not (tmp_path / "s.incomplete.csv").exists() or not complete


@pytest.mark.parametrize("complete, warnings", [(True, []), (True, ["a warning", "another"]), (False, ["late"])])
def test_a_streamed_npz_is_the_npz_written_whole(tmp_path, complete, warnings):
    data = table(777, seed=1)
    path = streamed(NpzStream(tmp_path / "s.npz", NAMES), data, [5, 100, 1]).finish(complete, warnings)
    reference = whole(data, complete, warnings).save(tmp_path / "whole.npz")
    assert path == (tmp_path / "s.npz" if complete else incomplete_name(tmp_path / "s.npz"))
    assert path.read_bytes() == reference.read_bytes()


def test_a_stream_under_way_is_marked_incomplete_and_a_reader_refuses_it(tmp_path):
    """What a killed run leaves: the CSV so far, its first line saying it is incomplete."""
    stream = streamed(CsvStream(tmp_path / "s.csv", NAMES), table(50), [10])
    stream._stream.flush()
    partial = tmp_path / "s.incomplete.csv"
    assert partial.read_text().splitlines()[0] == INCOMPLETE_COMMENT and not (tmp_path / "s.csv").exists()
    with pytest.raises(ValueError, match="marked incomplete"):
        load_result(partial)
    stream.finish(True)
    assert load_result(tmp_path / "s.csv").time.tolist() == table(50)[:, 0].tolist()


@pytest.mark.parametrize("every", [2, 3, 10, 999])
@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_an_output_interval_keeps_every_kth_sample_and_the_last(tmp_path, every, suffix):
    data = table(1000, seed=2)
    path = streamed(open_stream(tmp_path / f"s{suffix}", NAMES, every), data, [3, 333]).finish(True)
    reference = whole(data).every(every)
    kept = list(range(0, 1000, every)) + ([999] if 999 % every else [])
    assert reference.time.tolist() == data[kept, 0].tolist()
    assert path.read_bytes() == reference.save(tmp_path / f"whole{suffix}").read_bytes()


@pytest.mark.parametrize("blocks", [[1], [13, 7, 101], [600]])
def test_the_physical_checks_fed_in_blocks_say_what_they_say_of_the_whole(blocks):
    data = table(2000, seed=3)
    watch = PhysicalWatch(NAMES)
    start = 0
    for size in blocks * 40:
        watch.feed(data[start:start + size])
        start += size
    watch.feed(data[start:])
    expected = physical_warnings(whole(data))
    assert len(expected) == 2 and watch.warnings() == expected  # two of the three flags are raised


def test_the_recorder_hands_full_blocks_to_its_sink_and_keeps_one_block():
    data = table(5000, seed=4)
    kept = []
    recorder = Recorder(NAMES[1:], 5000, sink=lambda block: kept.append(block.copy()), block=64)
    position = 0
    for count in [1, 63, 2, 512, 1000, 3422]:
        view = recorder.reserve(count)
        view[:] = data[position:position + count]
        recorder.commit(count)
        position += count
        assert len(recorder.table) <= 2 * max(64, count)  # a block, or room for the longest request (grown by doubling)
        assert np.array_equal(recorder.last_row(), data[position - 1], equal_nan=True)
    assert recorder.rows == 5000
    result = recorder.result(True, {})
    assert len(result.time) == 0 and np.array_equal(np.concatenate(kept), data, equal_nan=True)
