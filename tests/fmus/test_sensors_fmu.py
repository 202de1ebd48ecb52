"""The Sensors FMU in the hopper: ideal it changes nothing, each error source shows in the
measurements as it should, its noise follows its samples, and it reads the plant's four
measurements only."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.engine.master import Master
from cosim.hopper.sensors import MEASURED, with_sensors
from cosim.hopper.systems import prepare_system
from cosim.system.spec import load_system

pytestmark = pytest.mark.usefixtures("build_env")


@pytest.fixture
def build_env(built_fmus, monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))


def run(scenario="drop", controller="force", **options):
    master = Master(prepare_system(scenario, controller, **options))
    return master, master.run()


@pytest.mark.parametrize("controller", ["force", "predictive", "force-c"])
@pytest.mark.parametrize("scenario", ["undisturbed", "drop", "soft"])
def test_the_ideal_sensors_leave_every_column_bit_identical(scenario, controller):
    _, without = run(scenario, controller)
    master, result = run(scenario, controller, sensors=True)
    assert master.stepping == "compiled"
    for name in without.columns:
        np.testing.assert_array_equal(result[name], without[name], err_msg=name)
    for name in MEASURED:
        np.testing.assert_array_equal(result[f"sensors.measured_{name}"], result[f"plant.{name}"], err_msg=name)


def test_under_jacobi_the_sensors_are_one_more_step_of_delay():
    _, result = run("drop", "force", sensors=True, coupling="jacobi")
    for name in MEASURED:
        np.testing.assert_array_equal(result[f"sensors.measured_{name}"][1:], result[f"plant.{name}"][:-1], err_msg=name)
    # The predictive law predicts its measurements over one held step; two it cannot.
    from cosim.errors import SystemDescriptionError

    with pytest.raises(SystemDescriptionError, match="two steps late, and it predicts over one held step only"):
        prepare_system("drop", "predictive", sensors=True, coupling="jacobi")
    assert prepare_system("drop", "predictive", coupling="jacobi").component("controller").start["measurement_delay_steps"] == 1


def test_offset_gain_and_quantization_show_in_every_sample():
    _, result = run(sensors=True, assignments=["sensors.spring_deflection_offset=1e-5", "sensors.motor_velocity_gain_error=0.05",
                                               "sensors.encoder_counts=4096"])
    np.testing.assert_allclose(result["sensors.measured_spring_deflection"], result["plant.spring_deflection"] + 1e-5, rtol=0, atol=1e-15)
    np.testing.assert_allclose(result["sensors.measured_motor_velocity"], 1.05 * result["plant.motor_velocity"], rtol=1e-15)
    counts = result["sensors.measured_motor_angle"] / (2 * np.pi / 4096)
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert np.max(np.abs(result["sensors.measured_motor_angle"] - result["plant.motor_angle"])) <= np.pi / 4096 * (1 + 1e-12)
    np.testing.assert_array_equal(result["sensors.sample_count"], np.arange(1, len(result.time) + 1))


def test_a_delay_of_two_samples_shows_the_plant_two_steps_back():
    _, result = run(sensors=True, assignments=["sensors.motor_angle_delay=2"])
    measured, true = result["sensors.measured_motor_angle"], result["plant.motor_angle"]
    np.testing.assert_array_equal(measured[2:], true[:-2])
    assert measured[0] == measured[1] == true[0]


def test_the_noise_follows_the_sensor_samples_not_the_other_components_steps():
    # A sensor sampling every 2 ms: at 1 ms and at 0.5 ms communication steps it samples at the
    # same instants with the same noise, though the plant between them steps differently.
    noise = ["sensors.spring_deflection_noise=5e-5", "sensors.sample_period=2e-3"]
    drawn = {}
    for step in (1e-3, 5e-4):
        _, result = run("undisturbed", sensors=True, step_size=step, stop_time=0.2, assignments=noise)
        count = result["sensors.sample_count"]
        taken = np.flatnonzero(np.diff(count, prepend=0) > 0)  # the rows where a new sample was shown
        drawn[step] = (result.time[taken], (result["sensors.measured_spring_deflection"] - result["plant.spring_deflection"])[taken])
    np.testing.assert_allclose(drawn[1e-3][0], drawn[5e-4][0], atol=1e-12)
    # The same draws; measured minus true loses the last bits of the deflection (1e-2 m x 2e-16).
    np.testing.assert_allclose(drawn[1e-3][1][1:], drawn[5e-4][1][1:], rtol=0, atol=1e-16)  # (sample 0: before any step)
    assert 0.5 < np.std(drawn[1e-3][1]) / 5e-5 < 1.5


def test_a_multi_rate_sensor_samples_at_its_own_rate(tmp_path):
    system = prepare_system("drop", sensors=True, stop_time=0.05)
    from dataclasses import replace

    system = replace(system, components=tuple(replace(c, step_multiple=2) if c.name in ("sensors", "controller") else c
                                              for c in system.components))
    result = Master(system).run()
    count = result["sensors.sample_count"]
    assert count[-1] == 1 + (len(result.time) - 1) // 2


def test_the_fmu_state_carries_the_samples(built_fmus):
    from cosim.fmi import open_fmu_component

    sensor = open_fmu_component("sensors", built_fmus["Sensors"])
    sensor.instantiate()
    sensor.setup_experiment(0.0, 1.0)
    sensor.writer(["spring_deflection_noise", "motor_angle_delay"])([1e-4, 1])
    sensor.enter_initialization()
    sensor.exit_initialization()
    write, read = sensor.writer(list(MEASURED)), sensor.reader([f"measured_{m}" for m in MEASURED] + ["sample_count"])
    for k in range(5):
        write([1e-3 * k, 0.1, 0.01 * k, 1.0])
        sensor.do_step(1e-3 * k, 1e-3)
    saved = sensor.save_state()
    after = []
    for _ in range(2):
        for k in range(5, 9):
            write([1e-3 * k, 0.1, 0.01 * k, 1.0])
            sensor.do_step(1e-3 * k, 1e-3)
        after.append(read())
        sensor.restore_state(saved)
    assert after[0] == after[1] and after[0][-1] == 10
    sensor.discard_state(saved)
    sensor.terminate()
    sensor.free()


def test_the_sensors_read_only_the_plants_measurements():
    system = prepare_system("drop", "predictive", sensors=True)
    into_sensors = sorted(c.source for c in system.connections if c.target_instance == "sensors")
    assert into_sensors == sorted(f"plant.{m}" for m in MEASURED)
    into_controller = sorted(c.source for c in system.connections if c.target_instance == "controller")
    assert into_controller == sorted(f"sensors.measured_{m}" for m in MEASURED)


def test_with_sensors_refuses_a_system_without_measurements_to_route():
    from cosim.errors import SystemDescriptionError
    from cosim.system.spec import SHIPPED_SYSTEMS

    with pytest.raises(SystemDescriptionError, match="nothing to measure"):
        with_sensors(load_system(SHIPPED_SYSTEMS["passive"]))


def test_sensors_travel_in_an_ssp_and_a_one_fmu_export(tmp_path, capsys):
    from cosim.cli import main
    from cosim.result import load_result

    noisy = ["--set", "sensors.spring_deflection_noise=5e-5", "--set", "sensors.encoder_counts=4096"]
    assert main(["run", "drop", "--sensors", *noisy, "--output", str(tmp_path / "run.csv")]) == 0
    assert main(["export-ssp", "--scenario", "drop", "--sensors", *noisy, "--output", str(tmp_path / "drop.ssp")]) == 0
    assert main(["run", "--system", str(tmp_path / "drop.ssp"), "--output", str(tmp_path / "ssp.csv")]) == 0
    assert (tmp_path / "run.csv").read_bytes() == (tmp_path / "ssp.csv").read_bytes()
    assert main(["export-fmu", "--scenario", "drop", "--sensors", *noisy, "--output", str(tmp_path / "Hopper.fmu")]) == 0
    assert "plant, sensors, ground, controller inside" in capsys.readouterr().out
    import fmpy

    result = fmpy.simulate_fmu(str(tmp_path / "Hopper.fmu"), output_interval=1e-3)
    ours = load_result(tmp_path / "run.csv")
    assert len(result) > 1000 and np.isfinite(ours["sensors.measured_spring_deflection"]).all()
