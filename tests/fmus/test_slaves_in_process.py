"""The pythonfmu adapters exercised in process (no build): same numbers as the physics core.

This layer checks the glue (variables, initialization, stepping, state, errors) fast; the
built FMUs are exercised through fmpy in ``test_built_fmus.py``.
"""

import math

import pytest
from support.adapter_slaves import initialized

from controller import ForceController as Law
from controller import ForceControllerParameters
from fmus.adapters import force_controller_fmu, ground_fmu, hopper_fmi2, hopper_fmi3, hopper_plant_fmu
from ground import GroundModel, scenario
from plant import HopperPlant as Plant
from plant import PlantParameters

# The FMI 2 classes the build writes into the FMUs, made here from the same adapters.
ForceController = hopper_fmi2.fmu_class(force_controller_fmu.ForceController)
Ground = hopper_fmi2.fmu_class(ground_fmu.Ground)
HopperPlant = hopper_fmi2.fmu_class(hopper_plant_fmu.HopperPlant)


def outputs(slave, names):
    by_name = {v.name: v for v in slave.vars.values()}
    return {name: by_name[name].getter() for name in names}


def test_plant_slave_matches_the_stepper():
    slave = initialized(HopperPlant, motor_locked=False)
    plant = Plant(PlantParameters())
    events = []
    for n in range(300):
        torque = 0.5 * math.sin(n / 10)
        slave.motor_torque = torque
        assert slave.do_step(n * 1e-3, 1e-3)
        events += plant.step(1e-3, torque, 0.0, 0.0)
    expected = plant.outputs()
    got = outputs(slave, ["body_height", "motor_angle", "spring_force", "motor_work", "in_contact", "stance_peak_force"])
    for name, value in got.items():
        assert value == getattr(expected, name), name
    counts = outputs(slave, ["touchdown_count", "liftoff_count", "last_touchdown_time"])
    assert counts["touchdown_count"] == 1 and counts["liftoff_count"] == 1
    assert counts["last_touchdown_time"] == next(e.time for e in events if e.kind == "touchdown")



def test_plant_slave_batch_reads_equal_the_getters_and_follow_each_step():
    from pythonfmu import Boolean, Integer, Real

    slave = initialized(HopperPlant, motor_locked=False)
    read = {Real: slave.get_real, Integer: slave.get_integer, Boolean: slave.get_boolean}
    by_type = {}
    for vr, variable in slave.vars.items():
        if variable.causality.name == "output":
            by_type.setdefault(type(variable), []).append(vr)
    for n in range(200):  # through a touchdown: events and contact change
        slave.motor_torque = 0.1
        assert slave.do_step(n * 1e-3, 1e-3)
        for kind, vrs in by_type.items():
            assert read[kind](vrs) == [kind_value(kind, slave.vars[vr].getter()) for vr in vrs]
    assert slave.get_integer([vr for vr in by_type[Integer] if slave.vars[vr].name == "touchdown_count"]) == [1]


def kind_value(kind, value):
    return {"Real": float, "Integer": int, "Boolean": bool}[kind.__name__](value)


def test_ground_slave_plays_the_schedule_from_its_inputs():
    slave = initialized(Ground, scenario="drop", drop_depth=0.08)
    model = GroundModel(scenario("drop", drop_depth=0.08))
    for n, (contact, toe) in enumerate([(False, 0.1), (True, 0.0), (False, 0.01), (True, -0.08), (False, -0.07), (False, 0.01)]):
        slave.in_contact, slave.toe_height = contact, toe
        slave.do_step(n * 0.1, 0.1)
        expected = model.update((n + 1) * 0.1, contact, toe)
        got = outputs(slave, ["ground_height", "ground_compliance"])
        assert (got["ground_height"], got["ground_compliance"]) == (expected.height, expected.compliance)
    assert outputs(slave, ["liftoff_count"])["liftoff_count"] == 2


def test_controller_slave_is_the_law_at_the_current_time_and_inputs():
    slave = initialized(ForceController, force_kp=80.0)
    law = Law(ForceControllerParameters(force_kp=80.0))
    slave.do_step(0.0, 0.15)  # time is now 0.15 s, inside the first nominal stance
    slave.spring_deflection, slave.spring_deflection_rate = 0.03, 0.3  # the torque is not saturated
    expected = law(0.15, 0.03, 0.3, 0.0, 0.0)
    got = outputs(slave, ["motor_torque", "desired_force", "mode"])
    assert (got["motor_torque"], got["desired_force"], got["mode"]) == tuple(expected)
    # Direct feedthrough: a new input changes the output at once, without a step, whichever
    # way it is set (an attribute here, fmi2SetReal through the table below).
    slave.spring_deflection = 0.0305
    changed = law(0.15, 0.0305, 0.3, 0.0, 0.0)
    assert changed.motor_torque != expected.motor_torque
    assert outputs(slave, ["motor_torque"])["motor_torque"] == changed.motor_torque
    by_name = {v.name: vr for vr, v in slave.vars.items()}
    slave.set_real([by_name["spring_deflection"]], [0.03])
    assert slave.get_real([by_name["motor_torque"], by_name["desired_force"]]) == list(expected[:2])
    assert slave.get_integer([by_name["mode"]]) == [expected.mode]
    with pytest.raises(KeyError):
        slave.get_integer([by_name["motor_torque"]])  # a Real read as an Integer: an error
    # Parameters and inputs read through the same tables, mixed with outputs.
    assert slave.get_real([by_name["force_kp"], by_name["motor_torque"], by_name["spring_deflection"]]) == \
        [80.0, expected.motor_torque, 0.03]


