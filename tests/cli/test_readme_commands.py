"""Every shell command of the README and of the pages in ``docs/``, run as written, in order, in
a fresh folder.

The ``sh`` blocks are the commands a new user types; templates with placeholders live in
``text`` blocks. The pages are read in the order the README's documentation table links them. The stand-ins the commands name (``MyController.fmu``,
``my_system.toml``) are made here first, and so are the sources the pages show as ``python``
blocks whose first line names their file (``# hold_controller.py``). Four lines are not run as they stand:

- the quick start's ``python3 -m venv ... && pip install ... &&`` prefix: this test runs in an
  installed environment already, so it runs what follows it (``.ci/run`` and the fresh-venv
  check before each release run the whole line);
- the test command's ``pytest`` (it would run this test again);
- the Dask line, unless a scheduler answers at its address;
- ``hopper-cosim reproduce``, the suite's longest command (some 20 s): its folder is the one
  the ``reproduction`` fixture (tests/conftest.py) wrote, running the same command in this
  process once per session for the reproduction's own test too. Every other line runs the
  installed ``hopper-cosim`` program, and so does ``reproduce`` in tests/cli/test_cli_predictive.py
  (one law, no sweeps) and in the fresh-venv check of the quick start before each release.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
from pathlib import Path

from support.commands import console
from support.readme_figures import check_readme_figures

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
_INSTALL = re.compile(r"^python3 -m venv \S+ && \. \S+/bin/activate && pip install \S+ && ")


def documentation() -> list[Path]:
    """The README, then every page of ``docs/`` it links, in the order it links them."""
    linked = re.findall(r"\]\((docs/[\w.-]+\.md)\)", README.read_text())
    return [README, *(ROOT / name for name in dict.fromkeys(linked))]


def documentation_text() -> str:
    """The README and the pages it links, one after the other."""
    return "\n\n".join(path.read_text() for path in documentation())


def readme_commands(text: str) -> list[str]:
    """The commands of the README's ``sh`` blocks, continuation lines joined, in order."""
    commands = []
    for block in re.findall(r"^```sh\n(.*?)^```", text, flags=re.S | re.M):
        for line in block.replace("\\\n", " ").splitlines():
            if line.strip() and not line.lstrip().startswith("#"):
                commands.append(line.strip())
    return commands


def source_files(text: str) -> dict[str, str]:
    """The ``python`` blocks that name their file in a first-line comment (``# my_fmu.py``): the
    sources the pages' commands build, by file name."""
    found = {}
    for block in re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M):
        first, _, rest = block.partition("\n")
        name = re.fullmatch(r"# ([\w.-]+\.py)", first.strip())
        if name:
            found[name.group(1)] = block
    return found


def _scheduler_answers(address: str) -> bool:
    host, port = address.removeprefix("tcp://").rsplit(":", 1)
    try:
        with socket.create_connection((host, int(port)), timeout=1):
            return True
    except OSError:
        return False


def runnable(command: str) -> str | None:
    """The command as this test runs it, or None to skip it (see the module docstring)."""
    command = _INSTALL.sub("", command)
    if command == "pytest":
        return None
    scheduler = re.search(r"--scheduler (\S+)", command)
    if scheduler and not _scheduler_answers(scheduler.group(1)):
        return None
    return command


# What the README says some commands print (its prose quotes these numbers).
PROMISED = {
    "hopper-cosim sweep drop --grid plant.reflected_inertia=0.03,0.1,0.3,1": "3 of 8 runs ended in a physically invalid state",
    "hopper-cosim reproduce": "wrote 7 figures, metrics.json and report.md",
    "hopper-cosim build": "8 FMUs in",
}


def test_every_page_of_docs_is_linked_from_the_readme():
    pages = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").glob("*.md"))
    linked = sorted(p.relative_to(ROOT).as_posix() for p in documentation()[1:])
    assert pages == linked, "a page the README does not link would escape this test"
    assert all(p.exists() for p in documentation())


