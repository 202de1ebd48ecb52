"""Everything a sweep will set, checked before the first run starts.

A sweep of hundreds of runs that each fail on a typo would waste minutes and write an empty
table; instead every ``--grid`` name and value, every step size and the ``--set`` values are
checked here exactly as ``run`` checks them: the names and types against the model
descriptions, then the values by the FMUs themselves (each distinct value is initialized once,
so an FMU's own range check, ``body_mass must be > 0``, speaks before the sweep starts).
"""

from __future__ import annotations

from cosim.engine.master import Master
from cosim.errors import ComponentError, SystemDescriptionError
from cosim.hopper.scenarios import check_scenario_value
from cosim.hopper.systems import prepare_system
from cosim.system.spec import SystemSpec

__all__ = ["check_sweep", "initializes"]


def _variants(grid: dict[str, list], seeds: list[int] | None, labels: dict[str, str]) -> list[tuple[str, dict, dict]]:
    """(label, start values, origins): the base system, then each grid value and the first and
    last seed alone."""
    variants = [("", {}, {})]
    for key, values in grid.items():
        given = labels.get(key) or f"--grid {key}={','.join(map(str, values))}"
        variants += [(given, {key: value}, {key: given}) for value in dict.fromkeys(values)]
    for seed in dict.fromkeys([seeds[0], seeds[-1]] if seeds else []):
        variants.append(("--terrain-seeds", {"ground.terrain_seed": seed}, {"ground.terrain_seed": f"--terrain-seeds (seed {seed})"}))
    return variants


def initializes(system: SystemSpec) -> tuple[str | None, dict]:
    """Open and initialize ``system``: (None, or why a component refused; the components'
    variables by instance)."""
    master = Master(system)  # opens the FMUs, checks names, types and connections
    variables = {name: component.variables for name, component in master.components.items()}
    try:
        master.initialize()
    except ComponentError as error:
        if error.refusal() is None:
            raise
        return error.refusal(), variables
    finally:
        master.close()
    return None, variables


def check_sweep(scenario: str, controller: str, grid: dict[str, list], seeds: list[int] | None, step_sizes: list[float],
                coupling: str = "gauss-seidel", assignments: tuple[str, ...] = (), *, sensors: bool = False,
                fmu_overrides: tuple[str, ...] = (), labels: dict[str, str] | None = None, fmi_version: str = "2") -> dict[str, str]:
    """Check a sweep's inputs; returns the unit of each grid variable ("" when it has none).

    ``labels`` names the option each grid variable came from (default ``--grid NAME=V1,V2``);
    ``sensors`` and ``fmu_overrides`` shape the system as ``prepare_system`` does.

    Raises
    ------
    SystemDescriptionError
        Listing every problem, each naming the option it came from.
    """
    problems: list[str] = []
    if seeds and scenario != "random":
        problems.append(f"--terrain-seeds needs the scenario 'random' (random terrain), not {scenario!r}: "
                        f"run 'sweep random --terrain-seeds ...', or drop --terrain-seeds")
    base = None
    for step in step_sizes:
        try:
            system = prepare_system(scenario, controller, step_size=step, coupling=coupling, assignments=list(assignments),
                                    fmu_overrides=list(fmu_overrides), sensors=sensors, fmi_version=fmi_version)
            base = base or system
        except SystemDescriptionError as error:
            # prepare_system speaks of run's --step-size; here the value came from --step-sizes.
            problems += [p.replace("--step-size ", "--step-sizes ... ", 1) for p in error.problems]
    if base is None:
        raise SystemDescriptionError(list(dict.fromkeys(problems)))
    units: dict[str, str] = {}
    for label, starts, origins in _variants(grid, seeds, labels or {}):
        try:
            check_scenario_value(base, starts, origins)
            refusal, variables = initializes(base.with_start_values(starts, origins))
        except SystemDescriptionError as error:
            problems += [p if p.startswith("--") or not label else f"{label}: {p}" for p in error.problems]
            continue
        if refusal is not None:
            problems.append(f"{label}: {refusal}" if label else refusal)
        for key in starts:
            instance, _, variable = key.partition(".")
            units[key] = variables[instance][variable].unit or ""
    if problems:
        raise SystemDescriptionError(list(dict.fromkeys(problems)))  # each value of a bad name says the same
    return {key: units.get(key, "") for key in grid}