def test_plant_state_round_trip_through_json():
    import json

    slave = initialized(HopperPlant)
    for n in range(130):
        slave.motor_torque = 1.0
        slave.do_step(n * 1e-3, 1e-3)
    saved = json.loads(json.dumps(slave._get_fmu_state()))
    slave.do_step(0.13, 0.01)
    first = outputs(slave, ["body_height", "motor_velocity", "touchdown_count"])
    slave._set_fmu_state(saved)
    slave.do_step(0.13, 0.01)
    assert outputs(slave, ["body_height", "motor_velocity", "touchdown_count"]) == first


def test_invalid_inputs_discard_the_step_and_log_what_and_when():
    slave = initialized(HopperPlant)
    before = slave._get_fmu_state()
    slave.motor_torque = math.nan
    assert slave.do_step(0.0, 1e-3) is False
    message = slave.log_queue[-1].msg
    assert "test at t = 0.0 s" in message and "motor_torque = nan" in message
    assert slave._get_fmu_state()["plant_state"] == before["plant_state"]
    slave.motor_torque, slave.ground_compliance = 0.0, -1.0
    assert slave.do_step(0.0, 1e-3) is False
    assert "ground_compliance = -1.0" in slave.log_queue[-1].msg


def test_plant_refuses_a_step_from_the_wrong_time():
    slave = initialized(HopperPlant)
    assert slave.do_step(0.5, 1e-3) is False
    assert "plant is at t = 0.0" in slave.log_queue[-1].msg


@pytest.mark.parametrize(
    "slave_class, values, fragment",
    [
        (HopperPlant, {"body_mass": -1.0}, "body_mass must be > 0, got -1.0"),
        (Ground, {"scenario": "dorp"}, "scenario = 'dorp'"),
        (ForceController, {"force_kd": math.nan}, "force_kd must be a finite number"),
    ],
)
def test_invalid_parameters_fail_initialization_with_a_logged_reason(slave_class, values, fragment):
    slave = slave_class(instance_name="bad")
    for name, value in values.items():
        setattr(slave, name, value)
    with pytest.raises(ValueError):
        slave.exit_initialization_mode()
    assert fragment in slave.log_queue[-1].msg


def test_controller_never_outputs_a_number_from_non_finite_inputs():
    slave = initialized(ForceController)
    slave.motor_velocity = math.inf
    assert math.isnan(outputs(slave, ["motor_torque"])["motor_torque"])
    assert slave.do_step(0.0, 1e-3) is False
    assert "motor_velocity = inf" in slave.log_queue[-1].msg


def test_the_ground_scenario_as_a_number_for_tools_that_set_numbers_only():
    from fmus.adapters.ground_fmu import SCENARIO_NAMES, scenario_name

    assert scenario_name({"scenario": "soft", "scenario_number": -1}) == "soft"  # -1: the String decides
    assert [scenario_name({"scenario": "undisturbed", "scenario_number": n}) for n in range(4)] == list(SCENARIO_NAMES)
    assert scenario_name({"scenario": "drop", "scenario_number": 1}) == "drop"  # both, agreeing
    with pytest.raises(ValueError, match=r"scenario = 'drop' and scenario_number = 2 \(soft\) disagree"):
        scenario_name({"scenario": "drop", "scenario_number": 2})
    with pytest.raises(ValueError, match=r"scenario_number = 4 is not -1 or one of 0 \(undisturbed\)"):
        scenario_name({"scenario": "undisturbed", "scenario_number": 4})


@pytest.mark.parametrize("adapter", [hopper_plant_fmu.HopperPlant, force_controller_fmu.ForceController, ground_fmu.Ground])
def test_the_fmi3_class_of_an_adapter_has_the_fmi2_value_references_and_reads_the_same(adapter):
    # Both versions' classes come from one adapter: the same variables at the same value
    # references (FMI 3 adds its independent variable after them), the same numbers.
    fmi2 = initialized(hopper_fmi2.fmu_class(adapter))
    fmi3 = initialized(hopper_fmi3.fmu_class(adapter, f"{adapter.__name__}3"))
    names2 = [v.name for v in fmi2.vars.values()]
    names3 = [v.name for v in fmi3.vars.values()]
    assert names3 == [*names2, "time"]
    groups = {"Real": (fmi2.get_real, fmi3.get_float64), "Integer": (fmi2.get_integer, fmi3.get_int32),
              "Boolean": (fmi2.get_boolean, fmi3.get_boolean)}
    for n in range(150):
        for slave in (fmi2, fmi3):
            assert slave.do_step(n * 1e-3, 1e-3)
        for group, (read2, read3) in groups.items():
            vrs = [vr for vr, g in fmi2.variable_groups.items() if g == group]
            assert read2(vrs) == read3(vrs), group
    assert fmi3.get_float64([len(names2)]) == [pytest.approx(0.15, abs=1e-12)]
    # Parameters are fixed; a Real set through either version's call reads back through both.
    assert {v.variability.name for v in fmi3.vars.values() if v.causality.name == "parameter"} == {"fixed"}
    real = next(vr for vr, g in fmi2.variable_groups.items() if g == "Real" and fmi2.vars[vr].causality.name in ("input", "parameter"))
    fmi3.set_float64([real], [0.125])
    fmi2.set_real([real], [0.125])
    assert fmi3.get_float64([real]) == fmi2.get_real([real]) == [0.125]
