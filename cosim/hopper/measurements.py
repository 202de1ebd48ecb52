"""When the predictive law's measurements were taken: a step late under Jacobi coupling.

With the Sensors FMU in between they would be two steps late (each Jacobi connection holds a
value one step), which the law cannot predict over (it keeps one held torque): that
combination is refused. So is the adaptive law under Jacobi: it dates its measurements at the
communication point (its estimators time touchdowns and liftoffs from them)."""

from __future__ import annotations

from cosim.fmi.builtin import fmi2_name
from cosim.system.controllers import CONTROLLERS
from cosim.system.overrides import Overrides
from cosim.system.spec import SystemSpec

__all__ = ["PREDICTIVE_FMU", "ADAPTIVE_FMU", "DELAY_PARAMETER", "measurement_dating", "date_measurements"]

# The predictive and adaptive laws' FMUs (from the one controller table), and the parameter that
# tells the predictive law its measurements come a step late.
PREDICTIVE_FMU = CONTROLLERS["predictive"].fmu
ADAPTIVE_FMU = CONTROLLERS["adaptive"].fmu
DELAY_PARAMETER = "measurement_delay_steps"
_WHY = "the jacobi coupling (measurements one step late)"


def measurement_dating(system: SystemSpec, overrides: Overrides, coupling: str) -> Overrides:
    """The start values that date the measurements of ``system`` once ``overrides`` apply:
    ``measurement_delay_steps = 1`` on every predictive-law component that does not set it, when
    ``coupling`` hands each component the outputs of the previous point (Jacobi, and the
    parallel container of ``export-fmu``). The law then predicts its measurements to the present
    instead of taking them for current. Empty for any other coupling."""
    if coupling != "jacobi":
        return Overrides()
    from cosim.errors import SystemDescriptionError
    from cosim.hopper.sensors import has_sensors

    adaptive = [c.name for c in system.components if fmi2_name(overrides.fmu_of(c)) == ADAPTIVE_FMU]
    if adaptive:
        raise SystemDescriptionError(f"the adaptive law ({', '.join(adaptive)}) under the jacobi coupling: its estimators date the "
                                     f"measurements at the communication point, and under jacobi they come one step late; "
                                     f"use --coupling gauss-seidel (or the predictive law, which predicts over the late step)")
    predictive = [c.name for c in system.components if fmi2_name(overrides.fmu_of(c)) == PREDICTIVE_FMU]
    if predictive and has_sensors(system):
        raise SystemDescriptionError(f"the predictive law ({', '.join(predictive)}) behind the sensors under the jacobi coupling: "
                                     f"its measurements would be two steps late, and it predicts over one held step only; "
                                     f"use --coupling gauss-seidel with --sensors")
    return Overrides(starts={f"{c.name}.{DELAY_PARAMETER}": (1, _WHY) for c in system.components
                             if fmi2_name(overrides.fmu_of(c)) == PREDICTIVE_FMU and DELAY_PARAMETER not in overrides.start_of(c)})


def date_measurements(system: SystemSpec, coupling: str) -> SystemSpec:
    """``system`` with its predictive-law measurements dated for ``coupling`` (see
    :func:`measurement_dating`)."""
    dating = measurement_dating(system, Overrides(), coupling)
    return system.with_overrides(dating) if dating.starts else system
