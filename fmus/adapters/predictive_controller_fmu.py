"""FMU adapter of the predictive sampled force controller (``PredictiveController.fmu``): FMI
glue around :class:`controller.PredictiveForceController`.

Same inputs and outputs as ``ForceController.fmu`` (plus three estimates), so either controller
plugs into the same system. The outputs at a communication point are computed from the inputs of
that point, the FMU's time and the law's memory (direct feedthrough). ``do_step`` commits the
sample whose outputs were last read at its start time (a Gauss-Seidel master has already set
the next point's inputs by then) and remembers the step size, which the law takes as the hold
of the next torque. The
memory travels with the FMU state, so a master that rolls a step back gets the same numbers.
"""

from __future__ import annotations

import math

from controller import PredictiveControllerParameters, PredictiveForceController, PredictiveMemory, PredictiveOutput

try:
    from . import hopper_fmu_support as support
except ImportError:  # pragma: no cover - exercised inside built FMUs
    import hopper_fmu_support as support

Var = support.Var
_DEFAULTS = PredictiveControllerParameters()

PARAMETERS = support.nominal_model_parameters(
    _DEFAULTS, initial_body_height="Nominal apex y0, where the body estimate starts at rest [m]",
    reflected_inertia="Reflected inertia I; the law predicts with J = I/G^2 [kg.m2]",
    motor_torque_limit="Saturation of the command, and the torque the force loop plans with [N.m]") + [
    Var("force_bandwidth", "Real", "parameter", "Force-loop bandwidth for small errors [Hz]", _DEFAULTS.force_bandwidth),
    Var("com_bandwidth", "Real", "parameter", "Centre-of-mass PD bandwidth, critically damped [Hz]", _DEFAULTS.com_bandwidth),
    Var("force_cap_ratio", "Real", "parameter", "Largest planned force as a multiple of the nominal peak [1]", _DEFAULTS.force_cap_ratio),
    Var("correction_limit", "Real", "parameter", "Largest correction the CoM loop adds to the nominal force [N]", _DEFAULTS.correction_limit),
    Var("authority_share", "Real", "parameter", "Share of the torque-limited force acceleration the force loop plans with [1]", _DEFAULTS.authority_share),
    Var("unload_force", "Real", "parameter", "How far below zero the loop aims to unload the toe late in stance [N]", _DEFAULTS.unload_force),
    Var("touch_force", "Real", "parameter", "Force that holds a toe on a ground found before the stance window [N]", _DEFAULTS.touch_force),
    Var("retract_bandwidth", "Real", "parameter", "Flight retract loop bandwidth [Hz]", _DEFAULTS.retract_bandwidth),
    Var("loop_gain_per_step", "Real", "parameter", "Largest loop gain times hold of the force and retract loops [1]", _DEFAULTS.loop_gain_per_step),
    Var("initial_hold", "Real", "parameter", "Hold assumed for the first step; later the last step size [s]", _DEFAULTS.initial_hold),
    Var("measurement_delay_steps", "Integer", "parameter",
        "Steps the measurements arrive late: 0 Gauss-Seidel (plant first), 1 Jacobi or a parallel container", _DEFAULTS.measurement_delay_steps),
]
INPUTS = list(support.MEASUREMENTS)
OUTPUTS = [
    Var("motor_torque", "Real", "output", "Saturated motor torque to hold over the coming step [N.m]"),
    Var("desired_force", "Real", "output", "The plan's toe force for the end of the hold: nominal profile plus CoM correction [N]"),
    Var("mode", "Integer", "output", "Active mode: 1 force control (stance or search), 0 flight retract"),
    Var("body_height_estimate", "Real", "output", "Body height dead-reckoned from the measured force [m]"),
    Var("body_velocity_estimate", "Real", "output", "Body velocity dead-reckoned from the measured force [m/s]"),
    Var("series_stiffness_estimate", "Real", "output", "Leg-plus-ground stiffness the force loop uses [N/m]"),
]
VARIABLES = PARAMETERS + INPUTS + OUTPUTS
DIRECT_FEEDTHROUGH = True
_INPUT_NAMES = tuple(var.name for var in INPUTS)


