"""Cost of one plant step with and without an event inside it, in process and through the FMU.

    python benchmarks/bench_plant_step.py
"""

from __future__ import annotations

import shutil
import time

from _common import machine
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.fmi.builtin import resolve_builtin
from plant import HopperPlant, PlantParameters

REPEATS = 20000


def in_process(with_event: bool) -> float:
    plants = []
    for _ in range(REPEATS):
        plant = HopperPlant(PlantParameters(motor_locked=True))
        plant.reset(plant.state._replace(body_height=0.1500005, body_velocity=-1.0))  # 0.5 um above touchdown
        plants.append(plant)
    step = 1e-6 if with_event else 1e-7  # the touchdown is 0.5 us away
    started = time.perf_counter()
    for plant in plants:
        events = plant.step(step, 0.0, 0.0, 0.0)
    elapsed = time.perf_counter() - started
    assert bool(events) == with_event
    return elapsed / REPEATS


def through_fmu() -> tuple[float, float]:
    path = resolve_builtin("builtin:HopperPlant")
    description = read_model_description(str(path))
    directory = extract(str(path))
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=directory,
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName="plant")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    do_step = fmu._functions["fmi2DoStep"]
    t, h = 0.0, 1e-5
    flight = []
    # 0 .. 0.1257 s is flight; the step that holds the touchdown has the event.
    while t + h < 0.1256:
        started = time.perf_counter()
        do_step(fmu.component, t, h, 1)
        flight.append(time.perf_counter() - started)
        t += h
    event = []
    for _ in range(3):
        started = time.perf_counter()
        do_step(fmu.component, t, 0.01, 1)  # holds the touchdown
        event.append(time.perf_counter() - started)
        t += 0.01
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(directory, ignore_errors=True)
    flight.sort()
    return flight[len(flight) // 2], min(event)


def main() -> None:
    print(f"machine: {machine()}")
    plain, event = in_process(False), in_process(True)
    print(f"stepper in process: {1e6 * plain:.2f} us without an event, {1e6 * event:.2f} us with one "
          f"(ratio {event / plain:.2f})")
    flight, crossing = through_fmu()
    print(f"HopperPlant.fmu doStep through FMI: {1e6 * flight:.2f} us in flight (median), "
          f"{1e6 * crossing:.2f} us for a step holding a touchdown (ratio {crossing / flight:.2f})")


if __name__ == "__main__":
    main()
