"""Self-contained Python FMUs (``hopper-cosim build --self-contained``) on a machine without
Python: in a private mount namespace where every CPython is hidden (tests/support/hidden_python.py),
each runs in our C hosts (FMI 2 and 3) and in the FMU Compliance Checker, gives the plain FMU's
numbers, and opens nothing outside its folder but the system's C libraries.

The default suite takes one FMU of each kind (the plant, the ground with numpy, a controller;
FMI 2 and 3) and the exported SSP in ecos; ``-m slow`` takes every FMU and the one-FMU export.
"""

from __future__ import annotations

import csv
import io
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from support.hidden_python import CPYTHON_SCAN, cpython_places, hidden, opened_files, outside, require_hiding, traced
from support.native import PYTHON_FMI3_FMUS, PYTHON_FMUS, bare_environment, build_host, build_parallel_host, parallel_arguments, run_in_host

from fmus.packaging import FMUS, build_fmu

DEFAULT = ("HopperPlant", "Ground", "ForceController", "HopperPlant3", "Ground3")
EVERY = [pytest.param(name, marks=() if name in DEFAULT else pytest.mark.slow) for name in PYTHON_FMUS + PYTHON_FMI3_FMUS]
STOP = 0.3


class SelfContained:
    """The session's self-contained FMUs, each built on first use."""

    def __init__(self, folder: Path) -> None:
        self.folder, self.specs = folder, {spec.model_name: spec for spec in FMUS}

    def __getitem__(self, name: str) -> Path:
        target = self.folder / f"{name}.fmu"
        return target if target.exists() else build_fmu(self.specs[name], self.folder, self_contained=True)


@pytest.fixture(scope="module")
def self_contained(tmp_path_factory) -> SelfContained:
    return SelfContained(tmp_path_factory.mktemp("self-contained"))


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("hosts")
    return {"2.0": build_host(folder), "3.0": build_host(folder, fmi_version=3)}


def _starts(fmu: Path) -> tuple[str, ...]:
    """The host's start values that make an FMU use what it packs: the ground's random terrain
    (numpy's generator), by its number (the hosts set numbers only)."""
    variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    return (f"i{variables['scenario_number'].valueReference}=3",) if "scenario_number" in variables else ()


def _run(hosts, fmu: Path, folder: Path, wrapper: tuple[str, ...] = ()) -> tuple[subprocess.CompletedProcess, np.ndarray]:
    version = read_model_description(str(fmu)).fmiVersion
    done, _ = run_in_host(hosts[version], fmu, folder, stop=STOP, starts=_starts(fmu), wrapper=wrapper)
    assert done.returncode == 0, (done.returncode, done.stderr[-3000:])
    return done, np.loadtxt(io.StringIO(done.stdout), delimiter=",", ndmin=2)


def test_the_namespace_hides_every_cpython_of_the_machine(hosts, built_fmus, tmp_path):
    # What the other tests rely on: there, a plain FMU finds no CPython, and no interpreter runs.
    require_hiding(tmp_path)
    folders, files = cpython_places()
    assert any(Path(sys.base_prefix).resolve().is_relative_to(f) for f in folders) or Path(sys.base_prefix) in (Path("/usr"),
                                                                                                                Path("/usr/local"))
    done, _ = run_in_host(hosts["2.0"], built_fmus["HopperPlant"], tmp_path, stop=STOP, wrapper=tuple(hidden([])))
    assert done.returncode == 3 and "needs the CPython" in done.stderr and "not found" in done.stderr, done.stderr
    interpreters = [sys.executable, *(f for f in files if "/bin/python" in f)]
    probe = "; ".join(f"{path} -c pass 2>/dev/null && echo RAN {path}" for path in interpreters) + "; true"
    ran = subprocess.run(hidden(["/bin/sh", "-c", probe]), capture_output=True, text=True)
    assert ran.returncode == 0 and "RAN" not in ran.stdout, (ran.stdout, ran.stderr)
    listed = subprocess.run(hidden(["find", *folders, "-mindepth", "1"]), capture_output=True, text=True)
    assert listed.returncode == 0 and listed.stdout.strip() == "", listed.stdout[:2000]
    # and a walk of the whole file system there finds no CPython program or library left
    import tempfile

    scan = CPYTHON_SCAN.format(temp=tempfile.gettempdir())
    left = subprocess.run(hidden(["/bin/sh", "-c", f"{scan} 2>/dev/null; true"]), capture_output=True, text=True, timeout=300)
    assert left.returncode == 0 and left.stdout.strip() == "", left.stdout[:2000]