class PredictiveController(support.FastAccess):
    """Predictive sampled force controller: hold prediction, braking-aware force loop, dead-reckoned CoM loop.

    A law with the same calling sequence (``evaluate``, ``advance``, ``memory``, ``restore``) is
    wrapped the same way by a subclass that names it in the class attributes below.
    """

    author = "hopper-cosim"
    description = "Force controller designed for the sample-and-hold: it predicts the held torque's effect over the step"
    default_experiment = support.Experiment(start_time=0.0, stop_time=1.0989935, step_size=1e-3)
    LAW, LAW_PARAMETERS, OUTPUT = PredictiveForceController, PredictiveControllerParameters, PredictiveOutput
    PARAMETER_TABLE, VARIABLE_TABLE = PARAMETERS, VARIABLES

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._law = self.LAW(self.LAW_PARAMETERS())
        self._time = 0.0
        self._memo_key = self._memo = None
        getters = {name: (lambda index=index: self._output()[index]) for index, name in enumerate(self.OUTPUT._fields)}
        support.register_table(self, self.VARIABLE_TABLE, getters, clock=lambda: self._time)
        self.index_variables(self._output, self.OUTPUT._fields, feedthrough=DIRECT_FEEDTHROUGH)

    def _parameters(self) -> PredictiveControllerParameters:
        return self.LAW_PARAMETERS(**{var.name: getattr(self, var.name) for var in self.PARAMETER_TABLE})

    def _invalid_output(self) -> PredictiveOutput:
        """What the outputs read while an input is not a finite number: no torque to apply."""
        memory = self._law.memory
        return PredictiveOutput(math.nan, 0.0, 0, memory.body_height, memory.body_velocity, math.nan)

    def _saved_memory(self) -> tuple:
        return tuple(self._law.memory)

    def _restore_memory(self, saved: tuple) -> None:
        self._law.restore(PredictiveMemory(*saved))

    def _output(self) -> PredictiveOutput:
        # Outputs are read in several calls per communication point; the law runs once per
        # distinct (time, inputs), and its last evaluation is the one do_step commits.
        key = (self._time, self.spring_deflection, self.spring_deflection_rate, self.motor_angle, self.motor_velocity)
        if key != self._memo_key:
            self._memo_key, self._memo = key, self._evaluate()
        return self._memo

    def _evaluate(self) -> PredictiveOutput:
        if support.check_finite_inputs(self, _INPUT_NAMES):
            # Never hand a number computed from garbage to the plant; do_step refuses the step.
            return self._invalid_output()
        return self._law.evaluate(self._time, self.spring_deflection, self.spring_deflection_rate, self.motor_angle,
                                  self.motor_velocity)

    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        self._time = float(start_time)

    def exit_initialization_mode(self) -> None:
        self._memo_key = None
        try:
            self._law = self.LAW(self._parameters())
        except ValueError as error:
            support.log_error(self, self._time, f"invalid parameter: {error}")
            raise

    def do_step(self, current_time: float, step_size: float) -> bool:
        bad = support.check_finite_inputs(self, _INPUT_NAMES)
        if bad:
            support.log_error(self, current_time, "invalid input, step refused: " + ", ".join(bad))
            return False
        if not step_size > 0.0:
            support.log_error(self, current_time, f"step refused: step_size must be > 0, got {step_size!r}")
            return False
        # The sample to commit is the one whose torque the plant holds over this step: the
        # outputs last read at this time. A master sets the inputs of the next point before
        # this call (the plant has stepped already), so they must not replace that sample.
        if self._memo_key is None or self._memo_key[0] != current_time:
            self._time = float(current_time)
            self._output()
        self._law.advance(self._memo_key[0], step_size)
        self._time = current_time + step_size
        self._memo_key = None
        return True

    def _get_fmu_state(self) -> dict:
        return {
            "parameters": {var.name: getattr(self, var.name) for var in self.PARAMETER_TABLE},
            "inputs": {var.name: getattr(self, var.name) for var in INPUTS},
            "time": self._time,
            "memory": self._saved_memory(),
        }

    def _set_fmu_state(self, saved: dict) -> None:
        for name, value in {**saved["parameters"], **saved["inputs"]}.items():
            setattr(self, name, value)
        self._law = self.LAW(self._parameters())
        self._restore_memory(saved["memory"])
        self._time = saved["time"]
        self._memo_key = None
