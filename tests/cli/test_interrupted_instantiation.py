"""A Ctrl-C during an FMU's instantiation is held until the instantiation returns, then ends the
command as any Ctrl-C does (exit 130), with every instance freed.

pythonfmu's fmi2Instantiate runs the FMU's Python code under a C++ layer that does not survive
a KeyboardInterrupt raised inside it: an in-process sweep interrupted there died of SIGSEGV
(once in about 150 Ctrl-Cs, CPython 3.11.2; the traceback ended in fmpy's fmi2Instantiate).
Here the signal is sent from inside the instantiation itself, so it lands there every time.
"""

from __future__ import annotations

import os
import signal
import time

import pytest

from cosim.cli import main
from cosim.fmi.fmi2 import Fmu2Component
from cosim.fmi.fmi3 import Fmu3Component


@pytest.mark.parametrize(("component", "version"), [(Fmu2Component, "2"), (Fmu3Component, "3")])
def test_a_ctrl_c_inside_an_instantiation_waits_for_it_then_stops_the_sweep(component, version, built_fmus, monkeypatch, tmp_path,
                                                                           capsys):
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(next(iter(built_fmus.values())).parent))
    instantiate, free = component.instantiate, component.free
    finished, freed = [], []

    def interrupted_instantiate(self):
        if not finished:
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C, delivered while the FMU's code runs
            time.sleep(0.05)  # Python code after it: where a KeyboardInterrupt would be raised
        instantiate(self)
        finished.append(self.name)

    def counted_free(self):
        freed.append(self.name)
        free(self)

    monkeypatch.setattr(component, "instantiate", interrupted_instantiate)
    monkeypatch.setattr(component, "free", counted_free)
    code = main(["sweep", "random", "--terrain-seeds", "0..3", "--processes", "1", "--fmi-version", version,
                 "--out-dir", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 130, err
    assert "hopper-cosim: interrupted" in err
    # The interrupted instantiation ran to its end, and only it: the sweep stopped after it.
    assert finished == ["plant"]
    assert sorted(freed) == sorted(finished)
    assert not (tmp_path / "out" / "sweep.csv").exists()
