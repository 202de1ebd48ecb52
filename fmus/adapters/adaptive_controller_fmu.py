"""FMU adapter of the adaptive force controller (``AdaptiveController.fmu``): FMI glue around
:class:`controller.AdaptiveForceController`.

The same inputs and the same first outputs as ``PredictiveController.fmu`` (so either plugs into
the same system), the estimators' settings as parameters, and every estimate as an output, so a
user can plot what the law believes. The calling sequence, the commit in ``do_step`` and the
state (the estimators' memory and the predictive law's) are the predictive adapter's.
"""

from __future__ import annotations

import math

from pythonfmu import DefaultExperiment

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
PARAMETERS = [var for var in PREDICTIVE_PARAMETERS if var.name != "measurement_delay_steps"] + [
    Var("force_noise", "Real", "parameter", "Least force noise the contact thresholds assume; the law measures it in flight [N]",
        _DEFAULTS.force_noise),
    Var("contact_sigmas", "Real", "parameter", "Touchdown at a corrected force above this many noise deviations [1]", _DEFAULTS.contact_sigmas),
    Var("release_sigmas", "Real", "parameter", "Liftoff at a corrected force below this many noise deviations [1]", _DEFAULTS.release_sigmas),
    Var("offset_samples", "Integer", "parameter", "Flight samples the force offset and noise are measured over", _DEFAULTS.offset_samples),
    Var("mass_prior_samples", "Real", "parameter", "Weight of the nominal mass in the first stance's fit, in samples [1]",
        _DEFAULTS.mass_prior_samples),
    Var("mass_memory_samples", "Real", "parameter", "Weight each stance adds to the mass estimate's prior, in samples [1]",
        _DEFAULTS.mass_memory_samples),
    Var("compliance_prior", "Real", "parameter", "One standard deviation of the ground compliance in the fit's prior [m/N]",
        _DEFAULTS.compliance_prior),
    Var("ground_change", "Real", "parameter", "A touchdown this far from the ground left is on another ground [m]", _DEFAULTS.ground_change),
    Var("actuator_max_length", "Real", "parameter", "Longest actuator of the robot, the end of its travel [m]", _DEFAULTS.actuator_max_length),
    Var("travel_margin", "Real", "parameter", "The actuator is stopped this far inside its travel [m]", _DEFAULTS.travel_margin),
    Var("launch_margin", "Real", "parameter", "A rising body with energy for this much above the apex is released [m]",
        _DEFAULTS.launch_margin),
    Var("deadband_sigmas", "Real", "parameter", "The CoM loop ignores height errors within this many noise deviations [1]",
        _DEFAULTS.deadband_sigmas),
    Var("rephase_after", "Real", "parameter", "A touchdown further than this from the schedule moves the gait's clock to it [s]",
        _DEFAULTS.rephase_after),
    Var("inertia_prior_samples", "Real", "parameter", "Weight of the nominal rotor inertia in its estimate, in full-torque steps [1]",
        _DEFAULTS.inertia_prior_samples),
]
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
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0989935, step_size=1e-3)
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
