"""Other tools' native programs run our FMUs in a bare environment: the ecos command-line
simulator (C++, shipped in the ecospy wheel) runs the exported soft SSP and the one-FMU export,
with its FMUs stepped in parallel threads and in one thread, and the soft run with noisy sensors,
and gives our Jacobi run's values at every sample to the 6 decimals its CSV prints; the FMU Compliance Checker (built from
../shared/tools/fmucheck) simulates each Python FMU 20 times in a row without an error."""

from __future__ import annotations

import csv
import subprocess
from pathlib import Path

import numpy as np
import pytest
from support.ecos import ecos_cli, ecos_environment
from support.native import PYTHON_FMUS, bare_environment

from cosim.engine.master import Master
from cosim.hopper.systems import prepare_system
from cosim.system.ssp import PARAMETER_SET, export_ssp

STEP, STOP = 1e-3, 1.0


@pytest.fixture(scope="module")
def ecos(tmp_path_factory) -> Path:
    """The ecos CLI from the ecospy wheel, with its execute bits and the tbb wheel's library (tests/support/ecos.py)."""
    return ecos_cli(tmp_path_factory.mktemp("ecos"))


def _ecos_run(ecos: Path, model: Path, folder: Path, parallel: bool, *options: str) -> dict[str, np.ndarray]:
    # TMPDIR only keeps ecos's SSP extraction in the test's folder (it leaves it behind); it
    # plays no part in finding Python.
    environment = ecos_environment(ecos.parent, {**bare_environment(folder), "TMPDIR": str(folder)})
    command = [str(ecos), "simulate", "--path", str(model), "--stepSize", repr(STEP), "--stopTime", repr(STOP), *options]
    done = subprocess.run(command + ([] if parallel else ["--noParallel"]), cwd=folder, env=environment,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    with open(folder / f"{model.stem}.csv") as stream:
        rows = list(csv.reader(stream, skipinitialspace=True))
    return {name: np.array([float(row[i]) for row in rows[1:]]) for i, name in enumerate(rows[0]) if name.endswith("[REAL]")}


def _jacobi(system):
    return Master(system.with_experiment(coupling="jacobi", stop=STOP)).run()


def _same_to_the_printed_digits(theirs: np.ndarray, ours: np.ndarray) -> None:
    # ecos prints %f: 6 decimals. Its clock sums floats, so it may stop one step short of STOP.
    assert len(theirs) >= round(STOP / STEP) - 1
    assert np.abs(theirs - ours[:len(theirs)]).max() <= 0.5e-6 + 1e-12


@pytest.mark.parametrize("parallel", [True, False], ids=["threads", "one-thread"])
def test_ecos_cli_runs_the_exported_soft_ssp(ecos, built_fmus, tmp_path, parallel):
    build = next(iter(built_fmus.values())).parent
    system = prepare_system("soft", "force", step_size=STEP)
    ssp = export_ssp(system, tmp_path / "soft.ssp", build)
    columns = _ecos_run(ecos, ssp, tmp_path, parallel, "--parameterSet", PARAMETER_SET)
    ours = _jacobi(system)
    # Row k of ecos's CSV is after its k-th step (its first row is the start).
    _same_to_the_printed_digits(columns["plant::body_height[REAL]"], ours["plant.body_height"])


def test_ecos_cli_runs_the_hopper_with_noisy_sensors(ecos, built_fmus, tmp_path):
    # The Sensors FMU in a native host: the same seeded noise and quantization as our Jacobi run.
    build = next(iter(built_fmus.values())).parent
    system = prepare_system("soft", "force", step_size=STEP, sensors=True,
                            assignments=["sensors.spring_deflection_noise=5e-5", "sensors.encoder_counts=4096"])
    ssp = export_ssp(system, tmp_path / "sensed.ssp", build)
    columns = _ecos_run(ecos, ssp, tmp_path, False, "--parameterSet", PARAMETER_SET)
    ours = _jacobi(system)
    _same_to_the_printed_digits(columns["sensors::measured_spring_deflection[REAL]"], ours["sensors.measured_spring_deflection"])
    _same_to_the_printed_digits(columns["plant::body_height[REAL]"], ours["plant.body_height"])


@pytest.mark.parametrize("parallel", [True, False], ids=["threads", "one-thread"])
def test_ecos_cli_runs_the_one_fmu_export(ecos, built_fmus, tmp_path, parallel):
    from cosim.hopper.fmu_export import export_fmu

    build = next(iter(built_fmus.values())).parent
    system = prepare_system("soft", "force", step_size=STEP, coupling="jacobi")
    fmu, _ = export_fmu(system, tmp_path / "Hopper.fmu", build)
    columns = _ecos_run(ecos, fmu, tmp_path, parallel)
    _same_to_the_printed_digits(columns["instance::plant.body_height[REAL]"], _jacobi(system)["plant.body_height"])


def test_an_fmu_after_the_first_finds_its_packages_too(ecos, built_fmus, tmp_path):
    # The plant, first in the SSP, starts the interpreter; the ground comes second and must
    # still get the folders its record names. Here it says it needs fmpy, which this
    # virtualenv has and the base interpreter the FMUs run on does not.
    import sys
    import zipfile

    from support.native import with_record

    base = Path(sys.base_prefix) / "bin" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    if subprocess.run([str(base), "-c", "import fmpy"], capture_output=True).returncode == 0:
        pytest.skip(f"{base} imports fmpy itself: it cannot show that the recorded folder is added")
    build = next(iter(built_fmus.values())).parent
    system = prepare_system("soft", "force", step_size=STEP)
    exported = export_ssp(system, tmp_path / "exported.ssp", build)
    ssp = tmp_path / "needy.ssp"
    with zipfile.ZipFile(exported) as source, zipfile.ZipFile(ssp, "w") as copy:
        for item in source.infolist():
            data = source.read(item.filename)
            if item.filename.endswith("_Ground.fmu"):
                (tmp_path / "ground.fmu").write_bytes(data)
                data = with_record(tmp_path / "ground.fmu", tmp_path / "needy.fmu", modules="numpy,fmpy").read_bytes()
            copy.writestr(item, data)
    columns = _ecos_run(ecos, ssp, tmp_path, False, "--parameterSet", PARAMETER_SET)
    _same_to_the_printed_digits(columns["plant::body_height[REAL]"], _jacobi(system)["plant.body_height"])


@pytest.mark.parametrize("name", PYTHON_FMUS)
def test_the_compliance_checker_simulates_each_python_fmu_20_times(fmucheck, built_fmus, name, tmp_path):
    # Twenty runs: an interpreter finalized at exit from freed memory crashed about half the
    # runs of the ground before our loader (exit 134 after the results were written). Two at a
    # time (each is its own process), as many as the machine has cores.
    from concurrent.futures import ThreadPoolExecutor

    def check(run: int):
        log, out = tmp_path / f"{run}.log", tmp_path / f"{run}.csv"
        done = subprocess.run([str(fmucheck), "-h", repr(STEP), "-s", repr(STOP), "-o", str(out), "-e", str(log), str(built_fmus[name])],
                              env=bare_environment(tmp_path), capture_output=True, text=True, timeout=120)
        return run, log, out, done

    with ThreadPoolExecutor(max_workers=2) as pool:
        checked = list(pool.map(check, range(20)))
    for run, log, out, done in checked:
        text = log.read_text()
        assert done.returncode == 0, f"run {run}: exit {done.returncode}\n{text[-3000:]}"
        assert "Simulation finished successfully" in text and "[ERROR]" not in text and "[FATAL]" not in text, text[-3000:]
        assert float(out.read_text().splitlines()[-1].split(",")[0]) == pytest.approx(STOP), run  # it reached the stop time
