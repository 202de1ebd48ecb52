"""FMU adapter of the thesis force controller (``ForceController.fmu``): FMI glue around :mod:`controller`.

The law is memoryless: its outputs at a communication point are computed from the inputs of
that point and the FMU's time whenever they are read (direct feedthrough), so a Gauss-Seidel
master that sets the plant's new outputs first applies the torque without delay.
"""

from __future__ import annotations

import math

from controller import ControlOutput, ForceControllerParameters
from controller import ForceController as ControlLaw

try:
    from . import hopper_fmu_support as support
except ImportError:  # pragma: no cover - exercised inside built FMUs
    import hopper_fmu_support as support

Var = support.Var
_DEFAULTS = ForceControllerParameters()

PARAMETERS = support.nominal_model_parameters(
    _DEFAULTS, reflected_inertia="Reflected inertia I, for reference only (gains are explicit) [kg.m2]") + [
    Var("force_kp", "Real", "parameter", "Force-mode proportional gain, motor side [N.m/rad]", _DEFAULTS.force_kp),
    Var("force_kd", "Real", "parameter", "Force-mode derivative gain, motor side [N.m.s/rad]", _DEFAULTS.force_kd),
    Var("retract_kp", "Real", "parameter", "Flight retract proportional gain [N.m/rad]", _DEFAULTS.retract_kp),
    Var("retract_kd", "Real", "parameter", "Flight retract derivative gain [N.m.s/rad]", _DEFAULTS.retract_kd),
]
INPUTS = list(support.MEASUREMENTS)
OUTPUTS = [
    Var("motor_torque", "Real", "output", "Saturated motor torque command [N.m]"),
    Var("desired_force", "Real", "output", "Desired toe force F_d of the nominal profile [N]"),
    Var("mode", "Integer", "output", "Active mode: 1 force control, 0 flight retract"),
]
VARIABLES = PARAMETERS + INPUTS + OUTPUTS
DIRECT_FEEDTHROUGH = True
_INPUT_NAMES = tuple(var.name for var in INPUTS)


class ForceController(support.FastAccess):
    """Force controller of Koepl (2009): spring compensation, force PD in stance, retract PD in flight."""

    author = "hopper-cosim"
    description = "Force controller tracking the ideal passive hopper's toe-force profile (Koepl 2009)"
    default_experiment = support.Experiment(start_time=0.0, stop_time=1.0989935, step_size=1e-3)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._law = ControlLaw(_DEFAULTS)
        self._time = 0.0
        self._memo_key = self._memo = None
        getters = {
            "motor_torque": lambda: self._output().motor_torque,
            "desired_force": lambda: self._output().desired_force,
            "mode": lambda: self._output().mode,
        }
        support.register_table(self, VARIABLES, getters, clock=lambda: self._time)
        self.index_variables(self._output, ControlOutput._fields, feedthrough=DIRECT_FEEDTHROUGH)

    def _output(self) -> ControlOutput:
        # The outputs are read in several calls at each communication point; the law runs once
        # per distinct (time, inputs), however the inputs were changed.
        key = (self._time, self.spring_deflection, self.spring_deflection_rate, self.motor_angle, self.motor_velocity)
        if key != self._memo_key:
            self._memo_key, self._memo = key, self._evaluate()
        return self._memo

    def _evaluate(self):
        if support.check_finite_inputs(self, _INPUT_NAMES):
            # Never hand a number computed from garbage to the plant: a zero command is safe and
            # do_step reports the problem with a Discard.
            return self._law(self._time, 0.0, 0.0, 0.0, 0.0)._replace(motor_torque=math.nan)
        return self._law(self._time, self.spring_deflection, self.spring_deflection_rate, self.motor_angle, self.motor_velocity)

    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        self._time = float(start_time)

    def exit_initialization_mode(self) -> None:
        self._memo_key = None
        try:
            self._law = ControlLaw(ForceControllerParameters(**{var.name: getattr(self, var.name) for var in PARAMETERS}))
        except ValueError as error:
            support.log_error(self, self._time, f"invalid parameter: {error}")
            raise

    def do_step(self, current_time: float, step_size: float) -> bool:
        bad = support.check_finite_inputs(self, _INPUT_NAMES)
        if bad:
            support.log_error(self, current_time, "invalid input, step refused: " + ", ".join(bad))
            return False
        self._time = current_time + step_size
        return True

    def _get_fmu_state(self) -> dict:
        return {
            "parameters": {var.name: getattr(self, var.name) for var in PARAMETERS},
            "inputs": {var.name: getattr(self, var.name) for var in INPUTS},
            "time": self._time,
        }

    def _set_fmu_state(self, saved: dict) -> None:
        for name, value in {**saved["parameters"], **saved["inputs"]}.items():
            setattr(self, name, value)
        self._law = ControlLaw(ForceControllerParameters(**saved["parameters"]))
        self._time = saved["time"]
        self._memo_key = None
