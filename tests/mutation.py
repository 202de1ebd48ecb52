"""Mutation testing with mutmut (not part of CI: the physics, predictive and stepping targets
take some 35 minutes on two cores; the others more).

    pip install -e ".[test,mutation]"
    python tests/mutation.py [--target NAME|all] [--sample N [--seed S]] [--survivors FILE] [--rerun FILE]

Each target is run in a throw-away copy of the checkout's tracked files (mutmut writes a
``mutants/`` folder and rewrites ``pyproject.toml``), so the checkout is left as it was. The
script prints, per package, how many mutants the tests killed, how many survived, timed out or
had no test, and can write the surviving mutants (name and diff) to a file.

Targets:

- ``physics``: ``plant/``, ``controller/``, ``ground/``, against ``tests/unit/`` (in-process
  physics, the law, the ground, the reference and the sampled coupling);
- ``predictive``: ``controller/predictive.py`` and ``controller/model.py``, against the
  predictive law's and the thesis law's unit tests;
- ``stepping``: ``cosim/engine/``, against the master's tests on mock components
  (``tests/engine/test_master_mock.py`` and ``test_compiled_pass.py`` but its tests on the
  hopper's FMUs);
- ``analysis``, ``system``, ``fmi``, ``studies``, ``reproduction`` (``cosim/...``) and
  ``adapters`` (``fmus/adapters/``), each against the tests that own it and run it in process
  (see ``TARGETS``); ``reference``: the reference's integrator, which ``analysis`` leaves to it.

``--sample N`` runs N mutants of each target drawn at random with a fixed seed (the larger
targets take hours whole); ``--rerun FILE`` runs again the mutants an earlier ``--survivors``
file lists, after tests were added (a killed mutant stays killed).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_EVERYTHING = ["cosim/", "fmus/", "plant/", "controller/", "ground/", "toolchain/", "tests/", "docs/", "README.md", "benchmarks/"]

TARGETS = {
    "physics": {"source_paths": ["plant/", "controller/", "ground/"], "also_copy": ["cosim/", "fmus/", "tests/"],
                "tests": ["tests/unit/"]},
    # The predictive law alone, against its own tests (a few minutes).
    "predictive": {"source_paths": ["controller/predictive.py", "controller/model.py"],
                   "also_copy": ["cosim/", "fmus/", "plant/", "ground/", "controller/", "tests/"],
                   "tests": ["tests/unit/test_predictive.py", "tests/unit/test_controller.py"]},
    "stepping": {"source_paths": ["cosim/engine/"],
                 "also_copy": ["cosim/", "fmus/", "plant/", "controller/", "ground/", "tests/"],
                 # The master on mock components; the tests that build the hopper's FMUs are left
                 # out (each mutant would build them again).
                 "tests": ["tests/engine/test_master_mock.py", "tests/engine/test_compiled_pass.py", "-k",
                           "not reproduction_runs and not slower_controller and not fmi3_system and not 64_bit"]},
    # The packages around the engine (issue 33), each against the tests that own it and run it
    # in process: a test that starts hopper-cosim as a program runs the installed code, not the
    # mutant. Their FMUs are kept between mutants (HOPPER_COSIM_TEST_FMUS) and built again only
    # when a mutant changes what goes into them.
    "analysis": {"source_paths": ["cosim/analysis/"], "also_copy": _EVERYTHING,
                 "tests": ["tests/unit/test_analysis_helpers.py", "tests/unit/test_claims_thresholds.py",
                           "tests/unit/test_metrics_fallbacks.py",
                           "tests/unit/test_reference.py", "tests/unit/test_sampled_coupling.py",
                           "tests/engine/test_cosim_runs.py"]},
    # The reference's integrator: each of its mutants solves the Radau reference again (some 8 s).
    "reference": {"source_paths": [f"cosim/analysis/reference/{name}.py" for name in
                                   ("simulate", "model", "events", "columns", "terrain")],
                  "also_copy": _EVERYTHING,
                  "tests": ["tests/unit/test_reference.py", "tests/unit/test_reference_jacobian.py", "tests/unit/test_sampled_coupling.py",
                            "tests/unit/test_analysis_helpers.py", "tests/engine/test_cosim_runs.py"]},
    "system": {"source_paths": ["cosim/system/"], "also_copy": _EVERYTHING,
               "tests": ["tests/unit/test_system_grammar.py", "tests/unit/test_wiring_checks.py", "tests/exchange/test_ssp_reader.py",
                         "tests/cli/test_bad_input_table.py",
                         "tests/exchange/test_ssp_read_back.py", "tests/cli/test_unit_conversions.py",
                         "tests/engine/test_master_mock.py", "tests/engine/test_data_source.py",
                         "tests/cli/test_derived_defaults.py", "tests/exchange/test_exchange.py"]},
    "fmi": {"source_paths": ["cosim/fmi/"], "also_copy": _EVERYTHING,
            "tests": ["tests/fmus/test_fmi3.py", "tests/fmus/test_fmi3_set.py", "tests/exchange/test_foreign_fmus.py",
                      "tests/exchange/test_native_hosts.py", "tests/engine/test_isolated_host.py",
                      "tests/engine/test_fmu_component_access.py",
                      "tests/engine/test_coupling_beyond_explicit.py::test_the_iterative_coupling_solves_the_algebraic_loop_ten_times_better_than_jacobi",
                      "tests/exchange/test_exchange.py::test_host_check_steps_every_built_fmu_in_a_bare_native_host",
                      "tests/exchange/test_exchange.py::test_host_check_fails_a_pythonfmu_fmu_without_our_loader_and_says_what_it_needs",
                      "tests/engine/test_failed_calls_named.py",
                      # The compiled pass's errors, made by the Component base class for components without their own.
                      "tests/engine/test_compiled_pass.py::test_failures_give_the_same_error_and_the_same_partial_result",
                      "tests/engine/test_compiled_pass.py::test_an_fmi3_request_to_terminate_ends_the_run_cleanly_the_same_way",
                      "tests/engine/test_compiled_pass.py::test_a_request_to_terminate_after_finishing_the_step_records_that_step_in_both_passes",
                      "tests/exchange/test_exchange.py::test_the_native_host_hint_names_this_machines_libpython_or_what_to_look_for",
                      "tests/exchange/test_exchange.py::test_the_native_host_check_refuses_an_fmu_without_co_simulation",
                      "tests/exchange/test_exchange.py::test_a_fresh_cache_builds_the_native_host_and_it_steps_an_fmu",
                      "tests/cli/test_unit_conversions.py", "tests/cli/test_bad_input_table.py",
                      "tests/engine/test_capabilities.py", "tests/engine/test_failing_fmus.py",
                      "tests/fmus/test_startup_caches.py", "tests/engine/test_data_source.py", "tests/engine/test_isolation.py"]},
    # Studies and the reproduction run their runs in worker processes, where mutmut sees
    # nothing; HOPPER_COSIM_PROCESSES=1 runs them in the test's process (tests that are about
    # workers ask for --processes 2 themselves).
    "studies": {"source_paths": ["cosim/studies/"], "also_copy": _EVERYTHING, "environment": {"HOPPER_COSIM_PROCESSES": "1"},
                "tests": ["tests/unit/test_study_summaries.py", "tests/unit/test_study_pieces.py", "tests/cli/test_sweeps.py", "tests/cli/test_robustness.py",
                          "tests/cli/test_targets.py",
                          "tests/cli/test_faults.py"]},
    "reproduction": {"source_paths": ["cosim/reproduction/"], "also_copy": _EVERYTHING,
                     "environment": {"HOPPER_COSIM_PROCESSES": "1"},
                     "tests": ["tests/unit/test_reproduction_judgements.py", "tests/cli/test_cli_run_reproduce.py",
                               "tests/cli/test_targets.py", "tests/cli/test_cli_predictive.py"]},
    "adapters": {"source_paths": ["fmus/adapters/"], "also_copy": _EVERYTHING,
                 "tests": ["tests/fmus/test_slaves_in_process.py", "tests/fmus/test_sampled_slaves_in_process.py", "tests/fmus/test_adapter_glue.py",
                           "tests/fmus/test_model_descriptions.py",
                           "tests/fmus/test_built_fmus.py", "tests/fmus/test_fmi3_set.py", "tests/fmus/test_predictive_fmu.py",
                           "tests/fmus/test_adaptive_fmu.py", "tests/fmus/test_sensors_fmu.py"]},
}

# mutmut's exit codes of a mutant's test run (mutmut.stats.status_by_exit_code), grouped.
# A test process that crashed (-11, -9: mutmut's "segfault") detected its mutant: killed.
_STATUS = {1: "killed", 3: "killed", 37: "killed", -11: "killed", -9: "killed", 0: "survived", 5: "no tests", 33: "no tests",
           36: "timeout", 24: "timeout", -24: "timeout", 152: "timeout", 255: "timeout", None: "not run"}


def _copy_checkout(destination: Path) -> None:
    """The tracked files of the checkout (as they are in the working tree) into ``destination``."""
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for name in listed.decode().split("\0"):
        if name and (ROOT / name).is_file():
            target = destination / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, target)


def _configure(folder: Path, target: dict) -> None:
    """Append mutmut's settings for ``target`` to the copy's pyproject.toml (test files the copy
    lacks left out: an older checkout measured with this harness)."""
    tests = [t for t in target["tests"] if not t.startswith("tests/") or (folder / t.split("::")[0]).exists()]
    settings = {
        "source_paths": target["source_paths"],
        "also_copy": target["also_copy"],
        "pytest_add_cli_args_test_selection": tests,
        "pytest_add_cli_args": ["-p", "no:cacheprovider", "-q"],
    }
    lines = ["", "[tool.mutmut]"] + [f"{key} = {json.dumps(value)}" for key, value in settings.items()]
    with open(folder / "pyproject.toml", "a") as stream:
        stream.write("\n".join(lines) + "\n")


def _statuses(folder: Path) -> dict[str, str]:
    """Every mutant's status, read from mutmut's per-file records."""
    statuses = {}
    for meta in (folder / "mutants").rglob("*.meta"):
        for name, code in json.loads(meta.read_text())["exit_code_by_key"].items():
            statuses[name] = _STATUS.get(code, "suspicious")
    return statuses


# mutmut's first step alone (copy the sources, write every mutant and its record), run in the
# target's copy, so that a sample can be drawn from the names before any test runs.
_GENERATE_ONLY = """
import os
from mutmut.__main__ import (config, copy_also_copy_files, copy_src_dir, create_mutants, get_mutants_dir,
                             set_mutant_under_test, setup_source_paths, store_lines_covered_by_tests)
