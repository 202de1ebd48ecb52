"""The monolithic reference: the hopper as one stiff ODE, solved with located events.

:mod:`.model` writes the equations, :mod:`.events` the segment ends, :mod:`.simulate` runs the
segments, :mod:`.columns` names the results as the co-simulation does.
"""

from cosim.analysis.reference.columns import CONTROLLER_COLUMNS, GROUND_COLUMNS, PLANT_COLUMNS
from cosim.analysis.reference.simulate import ReferenceOptions, simulate_reference

__all__ = ["ReferenceOptions", "simulate_reference", "PLANT_COLUMNS", "GROUND_COLUMNS", "CONTROLLER_COLUMNS"]
