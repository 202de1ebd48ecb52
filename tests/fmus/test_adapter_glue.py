"""The adapters' glue in process: what each FMU class records, refuses, logs and restores.

The physics is the core's (tested in ``tests/unit``); these are the parts only the FMU classes
have: event counters and the last apex, the spring's bottoming as a warning, a step the core
refused leaving the state as it was, the refusals before initialization, the nominal model's
parameter table, the random terrain's parameters, the FMI 3 classes' independent variable.
"""

from __future__ import annotations

import math

import pytest
from support.adapter_slaves import initialized

from controller import ForceControllerParameters
from controller.model import NominalModelParameters
from fmus.adapters import (
    adaptive_controller_fmu,
    force_controller_fmu,
    ground_fmu,
    hopper_fmi2,
    hopper_fmi3,
    hopper_fmu_support,
    hopper_plant_fmu,
    predictive_controller_fmu,
)
from ground import random_terrain
from plant import HopperPlant as Plant
from plant import PlantParameters

HopperPlant = hopper_fmi2.fmu_class(hopper_plant_fmu.HopperPlant)
ForceController = hopper_fmi2.fmu_class(force_controller_fmu.ForceController)
Ground = hopper_fmi2.fmu_class(ground_fmu.Ground)


def output(slave, name):
    return next(v for v in slave.vars.values() if v.name == name).getter()


def value_reference(slave, name) -> int:
    return next(vr for vr, v in slave.vars.items() if v.name == name)


def test_the_plant_counts_every_event_and_keeps_the_last_apex_of_a_passive_hop():
    slave, plant, events = initialized(HopperPlant, motor_locked=True), Plant(PlantParameters(motor_locked=True)), []
    assert output(slave, "last_apex_height") == PlantParameters().initial_body_height  # the start is an apex
    for n in range(700):  # a whole hop, the next apex at 0.37 s, and on into the next stance
        assert slave.do_step(n * 1e-3, 1e-3)
        events += plant.step(1e-3, 0.0, 0.0, 0.0)
    apexes = [e for e in events if e.kind == "apex"]
    assert len(apexes) == 1 and output(slave, "apex_count") == 1
    assert (output(slave, "last_apex_time"), output(slave, "last_apex_height")) == (apexes[0].time, apexes[0].body_height)
    for kind in ("touchdown", "liftoff"):
        assert output(slave, f"{kind}_count") == sum(e.kind == kind for e in events) == 2  # and the second touchdown
        assert output(slave, f"last_{kind}_time") == [e.time for e in events if e.kind == kind][-1]


def test_a_bottomed_spring_is_a_logged_warning_not_a_counted_event():
    # Dropped from 3 m onto a spring of 5 cm rest length: it bottoms out in the stance.
    slave = initialized(HopperPlant, motor_locked=True, initial_body_height=3.0)
    for n in range(1000):
        assert slave.do_step(n * 1e-3, 1e-3)
    warnings = [m.msg for m in slave.log_queue if "leg spring bottomed out" in m.msg]
    assert warnings and f"compression reached {PlantParameters().spring_rest_length!r} m" in warnings[0]
    assert output(slave, "touchdown_count") == 1


@pytest.mark.parametrize("failure", ["raises", "non-finite"])
def test_a_step_the_plant_core_fails_leaves_the_state_as_it_was(failure):
    slave = initialized(HopperPlant)
    for n in range(10):
        assert slave.do_step(n * 1e-3, 1e-3)
    model = slave._model
    before = slave._get_fmu_state()
    real_step = model.step

    def failing_step(*arguments):
        real_step(*arguments)  # the state moves on, then the step fails
        if failure == "raises":
            raise RuntimeError("no event found")
        model.state = model.state._replace(body_height=math.nan)
        return []

    model.step = failing_step
    assert slave.do_step(0.01, 1e-3) is False
    said = "step refused: no event found" if failure == "raises" else "non-finite state after the step"
    assert said in slave.log_queue[-1].msg
    model.step = real_step
    assert slave._get_fmu_state() == before
    assert slave.do_step(0.01, 1e-3)  # and it steps on from where it was


def test_a_step_before_initialization_is_refused_with_its_time():
    slave = HopperPlant(instance_name="early")
    slave.setup_experiment(0.0)
    assert slave.do_step(0.0, 1e-3) is False
    assert slave.log_queue[-1].msg.endswith("early at t = 0.0 s: doStep before the end of initialization"), slave.log_queue[-1].msg


def test_every_bad_input_is_named_in_one_refusal():
    slave = initialized(ForceController)
    slave.spring_deflection, slave.motor_velocity = math.nan, math.inf
    assert slave.do_step(0.0, 1e-3) is False
    assert slave.log_queue[-1].msg.endswith("invalid input, step refused: spring_deflection = nan, motor_velocity = inf")


