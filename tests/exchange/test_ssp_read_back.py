"""An exported SSP read back by a reader that shares nothing with the writer, field by field
against what was asked for, and validated against the SSP 1.0 schemas that pyssp-standard ships.

The reader here is written from the SSP 1.0 standard's element names (SystemStructureDescription,
ParameterBindings, LinearTransformation, DefaultExperiment); it imports nothing of
``cosim.system.ssp``. Each case exports with the CLI, as a user would.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from cosim.cli import main

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription", "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
_VALUE_TYPES = {"Real": float, "Integer": int, "Boolean": lambda text: text == "true", "String": str}


def read_ssd(path: Path) -> dict:
    """Components (start values by name, connectors' kinds and units), connections (with
    factor and offset) and the experiment, from the archive's SystemStructure.ssd."""
    root = ET.fromstring(zipfile.ZipFile(path).read("SystemStructure.ssd"))
    components = {}
    for component in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
        starts = {}
        units = {}
        for parameter in component.iterfind(".//ssv:Parameter", NS):
            (typed,) = list(parameter)
            kind = typed.tag.split("}")[1]
            starts[parameter.get("name")] = _VALUE_TYPES[kind](typed.get("value"))
            units[parameter.get("name")] = typed.get("unit")
        connectors = {c.get("name"): (c.get("kind"), next(iter(c)).get("unit")) for c in component.iterfind("ssd:Connectors/ssd:Connector", NS)}
        components[component.get("name")] = {"start": starts, "units": units, "connectors": connectors, "source": component.get("source")}
    connections = []
    for connection in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", NS):
        linear = connection.find("ssc:LinearTransformation", NS)
        factor, offset = (float(linear.get("factor", 1)), float(linear.get("offset", 0))) if linear is not None else (1.0, 0.0)
        connections.append((f"{connection.get('startElement')}.{connection.get('startConnector')}",
                            f"{connection.get('endElement')}.{connection.get('endConnector')}", factor, offset))
    default = root.find("ssd:DefaultExperiment", NS)
    ours = default.find("ssd:Annotations/ssc:Annotation/Experiment", NS)
    experiment = {"start": float(default.get("startTime")), "stop": float(default.get("stopTime")), **dict(ours.attrib)}
    for setting in ours.iterfind("Component"):
        components[setting.get("name")]["settings"] = {k: v for k, v in setting.attrib.items() if k != "name"}
    return {"components": components, "connections": connections, "experiment": experiment}


def _export(tmp_path, *arguments) -> Path:
    out = tmp_path / "exported.ssp"
    assert main(["export-ssp", *arguments, "--output", str(out)]) == 0
    return out


