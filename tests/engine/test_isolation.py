"""Isolated components: an FMU hosted in a child process crashes, aborts, exits or hangs without
taking the master along; the run fails as any step failure does, with the samples so far; and
an isolated FMU gives the numbers it gives in process."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from support.c_test_fmus import FAULT_MODES, build_faulty_fmu
from support.commands import console

from cosim.engine.master import Master
from cosim.errors import StepFailedError, SystemDescriptionError
from cosim.fmi.isolation import IsolatedComponent
from cosim.hopper.systems import prepare_system
from cosim.system.spec import load_system

# What the step failure says of each way of failing.
CAUSES = {"segfault": "(SIGSEGV)", "abort": "(SIGABRT)", "hang": "the process hosting the FMU was killed", "exit": "(exit code 3)"}


@pytest.fixture(scope="module")
def faulty(tmp_path_factory) -> dict[int, Path]:
    folder = tmp_path_factory.mktemp("faulty")
    return {version: build_faulty_fmu(version, folder / str(version)) for version in (2, 3)}


def faulty_system(tmp_path: Path, fmu: Path, mode: str, isolate: bool = True, fail_at: float = 0.5):
    path = tmp_path / f"faulty-{mode}.toml"
    path.write_text(f'[experiment]\nstop = 1.0\nstep = 0.1\n\n[[components]]\nname = "faulty"\nfmu = "{fmu}"\n'
                    f'isolate = {str(isolate).lower()}\nstart = {{ fail_at = {fail_at}, mode = {FAULT_MODES[mode]} }}\n')
    return load_system(path)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is dead too (its parent has not waited for it yet).
    return Path(f"/proc/{pid}/stat").read_text().split(") ")[1][0] != "Z"


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("mode", ["segfault", "abort", "hang", "exit"])
def test_a_failing_isolated_fmu_is_a_step_failure_with_the_samples_so_far(tmp_path, faulty, version, mode):
    master = Master(faulty_system(tmp_path, faulty[version], mode), step_timeout=1.0 if mode == "hang" else None)
    started = time.monotonic()
    with pytest.raises(StepFailedError) as raised:
        master.run()
    error = raised.value
    assert (error.instance, error.call, error.time, error.status) == ("faulty", "doStep", pytest.approx(0.4), None)
    assert CAUSES[mode] in error.detail, error.detail
    # The samples of every finished step: 0 to 0.4 s, the counter one per step.
    assert error.result.time[-1] == pytest.approx(0.4)
    np.testing.assert_array_equal(error.result["faulty.counter"], np.arange(5.0))
    assert time.monotonic() - started < 10
    assert master.components["faulty"].pid is None  # freed, its process waited for


@pytest.mark.parametrize("version", [2, 3])
def test_an_isolated_fmu_gives_its_in_process_numbers(tmp_path, faulty, version):
    isolated = Master(faulty_system(tmp_path, faulty[version], "none")).run()
    in_process = Master(faulty_system(tmp_path, faulty[version], "none", isolate=False)).run()
    np.testing.assert_array_equal(isolated["faulty.counter"], in_process["faulty.counter"])
    assert isolated["faulty.counter"][-1] == 10.0


@pytest.mark.parametrize("scenario", ["drop", "soft"])
def test_the_hopper_with_its_plant_and_controller_isolated_is_bit_identical(built_fmus, monkeypatch, scenario):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))
    in_process = Master(prepare_system(scenario))
    expected = in_process.run()
    assert in_process.stepping == "compiled"
    isolated = Master(prepare_system(scenario, isolate=("plant", "controller")))
    result = isolated.run()
    assert isolated.stepping == "python" and "isolated in a process of its own" in isolated.stepping_reason
    assert list(result.columns) == list(expected.columns)
    for name in expected.columns:
        np.testing.assert_array_equal(result[name], expected[name], err_msg=name)


def test_isolation_is_asked_in_the_file_on_the_command_line_and_kept_by_ssp(tmp_path, faulty, built_fmus, monkeypatch):
    from cosim.system.ssp import export_ssp, load_ssp

    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))
    system = prepare_system("drop", isolate=("plant",))
    assert [c.name for c in system.components if c.isolate] == ["plant"]
    archive = export_ssp(system, tmp_path / "drop.ssp")
    back = load_ssp(archive)
    assert [c.name for c in back.components if c.isolate] == ["plant"]
    assert not any(c.isolate for c in load_ssp(export_ssp(prepare_system("drop"), tmp_path / "plain.ssp")).components)
    with pytest.raises(SystemDescriptionError, match=r"--isolate plnt: no component 'plnt' \(did you mean 'plant'\?\)"):
        prepare_system("drop", isolate=("plnt",))
    bad = tmp_path / "bad.toml"
    bad.write_text(f'[experiment]\nstop = 1.0\n\n[[components]]\nname = "f"\nfmu = "{faulty[2]}"\nisolate = "yes"\n')
    with pytest.raises(SystemDescriptionError, match="isolate = 'yes' must be true or false"):
        load_system(bad)


def test_an_isolated_host_leaves_when_its_master_is_killed_even_inside_a_hung_step(tmp_path, faulty):
    # A master whose isolated FMU hangs in its first doStep (asked from a thread), that says
    # its host's pid and waits to be killed: the host, stuck in C, must notice by itself.
    script = (f"import sys, threading, time; sys.path[:0] = {[str(Path(__file__).parents[1])]!r}\n"
              "from cosim.fmi.isolation import IsolatedComponent\n"
              f"c = IsolatedComponent('faulty', {str(faulty[2])!r}); c.instantiate(); c.setup_experiment(0.0, 1.0)\n"
              f"c.writer(['fail_at', 'mode'])([0.0, {FAULT_MODES['hang']}]); c.enter_initialization(); c.exit_initialization()\n"
              "threading.Thread(target=c.do_step, args=(0.0, 0.1), daemon=True).start(); time.sleep(0.5)\n"
              "print(c.pid, flush=True); time.sleep(600)\n")
    master = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, env={**os.environ, "TMPDIR": str(tmp_path)})
    host = int(master.stdout.readline())
    assert alive(host)
    master.kill()
    master.wait()
    deadline = time.monotonic() + 5
    while alive(host) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not alive(host), "the isolated host outlived its master by 5 s"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("hopper-cosim-") and str(host) in p.name]


def test_run_keeps_the_samples_of_an_isolated_crash_and_in_process_a_hang_ends_the_run(tmp_path, faulty):
    environment = {**os.environ, "TMPDIR": str(tmp_path)}

    def run(system, *options):
        return subprocess.run([console(), "run", "--system", str(system), *options, "--output", str(tmp_path / "out.csv")],
                              capture_output=True, text=True, timeout=120, env=environment)

    faulty_system(tmp_path, faulty[2], "segfault")
    crashed = run(tmp_path / "faulty-segfault.toml")
    assert crashed.returncode == 1, crashed.stderr
    assert "faulty: doStep failed at t = 0.4 s: the process hosting the FMU ended (SIGSEGV)" in crashed.stderr
    kept = (tmp_path / "out.incomplete.csv").read_text().splitlines()
    assert kept[0].startswith("# INCOMPLETE") and kept[-1].startswith("0.4,4")
    (tmp_path / "out.incomplete.csv").unlink()
    # In process a native FMU stuck in C cannot be interrupted: the time limit ends the process,
    # after saving what it has.
    faulty_system(tmp_path, faulty[2], "hang", isolate=False)
    hung = run(tmp_path / "faulty-hang.toml", "--step-timeout", "0.5")
    assert hung.returncode == 1, hung.stderr
    assert "no answer within the per-step limit of 0.5 s, and native code in this process cannot be interrupted" in hung.stderr
    assert (tmp_path / "out.incomplete.csv").read_text().splitlines()[-1].startswith("0.4,4")
    # ... and a segfault in process ends it, which is what isolation is for.
    faulty_system(tmp_path, faulty[2], "segfault", isolate=False)
    assert run(tmp_path / "faulty-segfault.toml").returncode == -11


def test_an_isolated_component_is_refused_for_recorded_signals(tmp_path):
    data = tmp_path / "signals.csv"
    data.write_text("time,u\n0,1\n1,2\n")
    system = tmp_path / "data.toml"
    system.write_text(f'[experiment]\nstop = 1.0\n\n[[components]]\nname = "d"\nfmu = "data:{data}"\nisolate = true\n')
    with pytest.raises(SystemDescriptionError, match="recorded signals"):
        Master(load_system(system))


def test_an_isolated_component_describes_the_fmu_without_loading_it(faulty):
    component = IsolatedComponent("faulty", faulty[3])
    assert set(component.variables) == {"time", "fail_at", "counter", "mode"}
    assert component.pid is None
    component.free()  # before instantiate: nothing to do


@pytest.mark.parametrize("behaviour, status, said", [(1, 2, "refusing the step at t = 0.2"), (2, 4, "deliberate failure at t = 0.2")])
def test_an_isolated_fmus_failure_comes_back_whole(misbehaving_fmu, behaviour, status, said):
    """The error an FMU returns in its own process crosses the pipe as it is in process: the
    call, the time, the status and the FMU's log."""
    from cosim.system.spec import ComponentSpec, Experiment, SystemSpec

    spec = SystemSpec((ComponentSpec("bad", str(misbehaving_fmu), {"behaviour": behaviour, "fail_time": 0.2}, isolate=True),),
                      (), Experiment(0.0, 1.0, 0.1))
    with pytest.raises(StepFailedError) as failure:
        Master(spec).run()
    error = failure.value
    assert (error.instance, error.call, error.time, error.status) == ("bad", "doStep", pytest.approx(0.2), status)
    assert any(said in line for line in error.log), error.log
    assert str(error).startswith(f"bad: doStep failed at t = {error.time!r} s: status {status}\n  FMU log: ")