def test_every_system_file_the_pages_show_runs_as_it_stands(tmp_path, built_fmus):
    cache = next(iter(built_fmus.values())).parent
    blocks = re.findall(r"^```toml\n(.*?)^```", documentation_text(), flags=re.S | re.M)
    assert blocks, "the pages show no system file"
    environment = {**os.environ, "HOPPER_COSIM_BUILD_DIR": str(cache), "TMPDIR": str(tmp_path)}
    for number, block in enumerate(blocks):
        path = tmp_path / f"shown{number}.toml"
        path.write_text(block)
        done = subprocess.run([console(), "run", "--system", str(path), "--stop-time", "0.05",
                               "--output", str(tmp_path / f"shown{number}.csv")], capture_output=True, text=True, env=environment)
        assert done.returncode == 0, f"{block}\n{done.stderr}"


def test_the_readme_stays_a_front_door():
    assert len(README.read_text().splitlines()) <= 250


def test_the_readme_has_the_commands_this_test_expects():
    commands = readme_commands(documentation_text())
    assert len(commands) >= 20
    assert sum(_INSTALL.match(c) is not None for c in commands) == 2  # the two quick-start commands
    assert not [c for c in commands if "..." in c or "<" in c.split("#")[0]], "placeholders belong in text blocks"


def test_every_readme_command_runs_as_written(tmp_path, built_fmus, reproduction):
    folder = tmp_path / "user"
    folder.mkdir()
    cache = next(iter(built_fmus.values())).parent
    shutil.copy(cache / "ForceController.fmu", folder / "MyController.fmu")
    shutil.copy(Path(__file__).resolve().parents[2] / "cosim" / "system" / "shipped" / "force.toml", folder / "my_system.toml")
    for name, source in source_files(documentation_text()).items():  # the pages' own sources, as a reader saves them
        (folder / name).write_text(source)
    bin_dir = str(Path(sys.executable).parent)
    environment = {**os.environ, "PATH": bin_dir + os.pathsep + os.environ.get("PATH", ""),
                   "HOPPER_COSIM_BUILD_DIR": str(cache), "TMPDIR": str(tmp_path)}
    ran = 0
    for command in readme_commands(documentation_text()):
        line = runnable(command)
        if line is None:
            continue
        if line == "hopper-cosim reproduce":  # run once per session (the module docstring says why)
            run = reproduction.result()
            shutil.copytree(run.out_dir, folder / "reproduction")
            done = subprocess.CompletedProcess(line, run.code, run.out, run.err)
        else:
            done = subprocess.run(["bash", "-c", line], cwd=folder, env=environment, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"{command}\n{done.stdout}\n{done.stderr}"
        assert "Traceback" not in done.stderr, f"{command}\n{done.stderr}"
        for start, fragment in PROMISED.items():
            if line.startswith(start):
                assert fragment in done.stdout + done.stderr, f"{command}\n{done.stdout}\n{done.stderr}"
        ran += 1
    assert ran >= 18
    # What the commands promise is there.
    for name in ("reproduction/report.md", "build/fmus/HopperPlant.fmu", "sens/sensitivity.csv", "grid/sweep.csv",
                 "terrain/sweep.csv", "soft.ssp", "drop.csv", "soft.csv", "plant.csv", "HoldController.fmu", "hold-drop.csv",
                 "hold-steps/orders.csv", "hold-gains/sweep.csv", "hold-box/robustness.csv", "soft-ecos.csv", "tools-plant.csv",
                 "hold-c/HoldControllerC.fmu", "hold-reproduction/report.md", "hold-targets/targets.md"):
        assert (folder / name).exists(), name
    # And the figures the README quotes are what those commands wrote (tests/support/readme_figures.py).
    mismatches = check_readme_figures(documentation_text(), folder)
    assert not mismatches, "\n".join(mismatches)


def test_the_readme_says_what_ctrl_c_leaves_and_whose_machine_its_timings_are():
    # What a newcomer found untrue: "Ctrl-C anywhere: one line, nothing left behind" (a run keeps
    # NAME.incomplete.csv, a sweep its journal), "the same table byte for byte" (wall time aside),
    # and timings with no machine named.
    text = " ".join(README.read_text().split())
    assert "one line, exit 130, nothing left behind" not in text
    assert "a run keeps its samples in `NAME.incomplete.csv`" in text and "prints the `--resume` command" in text
    assert "byte for byte but the `wall_time_s` column" in text
    assert "Every timing here is of that machine (2 cores of an AMD EPYC, x86_64, CPython 3.11.7)" in text
    assert (ROOT / "benchmarks").is_dir() and "`benchmarks/` measures yours" in text