@pytest.mark.parametrize("name", EVERY)
def test_each_self_contained_fmu_runs_with_every_cpython_hidden_as_the_plain_one_runs(hosts, built_fmus, self_contained, name,
                                                                                      tmp_path):
    require_hiding(tmp_path)
    fmu = self_contained[name]
    record = zipfile.ZipFile(fmu).read("resources/python-host.txt").decode()
    assert "self_contained=1" in record and "library=python/lib/libpython" in record, record
    plain_done, plain = _run(hosts, built_fmus[name], tmp_path / "plain")
    log = tmp_path / "opened.log"
    wrapper = tuple(hidden(traced([], log) if shutil.which("strace") else []))
    done, ours = _run(hosts, fmu, tmp_path / "hidden", wrapper)
    assert done.stderr == plain_done.stderr  # the same messages (the plant alone warns that it falls), no more
    assert ours.shape == plain.shape and np.array_equal(ours, plain), name
    if shutil.which("strace"):
        opened = opened_files(log)
        assert any("resources/python/lib/libpython" in path for path in opened), "the FMU's own CPython was not loaded"
        assert outside(opened, tmp_path, hosts["2.0"].parent) == [], outside(opened, tmp_path, hosts["2.0"].parent)
        # and the system libraries it loaded are those its documentation names
        named = dict(line.split("=", 1) for line in record.splitlines())["system_libraries"].split(",")
        loaded = {Path(path).name for path in opened if path.startswith(("/lib/", "/usr/lib/")) and ".so" in path}
        assert loaded and loaded <= {*named, "ld-linux-x86-64.so.2"}, sorted(loaded - set(named))


def test_the_hosts_python_variables_do_not_reach_a_self_contained_fmus_interpreter(hosts, self_contained, tmp_path):
    # A numpy on PYTHONPATH that cannot import, and a PYTHONHOME elsewhere: the carried CPython
    # is isolated from the environment, so the ground's random terrain still runs.
    require_hiding(tmp_path)
    broken = tmp_path / "broken" / "numpy"
    broken.mkdir(parents=True)
    (broken / "__init__.py").write_text("raise ImportError('the host environment reached the FMU')\n")
    fmu = self_contained["Ground"]
    environment = {**bare_environment(tmp_path), "PYTHONPATH": str(broken.parent), "PYTHONHOME": "/nonexistent",
                   "PYTHONNOUSERSITE": "", "PYTHONSTARTUP": str(broken / "__init__.py")}
    done, _ = run_in_host(hosts["2.0"], fmu, tmp_path, stop=STOP, starts=_starts(fmu), environment=environment,
                          wrapper=tuple(hidden([])))
    assert done.returncode == 0 and "reached the FMU" not in done.stderr, (done.returncode, done.stderr[-3000:])


@pytest.mark.parametrize("name", ["Ground", "Ground3"])
def test_a_python_error_in_a_self_contained_fmu_is_reported_as_in_the_plain_one(hosts, built_fmus, self_contained, name,
                                                                                 tmp_path):
    # scenario_number 7 is bad input: the adapter logs it and pythonfmu reports the exception
    # (pythonfmu3 with its traceback: the traceback module and what it imports, carried too).
    require_hiding(tmp_path)
    said = {}
    for kind, fmu, wrapper in (("plain", built_fmus[name], ()), ("carried", self_contained[name], tuple(hidden([])))):
        variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
        done, _ = run_in_host(hosts[read_model_description(str(fmu)).fmiVersion], fmu, tmp_path / kind, stop=STOP,
                              starts=(f"i{variables['scenario_number'].valueReference}=7",), wrapper=wrapper)
        assert done.returncode == 4, (kind, done.returncode, done.stderr[-3000:])
        said[kind] = done.stderr.replace(str(tmp_path / kind), "FOLDER")
    assert "scenario_number = 7 is not -1 or one of 0 (undisturbed)" in said["plain"], said["plain"]
    assert said["carried"] == said["plain"]


def test_every_opened_file_is_accounted_for_only_where_strace_is(tmp_path):
    # The check above of what the process opened needs strace; say so where it is missing.
    if shutil.which("strace") is None:
        pytest.skip("no strace here: the self-contained runs are checked without the list of files they open")
    log = tmp_path / "ls.log"
    subprocess.run(traced(["/bin/cat", "/etc/hostname"], log), check=True, capture_output=True, env={"PATH": "/usr/bin:/bin"})
    assert "/etc/hostname" in opened_files(log) and outside(opened_files(log), tmp_path) == ["/etc/hostname"]


