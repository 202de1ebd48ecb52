"""A failed FMI call is named in its error, with the component and the time it failed at.

A user who reads "m: getString failed at t = 0.1 s: status 3" looks the call up in the FMU's
documentation or log; a wrong or missing name sends them to the wrong function. Each call is
made to fail on a real FMU (the all-types C FMUs of both FMI versions): fmpy's call raises the
exception it raises for a bad status, or the bound C function returns the status itself. The
texts an FMU hands back in a form we did not expect (bytes that are not UTF-8, an FMI 3 Binary
given as NULL) are read, not fatal.
"""

from __future__ import annotations

import pytest
from support.c_test_fmus import build_types_fmu

from cosim.errors import ComponentError
from cosim.fmi import open_fmu_component


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("named")
    return {version: build_types_fmu(version, folder / str(version)) for version in (2, 3)}


def started(fmu, start_time=0.0):
    component = open_fmu_component("m", fmu)
    component.instantiate()
    component.setup(start_time, 1.0)
    component.exit_initialization()
    return component


def failing(status=3, function="fmi2GetString"):
    from fmpy.fmi1 import FMICallException

    def fail(*arguments, **keywords):
        raise FMICallException(function, status)

    return fail


def assert_names(error: ComponentError, call: str, time: float, detail: str) -> None:
    assert (error.instance, error.call, error.time, error.detail) == ("m", call, pytest.approx(time), detail)
    assert str(error).startswith(f"m: {call} failed at t = {time!r} s: {detail}")


@pytest.mark.parametrize("version", [2, 3])
def test_a_refused_instantiation_names_instantiate(fmus, version, monkeypatch):
    import fmpy.fmi2
    import fmpy.fmi3

    slave = fmpy.fmi3.FMU3Slave if version == 3 else fmpy.fmi2.FMU2Slave
    monkeypatch.setattr(slave, "instantiate", failing(function="instantiate"))
    component = open_fmu_component("m", fmus[version])
    try:
        with pytest.raises(ComponentError) as raised:
            component.instantiate()
        assert_names(raised.value, "instantiate", 0.0, "status 3")
    finally:
        component.free()


@pytest.mark.parametrize("version", [2, 3])
def test_failed_text_calls_name_their_call(fmus, version):
    component = started(fmus[version], start_time=0.25)
    try:
        component._fmu.getString = failing()
        with pytest.raises(ComponentError) as raised:
            component.text_reader(["label"])()
        assert_names(raised.value, "getString", 0.25, "status 3")
        component._fmu.setString = failing(2)
        with pytest.raises(ComponentError) as raised:
            component.set_string("label", "x")
        assert_names(raised.value, "setString", 0.25, "status 2")
        if version == 3:
            component._fmu.getBinary = failing()
            with pytest.raises(ComponentError) as raised:
                component.text_reader(["Binary_out"])()
            assert_names(raised.value, "getBinary", 0.25, "status 3")
    finally:
        component.free()


def test_an_exception_other_than_a_status_names_the_call_and_its_text(fmus):
    component = started(fmus[2], start_time=0.5)
    try:
        def broken(*arguments):
            raise ValueError("bad value reference")

        component._fmu.getString = broken
        with pytest.raises(ComponentError) as raised:
            component.text_reader(["label"])()
        assert_names(raised.value, "getString", 0.5, "bad value reference")
        assert raised.value.status is None
    finally:
        component.free()


@pytest.mark.parametrize("version", [2, 3])
def test_a_failed_step_names_do_step_and_the_step_start(fmus, version):
    component = started(fmus[version])
    try:
        component.do_step(0.0, 0.1)
        component._do_step = lambda *arguments: 3
        with pytest.raises(ComponentError) as raised:
            component.do_step(0.1, 0.1)
        assert_names(raised.value, "doStep", 0.1, "status 3")
    finally:
        component.free()


@pytest.mark.parametrize("version", [2, 3])
def test_a_failed_write_and_read_of_values_name_set_and_get(fmus, version):
    setter, getter = ("fmi3SetFloat64", "fmi3GetFloat64") if version == 3 else ("fmi2SetReal", "fmi2GetReal")
    # FMI 3 arrays go through their own per-type calls, FMI 2 scalars through the grouped ones.
    names = ["vector_in[1]"] if version == 3 else ["Float64_in"]
    component = started(fmus[version])
    try:
        component._bound[setter] = lambda *arguments: 3
        component._bound[getter] = lambda *arguments: 2
        with pytest.raises(ComponentError) as raised:
            component.writer(names)([1.0])
        assert_names(raised.value, "set", 0.0, "status 3")
        with pytest.raises(ComponentError) as raised:
            component.reader(["vector_out[1]"] if version == 3 else ["Float64_out"])()
        assert_names(raised.value, "get", 0.0, "status 2")
    finally:
        component.free()


def test_text_an_fmu_gives_in_another_form_is_still_read(fmus):
    component = started(fmus[2])
    try:
        component._fmu.getString = lambda vrs: [b"caf\xe9", None, "plain"]
        assert component.text_reader(["label", "label", "label"])() == ["caf\ufffd", "", "plain"]
    finally:
        component.free()
    component = started(fmus[3])
    try:
        component._fmu.getBinary = lambda vrs: [None]
        assert component.text_reader(["Binary_out"])() == [""]
    finally:
        component.free()


@pytest.mark.parametrize("version", [2, 3])
def test_what_an_fmu_logs_while_it_is_instantiated_is_kept(fmus, version, monkeypatch):
    import fmpy.fmi2
    import fmpy.fmi3

    slave = fmpy.fmi3.FMU3Slave if version == 3 else fmpy.fmi2.FMU2Slave
    real = slave.instantiate

    def logging_instantiate(self, **keywords):
        real(self, **keywords)
        if version == 3:
            keywords["logMessage"](None, 1, b"logStatusWarning", b"calibration table missing, using defaults")
        else:
            keywords["callbacks"].logger(None, b"m", 1, b"logStatusWarning", b"calibration table missing, using defaults")

    monkeypatch.setattr(slave, "instantiate", logging_instantiate)
    component = open_fmu_component("m", fmus[version])
    try:
        component.instantiate()
        assert any("calibration table missing, using defaults" in line for line in component.log_messages()), component.log_messages()
    finally:
        component.free()


def test_an_fmu_is_extracted_into_this_process_scratch_folder_once(fmus):
    import os

    from cosim.fmi.caches import extracted
    from cosim.scratch import PREFIX

    folder = extracted(fmus[2])
    assert folder.name.startswith(f"{PREFIX}fmu-{os.getpid()}-") and (folder / "modelDescription.xml").exists()
    assert extracted(fmus[2]) == folder


def test_the_built_in_set_comes_from_the_folder_it_is_given(built_fmus, tmp_path, monkeypatch):
    from cosim.fmi.builtin import builtin_set

    folder = next(iter(built_fmus.values())).parent
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(tmp_path / "elsewhere"))
    paths = builtin_set("2", folder)
    assert paths and {path.parent for path in paths} == {folder} and not (tmp_path / "elsewhere").exists()
