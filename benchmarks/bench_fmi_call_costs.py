"""What each FMI call of our Python FMUs costs a host, in this tree and in another commit's.

Each FMU (plant, ground, thesis-law controller; FMI 2) is built by each tree, then driven
alone through the calls a master makes at each step of the soft run, in its order (sets,
doStep, gets; a get of a feedthrough FMU's outputs right after the set of its inputs), for
``--steps`` steps of 1 ms, and each call's mean wall time is printed:

- **from C** (``benchmarks/fmi_call_timer.c``, compiled here): what a native host pays, such as
  the ecos command line or the FMU Compliance Checker, and what our master's compiled pass pays
  (it calls the FMUs' entry points from C). The timer runs in a bare environment, as ecos does:
  the FMU's loader brings its CPython in;
- **through fmpy** (its ``FMU2Slave`` methods, ctypes from Python): what a Python host pays.

The trees alternate for ``--rounds`` rounds; the best round of each call is printed.

    python benchmarks/bench_fmi_call_costs.py --other-tree ../old --other-python ../old-venv/bin/python
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import machine

HERE = Path(__file__).resolve().parent

# Per FMU, the calls of one step: (label, call, variable names or "outputs", values to set).
CYCLES = {
    "HopperPlant": [
        ("set 3 Real inputs", "set_real", ["motor_torque", "ground_height", "ground_compliance"], [0.5, 0.0, 0.0]),
        ("doStep", "do_step", [], []),
        ("get the Real outputs", "get_real", "outputs", []),
        ("get the Integer outputs", "get_integer", "outputs", []),
        ("get the Boolean outputs", "get_boolean", "outputs", []),
    ],
    "Ground": [
        ("set 1 Real input", "set_real", ["toe_height"], [0.1]),
        ("set 1 Boolean input", "set_boolean", ["in_contact"], [0]),
        ("get the Real outputs (computed)", "get_real", "outputs", []),
        ("get the Integer outputs", "get_integer", "outputs", []),
        ("doStep", "do_step", [], []),
    ],
    "ForceController": [
        ("set 4 Real inputs", "set_real", ["spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity"],
         [0.001, 0.0, 0.0, 0.0]),
        ("get the Real outputs (computed)", "get_real", "outputs", []),
        ("get the Integer outputs", "get_integer", "outputs", []),
        ("doStep", "do_step", [], []),
    ],
}
_TYPES = {"get_real": "Real", "get_integer": "Integer", "get_boolean": "Boolean", "set_real": "Real", "set_boolean": "Boolean"}

_BUILD = """
from cosim.engine.master import Master
from cosim.hopper.systems import prepare_system
Master(prepare_system("soft", "force", stop_time=0.01)).run()
"""

_THROUGH_FMPY = """
import json, sys, time
from fmpy.fmi2 import FMU2Slave
folder, guid, model, steps = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
cycle = json.loads(sys.argv[5])
slave = FMU2Slave(guid=guid, unzipDirectory=folder, modelIdentifier=model, instanceName="timed")
slave.instantiate(); slave.setupExperiment(startTime=0.0); slave.enterInitializationMode(); slave.exitInitializationMode()
calls = {"set_real": slave.setReal, "set_boolean": slave.setBoolean, "get_real": slave.getReal,
         "get_integer": slave.getInteger, "get_boolean": slave.getBoolean}
spent = [0] * len(cycle)
clock = time.perf_counter_ns
for step in range(steps):
    now = step * 1e-3
    for index, (call, vrs, values) in enumerate(cycle):
        started = clock()
        if call == "do_step":
            slave.doStep(now, 1e-3)
        elif call.startswith("set"):
            calls[call](vrs, values)
        else:
            calls[call](vrs)
        spent[index] += clock() - started
print(json.dumps([total / steps for total in spent]))
slave.terminate(); slave.freeInstance()
"""


def resolved(model: str, folder: Path) -> list[tuple[str, str, list[int], list]]:
    """The cycle of ``model`` with value references, from the FMU's model description."""
    from fmpy import read_model_description

    description = read_model_description(str(folder))
    variables = {v.name: v for v in description.modelVariables}
    cycle = []
    for label, call, names, values in CYCLES[model]:
        if names == "outputs":
            names = [v.name for v in description.modelVariables if v.causality == "output" and v.type == _TYPES[call]]
        cycle.append((f"{label} ({len(names)})" if names and call.startswith("get") else label, call,
                      [variables[name].valueReference for name in names], values))
    return cycle


