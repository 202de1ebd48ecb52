"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""

import sys
from pathlib import Path

import pytest

_EXIT_STATUS = {}


def pytest_collection_finish(session):
    """Start the FMU Compliance Checker's build now when a collected test uses it (it builds
    while the other tests run; see tests/support/native.py)."""
    if any("fmucheck" in getattr(item, "fixturenames", ()) for item in session.items):
        from support.native import FMUCHECK_BUILD

        FMUCHECK_BUILD.start()


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS["code"] = int(exitstatus)
    from support.native import FMUCHECK_BUILD

    FMUCHECK_BUILD.remove()


def _pytest_is_the_program() -> bool:
    program = Path(sys.argv[0])
    return program.name in ("pytest", "py.test") or (program.name == "__main__.py" and program.parent.name == "pytest")


def _remove_empty_pytest_root() -> None:
    """pytest's ``pytest-of-USER`` folder, once a passing run removed its own (the retention
    policy in pyproject.toml): gone too if nothing else is in it."""
    import getpass
    import os
    import tempfile

    try:
        os.rmdir(Path(tempfile.gettempdir()) / f"pytest-of-{getpass.getuser()}")
    except OSError:  # not empty (another run's, a failed test's), or not there
        pass


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Leave the test process as the CLI leaves (see cosim.cli.exit_skipping_library_destructors):
    pythonfmu 0.7's exit-time destructor can corrupt the heap of a process that loaded its FMUs,
    which then aborts after every result was reported. Only when pytest is the program: a tool
    that runs ``pytest.main`` in its own process (mutmut, an IDE) keeps its process."""
    _remove_empty_pytest_root()
    if "code" in _EXIT_STATUS and _pytest_is_the_program():
        from cosim.cli import exit_skipping_library_destructors

        exit_skipping_library_destructors(_EXIT_STATUS["code"])


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory) -> dict[str, Path]:
    """Fresh FMUs built from the working tree, both FMI versions: ``{"HopperPlant": path, "HopperPlant3": path, ...}``.

    With ``HOPPER_COSIM_TEST_FMUS`` set to a folder (tests/mutation.py sets one per target),
    the FMUs there that are fresh by their source digest are kept and only stale ones built:
    each mutant's test run then builds only the FMUs its mutation changed.
    """
    import os

    from fmus.packaging import build_fmus

    kept = os.environ.get("HOPPER_COSIM_TEST_FMUS")
    out = Path(kept) if kept else tmp_path_factory.mktemp("fmus")
    return {path.stem: path for path in build_fmus(out, only_stale=bool(kept), fmi_version="all")}


class Reproduction:
    """``hopper-cosim reproduce`` run once per session, in this process, with the session's
    FMUs, on the first call of :meth:`result` (inside a test's body, so that its time counts
    as that test's: mutmut's time limit for a mutant adds up the tests' bodies, not fixtures)."""

    def __init__(self, out_dir: Path, build_dir: Path) -> None:
        self._out_dir, self._build_dir, self._result = out_dir, build_dir, None

    def result(self):
        """The run's folder (``out_dir``), exit code, printed text (``out``, ``err``) and what
        :func:`support.reproduction_shape.looked_at` read of each figure (``figures``)."""
        if self._result is None:
            import contextlib
            import io
            from types import SimpleNamespace

            from support.reproduction_shape import capture

            from cosim.cli import main

            printed, said = io.StringIO(), io.StringIO()
            with pytest.MonkeyPatch.context() as patch:
                patch.setenv("HOPPER_COSIM_BUILD_DIR", str(self._build_dir))
                figures = capture(patch)
                with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(said):
                    code = main(["reproduce", "--out-dir", str(self._out_dir)])
            self._result = SimpleNamespace(out_dir=self._out_dir, code=code, out=printed.getvalue(), err=said.getvalue(),
                                           figures=figures)
        return self._result


@pytest.fixture(scope="session")
def reproduction(tmp_path_factory, built_fmus) -> Reproduction:
    """The session's one reproduction (some 20 seconds), read by the README's quick-start
    command and the reproduction's own test: in process, its figures can be looked at before
    they are written, and mutation testing credits the run to the first test that reads it."""
    return Reproduction(tmp_path_factory.mktemp("reproduction") / "reproduction", next(iter(built_fmus.values())).parent)


@pytest.fixture(scope="session")
def fmucheck() -> Path:
    """The FMU Compliance Checker's program, built from ../shared/tools/fmucheck (the test is
    skipped, with the reason, where those sources are absent)."""
    from support.native import FMUCHECK_BUILD, FMUCHECK_SCRIPT

    if not FMUCHECK_SCRIPT.exists():
        pytest.skip(f"the FMU Compliance Checker's sources are not beside this clone ({FMUCHECK_SCRIPT} is absent)")
    return FMUCHECK_BUILD.result()  # started when the session was collected (pytest_collection_finish)


@pytest.fixture(scope="session")
def oscillator_fmus(tmp_path_factory) -> dict[str, Path]:
    """The two-mass oscillator's C test FMUs, compiled once per session (tests/support/c_test_fmus.py)."""
    from support.c_test_fmus import build_oscillator_fmus

    return build_oscillator_fmus(tmp_path_factory.mktemp("oscillator"))


@pytest.fixture(scope="session")
def misbehaving_fmu(tmp_path_factory) -> Path:
    """A pythonfmu FMU that fails on purpose (see tests/support/fmu_sources/misbehaving_slave.py)."""
    from pythonfmu import FmuBuilder

    out = tmp_path_factory.mktemp("misbehaving")
    return Path(FmuBuilder.build_FMU(Path(__file__).parent / "support" / "fmu_sources" / "misbehaving_slave.py", dest=out))


@pytest.fixture(scope="session")
def foreign_controller_fmu(tmp_path_factory) -> Path:
    """A controller with other variable names and units (tests/support/fmu_sources/foreign_controller.py)."""
    from pythonfmu import FmuBuilder

    out = tmp_path_factory.mktemp("foreign")
    import controller

    return Path(FmuBuilder.build_FMU(Path(__file__).parent / "support" / "fmu_sources" / "foreign_controller.py", dest=out,
                                     project_files=[Path(controller.__file__).parent]))


class FmuHandle:
    """A raw fmpy FMU2Slave with a logger that records messages (for call-sequence tests)."""

    def __init__(self, path: Path, name: str = "unit", guid: str | None = None):
        from fmpy import calloc, extract, free, read_model_description
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        self.description = read_model_description(str(path))
        self.directory = extract(str(path))
        self.messages: list[tuple[int, str]] = []
        self.vr = {v.name: v.valueReference for v in self.description.modelVariables}
        self.fmu = FMU2Slave(guid=guid or self.description.guid, unzipDirectory=self.directory,
                             modelIdentifier=self.description.coSimulation.modelIdentifier, instanceName=name)
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: self.messages.append((status, msg.decode())))
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.callbacks = callbacks
        try:
            self.fmu.instantiate(callbacks=callbacks, loggingOn=True)
        except Exception:
            import shutil

            shutil.rmtree(self.directory, ignore_errors=True)
            raise

    def initialize(self, **reals):
        if reals:
            self.fmu.setReal([self.vr[k] for k in reals], list(reals.values()))
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def close(self):
        import shutil

        try:
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self.directory, ignore_errors=True)


@pytest.fixture
def fmu_handle():
    handles = []

    def open_handle(path, name="unit", guid=None):
        handle = FmuHandle(path, name, guid)
        handles.append(handle)
        return handle

    yield open_handle
    for handle in handles:
        handle.close()
