"""A sweep's journal is the journal of one sweep: ``--resume`` with anything else is refused,
naming what differs, before a run starts.

The interrupted sweep here is a real one whose journal was kept: the sweep runs in process to
its end with the journal's removal left out, so ``journal/`` holds its arguments and every run,
as after a kill just before the table was written (tests/cli/test_faults.py kills one for real).
Each resume then changes one field of the journal's key. Nothing else changes, so a field
missing from the key would let that resume through.
"""

from __future__ import annotations

import shutil
import zipfile

import pytest

from cosim.cli import main
from cosim.studies.journal import Journal

BASE = ["sweep", "undisturbed", "--controller", "force", "--grid", "plant.body_mass=10,11", "--processes", "1"]


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory, built_fmus):
    """(folder of the interrupted sweep, build folder of its FMUs)."""
    build = next(iter(built_fmus.values())).parent
    folder = tmp_path_factory.mktemp("interrupted")
    patch = pytest.MonkeyPatch()
    try:
        patch.setenv("HOPPER_COSIM_BUILD_DIR", str(build))
        patch.setattr(Journal, "remove", lambda self: None)
        assert main([*BASE, "--out-dir", str(folder / "out")]) == 0
    finally:
        patch.undo()
    assert Journal.exists_in(folder / "out")
    assert len(list((folder / "out" / "journal").glob("run-*.pickle"))) == 2
    return folder / "out", build


def _rebuilt(build, folder):
    """A copy of the build whose Ground FMU differs, as after a rebuild from changed sources."""
    copy = folder / "rebuilt"
    shutil.copytree(build, copy)
    with zipfile.ZipFile(copy / "Ground.fmu", "a") as archive:
        archive.writestr("documentation/changed.txt", "the sources changed since the sweep was interrupted\n")
    return copy


# Per field: the resume's arguments, the line that must name the difference, and the fields
# that differ with it (random terrain needs its scenario, so seeds come with it).
CHANGES = {
    "scenario": (["sweep", "drop", *BASE[2:]], "scenario: journal \"undisturbed\", now \"drop\"", {"scenario"}),
    "controller": ([*BASE[:3], "predictive", *BASE[4:]], "controller: journal \"force\", now \"predictive\"", {"controller"}),
    "grid": ([*BASE[:5], "plant.body_mass=10,12", *BASE[6:]],
             "grid: journal {\"plant.body_mass\": [10, 11]}, now {\"plant.body_mass\": [10, 12]}", {"grid"}),
    "terrain_seeds": (["sweep", "random", *BASE[2:], "--terrain-seeds", "0..1"], "terrain_seeds: journal (none), now \"0..1\"",
                      {"terrain_seeds", "scenario"}),
    "step_sizes": ([*BASE, "--step-sizes", "2e-3"], "step_sizes: journal [0.001], now [0.002]", {"step_sizes"}),
    "coupling": ([*BASE, "--coupling", "jacobi"], "coupling: journal \"gauss-seidel\", now \"jacobi\"", {"coupling"}),
    "set": ([*BASE, "--set", "plant.spring_stiffness=11000"], "set: journal [], now [\"plant.spring_stiffness=11000\"]", {"set"}),
    "sensors": ([*BASE, "--sensors"], "sensors: journal false, now true", {"sensors"}),
    "fmi_version": ([*BASE, "--fmi-version", "3"], "fmi_version: journal \"2\", now \"3\"", {"fmi_version", "fmus"}),
    "fmus": (BASE, "fmus: journal \"", {"fmus"}),
}


@pytest.mark.parametrize("field", list(CHANGES))
def test_a_resume_that_differs_in_one_field_is_refused_naming_it(interrupted, tmp_path, monkeypatch, capsys, field):
    out, build = interrupted
    arguments, named, fields = CHANGES[field]
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(_rebuilt(build, tmp_path) if field == "fmus" else build))
    before = {path.name: path.read_bytes() for path in (out / "journal").iterdir()}
    code = main([*arguments, "--out-dir", str(out), "--resume"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "is of a sweep with other arguments" in err and named in err, err
    # Only those fields differ, and the journal is as it was.
    differences = {line.split("error:", 1)[1].strip().split(":")[0] for line in err.splitlines() if ": journal " in line}
    assert differences == fields, err
    assert {path.name: path.read_bytes() for path in (out / "journal").iterdir()} == before


def test_the_same_arguments_resume(interrupted, tmp_path, monkeypatch, capsys):
    out, build = interrupted
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(build))
    assert main([*BASE, "--out-dir", str(copy), "--resume"]) == 0, capsys.readouterr().err
    assert "resuming: 2 finished runs" in capsys.readouterr().out
    assert not (copy / "journal").exists() and (copy / "sweep.csv").exists()
