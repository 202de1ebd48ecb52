"""Real FMUs that fail, and untrusted archives: one clear error, everything freed, nothing lost."""

import stat
import zipfile
from pathlib import Path

import pytest

from cosim.engine.master import Master
from cosim.errors import StepFailedError, SystemDescriptionError
from cosim.fmi.archive import check_archive, extract_archive
from cosim.system.spec import ComponentSpec, Experiment, SystemSpec


def run(fmu, behaviour, **options):
    spec = SystemSpec(
        (ComponentSpec("bad", str(fmu), {"behaviour": behaviour, "fail_time": 0.5}),),
        (), Experiment(0.0, 1.0, 0.1),
    )
    return Master(spec, **options).run()


def leftover_folders(tmp_root: Path) -> set[str]:
    return {p.name for p in tmp_root.glob("hopper-cosim-bad-*")}


def test_a_good_run(misbehaving_fmu):
    result = run(misbehaving_fmu, 0)
    assert result.complete and result["bad.y"][-1] == pytest.approx(1.0)


@pytest.mark.parametrize("behaviour, status, fragment", [(1, 2, "status 2"), (2, 4, "status 4"), (3, None, "y = nan")])
def test_failures_stop_with_the_component_time_and_log(misbehaving_fmu, behaviour, status, fragment):
    import tempfile

    before = leftover_folders(Path(tempfile.gettempdir()))
    with pytest.raises(StepFailedError) as failure:
        run(misbehaving_fmu, behaviour)
    error = failure.value
    assert error.instance == "bad" and error.time == pytest.approx(0.5) and error.status == status
    assert fragment in str(error)
    assert not error.result.complete and error.result.time[-1] == pytest.approx(0.5)
    if behaviour == 1:
        assert any("refusing the step at t = 0.5" in line for line in error.log)
    if behaviour == 2:
        assert any("deliberate failure" in line for line in error.log)
    assert leftover_folders(Path(tempfile.gettempdir())) == before  # extraction folder removed


def test_a_hanging_fmu_is_stopped(misbehaving_fmu):
    with pytest.raises(StepFailedError, match="per-step limit of 0.5 s") as failure:
        run(misbehaving_fmu, 4, step_timeout=0.5)
    assert failure.value.result.time[-1] == pytest.approx(0.5)


def zip_with(tmp_path, name, entries, link=None):
    path = tmp_path / name
    with zipfile.ZipFile(path, "w") as archive:
        for entry, data in entries.items():
            archive.writestr(entry, data)
        if link:
            info = zipfile.ZipInfo(link)
            info.external_attr = (stat.S_IFLNK | 0o777) << 16
            archive.writestr(info, "/etc/passwd")
    return path


@pytest.mark.parametrize(
    "entries, link, fragment",
    [
        ({"../evil.txt": "x", "modelDescription.xml": "<a/>"}, None, "outside the extraction folder"),
        ({"/etc/evil": "x"}, None, "absolute path"),
        ({"C:/evil": "x"}, None, "absolute path"),
        ({"modelDescription.xml": "<a/>"}, "resources/link", "symbolic link"),
        ({}, None, "empty"),
    ],
)
def test_untrusted_archives_are_refused(tmp_path, entries, link, fragment):
    path = zip_with(tmp_path, "bad.fmu", entries, link)
    with pytest.raises(SystemDescriptionError, match=fragment):
        check_archive(path)
    assert not (tmp_path / "evil.txt").exists()


def test_limits_on_entries_and_size(tmp_path):
    many = zip_with(tmp_path, "many.fmu", {f"f{i}": "" for i in range(30)})
    with pytest.raises(SystemDescriptionError, match="more than the limit of 20"):
        check_archive(many, max_entries=20)
    big = zip_with(tmp_path, "big.fmu", {"a": "x" * 5000})
    with pytest.raises(SystemDescriptionError, match="bytes uncompressed"):
        check_archive(big, max_bytes=1000)
    assert [entry.filename for entry in check_archive(big, max_bytes=5000)] == ["a"]  # the limit itself is allowed
    assert len(check_archive(many, max_entries=30)) == 30


def test_validate_names_an_archive_without_a_model_description(tmp_path):
    from cosim.fmi.conformance import validate_fmu_file

    path = zip_with(tmp_path, "empty.fmu", {"readme.txt": "hello"})
    assert validate_fmu_file(path) == ["not an FMU: the archive has no modelDescription.xml"]
    assert validate_fmu_file(tmp_path / "missing.fmu") == ["not an FMU: no such file"]


