"""Every command that takes --controller offers every controller of the one table."""

from __future__ import annotations

import pytest

from cosim.cli import main
from cosim.system.presets import CONTROLLERS


@pytest.mark.parametrize("command", ["run", "sweep", "export-ssp"])
def test_help_lists_every_controller(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert all(name in text for name in CONTROLLERS) and "force-c3" in text