def test_the_nominal_model_parameters_are_the_models_fields_with_units():
    table = hopper_fmu_support.nominal_model_parameters(NominalModelParameters(), body_mass="Body mass m [kg]")
    defaults = NominalModelParameters()
    names = ["body_mass", "gravity", "spring_stiffness", "spring_rest_length", "actuator_rest_length", "initial_body_height",
             "initial_motor_angle", "output_radius", "gear_ratio", "reflected_inertia", "motor_torque_limit"]
    assert [v.name for v in table] == names
    assert {(v.type, v.causality) for v in table} == {("Real", "parameter")}
    assert [v.start for v in table] == [getattr(defaults, name) for name in names]
    assert table[0].description == "Body mass m [kg]"  # replaced
    assert table[1].description == "Nominal gravitational acceleration g [m/s2]"  # as written in the table
    assert [hopper_fmu_support.unit_of(v.description) for v in table] == [
        "kg", "m/s2", "N/m", "m", "m", "m", "rad", "m", "1", "kg.m2", "N.m"]


def test_the_random_grounds_parameters_make_its_schedule():
    values = {"scenario": "random", "scenario_number": -1, "terrain_seed": 11.0, "terrain_hops": 4.0,
              "terrain_height_min": -0.03, "terrain_height_max": 0.02,
              "terrain_compliance_min": 1e-5, "terrain_compliance_max": 4e-4}
    assert ground_fmu.schedule_from(values) == random_terrain(11, 4, (-0.03, 0.02), (1e-5, 4e-4))
    assert ground_fmu.schedule_from({**values, "terrain_seed": 12.0}) != random_terrain(11, 4, (-0.03, 0.02), (1e-5, 4e-4))


def test_integers_set_through_the_fmi2_table_reach_the_ground():
    slave = Ground(instance_name="g")
    slave.set_integer([value_reference(slave, "scenario_number")], [2])
    assert slave.get_integer([value_reference(slave, "scenario_number")]) == [2]
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    assert output(slave, "ground_compliance") == 0.0
    values = slave.get_integer([value_reference(slave, "liftoff_count")])
    assert values == [0] and type(values[0]) is int


def test_a_restored_force_controller_has_its_gains_and_time_back():
    slave = initialized(ForceController, force_kp=80.0)
    slave.do_step(0.0, 0.15)
    saved = slave._get_fmu_state()
    slave.force_kp = 10.0
    slave.do_step(0.15, 0.05)
    slave._set_fmu_state(saved)
    assert slave.force_kp == 80.0 and slave._law.parameters == ForceControllerParameters(force_kp=80.0)
    assert slave._time == 0.15


@pytest.mark.parametrize("adapter", [predictive_controller_fmu.PredictiveController, adaptive_controller_fmu.AdaptiveController,
                                     hopper_plant_fmu.HopperPlant])
def test_an_fmi3_class_reads_its_time_and_keeps_the_adapters_module_and_texts(adapter):
    cls = hopper_fmi3.fmu_class(adapter, f"{adapter.__name__}3")
    assert (cls.__module__, cls.__name__) == (adapter.__module__, f"{adapter.__name__}3")  # where the build finds it
    slave = initialized(cls)
    assert (slave.author, slave.description) == (adapter.author, adapter.description)
    clock = next(v for v in slave.vars.values() if v.name == "time")
    for n in range(3):
        assert slave.do_step(n * 1e-3, 1e-3)
    assert clock.getter() == pytest.approx(3e-3, abs=1e-15)


def test_outputs_read_in_initialization_mode_and_after_steps_are_values_of_their_type():
    from pythonfmu import Boolean, Integer, Real

    slave = HopperPlant(instance_name="t")
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()  # FMI allows reading outputs here, before the first step
    read = {Real: (slave.get_real, float), Integer: (slave.get_integer, int), Boolean: (slave.get_boolean, bool)}
    outputs = {}
    for vr, variable in slave.vars.items():
        if variable.causality.name == "output":
            outputs.setdefault(type(variable), []).append(vr)

    def check() -> None:
        for kind, vrs in outputs.items():
            getter, python_type = read[kind]
            for values in (getter(vrs), [getter([vr])[0] for vr in vrs]):  # in one call, and one by one
                assert [type(v) for v in values] == [python_type] * len(vrs), kind

    check()
    assert output(slave, "last_apex_height") == PlantParameters().initial_body_height
    slave.exit_initialization_mode()
    for n in range(200):
        assert slave.do_step(n * 1e-3, 1e-3)
    check()