def test_corrupt_and_truncated_archives(tmp_path, built_fmus):
    good = built_fmus["Ground"].read_bytes()
    truncated = tmp_path / "truncated.fmu"
    truncated.write_bytes(good[: len(good) // 2])
    with pytest.raises(SystemDescriptionError, match="corrupt or truncated"):
        check_archive(truncated)
    # Damage the compressed bytes of the binary but keep the directory: extraction fails on
    # the CRC or the inflate, and the half-filled folder is removed.
    damaged = bytearray(good)
    offset = good.find(b"binaries/linux64") + 400
    damaged[offset:offset + 256] = bytes(256)
    path = tmp_path / "damaged.fmu"
    path.write_bytes(bytes(damaged))
    import tempfile

    before = set(Path(tempfile.gettempdir()).glob("hopper-cosim-x-*"))
    with pytest.raises(SystemDescriptionError, match="cannot extract"):
        extract_archive(path, prefix="hopper-cosim-x-")
    assert set(Path(tempfile.gettempdir()).glob("hopper-cosim-x-*")) == before


def test_an_fmu_without_model_description_or_cosimulation_is_refused(tmp_path):
    empty = zip_with(tmp_path, "nodesc.fmu", {"resources/x": "1"})
    spec = SystemSpec((ComponentSpec("c", str(empty)),), (), Experiment(0.0, 1.0, 0.1))
    with pytest.raises(SystemDescriptionError, match="no modelDescription.xml"):
        Master(spec)
    model_exchange = zip_with(tmp_path, "me.fmu", {"modelDescription.xml": (
        '<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="m" guid="{x}">'
        '<ModelExchange modelIdentifier="m"/><ModelVariables/><ModelStructure/></fmiModelDescription>')})
    spec = SystemSpec((ComponentSpec("c", str(model_exchange)),), (), Experiment(0.0, 1.0, 0.1))
    with pytest.raises(SystemDescriptionError, match="no co-simulation interface"):
        Master(spec)
    broken = zip_with(tmp_path, "broken.fmu", {"modelDescription.xml": "<not xml"})
    spec = SystemSpec((ComponentSpec("c", str(broken)),), (), Experiment(0.0, 1.0, 0.1))
    with pytest.raises(SystemDescriptionError, match="cannot read the model description"):
        Master(spec)


@pytest.mark.parametrize("behaviour, status", [(1, 2), (2, 4)])
def test_a_failed_step_names_its_call_and_time_and_after_fatal_nothing_more_is_called(misbehaving_fmu, behaviour, status):
    """A Discard (2) leaves the instance usable: terminate and free reach the FMU. Fatal (4)
    forbids any further call on it, fmi2FreeInstance included (FMI 2.0.4, section 2.1.3)."""
    from cosim.errors import ComponentError
    from cosim.fmi import open_fmu_component

    component = open_fmu_component("bad", misbehaving_fmu)
    called = []
    try:
        component.instantiate()
        for name in ("terminate", "freeInstance"):
            original = getattr(component._fmu, name)
            setattr(component._fmu, name, lambda original=original, name=name: (called.append(name), original())[1])
        component.writer(["behaviour", "fail_time"])([behaviour, 0.2])
        component.setup(0.0, 1.0)
        component.exit_initialization()
        component.do_step(0.0, 0.1)
        component.do_step(0.1, 0.1)
        with pytest.raises(ComponentError) as failure:
            component.do_step(0.2, 0.1)
        error = failure.value
        assert (error.instance, error.call, error.time, error.status, error.detail) == ("bad", "doStep", 0.2, status, f"status {status}")
        assert str(error).startswith(f"bad: doStep failed at t = 0.2 s: status {status}\n  FMU log: ")
        component.terminate()
    finally:
        component.free()
    assert called == ([] if status == 4 else ["terminate", "freeInstance"])


def test_a_folder_or_a_missing_file_in_place_of_an_fmu_says_which(tmp_path):
    from cosim.fmi import open_fmu_component

    def refusal(path) -> str:
        with pytest.raises(SystemDescriptionError) as refused:
            open_fmu_component("c", path)
        return str(refused.value)

    assert refusal(tmp_path / "nothere.fmu") == f"{tmp_path / 'nothere.fmu'}: no such FMU file"
    folder = tmp_path / "fmus"
    folder.mkdir()
    assert refusal(folder) == f"{folder}: a folder, not an FMU file; give one .fmu file"
    for name in "edcba":
        (folder / f"{name}.fmu").write_text("")
        if name == "b":
            assert refusal(folder) == f"{folder}: a folder, not an FMU file; give one .fmu file (it holds b.fmu, c.fmu, d.fmu, e.fmu)"
    assert refusal(folder) == f"{folder}: a folder, not an FMU file; give one .fmu file (it holds a.fmu, b.fmu, c.fmu, d.fmu, ...)"
