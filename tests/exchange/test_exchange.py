"""Exchanging components and systems with other tools: foreign controllers, SSP, ecos, libcosim."""

import re
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.engine.master import Master
from cosim.errors import SystemDescriptionError
from cosim.hopper.systems import prepare_system
from cosim.system.spec import ComponentSpec, ConnectionSpec, SystemSpec
from cosim.system.ssp import NAMESPACES, export_ssp, load_ssp


@pytest.fixture
def build(built_fmus, monkeypatch):
    folder = next(iter(built_fmus.values())).parent
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(folder))
    return folder


def foreign_system(fmu):
    base = prepare_system("soft", "force", stop_time=1.0)
    components = tuple(c if c.name != "controller" else ComponentSpec("controller", str(fmu)) for c in base.components)
    renamed = {
        "controller.spring_deflection": ("controller.deflection_mm", 1000.0),
        "controller.spring_deflection_rate": ("controller.compression_speed", 1.0),
        "controller.motor_angle": ("controller.shaft_angle", 1.0),
        "controller.motor_velocity": ("controller.shaft_speed", 1.0),
    }
    connections = []
    for c in base.connections:
        if c.target in renamed:
            target, factor = renamed[c.target]
            connections.append(ConnectionSpec(c.source, target, factor))
        elif c.source == "controller.motor_torque":
            connections.append(ConnectionSpec("controller.torque_mNm", c.target, 1e-3))
        else:
            connections.append(c)
    return SystemSpec(components, tuple(connections), base.experiment, base.base_dir, "foreign")


def test_a_controller_with_other_names_and_units_gives_the_same_result(build, foreign_controller_fmu):
    ours = Master(prepare_system("soft", "force", stop_time=1.0), build_dir=build).run()
    theirs = Master(foreign_system(foreign_controller_fmu), build_dir=build).run()
    # x1000 then x1e-3 on each side: equal to round-off, amplified a little over three hops.
    assert np.abs(ours["plant.body_height"] - theirs["plant.body_height"]).max() < 1e-9
    assert np.abs(ours["plant.motor_angle"] - theirs["plant.motor_angle"]).max() < 1e-7


def test_export_ssp_writes_components_parameters_and_transformations(tmp_path, build, foreign_controller_fmu):
    path = export_ssp(foreign_system(foreign_controller_fmu), tmp_path / "foreign.ssp", build)
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
        ssd = ET.fromstring(archive.read("SystemStructure.ssd"))
    assert {"SystemStructure.ssd", "resources/plant_HopperPlant.fmu", "resources/ground_Ground.fmu"} <= set(names)
    ns = {k: v for k, v in NAMESPACES.items()}
    assert ssd.get("version") == "1.0"
    components = {c.get("name"): c for c in ssd.iterfind("ssd:System/ssd:Elements/ssd:Component", ns)}
    assert set(components) == {"plant", "ground", "controller"}
    soft = components["ground"].find("ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/ssv:ParameterSet/"
                                     "ssv:Parameters/ssv:Parameter[@name='scenario']/ssv:String", ns)
    assert soft.get("value") == "soft"
    transforms = [(c.get("endConnector"), c.find("ssc:LinearTransformation", ns))
                  for c in ssd.iterfind("ssd:System/ssd:Connections/ssd:Connection", ns)]
    scaled = {end: float(t.get("factor")) for end, t in transforms if t is not None}
    assert scaled == {"deflection_mm": 1000.0, "motor_torque": 1e-3}
    connector = components["plant"].find("ssd:Connectors/ssd:Connector[@name='spring_force']/ssc:Real", ns)
    assert connector.get("unit") == "N"


def test_our_ssp_round_trips_to_identical_results(tmp_path, build, foreign_controller_fmu):
    system = foreign_system(foreign_controller_fmu)
    direct = Master(system, build_dir=build).run()
    path = export_ssp(system, tmp_path / "foreign.ssp", build)
    again = Master(load_ssp(path), build_dir=build).run()
    for name in direct.columns:
        assert np.array_equal(direct[name], again[name]), name


def test_cli_export_and_run_ssp(tmp_path, build, capsys):
    ssp = tmp_path / "force.ssp"
    assert main(["export-ssp", "--scenario", "drop", "--controller", "force", "--stop-time", "0.5", "--output", str(ssp)]) == 0
    assert main(["run", "--system", str(ssp), "--output", str(tmp_path / "a.csv")]) == 0
    assert main(["run", "drop", "--stop-time", "0.5", "--output", str(tmp_path / "b.csv")]) == 0
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def make_ssp(tmp_path, ssd: str, extra: dict | None = None, name="made.ssp"):
    path = tmp_path / name
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("SystemStructure.ssd", ssd)
        for entry, data in (extra or {}).items():
            archive.writestr(entry, data)
    return path


SSD_HEAD = ('<?xml version="1.0"?><ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
            'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
            'version="1.0" name="x">')


