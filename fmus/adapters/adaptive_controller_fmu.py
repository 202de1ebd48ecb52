"""FMU adapter of the adaptive force controller (``AdaptiveController.fmu``): FMI glue around
:class:`controller.AdaptiveForceController`.

The same inputs and the same first outputs as ``PredictiveController.fmu`` (so either plugs into
the same system), the estimators' settings as parameters, and every estimate as an output, so a
user can plot what the law believes. The calling sequence, the commit in ``do_step`` and the
state (the estimators' memory and the predictive law's) are the predictive adapter's.
"""

from __future__ import annotations

import math

from controller import AdaptiveControllerParameters, AdaptiveForceController, AdaptiveMemory, AdaptiveOutput, PredictiveMemory

try:
    from . import hopper_fmu_support as support
    from .predictive_controller_fmu import INPUTS, PredictiveController
    from .predictive_controller_fmu import OUTPUTS as PREDICTIVE_OUTPUTS
    from .predictive_controller_fmu import PARAMETERS as PREDICTIVE_PARAMETERS
except ImportError:  # pragma: no cover - exercised inside built FMUs
    import hopper_fmu_support as support
    from predictive_controller_fmu import INPUTS, PredictiveController
    from predictive_controller_fmu import OUTPUTS as PREDICTIVE_OUTPUTS
    from predictive_controller_fmu import PARAMETERS as PREDICTIVE_PARAMETERS

Var = support.Var
_DEFAULTS = AdaptiveControllerParameters()

# The predictive law's parameters (its nominal model is where every estimate starts), but the
# measurement delay: the adaptive law dates its measurements at the communication point.
# The estimators' settings: name, type and description (the defaults are the law's).
_SETTINGS = (
    ("force_noise", "Real", "Least force noise the contact thresholds assume; the law measures it in flight [N]"),
    ("contact_sigmas", "Real", "Touchdown at a corrected force above this many noise deviations [1]"),
    ("release_sigmas", "Real", "Liftoff at a corrected force below this many noise deviations [1]"),
    ("offset_samples", "Integer", "Flight samples the force offset and noise are measured over"),
    ("mass_prior_samples", "Real", "Weight of the nominal mass in the first stance's fit, in samples [1]"),
    ("mass_memory_samples", "Real", "Weight each stance adds to the mass estimate's prior, in samples [1]"),
    ("compliance_prior", "Real", "One standard deviation of the ground compliance in the fit's prior [m/N]"),
    ("ground_change", "Real", "A touchdown this far from the ground left is on another ground [m]"),
    ("actuator_max_length", "Real", "Longest actuator of the robot, the end of its travel [m]"),
    ("travel_margin", "Real", "The actuator is stopped this far inside its travel [m]"),
    ("launch_margin", "Real", "A rising body with energy for this much above the apex is released [m]"),
    ("deadband_sigmas", "Real", "The CoM loop ignores height errors within this many noise deviations [1]"),
    ("rephase_after", "Real", "A touchdown further than this from the schedule moves the gait's clock to it [s]"),
    ("inertia_prior_samples", "Real", "Weight of the nominal rotor inertia in its estimate, in full-torque steps [1]"),
)
# The predictive law's parameters (its nominal model is where every estimate starts), but the
# measurement delay: the adaptive law dates its measurements at the communication point.
PARAMETERS = [var for var in PREDICTIVE_PARAMETERS if var.name != "measurement_delay_steps"] + [
    Var(name, kind, "parameter", text, getattr(_DEFAULTS, name)) for name, kind, text in _SETTINGS]
OUTPUTS = [var if var.name not in ("body_height_estimate", "body_velocity_estimate") else
           Var(var.name, var.type, var.causality, var.description.replace("dead-reckoned from the measured force",
                                                                          "estimated hop by hop from the measurements"))
           for var in PREDICTIVE_OUTPUTS] + [
    Var("mass_estimate", "Real", "output", "Body mass per measured force, estimated from each stance [kg]"),
    Var("force_offset_estimate", "Real", "output", "Force sensor offset, estimated in flight [N]"),
    Var("reflected_inertia_estimate", "Real", "output", "Reflected inertia, estimated from the free motor in flight [kg.m2]"),
    Var("contact_estimate", "Integer", "output", "Contact after the thresholds and hysteresis: 1 stance, 0 flight"),
    Var("ground_height_estimate", "Real", "output", "Where the toe was last unloaded [m]"),
    Var("ground_compliance_estimate", "Real", "output", "Ground compliance per measured force of the last stance's fit [m/N]"),
]
VARIABLES = PARAMETERS + INPUTS + OUTPUTS
DIRECT_FEEDTHROUGH = True


class AdaptiveController(PredictiveController):
    """Adaptive force controller: the predictive law on online estimates of mass, offset, inertia and contact."""

    description = "Predictive force controller that estimates the robot it runs on: mass, force offset, inertia, contact"
    default_experiment = support.Experiment(start_time=0.0, stop_time=1.0989935, step_size=1e-3)
    LAW, LAW_PARAMETERS, OUTPUT = AdaptiveForceController, AdaptiveControllerParameters, AdaptiveOutput
    PARAMETER_TABLE, VARIABLE_TABLE = PARAMETERS, VARIABLES

    def _invalid_output(self) -> AdaptiveOutput:
        memory, p = self._law.memory, self._law.parameters
        return AdaptiveOutput(math.nan, 0.0, 0, memory.phase_height, memory.phase_velocity, math.nan, memory.mass,
                              p.spring_stiffness * memory.offset.mean, p.reflected_inertia, int(memory.contact), memory.ground,
                              memory.compliance)

    def _saved_memory(self) -> tuple:
        return tuple(self._law.memory), tuple(self._law.law.memory)

    def _restore_memory(self, saved: tuple) -> None:
        estimators, law = saved
        self._law.restore(AdaptiveMemory(*estimators), PredictiveMemory(*law))
