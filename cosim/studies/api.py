"""The studies from Python, as the command line runs them: the FMUs bundled, the workers made
and closed, the table returned (docs/python.md).

Each function takes what its command takes, with ``fmus`` for ``--fmu`` swaps as
``{instance: path}``, and returns the study as a dict whose ``rows`` are its table, one dict per
run; :func:`as_table` makes them a NumPy structured array.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.fmi.builtin import builtin_set
from cosim.studies.executors import LocalExecutor, bundle_fmus
from cosim.studies.system_runs import check_outputs, real_outputs, shippable
from cosim.studies.system_steps import default_outputs, system_step_study
from cosim.studies.tasks import bundled_swaps
from cosim.system.spec import SystemSpec

__all__ = ["step_size_study", "grid_sweep", "robustness_box", "as_table"]


def step_size_study(system: SystemSpec, step_sizes: list[float], outputs: list[str] | None = None, processes: int = 1,
                    fmi_version: str = "2") -> dict:
    """``sweep --system ... --step-sizes ...``: ``system`` at each step against itself at a
    sixteenth of the finest (:func:`cosim.studies.system_steps.system_step_study`).

    Parameters
    ----------
    system : SystemSpec
        Any system with a stop time (:func:`cosim.prepare_system`, :func:`cosim.load_system`, :func:`cosim.load_ssp`).
    step_sizes : list of float
        The communication steps [s], two or more.
    outputs : list of str, optional
        The judged outputs ``inst.var``; default the hopper's CoM and toe force, else every Real output.
    processes : int
        Worker processes (1: in this process).

    Raises
    ------
    SystemDescriptionError
        For an output the system lacks (with the nearest name) or fewer than two steps.
    """
    available = real_outputs(system)
    outputs = list(outputs) if outputs else default_outputs(available)[0]
    check_outputs(outputs, available, "outputs")
    _, files = shippable(system)
    with LocalExecutor(bundle_fmus(builtin_set(fmi_version), files), processes=processes) as executor:
        return system_step_study(system, step_sizes, executor, outputs)


def grid_sweep(scenario: str, controller: str, grid: dict[str, list], step_sizes: list[float] = (1e-3,), processes: int = 1,
               fmus: dict[str, str | Path] | None = None, assignments: tuple[str, ...] = (), coupling: str = "gauss-seidel") -> dict:
    """``sweep SCENARIO --grid ...``: every combination of ``grid`` (``{"inst.var": [values]}``)
    on the hopper, judged by its metrics (:func:`cosim.studies.grid.grid_study`)."""
    from cosim.studies.checks import check_sweep
    from cosim.studies.grid import grid_study

    named, files = bundled_swaps(fmus or {})
    check_sweep(scenario, controller, grid, None, list(step_sizes), coupling, tuple(assignments),
                fmu_overrides=tuple(f"{i}={files[n]}" for i, n in named))
    with LocalExecutor(bundle_fmus(builtin_set("2"), files), processes=processes) as executor:
        return grid_study(scenario, controller, grid, None, list(step_sizes), executor, coupling, tuple(assignments), fmus=named)


def robustness_box(controllers: list[str], box: dict[str, tuple[float, float]], scenarios: list[str] = ("undisturbed",),
                   samples: int = 0, processes: int = 1, fmus: dict[str, str | Path] | None = None, **options) -> dict:
    """``robustness --vary ...``: the controllers over the box's corners and ``samples`` Latin
    hypercube samples (:func:`cosim.studies.robustness.robustness_study`; ``options`` are its
    keywords: ``step_size``, ``coupling``, ``assignments``, ``stop_time``, ``sensors``, ``seed``)."""
    from cosim.studies.robustness import robustness_study

    named, files = bundled_swaps(fmus or {})
    with LocalExecutor(bundle_fmus(builtin_set("2"), files), processes=processes) as executor:
        return robustness_study(list(controllers), list(scenarios), dict(box), executor, samples=samples, fmus=named, **options)


def as_table(rows: list[dict]) -> np.ndarray:
    """A study's ``rows`` as a NumPy structured array, one field per key of the first row (text
    fields as unicode, numbers as float).

    Examples
    --------
    >>> as_table([{"h": 1e-3, "error": ""}, {"h": 2e-3, "error": "failed"}])["h"]
    array([0.001, 0.002])
    """
    names = list(rows[0]) if rows else []
    columns = {}
    for name in names:
        values = [row.get(name) for row in rows]
        text = any(isinstance(v, str) for v in values)
        columns[name] = np.array(["" if v is None else str(v) for v in values]) if text else np.array(
            [np.nan if v is None else float(v) for v in values])
    table = np.empty(len(rows), dtype=[(name, column.dtype) for name, column in columns.items()])
    for name, column in columns.items():
        table[name] = column
    return table
