"""Our Python FMUs in a native host with a bare environment (no LD_PRELOAD, PYTHONPATH,
PYTHONHOME or virtualenv): plain C hosts of ours run each one's FMI 2 (and, for the FMI 3 set,
FMI 3) calling sequence and give fmpy's numbers, and every way of lacking the right Python is a
logged message and a NULL instance, never a crash."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from support.native import PYTHON_FMI3_FMUS, PYTHON_FMUS, build_host, run_in_host, with_record


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    return build_host(tmp_path_factory.mktemp("host"))


@pytest.fixture(scope="module")
def host3(tmp_path_factory):
    return build_host(tmp_path_factory.mktemp("host3"), fmi_version=3)


@pytest.mark.parametrize("name", PYTHON_FMUS + PYTHON_FMI3_FMUS)
def test_each_python_fmu_runs_in_a_plain_c_host_with_fmpys_numbers(host, host3, built_fmus, name, tmp_path):
    from fmpy import simulate_fmu

    done, columns = run_in_host(host3 if name in PYTHON_FMI3_FMUS else host, built_fmus[name], tmp_path)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    ours = np.loadtxt(io.StringIO(done.stdout), delimiter=",", ndmin=2)
    theirs = simulate_fmu(str(built_fmus[name]), step_size=1e-3, output_interval=1e-3, stop_time=1.0, output=columns)
    assert ours.shape == (1001, 1 + len(columns)) and len(theirs) == 1001
    assert np.array_equal(ours[:, 0], theirs["time"])
    for position, column in enumerate(columns, 1):
        assert np.array_equal(ours[:, position], theirs[column].astype(float)), column


def test_the_random_terrain_finds_numpy_where_the_build_found_it(host, built_fmus, tmp_path):
    # Only the ground's random scenario imports numpy; the build recorded where it was.
    import zipfile

    record = zipfile.ZipFile(built_fmus["Ground"]).read("resources/python-host.txt").decode()
    assert "modules=numpy" in record
    done, _ = run_in_host(host, built_fmus["Ground"], tmp_path)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("name", ["Ground", "Ground3"])
def test_the_random_terrain_in_a_c_host_ends_cleanly_every_time(host, host3, built_fmus, name, tmp_path):
    # pythonfmu's library released its interpreter state at exit after the C++ runtime had
    # destroyed it (valgrind: finalizePythonInterpreter reading a freed block), corrupting the
    # heap: every run of the random terrain then aborted at exit ("free(): corrupted unsorted
    # chunks", in libgfortran's clean-up), after its results. The loader releases it first.
    from fmpy import read_model_description

    number = next(v for v in read_model_description(str(built_fmus[name])).modelVariables if v.name == "scenario_number")
    for run in range(5):
        done, _ = run_in_host(host3 if name.endswith("3") else host, built_fmus[name], tmp_path / str(run), stop=0.05,
                              starts=(f"i{number.valueReference}=3",))
        assert done.returncode == 0, (run, done.returncode, done.stderr[-2000:])


def _refused(host, fmu, tmp_path, environment=None):
    from support.native import bare_environment

    done, _ = run_in_host(host, fmu, tmp_path, environment={**bare_environment(tmp_path), **(environment or {})})
    assert done.returncode == 3, (done.returncode, done.stderr)  # fmi2Instantiate returned NULL: no crash
    assert "Traceback" not in done.stderr
    return done.stderr


def test_no_cpython_found_is_a_message_and_no_instance(host, built_fmus, tmp_path):
    fmu = with_record(built_fmus["ForceController"], tmp_path / "Elsewhere.fmu",
                      library="/nonexistent/lib/libpython3.11.so.1.0", soname="libpython3.99.so.1.0")
    said = _refused(host, fmu, tmp_path)
    assert "needs the CPython 3.11 shared library it was built with; not found" in said
    assert "/nonexistent/lib/libpython3.11.so.1.0" in said and "set HOPPER_COSIM_LIBPYTHON" in said


def test_a_library_the_user_names_must_exist(host, built_fmus, tmp_path):
    said = _refused(host, built_fmus["ForceController"], tmp_path, {"HOPPER_COSIM_LIBPYTHON": "/nowhere/libpython3.11.so"})
    assert "tried: /nowhere/libpython3.11.so;" in said


def test_another_cpython_minor_version_is_a_message_and_no_instance(host, built_fmus, tmp_path):
    # The FMU says it was built for 3.10; the CPython it finds is this one (3.11).
    fmu = with_record(built_fmus["HopperPlant"], tmp_path / "Old.fmu", version="3.10")
    said = _refused(host, fmu, tmp_path)
    assert "is CPython 3.11" in said and "this FMU was built for CPython 3.10" in said and "HOPPER_COSIM_LIBPYTHON" in said


def test_a_missing_package_is_a_message_and_no_instance(host, built_fmus, tmp_path):
    import sys
    import sysconfig

    fmu = with_record(built_fmus["Ground"], tmp_path / "Needy.fmu", modules="hopper_cosim_no_such_package")
    said = _refused(host, fmu, tmp_path)
    assert "needs the Python package hopper_cosim_no_such_package" in said and "HOPPER_COSIM_PYTHONPATH" in said
    # The message names the CPython that tried, and a fix that works for it: this one takes pip.
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    assert f"which CPython {version} (" in said and f"home {sys.base_prefix})" in said, said
    if not (Path(sysconfig.get_paths()["stdlib"]) / "EXTERNALLY-MANAGED").exists():
        assert f"{sys.base_prefix}/bin/python{version} -m pip install hopper_cosim_no_such_package" in said, said


def test_a_missing_package_on_debians_python_names_its_package_not_pip(host, built_fmus, tmp_path):
    # Debian refuses pip on its own Python (EXTERNALLY-MANAGED): the advice is its package, or the variable.
    import sys

    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    library = Path(f"/usr/lib/x86_64-linux-gnu/libpython{version}.so.1.0")
    marker = Path(f"/usr/lib/python{version}/EXTERNALLY-MANAGED")
    if not (library.exists() and marker.exists()):
        pytest.skip(f"no Debian CPython {version} with its shared library here ({library}, {marker})")
    fmu = with_record(built_fmus["Ground"], tmp_path / "Debian.fmu", modules="hopper_cosim_no_such_package",
                      library=str(library), home="/usr", executable=f"/usr/bin/python{version}", paths="")
    said = _refused(host, fmu, tmp_path)
    assert f"which CPython {version} ({library}, home /usr) cannot import" in said, said
    assert f"that Python is the system's ({marker}: pip refuses to install into it)" in said
    assert "apt install python3-hopper-cosim-no-such-package" in said and "HOPPER_COSIM_PYTHONPATH" in said
    assert "-m pip install" not in said


def _numpy_less_virtualenv(folder: Path) -> Path:
    """A virtualenv without numpy (nor pip), as a user's may be, made from the CPython of the build."""
    import subprocess
    import sys

    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(folder)], check=True, capture_output=True)
    return folder / "bin"