def test_an_isolated_component_refuses_calls_before_it_is_instantiated_and_after_it_is_freed(faulty):
    from cosim.errors import ComponentError

    component = IsolatedComponent("faulty", faulty[2])
    with pytest.raises(ComponentError, match=r"^faulty: doStep failed at t = 0.0 s: not instantiated$") as refused:
        component.do_step(0.0, 0.1)
    assert (refused.value.call, refused.value.status) == ("doStep", None)
    component.instantiate()
    pid = component.pid
    component.setup(0.0, 1.0)
    component.exit_initialization()
    assert component.do_step(0.0, 0.1) == 0
    component.free()
    assert not alive(pid)
    component.free()  # twice: nothing more to do


def test_a_killed_host_is_named_in_the_next_call_with_the_time_of_the_last_one(faulty):
    """After the child dies between calls, the next call says so: the FMI call it was, the
    time the component was at (here the experiment's start) and the signal; its log so far."""
    import signal

    from cosim.errors import ComponentError

    component = IsolatedComponent("faulty", faulty[2])
    try:
        component.instantiate()
        component.setup_experiment(0.25, 1.0)
        write = component.writer(["fail_at"])
        os.kill(component.pid, signal.SIGKILL)
        with pytest.raises(ComponentError) as raised:
            for _ in range(100):  # the write is not answered: the pipe reports the death only once it is closed
                write([0.5])
                time.sleep(0.01)
        assert (raised.value.call, raised.value.time) == ("set values", 0.25)
        with pytest.raises(ComponentError) as raised:
            component.enter_initialization()
        error = raised.value
        assert (error.instance, error.call, error.time, error.status) == ("faulty", "enterInitializationMode", 0.25, None)
        assert "the process hosting the FMU ended (SIGKILL)" in error.detail
        assert component.log_messages() == []
        with pytest.raises(ComponentError) as raised:  # the death known now: said at once, of every call
            write([0.5])
        assert (raised.value.call, raised.value.time) == ("set values", 0.25)
    finally:
        component.free()
    assert component.pid is None


def test_the_log_of_a_failed_call_outlives_the_host(misbehaving_fmu):
    """The FMU's log sent with an error is kept: after the child is gone it is still there."""
    import signal

    from cosim.errors import ComponentError

    component = IsolatedComponent("bad", misbehaving_fmu)
    try:
        component.instantiate()
        write = component.writer(["behaviour", "fail_time"])
        component.setup(0.0, 1.0)
        write([1, 0.1])
        component.exit_initialization()
        with pytest.raises(ComponentError) as raised:
            for n in range(5):
                component.do_step(0.1 * n, 0.1)
        said = raised.value.log
        assert any("refusing the step" in line for line in said), said
        os.kill(component.pid, signal.SIGKILL)
        component._process.wait()
        assert component.log_messages() == said
    finally:
        component.free()
