"""An adapter's FMU class instantiated in process (no build), for the tests that step it directly."""

from __future__ import annotations

__all__ = ["initialized"]


def initialized(slave_class, **values):
    """An instance of ``slave_class`` with ``values`` set as attributes, set up at time 0 and
    through initialization mode, ready for its first ``do_step``."""
    slave = slave_class(instance_name="test")
    for name, value in values.items():
        setattr(slave, name, value)
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    return slave