@pytest.mark.parametrize("name", [pytest.param(n, marks=() if n in DEFAULT else pytest.mark.slow) for n in PYTHON_FMUS])
def test_the_compliance_checker_runs_each_self_contained_fmu_with_every_cpython_hidden(fmucheck, built_fmus, self_contained,
                                                                                      name, tmp_path):
    require_hiding(tmp_path)
    results = {}
    for kind, fmu, wrapper in (("plain", built_fmus[name], []), ("self-contained", self_contained[name], hidden([]))):
        out, log, scratch = tmp_path / f"{kind}.csv", tmp_path / f"{kind}.log", tmp_path / f"{kind}-unpacked"
        scratch.mkdir()
        done = subprocess.run([*wrapper, str(fmucheck), "-h", "1e-3", "-s", repr(STOP), "-t", str(scratch), "-o", str(out),
                               "-e", str(log), str(fmu)], env=bare_environment(tmp_path), capture_output=True, text=True,
                              timeout=300)
        text = log.read_text()
        assert done.returncode == 0 and "Simulation finished successfully" in text, (kind, text[-3000:])
        assert "[ERROR]" not in text and "[FATAL]" not in text, text[-3000:]
        results[kind] = list(csv.reader(out.read_text().splitlines()))
    assert len(results["plain"]) > 100 and results["self-contained"] == results["plain"]


def test_two_self_contained_fmus_in_one_process_share_one_interpreter(built_fmus, self_contained, tmp_path):
    # Instantiated at once in two threads: one loader starts its CPython, the other finds it.
    require_hiding(tmp_path)
    host = build_parallel_host(tmp_path)
    log = tmp_path / "opened.log"
    arguments = [*parallel_arguments(self_contained["Ground"], tmp_path / "a"),
                 *parallel_arguments(self_contained["HopperPlant3"], tmp_path / "b"), "50"]
    command = hidden(traced([str(host), *arguments], log) if shutil.which("strace") else [str(host), *arguments])
    done = subprocess.run(command, capture_output=True, text=True, env=bare_environment(tmp_path), timeout=120)
    assert done.returncode == 0, (done.returncode, done.stderr[-3000:])
    if shutil.which("strace"):
        libraries = {path for path in opened_files(log) if "/libpython" in path}
        assert len(libraries) == 1, libraries


