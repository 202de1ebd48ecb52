"""A controller choice travels from the command line to its FMU one way, down the layers.

Every call of our code that receives the ``--controller`` name (as an argument, or inside a
list, tuple or namespace it is given) is traced while a command runs; a call from a module of
a lower layer into one of a higher layer would be the choice climbing back up (a lower layer
asking a higher one what the name means). The layers are read from the import-linter contract
in pyproject.toml, not written here again.
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import pytest

from cosim.cli import main

ROOT = Path(__file__).resolve().parents[2]


def layer_ranks() -> list[tuple[str, int]]:
    """(module prefix, rank) from the contract "cosim's layers import downwards only": the top
    layer has the highest rank; modules of one layer share it."""
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    layers = next(c["layers"] for c in contracts if c["name"] == "cosim's layers import downwards only")
    return [(module.strip(), len(layers) - i) for i, layer in enumerate(layers) for module in layer.split("|")]


RANKS = layer_ranks()


def rank(module: str) -> int | None:
    return next((r for prefix, r in RANKS if module == prefix or module.startswith(prefix + ".")), None)


def carries(value, name: str, depth: int = 0) -> bool:
    if isinstance(value, str):
        return value == name
    if depth < 2 and isinstance(value, (list, tuple)):
        return any(carries(v, name, depth + 1) for v in value)
    if depth < 1 and hasattr(value, "__dict__") and not isinstance(value, type):
        return any(carries(v, name, depth + 1) for v in vars(value).values())
    return False


def climbs(argv: list[str], name: str) -> tuple[int, list[str]]:
    """Run ``hopper-cosim ARGV``; the calls that received ``name``, and those of them that climbed."""
    carried, up = [], []

    def profile(frame, event, arg):
        if event != "call":
            return
        module = frame.f_globals.get("__name__", "")
        callee = rank(module)
        if callee is None:
            return
        code = frame.f_code
        arguments = [frame.f_locals.get(n) for n in code.co_varnames[:code.co_argcount + code.co_kwonlyargcount]]
        if not any(carries(a, name) for a in arguments):
            return
        caller_module = frame.f_back.f_globals.get("__name__", "") if frame.f_back is not None else ""
        caller = rank(caller_module)
        carried.append(f"{module}.{code.co_name}")
        if caller is not None and callee > caller:
            up.append(f"{caller_module} -> {module}.{code.co_name}")

    sys.setprofile(profile)
    try:
        code = main(argv)
    finally:
        sys.setprofile(None)
    assert code == 0
    return len(carried), up


@pytest.fixture(autouse=True)
def build_dir(built_fmus, monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))


@pytest.mark.parametrize("controller", ["passive", "force", "predictive", "adaptive"])
def test_run_takes_the_controller_down_the_layers_only(tmp_path, controller):
    carried, up = climbs(["run", "drop", "--controller", controller, "--stop-time", "0.01", "--output", str(tmp_path / "r.csv")],
                         controller)
    assert carried >= 3 and up == []  # the CLI, the translator, its overrides: it does travel


def test_a_sweep_takes_it_down_the_layers_only(tmp_path, monkeypatch):
    monkeypatch.setenv("HOPPER_COSIM_PROCESSES", "1")  # the runs in this process, where the trace sees them
    carried, up = climbs(["sweep", "drop", "--controller", "predictive", "--step-sizes", "1e-3", "2e-3", "--out-dir",
                          str(tmp_path / "sweep")], "predictive")
    assert carried >= 10 and up == []


def test_the_trace_sees_a_climb(tmp_path, monkeypatch):
    """The check can fail: a translator (the hopper layer) that asks a function of the command
    line's what the name means, made here with those modules' names."""
    import cosim.hopper.systems as systems

    higher = {"__name__": "cosim.cli.common"}
    exec("def meaning(name):\n    return name\n", higher)
    lower = {"__name__": "cosim.hopper.systems", "meaning": higher["meaning"], "real": systems.prepare_system}
    exec("def asking(scenario, controller, *args, **kwargs):\n    meaning(controller)\n"
         "    return real(scenario, controller, *args, **kwargs)\n", lower)
    monkeypatch.setattr(systems, "prepare_system", lower["asking"])
    _, up = climbs(["run", "drop", "--controller", "force", "--stop-time", "0.01", "--output", str(tmp_path / "r.csv")], "force")
    assert up == ["cosim.hopper.systems -> cosim.cli.common.meaning"], up