def test_an_ssp_made_elsewhere_with_an_ssv_file_runs(tmp_path, built_fmus):
    ssd = SSD_HEAD + (
        '<ssd:System name="x"><ssd:Elements>'
        '<ssd:Component name="p" source="resources/plant.fmu"><ssd:ParameterBindings>'
        '<ssd:ParameterBinding source="resources/locked.ssv"/></ssd:ParameterBindings></ssd:Component>'
        '</ssd:Elements></ssd:System><ssd:DefaultExperiment startTime="0" stopTime="0.4"/></ssd:SystemStructureDescription>')
    ssv = ('<?xml version="1.0"?><ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
           'version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="motor_locked"><ssv:Boolean value="true"/></ssv:Parameter>'
           '<ssv:Parameter name="initial_body_height"><ssv:Real value="0.3"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>')
    path = make_ssp(tmp_path, ssd, {"resources/plant.fmu": built_fmus["HopperPlant"].read_bytes(), "resources/locked.ssv": ssv})
    system = load_ssp(path)
    assert system.components[0].start == {"motor_locked": True, "initial_body_height": 0.3}
    result = Master(system).run()
    assert result["p.body_height"][0] == 0.3 and result.time[-1] == pytest.approx(0.4)


@pytest.mark.parametrize(
    "ssd, extra, fragment",
    [
        ("<not xml", None, "not well-formed XML"),
        (SSD_HEAD.replace('version="1.0" name', 'version="2.0" name') + "</ssd:SystemStructureDescription>", None,
         "SSP version '2.0' is not supported"),
        (SSD_HEAD + '<ssd:System name="x"><ssd:Elements><ssd:Component name="p" source="resources/p.fmu" type="application/x-ssp-package"/>'
         '</ssd:Elements></ssd:System></ssd:SystemStructureDescription>', None, "only FMUs are supported"),
        (SSD_HEAD + '<ssd:System name="x"><ssd:Elements><ssd:Component name="p" source="resources/p.fmu"><ssd:ParameterBindings>'
         '<ssd:ParameterBinding source="../../etc/passwd"/></ssd:ParameterBindings></ssd:Component></ssd:Elements></ssd:System>'
         '</ssd:SystemStructureDescription>', None, "parameter file '../../etc/passwd' is missing"),
    ],
)
def test_broken_or_unsupported_ssp_is_refused(tmp_path, ssd, extra, fragment):
    with pytest.raises(SystemDescriptionError, match=fragment):
        load_ssp(make_ssp(tmp_path, ssd, extra))


def test_an_archive_without_ssd_is_refused(tmp_path):
    path = tmp_path / "empty.ssp"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("readme.txt", "hello")
    with pytest.raises(SystemDescriptionError, match="no SystemStructure.ssd"):
        load_ssp(path)


def test_host_check_steps_every_built_fmu_in_a_bare_native_host(built_fmus, capsys):
    assert main(["host-check", *map(str, built_fmus.values())]) == 0
    out = capsys.readouterr().out
    for name in built_fmus:  # the Python ones, the C ones, FMI 3's binaries/x86_64-linux
        assert f"{name}.fmu: loads and steps in a native host (bare environment)" in out, out


def test_host_check_fails_a_pythonfmu_fmu_without_our_loader_and_says_what_it_needs(misbehaving_fmu, capsys):
    # An FMU straight from pythonfmu, as another project would make it.
    assert main(["host-check", str(misbehaving_fmu)]) == 1
    out = capsys.readouterr().out
    assert "fails in a native host (bare environment): cannot load:" in out and "undefined symbol" in out
    assert f"{misbehaving_fmu.name}: with libpython preloaded: steps" in out  # what the hint says works does
    assert "hint: pythonfmu FMUs made elsewhere call into Python" in out and "LD_PRELOAD=" in out


def test_fmpy_simulates_the_c_controller_alone(built_fmus):
    from fmpy import simulate_fmu

    from controller import ForceController

    result = simulate_fmu(str(built_fmus["ForceControllerC"]), stop_time=0.5, step_size=1e-3, output_interval=1e-3)
    law = ForceController()
    assert result["motor_torque"] == pytest.approx([law(t, 0.0, 0.0, 0.0, 0.0).motor_torque for t in result["time"]], abs=1e-12)


def test_the_native_host_hint_names_this_machines_libpython_or_what_to_look_for(monkeypatch):
    from cosim.fmi import hosting

    monkeypatch.setattr(hosting, "libpython_path", lambda: Path("/opt/python/lib/libpython3.11.so.1.0"))
    assert "`LD_PRELOAD=/opt/python/lib/libpython3.11.so.1.0 PYTHONHOME=" in hosting.native_host_hint()
    monkeypatch.setattr(hosting, "libpython_path", lambda: None)
    assert "`LD_PRELOAD=<path to libpython3.X.so.1.0> PYTHONHOME=" in hosting.native_host_hint()


def test_the_native_host_check_refuses_an_fmu_without_co_simulation(tmp_path):
    from cosim.fmi.hosting import check_native_host

    path = tmp_path / "me.fmu"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("modelDescription.xml", '<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="m" '
                         'guid="{x}"><ModelExchange modelIdentifier="m"/><ModelVariables><ScalarVariable name="x" valueReference="0" '
                         'causality="local"><Real/></ScalarVariable></ModelVariables><ModelStructure/></fmiModelDescription>')
    with pytest.raises(RuntimeError, match=rf"^{re.escape(str(path))}: not a co-simulation FMU$"):
        check_native_host(path)


def test_a_fresh_cache_builds_the_native_host_and_it_steps_an_fmu(built_fmus, tmp_path, monkeypatch):
    from cosim.fmi import hosting

    monkeypatch.setattr(hosting, "native_dir", lambda: tmp_path)
    check = hosting.check_native_host(built_fmus["ForceControllerC"])
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith("host-check-")], "built into the cache"
    assert check.steps and check.preloaded is None, check.outcome