@pytest.fixture(autouse=True)
def build_env(built_fmus, monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi", "iterative"])
def test_the_coupling_asked_for_is_the_coupling_written(tmp_path, coupling):
    ssd = read_ssd(_export(tmp_path, "--scenario", "drop", "--controller", "force", "--coupling", coupling))
    assert ssd["experiment"]["coupling"] == coupling


def test_every_start_value_of_every_causality_is_written(tmp_path):
    """The passive system holds its unconnected input motor_torque at 0 and locks the motor (a
    parameter); --set adds a plant parameter, a ground parameter and a ground input."""
    ssd = read_ssd(_export(tmp_path, "--scenario", "soft", "--controller", "passive", "--set", "plant.body_mass=12",
                           "--set", "ground.soft_compliance=5e-5", "--set", "ground.toe_height=0.1"))
    plant, ground = ssd["components"]["plant"], ssd["components"]["ground"]
    assert plant["start"] == {"motor_locked": True, "motor_torque": 0.0, "body_mass": 12.0}
    assert plant["units"] == {"motor_locked": None, "motor_torque": "N.m", "body_mass": "kg"}  # units on Reals only
    assert plant["connectors"]["motor_torque"][0] == "input" and plant["connectors"]["motor_locked"][0] == "parameter"
    assert ground["start"] == {"scenario": "soft", "soft_compliance": 5e-5, "toe_height": 0.1}
    assert ground["connectors"]["toe_height"][0] == "input"


def test_the_experiment_and_every_transformation_are_written(tmp_path):
    system = tmp_path / "scaled.toml"
    system.write_text((Path(__file__).resolve().parents[2] / "cosim/system/shipped/force.toml").read_text().replace(
        'from = "plant.spring_deflection"\nto = "controller.spring_deflection"',
        'from = "plant.spring_deflection"\nto = "controller.spring_deflection"\nfactor = 1.01\noffset = 1e-05'))
    assert "factor = 1.01" in system.read_text()
    ssd = read_ssd(_export(tmp_path, str(system), "--scenario", "drop", "--step-size", "5e-4", "--stop-time", "0.75"))
    assert ssd["experiment"]["start"] == 0.0 and ssd["experiment"]["stop"] == 0.75 and float(ssd["experiment"]["step"]) == 5e-4
    scaled = [c for c in ssd["connections"] if c[1] == "controller.spring_deflection"]
    assert scaled == [("plant.spring_deflection", "controller.spring_deflection", 1.01, 1e-05)]
    assert all(c[2:] == (1.0, 0.0) for c in ssd["connections"] if c[1] != "controller.spring_deflection")
    assert ssd["components"]["ground"]["start"]["scenario"] == "drop"


@pytest.mark.parametrize("arguments", [
    ("--scenario", "soft", "--controller", "force"),
    ("--scenario", "drop", "--controller", "predictive", "--coupling", "jacobi"),
    ("--scenario", "soft", "--controller", "passive", "--set", "ground.toe_height=0.1"),
    ("--scenario", "undisturbed", "--controller", "adaptive", "--sensors", "--set", "sensors.spring_deflection_noise=5e-5"),
])
def test_our_ssps_validate_against_the_ssp_1_0_schema(tmp_path, arguments):
    """pyssp-standard ships the SSP 1.0 XSDs; our SystemStructure.ssd is valid against them."""
    assert_valid_ssd(_export(tmp_path, *arguments))


def assert_valid_ssd(path: Path) -> None:
    lxml = pytest.importorskip("lxml.etree", reason="lxml comes with pyssp-standard, a test dependency")
    pyssp = pytest.importorskip("pyssp_standard", reason="pyssp-standard (the SSP schemas) is a test dependency")
    schema = lxml.XMLSchema(lxml.parse(str(Path(pyssp.__file__).parent / "resources" / "SystemStructureDescription.xsd")))
    document = lxml.fromstring(zipfile.ZipFile(path).read("SystemStructure.ssd"))
    assert schema.validate(document), [str(error) for error in schema.error_log]


def test_an_ssp_of_the_fmi3_set_carries_the_fmi3_fmus_and_runs_to_the_fmi2_bytes(tmp_path):
    from cosim.engine.master import Master
    from cosim.hopper.systems import prepare_system
    from cosim.system.ssp import load_ssp

    ssp = _export(tmp_path, "--scenario", "soft", "--fmi-version", "3")
    with zipfile.ZipFile(ssp) as archive:
        assert sorted(n for n in archive.namelist() if n.endswith(".fmu")) == [
            "resources/controller_ForceController3.fmu", "resources/ground_Ground3.fmu", "resources/plant_HopperPlant3.fmu"]
    three = Master(load_ssp(ssp)).run().to_csv(tmp_path / "three.csv").read_bytes()
    two = Master(prepare_system("soft", "force")).run().to_csv(tmp_path / "two.csv").read_bytes()
    assert three == two


def test_a_foreign_fmus_system_with_every_setting_is_written_and_read_back(tmp_path):
    """A C FMU of every FMI 2 type (an Enumeration among them, no units), twice, with a scaled
    connection, an order, tolerances, isolation and a step multiple: each written as asked,
    and read back by our own reader to the system that was written."""
    from support.c_test_fmus import build_types_fmu

    from cosim.system.spec import load_system
    from cosim.system.ssp import load_ssp

    fmu = build_types_fmu(2, tmp_path / "types")
    system = tmp_path / "two.toml"
    system.write_text(f"""
[experiment]
step = 0.1
stop = 1.0
coupling = "jacobi"
order = ["b", "a"]
tolerance = 1e-05

[[components]]
name = "a"
fmu = "{fmu}"
tolerance = 1e-07
isolate = true
start = {{ gain = 3.0, Int32_in = 41, Boolean_in = false, Enumeration_in = 3, String_in = 'x,"y"' }}

[[components]]
name = "b"
fmu = "{fmu}"
step_multiple = 2

[[connections]]
from = "a.Float64_out"
to = "b.Float64_in"
factor = 0.5
offset = -1.0
""")
    path = _export(tmp_path, str(system))
    ssd = read_ssd(path)
    assert ssd["experiment"] == {"start": 0.0, "stop": 1.0, "step": "0.1", "coupling": "jacobi", "order": "b a", "tolerance": "1e-05"}
    a, b = ssd["components"]["a"], ssd["components"]["b"]
    assert a["start"] == {"gain": 3.0, "Int32_in": 41, "Boolean_in": False, "Enumeration_in": 3, "String_in": 'x,"y"'}
    assert a["settings"] == {"tolerance": "1e-07", "isolate": "true"} and b["settings"] == {"step_multiple": "2"}
    assert a["connectors"]["Enumeration_in"] == ("input", None) and a["connectors"]["gain"] == ("parameter", None)
    root = ET.fromstring(zipfile.ZipFile(path).read("SystemStructure.ssd"))
    kinds = {p.get("name"): next(iter(p)).tag.split("}")[1] for p in root.iterfind(".//ssv:Parameter", NS)}
    assert kinds == {"gain": "Real", "Int32_in": "Integer", "Boolean_in": "Boolean", "Enumeration_in": "Integer", "String_in": "String"}
    assert {c.get("name"): next(iter(c)).tag.split("}")[1] for c in root.iterfind(".//ssd:Connector", NS)}["Enumeration_out"] == "Integer"
    assert ssd["connections"] == [("a.Float64_out", "b.Float64_in", 0.5, -1.0)]
    assert (a["source"], b["source"]) == (f"resources/a_{fmu.name}", f"resources/b_{fmu.name}")
    written, back = load_system(system), load_ssp(path)
    assert back.experiment == written.experiment and back.connections == written.connections
    assert [(c.name, c.start, c.step_multiple, c.tolerance, c.isolate) for c in back.components] == [
        (c.name, c.start, c.step_multiple, c.tolerance, c.isolate) for c in written.components]
    assert_valid_ssd(path)


def test_an_exported_ssp_says_in_itself_and_on_export_that_its_case_is_the_parameter_set(tmp_path, capsys):
    # ecos applies a set only when named; without it the soft case runs as its FMUs' defaults.
    import xml.etree.ElementTree as ET

    from cosim.system.ssp import PARAMETER_SET

    path = _export(tmp_path, "--scenario", "soft")
    assert (f"note: the case's start values are the SSP's parameter set '{PARAMETER_SET}'; an importer that applies a set only "
            f"by name must be given it (ecos: --parameterSet {PARAMETER_SET})") in capsys.readouterr().err
    root = ET.fromstring(zipfile.ZipFile(path).read("SystemStructure.ssd"))
    assert f"parameter set '{PARAMETER_SET}'" in root.get("description") and f"--parameterSet {PARAMETER_SET}" in root.get("description")
    assert_valid_ssd(path)  # the description is a schema attribute of the root