@pytest.mark.parametrize("model, host_name", [("Ground", "host"), ("Ground3", "host3")])
def test_a_virtualenv_first_on_path_leaves_the_fmu_the_python_it_was_built_with(request, built_fmus, tmp_path, model,
                                                                                  host_name):
    # CPython embedded without a program name looks for "python3" on PATH and adopts the
    # virtualenv it finds: there, no numpy. With no folder recorded for numpy, only the build's
    # own environment (the recorded interpreter's) has it.
    fmu = with_record(built_fmus[model], tmp_path / f"{model}.fmu", paths="")
    environment = {"PATH": f"{_numpy_less_virtualenv(tmp_path / 'venv')}:/usr/bin:/bin", "HOME": str(tmp_path)}
    done, _ = run_in_host(request.getfixturevalue(host_name), fmu, tmp_path, environment=environment, stop=0.01)
    assert done.returncode == 0, done.stderr
    assert "Warning" not in done.stderr and "is gone" not in done.stderr, done.stderr


def test_the_build_interpreter_gone_is_a_warning_and_its_home_runs_the_fmu(host, built_fmus, tmp_path):
    fmu = with_record(built_fmus["Ground"], tmp_path / "Moved.fmu", executable="/nonexistent/venv/bin/python3")
    done, _ = run_in_host(host, fmu, tmp_path, stop=0.01)
    assert done.returncode == 0, done.stderr
    assert "1 logStatusWarning: the interpreter this FMU was built with, /nonexistent/venv/bin/python3, is gone: running the " \
           "CPython of home" in done.stderr, done.stderr


def test_a_recorded_package_folder_gone_is_a_warning_and_the_interpreter_looks_for_it(host, built_fmus, tmp_path):
    # numpy is still where the build's interpreter finds it (its environment), so the FMU runs.
    fmu = with_record(built_fmus["Ground"], tmp_path / "Pruned.fmu", paths="/nonexistent/site-packages")
    done, _ = run_in_host(host, fmu, tmp_path, stop=0.01)
    assert done.returncode == 0, done.stderr
    assert "1 logStatusWarning: the folder /nonexistent/site-packages, where the build found numpy, is gone" in done.stderr


def test_an_fmi3_fmu_without_its_python_is_a_message_and_no_instance(host3, built_fmus, tmp_path):
    # The FMI 3 calling sequence takes the loader's failure path as the FMI 2 one does.
    fmu = with_record(built_fmus["HopperPlant3"], tmp_path / "Old3.fmu", version="3.10")
    done, _ = run_in_host(host3, fmu, tmp_path)
    assert done.returncode == 3, (done.returncode, done.stderr)  # fmi3InstantiateCoSimulation returned NULL
    assert "this FMU was built for CPython 3.10" in done.stderr and "Traceback" not in done.stderr