set_mutant_under_test("mutant_generation")
config()
os.makedirs(get_mutants_dir(), exist_ok=True)
copy_src_dir()
copy_also_copy_files()
setup_source_paths()
store_lines_covered_by_tests()
create_mutants(os.cpu_count() or 2)
"""


def _sampled_names(folder: Path, environment: dict, size: int, seed: int) -> list[str]:
    """``size`` of the target's mutants drawn uniformly without replacement (all of them when
    there are fewer), the same ones for the same sources and seed."""
    subprocess.run([sys.executable, "-c", _GENERATE_ONLY], cwd=folder, env=environment, check=True,
                   stdout=subprocess.DEVNULL)
    names = sorted(_statuses(folder))
    return sorted(random.Random(seed).sample(names, min(size, len(names))))


def _run_mutmut(name: str, folder: Path, environment: dict, only: list[str] | None, attempts: int = 4) -> None:
    """``mutmut run`` in ``folder`` until every mutant (of ``only``) has a result.

    mutmut's own process has died of a corrupted heap in the middle of a run (glibc's "corrupted
    double-linked list", after forking with the FMUs' libraries loaded); each mutant's result is
    recorded as it comes, so a new run of the mutants still without one loses nothing."""
    pending = only
    for _attempt in range(attempts):
        with open(folder / "mutmut.log", "a") as log:
            done = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(os.cpu_count() or 2),
                                   *(pending or [])], cwd=folder, env=environment, stdout=log, stderr=subprocess.STDOUT)
        statuses = _statuses(folder)
        left = [mutant for mutant, status in statuses.items() if status == "not run" and (only is None or mutant in set(only))]
        if done.returncode == 0 or not left or (pending is not None and len(left) == len(pending)):
            break
        print(f"{name}: mutmut ended with {done.returncode}; running the {len(left)} mutants left", file=sys.stderr)
        pending = left
    if done.returncode != 0:  # mutmut's own report (a failing clean run names its test), before the copy goes
        print("\n".join((folder / "mutmut.log").read_text(errors="replace").splitlines()[-60:]), file=sys.stderr)
        raise SystemExit(f"{name}: mutmut exited with {done.returncode}")


def run_target(name: str, survivors: list[str], only: list[str] | None = None, sample: int | None = None,
               seed: int = 33, tests: list[str] | None = None) -> Counter:
    """Run mutmut on one target in a copy (``only``: these mutants alone, by name; ``sample``:
    that many drawn at random with ``seed``; ``tests``: these instead of the target's own, for a
    lower bound of what they kill); print and return its counts by package and status."""
    target = {**TARGETS[name], **({"tests": tests} if tests else {})}
    with tempfile.TemporaryDirectory(prefix=f"hopper-mutation-{name}-") as scratch:
        folder = Path(scratch)
        _copy_checkout(folder)
        _configure(folder, target)
        # FMUs kept between the mutants' test runs (tests/conftest.py builds only stale ones).
        # The target's variables that the copy's code reads (an older checkout may read none).
        code = "".join(path.read_text() for path in (folder / "cosim").rglob("*.py"))
        environment = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1", "HOPPER_COSIM_TEST_FMUS": str(folder / "test-fmus"),
                       **{key: value for key, value in target.get("environment", {}).items() if key in code}}
        if sample is not None and not only:
            only = _sampled_names(folder, environment, sample, seed)
            total = len(_statuses(folder))
            print(f"{name}: {len(only)} of {total} mutants drawn at random (seed {seed})")
        _run_mutmut(name, folder, environment, only)
        statuses = _statuses(folder)
        if only:
            statuses = {mutant: status for mutant, status in statuses.items() if mutant in set(only)}
        for mutant, status in sorted(statuses.items()):
            if status in ("survived", "no tests"):
                shown = subprocess.run([sys.executable, "-m", "mutmut", "show", mutant], cwd=folder, env=environment,
                                       capture_output=True, text=True)
                survivors.append(f"## {mutant}\n{shown.stdout.strip()}\n")
    counts = Counter((mutant.split(".")[0], status) for mutant, status in statuses.items())
    packages = sorted({package for package, _ in counts})
    columns = ("killed", "survived", "timeout", "no tests", "suspicious", "not run")
    print(f"{name}: {len(statuses)} mutants")
    print(f"  {'package':<12}" + "".join(f"{c:>11}" for c in columns))
    for package in packages:
        print(f"  {package:<12}" + "".join(f"{counts[package, c]:>11}" for c in columns))
    return counts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", choices=[*TARGETS, "all"], default="all", help="what to mutate (default: all)")
    parser.add_argument("--survivors", type=Path,
                        help="write the surviving mutants and those no test ran (names and diffs) to this file")
    parser.add_argument("--sample", type=int, metavar="N",
                        help="run N of each target's mutants, drawn at random (when all would take hours)")
    parser.add_argument("--seed", type=int, default=33, help="the seed of --sample's draw (default: 33)")
    parser.add_argument("--tests", nargs="+", metavar="TEST",
                        help="run these tests instead of the target's (what they kill, the target's tests kill too)")
    parser.add_argument("--rerun", type=Path, metavar="FILE",
                        help="run only the mutants of an earlier --survivors file (after tests were added: a killed "
                             "mutant stays killed, so the earlier counts and these give the new ones)")
    args = parser.parse_args(argv)
    survivors: list[str] = []
    only = [line[3:].strip() for line in args.rerun.read_text().splitlines() if line.startswith("## ")] if args.rerun else None
    for name in TARGETS if args.target == "all" else [args.target]:
        run_target(name, survivors, only, args.sample, args.seed, args.tests)
    if args.survivors:
        args.survivors.write_text("\n".join(survivors))
        print(f"{len(survivors)} surviving or untested mutants written to {args.survivors}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
