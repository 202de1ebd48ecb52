"""``hopper-cosim build`` and ``validate``."""

import zipfile
from pathlib import Path

from cosim.cli import main


def test_build_then_validate(tmp_path, capsys):
    out = tmp_path / "fmus"
    assert main(["build", "--out", str(out)]) == 0
    fmus = sorted(out.glob("*.fmu"))
    assert [p.name for p in fmus] == ["AdaptiveController.fmu", "ForceController.fmu", "ForceControllerC.fmu", "ForceControllerC3.fmu", "Ground.fmu",
                                      "HopperPlant.fmu", "PredictiveController.fmu", "Sensors.fmu"]
    stamp = {p: p.stat().st_mtime_ns for p in fmus}
    assert main(["build", "--out", str(out)]) == 0  # up to date: nothing rebuilt
    assert {p: p.stat().st_mtime_ns for p in fmus} == stamp
    capsys.readouterr()
    assert main(["validate", *map(str, fmus)]) == 0
    assert capsys.readouterr().out.count("no problems") == 8


def test_validate_reports_bad_files(tmp_path, capsys):
    # A file that is not an FMU is bad input (exit 2), as a missing one is; the others are still checked.
    text = tmp_path / "notes.fmu"
    text.write_text("not a zip")
    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w"):
        pass
    assert main(["validate", str(text), str(empty)]) == 2
    err = capsys.readouterr().err
    assert f"{text}: not an FMU: the file is not a zip archive" in err and f"{empty}: not an FMU: the archive has no modelDescription.xml" in err
    assert main(["validate", str(text), str(tmp_path / "missing.fmu")]) == 2
    captured = capsys.readouterr()
    assert "not a zip archive" in captured.err and "missing.fmu: no such file" in captured.err


def test_validate_tells_errors_from_warnings(tmp_path, capsys, built_fmus):
    # A standard's error (a host may refuse the FMU) exits 1; a missing InitialUnknowns, which
    # pythonfmu never writes and hosts accept, is a warning that says so, exit 0.
    plant = next(p for name, p in built_fmus.items() if name == "HopperPlant")
    broken = tmp_path / "Broken.fmu"
    without = tmp_path / "Without.fmu"
    with zipfile.ZipFile(plant) as source, zipfile.ZipFile(broken, "w") as bad, zipfile.ZipFile(without, "w") as plain:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                start, end = text.index("<InitialUnknowns>"), text.index("</InitialUnknowns>") + len("</InitialUnknowns>")
                plain.writestr(item.filename, text[:start] + text[end:])
                bad.writestr(item.filename, text.replace('fmiVersion="2.0"', 'fmiVersion="2.0" numberOfEventIndicators="x"', 1))
            else:
                plain.writestr(item, data)
                bad.writestr(item, data)
    assert main(["validate", str(without)]) == 0
    out = capsys.readouterr().out
    assert f"{without}: warning: ModelStructure/InitialUnknowns does not contain the expected set of variables" in out
    assert "pythonfmu does not write them" in out and f"{without}: no errors; 1 warning(s): hosts run it as it is" in out
    assert main(["validate", str(broken), str(without)]) == 1
    assert f"{broken}: error: " in capsys.readouterr().out


def test_build_writes_to_build_fmus_of_the_working_folder_with_the_umask(tmp_path, monkeypatch, capsys):
    import os

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(tmp_path / "cache"))  # the runs' cache is not where build writes
    previous = os.umask(0o027)
    try:
        assert main(["build"]) == 0
    finally:
        os.umask(previous)
    out = capsys.readouterr().out
    assert f"8 FMUs in {tmp_path / 'build' / 'fmus'}" in out
    fmus = sorted((tmp_path / "build" / "fmus").glob("*.fmu"))
    assert len(fmus) == 8 and not (tmp_path / "cache").exists()
    assert {oct(p.stat().st_mode & 0o777) for p in fmus} == {oct(0o640)}  # 0666 less the umask, not 0600
    assert main(["build", "--print-dir"]) == 0
    assert capsys.readouterr().out == f"{tmp_path / 'build' / 'fmus'}\n"


def test_build_takes_the_fmi_version_of_the_python_fmus(built_fmus, tmp_path, capsys):
    # The session's FMUs are fresh (the build itself is the fixture's): the command picks the
    # set of each version and rebuilds none of them.
    import shutil

    out = tmp_path / "fmus"
    out.mkdir()
    for path in built_fmus.values():
        shutil.copy2(path, out / path.name)
    stamp = {p.name: p.stat().st_mtime_ns for p in out.glob("*.fmu")}
    assert main(["build", "--fmi-version", "3", "--out", str(out)]) == 0
    listed = [Path(line).name for line in capsys.readouterr().out.splitlines()[:-1]]
    assert sorted(listed) == ["AdaptiveController3.fmu", "ForceController3.fmu", "ForceControllerC.fmu", "ForceControllerC3.fmu",
                              "Ground3.fmu", "HopperPlant3.fmu", "PredictiveController3.fmu", "Sensors3.fmu"]
    assert main(["build", "--fmi-version", "all", "--out", str(out)]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert len(listed) == 15 and "14 FMUs in" in listed[-1]
    assert main(["build", "--out", str(out)]) == 0  # the default: FMI 2
    assert sorted(Path(line).name for line in capsys.readouterr().out.splitlines()[:-1]) == [
        "AdaptiveController.fmu", "ForceController.fmu", "ForceControllerC.fmu", "ForceControllerC3.fmu", "Ground.fmu",
        "HopperPlant.fmu", "PredictiveController.fmu", "Sensors.fmu"]
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.fmu")} == stamp
