"""``hopper-cosim build`` and ``validate``."""

import zipfile

from cosim.cli import main


def test_build_then_validate(tmp_path, capsys):
    out = tmp_path / "fmus"
    assert main(["build", "--out", str(out)]) == 0
    fmus = sorted(out.glob("*.fmu"))
    assert [p.name for p in fmus] == ["ForceController.fmu", "ForceControllerC.fmu", "ForceControllerC3.fmu", "Ground.fmu",
                                      "HopperPlant.fmu"]
    stamp = {p: p.stat().st_mtime_ns for p in fmus}
    assert main(["build", "--out", str(out)]) == 0  # up to date: nothing rebuilt
    assert {p: p.stat().st_mtime_ns for p in fmus} == stamp
    capsys.readouterr()
    assert main(["validate", *map(str, fmus)]) == 0
    assert capsys.readouterr().out.count("no problems") == 5


def test_validate_reports_bad_files(tmp_path, capsys):
    text = tmp_path / "notes.fmu"
    text.write_text("not a zip")
    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w"):
        pass
    assert main(["validate", str(text), str(empty), str(tmp_path / "missing.fmu")]) == 1
    out = capsys.readouterr().out
    assert "not a zip archive" in out and "no modelDescription.xml" in out and "no such file" in out
