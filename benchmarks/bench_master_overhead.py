"""The master's overhead against the bare fmpy calls it makes.

Same FMUs, same steps, same calls (set the connected inputs, doStep, get every output, in the
Gauss-Seidel order plant, ground, controller) written out by hand with fmpy's FMU2Slave, versus
``Master.run`` on the force-controlled soft scenario at 1 kHz, with the master's compiled pass
(the default) and with its Python pass. Target: at most 25 % overhead.

    python benchmarks/bench_master_overhead.py
"""

from __future__ import annotations

import shutil

from _common import best_of, machine
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.engine.master import Master
from cosim.fmi.builtin import resolve_builtin
from cosim.hopper.systems import prepare_system

STEP, STOP = 1e-3, 1.0989935259408077


def bare_fmpy_loop(paths: dict) -> list:
    units = {}
    for name, path in paths.items():
        description = read_model_description(str(path))
        directory = extract(str(path))
        fmu = FMU2Slave(guid=description.guid, unzipDirectory=directory,
                        modelIdentifier=description.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate()
        variables = {v.name: v for v in description.modelVariables}
        outputs = [v for v in description.modelVariables if v.causality == "output"]
        units[name] = (fmu, variables, {t: [v.valueReference for v in outputs if v.type == t] for t in ("Real", "Integer", "Boolean")},
                       directory)
    plant, ground, controller = units["plant"], units["ground"], units["controller"]
    plant[0].setBoolean([plant[1]["motor_locked"].valueReference], [False])
    ground[0].setString([ground[1]["scenario"].valueReference], ["soft"])
    for fmu, *_ in units.values():
        fmu.setupExperiment(startTime=0.0, stopTime=STOP)
        fmu.enterInitializationMode()
    for fmu, *_ in units.values():
        fmu.exitInitializationMode()

    def vr(unit, name):
        return unit[1][name].valueReference

    p_in = [vr(plant, n) for n in ("motor_torque", "ground_height", "ground_compliance")]
    p_out = {n: vr(plant, n) for n in ("in_contact", "toe_height", "spring_deflection", "spring_deflection_rate",
                                       "motor_angle", "motor_velocity")}
    g_real, g_bool = [vr(ground, "toe_height")], [vr(ground, "in_contact")]
    c_in = [vr(controller, n) for n in ("spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity")]
    rows = []
    torque, height, compliance = 0.0, 0.0, 0.0
    steps = 1099
    for n in range(steps):
        t = n * STEP
        h = (STOP - t) if n == steps - 1 else STEP
        fmu = plant[0]
        fmu.setReal(p_in, [torque, height, compliance])
        fmu.doStep(t, h)
        reals = dict(zip(plant[2]["Real"], fmu.getReal(plant[2]["Real"])))
        ints = fmu.getInteger(plant[2]["Integer"])
        bools = dict(zip(plant[2]["Boolean"], fmu.getBoolean(plant[2]["Boolean"])))
        fmu = ground[0]
        fmu.setReal(g_real, [reals[p_out["toe_height"]]])
        fmu.setBoolean(g_bool, [bools[p_out["in_contact"]]])
        fmu.doStep(t, h)
        g = fmu.getReal(ground[2]["Real"])
        gi = fmu.getInteger(ground[2]["Integer"])
        height, compliance = g[0], g[1]
        fmu = controller[0]
        fmu.setReal(c_in, [reals[p_out[k]] for k in ("spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity")])
        fmu.doStep(t, h)
        c = fmu.getReal(controller[2]["Real"])
        ci = fmu.getInteger(controller[2]["Integer"])
        torque = c[0]
        rows.append([t + h, *reals.values(), *ints, *bools.values(), *g, *gi, *c, *ci])
    for fmu, _, _, directory in units.values():
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(directory, ignore_errors=True)
    return rows


def main() -> None:
    paths = {"plant": resolve_builtin("builtin:HopperPlant"), "ground": resolve_builtin("builtin:Ground"),
             "controller": resolve_builtin("builtin:ForceController")}
    system = prepare_system("soft", "force", step_size=STEP, stop_time=STOP)
    bare = best_of(lambda: bare_fmpy_loop(paths))
    compiled = best_of(lambda: Master(system).run())
    python = best_of(lambda: Master(system, compiled=False).run())
    print(f"machine: {machine()}")
    print("force-controlled soft run, 1099 steps of 1 ms, plant + ground + controller (Gauss-Seidel)")
    print(f"bare fmpy loop:               {1e3 * bare:6.1f} ms ({1e6 * bare / 1099:5.1f} us/step)")
    for label, elapsed in (("Master.run, compiled pass:", compiled), ("Master.run, Python pass:", python)):
        print(f"{label:<29} {1e3 * elapsed:6.1f} ms ({1e6 * elapsed / 1099:5.1f} us/step), "
              f"{100 * (elapsed / bare - 1):+.1f} % over the bare fmpy calls (target <= +25 %)")


if __name__ == "__main__":
    main()