def compile_timer(folder: Path) -> Path:
    import fmpy

    from toolchain.compiler import compile_c

    headers = Path(fmpy.__file__).parent / "c-code"
    return compile_c([HERE / "fmi_call_timer.c"], folder / "fmi_call_timer", ["-O2", "-std=c99", f"-I{headers}"], ["-ldl"],
                     what="the FMI call timer")


def from_c(timer: Path, folder: Path, model: str, guid: str, cycle, steps: int) -> list[float]:
    lines = "".join(f"{call} {','.join(map(str, vrs))} {','.join(str(float(v)) for v in values)}\n"
                    for _, call, vrs, values in cycle)
    binary = folder / "binaries" / "linux64" / f"{model}.so"
    bare = {"PATH": "/usr/bin:/bin", "HOME": str(folder)}
    done = subprocess.run([str(timer), str(binary), (folder / "resources").as_uri(), guid, str(steps)], input=lines,
                          capture_output=True, text=True, env=bare, check=False)
    if done.returncode != 0:
        raise SystemExit(f"the timer failed on {binary}:\n{done.stderr[-2000:]}")
    return [float(value) for value in done.stdout.split()]


def through_fmpy(folder: Path, model: str, guid: str, cycle, steps: int) -> list[float]:
    plain = [(call, vrs, values) for _, call, vrs, values in cycle]
    done = subprocess.run([sys.executable, "-c", _THROUGH_FMPY, str(folder), guid, model, str(steps), json.dumps(plain)],
                          capture_output=True, text=True, check=False, env={**os.environ, "PYTHONPATH": ""})
    if done.returncode != 0:
        raise SystemExit(f"fmpy failed on {folder}:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.split("\n")[0])


def main() -> None:
    from fmpy import extract, read_model_description

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--other-tree", type=Path, required=True, help="a checkout of the commit to compare with")
    parser.add_argument("--other-python", default=sys.executable, help="the interpreter of that checkout's virtualenv")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=5000)
    arguments = parser.parse_args()
    trees = {"now": (HERE.parent, sys.executable), "other": (arguments.other_tree.resolve(), arguments.other_python)}
    print(machine())
    print(f"other: {arguments.other_tree.resolve()}; {arguments.steps} steps of 1 ms, best of {arguments.rounds} "
          "alternated rounds; mean time per call [us]")
    with tempfile.TemporaryDirectory(prefix="hopper-call-costs-") as scratch:
        work = Path(scratch)
        timer = compile_timer(work)
        folders = {}
        for name, (tree, python) in trees.items():
            build = work / f"build-{name}"
            subprocess.run([python, "-c", _BUILD], cwd=tree, check=True, capture_output=True,
                           env={**os.environ, "PYTHONPATH": str(tree), "HOPPER_COSIM_BUILD_DIR": str(build)})
            for model in CYCLES:
                folders[name, model] = Path(extract(str(build / f"{model}.fmu"), str(work / f"{name}-{model}")))
        print(f"{'FMU and call':46s} {'C now':>8s} {'C other':>8s} {'fmpy now':>9s} {'fmpy other':>10s}")
        for model in CYCLES:
            cycle = resolved(model, folders["now", model])
            guid = {name: read_model_description(str(folders[name, model])).guid for name in trees}
            best = {(host, name): [float("inf")] * len(cycle) for host in ("C", "fmpy") for name in trees}
            for _ in range(arguments.rounds):
                for name in trees:
                    folder = folders[name, model]
                    for host, measured in (("C", from_c(timer, folder, model, guid[name], cycle, arguments.steps)),
                                           ("fmpy", through_fmpy(folder, model, guid[name], cycle, arguments.steps))):
                        best[host, name] = [min(a, b) for a, b in zip(best[host, name], measured, strict=True)]
            for index, (label, *_) in enumerate(cycle):
                row = [best[host, name][index] / 1e3 for host in ("C", "fmpy") for name in ("now", "other")]
                print(f"{model + ': ' + label:46s} {row[0]:8.2f} {row[1]:8.2f} {row[2]:9.2f} {row[3]:10.2f}", flush=True)
            totals = [sum(best[host, name]) / 1e3 for host in ("C", "fmpy") for name in ("now", "other")]
            print(f"{model + ': the whole step':46s} {totals[0]:8.2f} {totals[1]:8.2f} {totals[2]:9.2f} {totals[3]:10.2f}")


if __name__ == "__main__":
    main()