def test_a_self_contained_fmu_in_a_python_host_uses_the_hosts_interpreter(built_fmus, self_contained, tmp_path):
    # fmpy in a process of its own (ended with os._exit: pythonfmu's exit-time destructor):
    # the plain FMU's numbers, and no CPython of the FMU's mapped into the process.
    code = f"""
import os, sys
import numpy as np
from fmpy import simulate_fmu
runs = [simulate_fmu(path, step_size=1e-3, stop_time={STOP}) for path in sys.argv[1:3]]
print(all(np.array_equal(runs[0][n], runs[1][n]) for n in runs[0].dtype.names), len(runs[0]))
print(sum("resources/python/lib/libpython" in line for line in open("/proc/self/maps")))
sys.stdout.flush()
os._exit(0)
"""
    done = subprocess.run([sys.executable, "-c", code, str(built_fmus["HopperPlant"]), str(self_contained["HopperPlant"])],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.split() == ["True", str(int(round(STOP / 1e-3)) + 1), "0"], done.stdout


def test_the_cli_builds_self_contained_fmus_and_keeps_them_while_fresh(monkeypatch, tmp_path):
    # One Python FMU and the C one (the whole set is built by the docs' command, run by the
    # README-command test): the flag reaches the build, and freshness tells the kinds apart.
    import fmus.packaging
    from cosim.cli import main

    chosen = tuple(spec for spec in FMUS if spec.model_name in ("ForceController", "ForceControllerC"))
    monkeypatch.setattr(fmus.packaging, "fmu_set", lambda version: chosen)
    assert main(["build", "--self-contained", "--out-dir", str(tmp_path)]) == 0
    record = zipfile.ZipFile(tmp_path / "ForceController.fmu").read("resources/python-host.txt").decode()
    assert "self_contained=1" in record, record
    stamp = (tmp_path / "ForceController.fmu").stat().st_mtime_ns
    assert main(["build", "--self-contained", "--out-dir", str(tmp_path)]) == 0
    assert (tmp_path / "ForceController.fmu").stat().st_mtime_ns == stamp  # up to date: kept
    assert main(["build", "--out-dir", str(tmp_path)]) == 0  # a plain build over it: another digest, rebuilt
    assert "self_contained" not in zipfile.ZipFile(tmp_path / "ForceController.fmu").read("resources/python-host.txt").decode()


def test_a_cpython_without_its_shared_library_cannot_make_one_and_says_what_to_do(monkeypatch, tmp_path, capsys):
    import sysconfig

    from cosim.cli import main

    real = sysconfig.get_config_var
    monkeypatch.setattr(sysconfig, "get_config_var", lambda name: str(tmp_path) if name == "LIBDIR" else real(name))
    assert main(["build", "--self-contained", "--out-dir", str(tmp_path / "out")]) == 2
    said = capsys.readouterr().err
    assert "--self-contained: a self-contained FMU carries CPython's shared library" in said and "--enable-shared" in said, said
    assert not list((tmp_path / "out").glob("*.fmu")) or all("self_contained" not in zipfile.ZipFile(p).read(
        "resources/python-host.txt").decode() for p in (tmp_path / "out").glob("*.fmu"))


@pytest.fixture(scope="module")
def carried_build(tmp_path_factory) -> Path:
    """The build folder of the exports' self-contained FMUs (the plain ones stay the session's)."""
    return tmp_path_factory.mktemp("carried-build")


def _body_heights(csv_file: Path) -> list[str]:
    rows = list(csv.reader(csv_file.read_text().splitlines(), skipinitialspace=True))
    column = next(i for i, name in enumerate(rows[0]) if name.startswith("plant::body_height"))
    return [row[column] for row in rows[1:]]


def test_an_exported_ssp_of_self_contained_fmus_runs_in_ecos_with_every_cpython_hidden(built_fmus, carried_build, tmp_path):
    from support.ecos import ecos_cli, ecos_environment

    from cosim.hopper.systems import prepare_system
    from cosim.system.ssp import PARAMETER_SET, export_ssp

    require_hiding(tmp_path)
    (tmp_path / "ecos").mkdir()
    ecos = ecos_cli(tmp_path / "ecos")
    system = prepare_system("soft", "force", step_size=1e-3, stop_time=STOP)
    heights = {}
    for kind, build, wrapper in (("plain", next(iter(built_fmus.values())).parent, []), ("carried", carried_build, None)):
        ssp = export_ssp(system, tmp_path / f"{kind}.ssp", build, self_contained=kind == "carried")
        with zipfile.ZipFile(ssp) as archive:
            inner = [n for n in archive.namelist() if n.endswith("_Ground.fmu")]
            record = zipfile.ZipFile(io.BytesIO(archive.read(inner[0]))).read("resources/python-host.txt").decode()
        assert ("self_contained=1" in record) == (kind == "carried"), record
        folder = tmp_path / kind
        folder.mkdir()
        command = [str(ecos), "simulate", "--path", str(ssp), "--stepSize", "0.001", "--stopTime", repr(STOP),
                   "--parameterSet", PARAMETER_SET]
        environment = ecos_environment(ecos.parent, {**bare_environment(folder), "TMPDIR": str(folder)})
        done = subprocess.run(command if wrapper is not None else hidden(command), cwd=folder, env=environment,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, (kind, done.stdout[-2000:], done.stderr[-2000:])
        heights[kind] = _body_heights(folder / f"{kind}.csv")
    assert len(heights["plain"]) >= round(STOP / 1e-3) - 1 and heights["carried"] == heights["plain"]


@pytest.mark.slow  # some 18 s; the exported SSP above is the exports' test of the default suite
def test_an_exported_fmu_of_self_contained_fmus_runs_in_a_c_host_with_every_cpython_hidden(hosts, built_fmus, carried_build,
                                                                                           tmp_path):
    from cosim.hopper.fmu_export import export_fmu
    from cosim.hopper.systems import prepare_system

    require_hiding(tmp_path)
    system = prepare_system("drop", "force", step_size=1e-3, stop_time=STOP)
    plain, _ = export_fmu(system, tmp_path / "Plain.fmu", next(iter(built_fmus.values())).parent)
    carried, _ = export_fmu(system, tmp_path / "Carried.fmu", carried_build, self_contained=True)
    _, expected = _run(hosts, plain, tmp_path / "plain")
    done, got = _run(hosts, carried, tmp_path / "carried", tuple(hidden([])))
    assert expected.shape[0] == round(STOP / 1e-3) + 1 and np.array_equal(got, expected)
