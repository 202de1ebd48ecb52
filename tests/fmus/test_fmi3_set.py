"""The Python FMUs as FMI 3.0 (pythonfmu3): built from the same adapters, validated, run alone
by fmpy, and the same bytes as the FMI 2 set in the reproduction's runs, in both couplings and
multi-rate, through the compiled pass; and the two mixed systems."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from support.native import PYTHON_FMI3_FMUS, PYTHON_FMUS

from cosim.engine.master import Master
from cosim.hopper.systems import prepare_system


def _build(built_fmus):
    return next(iter(built_fmus.values())).parent


def _run(built_fmus, tmp_path, label, *args, multi_rate=False, **options):
    """The run's CSV bytes, its stepping pass and its components' FMUs."""
    system = prepare_system(*args, **options)
    if multi_rate:  # the controller stepped every other base step
        system = replace(system, components=tuple(replace(c, step_multiple=2 if c.name == "controller" else 1)
                                                  for c in system.components))
    master = Master(system, build_dir=_build(built_fmus))
    result = master.run()
    path = result.to_csv(tmp_path / f"{label}.csv")
    return path.read_bytes(), master.stepping, {c.name: c.fmu for c in system.components}


@pytest.mark.parametrize("name", PYTHON_FMI3_FMUS)
def test_each_fmi3_fmu_validates_and_fmpy_simulates_it_alone_as_the_fmi2_one(built_fmus, name):
    from fmpy import read_model_description, simulate_fmu
    from fmpy.validation import validate_fmu

    fmu3, fmu2 = built_fmus[name], built_fmus[name.removesuffix("3")]
    assert validate_fmu(str(fmu3)) == []
    description = read_model_description(str(fmu3))
    assert description.fmiVersion == "3.0" and description.coSimulation.modelIdentifier == name
    assert description.coSimulation.canGetAndSetFMUstate and description.coSimulation.canSerializeFMUstate
    assert description.coSimulation.canHandleVariableCommunicationStepSize
    ours = simulate_fmu(str(fmu3), output_interval=1e-3)
    theirs = simulate_fmu(str(fmu2), output_interval=1e-3)
    assert ours.dtype.names == theirs.dtype.names and len(ours) == len(theirs) > 1000
    for column in ours.dtype.names:
        assert np.array_equal(ours[column], theirs[column]), column


def test_the_fmi3_descriptions_have_the_fmi2_variables_with_fmi3_types(built_fmus):
    from fmpy import read_model_description

    fmi3_types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    for name in PYTHON_FMUS:
        two = read_model_description(str(built_fmus[name])).modelVariables
        three = read_model_description(str(built_fmus[f"{name}3"])).modelVariables
        assert [v.name for v in three] == [v.name for v in two] + ["time"], name
        assert three[-1].causality == "independent" and three[-1].unit == "s"
        for a, b in zip(two, three):
            assert (b.valueReference, fmi3_types[a.type], b.causality, b.variability, b.description, b.unit, b.start) \
                == (a.valueReference, b.type, a.causality, a.variability, a.description, a.unit, a.start), (name, a.name)
            if b.unit in ("rad", "rad/s"):  # degrees and revolutions per minute on screen
                assert b.displayUnit == {"rad": "deg", "rad/s": "rpm"}[b.unit], b.name


@pytest.mark.parametrize("scenario", ["undisturbed", "drop", "soft"])
@pytest.mark.parametrize("controller", ["passive", "force"])
def test_the_reproduction_runs_through_the_fmi3_set_are_the_fmi2_bytes(built_fmus, tmp_path, scenario, controller):
    two, stepping2, fmus2 = _run(built_fmus, tmp_path, "two", scenario, controller, step_size=1e-3)
    three, stepping3, fmus3 = _run(built_fmus, tmp_path, "three", scenario, controller, step_size=1e-3, fmi_version="3")
    assert fmus3["plant"] == "builtin:HopperPlant3" and fmus3["ground"] == "builtin:Ground3"
    assert fmus2["plant"] == "builtin:HopperPlant"
    assert stepping2 == stepping3 == "compiled"  # no fallback to the Python pass for pythonfmu3's FMUs
    assert three == two


@pytest.mark.parametrize("controller", ["predictive", "adaptive"])
def test_the_sampled_laws_through_the_fmi3_set_are_the_fmi2_bytes(built_fmus, tmp_path, controller):
    options = {"step_size": 1e-3, "sensors": controller == "adaptive",
               "assignments": ["sensors.spring_deflection_noise=5e-5"] if controller == "adaptive" else []}
    two, _, _ = _run(built_fmus, tmp_path, "two", "drop", controller, **options)
    three, stepping, fmus = _run(built_fmus, tmp_path, "three", "drop", controller, fmi_version="3", **options)
    assert stepping == "compiled" and three == two
    assert set(fmus.values()) >= {"builtin:PredictiveController3" if controller == "predictive" else "builtin:AdaptiveController3"}


@pytest.mark.parametrize("coupling", ["jacobi", "gauss-seidel"])
def test_jacobi_and_multi_rate_through_the_fmi3_set_are_the_fmi2_bytes(built_fmus, tmp_path, coupling):
    for multi_rate in (False, True):
        args = ("soft", "force")
        two, _, _ = _run(built_fmus, tmp_path, "two", *args, step_size=5e-4, coupling=coupling, multi_rate=multi_rate)
        three, stepping, _ = _run(built_fmus, tmp_path, "three", *args, step_size=5e-4, coupling=coupling,
                                  multi_rate=multi_rate, fmi_version="3")
        assert stepping == "compiled" and three == two, (coupling, multi_rate)


@pytest.mark.parametrize("plant, controller", [("builtin:HopperPlant", "builtin:ForceController3"),
                                               ("builtin:HopperPlant3", "builtin:ForceController")])
def test_mixed_systems_of_fmi2_and_fmi3_fmus_run_and_give_the_same_bytes(built_fmus, tmp_path, plant, controller):
    # One process loads both versions of our Python modules side by side (each FMU's script has
    # a name of its own), an FMI 2 plant with an FMI 3 controller and the reverse.
    two, _, _ = _run(built_fmus, tmp_path, "two", "drop", "force", step_size=1e-3)
    mixed, stepping, fmus = _run(built_fmus, tmp_path, "mixed", "drop", "force", step_size=1e-3,
                                 fmu_overrides=[f"plant={plant}", f"controller={controller}"])
    assert (fmus["plant"], fmus["controller"]) == (plant, controller)
    assert stepping == "compiled" and mixed == two


def test_an_fmu_swap_wins_over_the_fmi_version(built_fmus, tmp_path):
    _, _, fmus = _run(built_fmus, tmp_path, "swap", "drop", "force", step_size=1e-3, fmi_version="3",
                      fmu_overrides=["controller=builtin:ForceControllerC"])
    assert fmus == {"plant": "builtin:HopperPlant3", "ground": "builtin:Ground3", "controller": "builtin:ForceControllerC"}


def test_the_fmi3_plant_saves_and_restores_its_state_across_a_touchdown(built_fmus, tmp_path):
    # Save before the touchdown, step through it, restore, step again: every output and
    # counter as the first time, also after a serialize and deserialize of the state.
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    path = built_fmus["HopperPlant3"]
    description = read_model_description(str(path))
    refs = {v.name: v.valueReference for v in description.modelVariables}
    outputs = [v for v in description.modelVariables if v.causality == "output"]
    floats = [v.valueReference for v in outputs if v.type == "Float64"]
    ints = [v.valueReference for v in outputs if v.type == "Int32"]
    fmu = FMU3Slave(guid=description.instantiationToken, unzipDirectory=extract(str(path), unzipdir=str(tmp_path / "unzipped")),
                    modelIdentifier="HopperPlant3", instanceName="plant")
    try:
        fmu.instantiate()
        fmu.setBoolean([refs["motor_locked"]], [True])
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        t = 0.0
        for _ in range(100):  # the touchdown comes at 0.126 s
            fmu.doStep(t, 1e-3)
            t += 1e-3
        state = fmu.getFMUState()
        serialized = fmu.serializeFMUState(state)

        def through(count):
            now = t
            for _ in range(count):
                fmu.doStep(now, 1e-3)
                now += 1e-3
            return fmu.getFloat64(floats), fmu.getInt32(ints)

        first = through(60)
        assert first[1][[v.name for v in outputs if v.type == "Int32"].index("touchdown_count")] == 1
        fmu.setFMUState(state)
        assert through(60) == first
        fmu.setFMUState(fmu.deserializeFMUState(serialized))
        assert through(60) == first
        fmu.freeFMUState(state)
        fmu.terminate()
    finally:
        fmu.freeInstance()
