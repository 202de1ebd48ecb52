"""Real-time factor of the six reproduction runs at 1 kHz and 10 kHz (and through the FMI 3
Python FMUs against the FMI 2 ones), and co-simulation wall time against the monolithic reference.

Real-time factor = simulated time / wall time, for a whole ``Master.run`` (opening the FMUs,
instantiation, initialization, stepping, freeing) and for the stepping alone, with the master's
compiled pass (the default) and, in the last column, the whole run with its Python pass.
Target: the force-controlled hopper at least 20 times faster than real time at 1 kHz.

    python benchmarks/bench_realtime.py
    python benchmarks/bench_realtime.py --fmi-versions     # only FMI 2 against FMI 3, three rounds
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from _common import best_of, machine, stepping_time

from cosim.analysis.cases import reference_case
from cosim.analysis.reference import simulate_reference
from cosim.engine.master import Master
from cosim.hopper.systems import prepare_system

SCENARIOS = ("undisturbed", "drop", "soft")
CONTROLLERS = ("passive", "force")


def with_slower(system, name: str, multiple: int):
    """``system`` with instance ``name`` stepped every ``multiple`` base steps."""
    return replace(system, components=tuple(replace(c, step_multiple=multiple) if c.name == name else c
                                            for c in system.components))


def report(label: str, system, rate: str, repeats: int) -> None:
    """One line: whole run and stepping with the compiled pass, whole run with the Python pass
    (each the best of ``repeats``), in ms and as real-time factors."""
    simulated = system.experiment.stop - system.experiment.start
    Master(system).run()  # build and warm up
    whole = best_of(lambda: Master(system).run(), repeats)
    stepping = min(stepping_time(system) for _ in range(repeats))
    python = best_of(lambda: Master(system, compiled=False).run(), repeats)
    print(f"{label:<22} {rate:>7} {1e3 * whole:8.1f} ms {simulated / whole:6.1f}x "
          f"{1e3 * stepping:8.1f} ms {simulated / stepping:6.1f}x   {1e3 * python:8.1f} ms {simulated / python:6.1f}x")


def fmi_versions(rounds: int) -> None:
    """The six reproduction runs through the FMI 2 and the FMI 3 Python FMUs, alternated."""
    print(f"the six reproduction runs at 1 kHz through the FMI 2 and the FMI 3 Python FMUs (--fmi-version), {rounds} rounds alternated:")
    for round_ in range(1, rounds + 1):
        for scenario in SCENARIOS:
            for controller in CONTROLLERS:
                for version in ("2", "3"):
                    system = prepare_system(scenario, controller, step_size=1e-3, fmi_version=version)
                    report(f"{scenario}/{controller} FMI {version}", system, f"round {round_}", 5)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmi-versions", action="store_true", help="only the FMI 2 against FMI 3 section, three rounds")
    args = parser.parse_args()
    print(f"machine: {machine()}")
    if args.fmi_versions:
        fmi_versions(3)
        return
    print(f"{'run':<22} {'rate':>7} {'whole run':>10} {'RTF':>7} {'stepping':>10} {'RTF':>7}   {'Python pass':>11} {'RTF':>7}")
    for rate, step, repeats in (("1 kHz", 1e-3, 7), ("10 kHz", 1e-4, 3)):
        for scenario in SCENARIOS:
            for controller in CONTROLLERS:
                report(f"{scenario}/{controller}", prepare_system(scenario, controller, step_size=step), rate, repeats)
    print()
    print("force-controlled soft run at 1 kHz, by controller FMU:")
    for controller in ("force", "force-c", "force-c3", "predictive", "adaptive"):
        report(f"soft/{controller}", prepare_system("soft", controller, step_size=1e-3), "1 kHz", 7)
    print()
    fmi_versions(2)
    print()
    print("force-controlled soft run at 1 kHz, by coupling (both compiled; the last column the Python pass):")
    for coupling in ("gauss-seidel", "jacobi"):
        report(f"soft/force {coupling}", prepare_system("soft", "force", step_size=1e-3, coupling=coupling), "1 kHz", 7)
    print()
    print("force-controlled soft run, base step 1 ms, the controller stepped every base step or every 2nd (500 Hz):")
    for coupling in ("gauss-seidel", "jacobi"):
        for multiple in (1, 2):
            system = with_slower(prepare_system("soft", "force", step_size=1e-3, coupling=coupling), "controller", multiple)
            report(f"{coupling} x{multiple}", system, "1 kHz", 7)
    print()
    print("co-simulation (1 kHz, whole run) against the monolithic reference (Radau, rtol 1e-10):")
    for scenario in SCENARIOS:
        for controller in CONTROLLERS:
            system = prepare_system(scenario, controller, step_size=1e-3)
            case = reference_case(scenario, controller)
            stop = system.experiment.stop
            cosim = best_of(lambda system=system: Master(system).run(), 3)
            reference = best_of(lambda case=case, stop=stop: simulate_reference(case.plant, case.schedule, case.controller, stop), 3)
            print(f"  {scenario + '/' + controller:<22} co-sim {1e3 * cosim:7.1f} ms, reference {1e3 * reference:7.1f} ms, "
                  f"ratio reference / co-sim {reference / cosim:5.2f}")


if __name__ == "__main__":
    main()
