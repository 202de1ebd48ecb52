"""hopper-cosim's co-simulation side: the public API.

Layers, each importing only those below it (checked by ``lint-imports``):

- :mod:`cosim.cli`: the ``hopper-cosim`` command line;
- :mod:`cosim.reproduction`: the thesis's runs, report and figures;
- :mod:`cosim.studies`: step-size and parameter sweeps, gain and inertia sweeps, the executors;
- :mod:`cosim.analysis` (the monolithic reference, metrics, claims), :mod:`cosim.engine`
  (the master, its couplings and their executors) and :mod:`cosim.hopper` (this project's controllers,
  scenarios and the system a command's words describe);
- :mod:`cosim.system`: system files, SSP, overrides and the ``--set`` grammar, the wiring checks;
- :mod:`cosim.fmi`: opening FMI 2 and FMI 3 FMUs;
- :mod:`cosim.result`, :mod:`cosim.result_stream`, :mod:`cosim.files`, :mod:`cosim.errors`, :mod:`cosim.scratch`.

The names below are the public API, and only they: what docs/python.md shows, kept from one
release to the next; every other module is internal and may change. They are loaded on first
use, so ``import cosim`` stays cheap for worker processes.

Examples
--------
>>> from cosim import Master, prepare_system
>>> result = Master(prepare_system("drop", "force", step_size=1e-3)).run()  # doctest: +SKIP
"""

from __future__ import annotations

import importlib

__all__ = ["Master", "SimulationResult", "SystemSpec", "load_system", "load_ssp", "export_ssp", "prepare_system",
           "simulate_reference", "CosimError", "SystemDescriptionError", "ConnectionCheckError", "ComponentError",
           "StepFailedError", "step_size_study", "grid_sweep", "robustness_box", "as_table", "reproduce", "open_stream"]

_WHERE = {
    "Master": "cosim.engine.master", "SimulationResult": "cosim.result", "SystemSpec": "cosim.system.spec",
    "load_system": "cosim.system.spec", "load_ssp": "cosim.system.ssp", "export_ssp": "cosim.system.ssp",
    "prepare_system": "cosim.hopper.systems", "simulate_reference": "cosim.analysis.reference",
    "CosimError": "cosim.errors", "SystemDescriptionError": "cosim.errors", "ConnectionCheckError": "cosim.errors",
    "ComponentError": "cosim.errors", "StepFailedError": "cosim.errors",
    "step_size_study": "cosim.studies.api", "grid_sweep": "cosim.studies.api", "robustness_box": "cosim.studies.api",
    "as_table": "cosim.studies.api", "reproduce": "cosim.reproduction.api", "open_stream": "cosim.result_stream",
}


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
