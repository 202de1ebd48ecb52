"""FMU adapter of the robot's sensors (``Sensors.fmu``): FMI glue around :mod:`plant.sensors`.

It sits between the plant's four measurement outputs and a controller's inputs: inputs
``spring_deflection``, ``spring_deflection_rate``, ``motor_angle``, ``motor_velocity`` (the
true values), outputs ``measured_...`` of each. Every parameter at its default is an ideal
sensor, which hands its inputs on bit for bit.

When it samples: at every communication point (``sample_period = 0``, the default) or at the
first communication point at or after each multiple of ``sample_period`` from the start (held
in between); a sample period shorter than the FMU's communication step is refused. A sample
takes the inputs as they are when the step that ends on it is made: under Gauss-Seidel, with
the plant stepped first, the plant's values at that instant, so an ideal sensor adds no delay;
under Jacobi the previous point's, one step late like every Jacobi connection. The sample at
the start time is the one read before the first step (its outputs follow the inputs until
then). Sample k's noise depends on k alone (:mod:`plant.sensors`): runs that step the sensors
at the same instants draw the same noise whatever the other components' steps, and a
multi-rate sensor (``step_multiple``) samples at its own rate.
"""

from __future__ import annotations

import math

from plant.sensors import CHANNELS, ChannelErrors, SensorParameters
from plant.sensors import Sensors as SensorModel

try:
    from . import hopper_fmu_support as support
except ImportError:  # pragma: no cover - exercised inside built FMUs
    import hopper_fmu_support as support

Var = support.Var

_UNITS = {"spring_deflection": "m", "spring_deflection_rate": "m/s", "motor_angle": "rad", "motor_velocity": "rad/s"}
_WHAT = {"spring_deflection": "spring compression x (the force sensor: F = k x)", "spring_deflection_rate": "compression rate x'",
         "motor_angle": "motor angle theta, motor side", "motor_velocity": "motor velocity theta'"}

PARAMETERS = [
    Var("seed", "Integer", "parameter", "Seed of every channel's noise", 0),
    Var("sample_period", "Real", "parameter", "Sensor sample period; 0 samples at every communication point [s]", 0.0),
    Var("encoder_counts", "Integer", "parameter", "Motor encoder counts per motor revolution (resolution 2 pi / counts); 0 for none", 0),
    Var("rates_from_positions", "Boolean", "parameter",
        "Difference the measured deflection and angle into the rates, instead of measuring the rates", False),
]
for _name in CHANNELS:
    _unit = _UNITS[_name]
    PARAMETERS += [
        Var(f"{_name}_offset", "Real", "parameter", f"Constant offset on the {_WHAT[_name]} [{_unit}]", 0.0),
        Var(f"{_name}_gain_error", "Real", "parameter", f"Relative gain error of the {_WHAT[_name]}: 0.01 reads 1 % high [1]", 0.0),
        Var(f"{_name}_noise", "Real", "parameter", f"Standard deviation of white noise on the {_WHAT[_name]}, one draw per sample [{_unit}]", 0.0),
        Var(f"{_name}_resolution", "Real", "parameter", f"Quantization step of the {_WHAT[_name]}; 0 for none [{_unit}]", 0.0),
        Var(f"{_name}_delay", "Integer", "parameter", f"Samples the {_WHAT[_name]} arrives late", 0),
    ]
INPUTS = [Var(name, "Real", "input", f"True {_WHAT[name]}, from the plant [{_UNITS[name]}]", 0.0) for name in CHANNELS]
OUTPUTS = [Var(f"measured_{name}", "Real", "output", f"Measured {_WHAT[name]} [{_UNITS[name]}]") for name in CHANNELS] + [
    Var("sample_count", "Integer", "output", "Samples taken so far"),
]
VARIABLES = PARAMETERS + INPUTS + OUTPUTS
DIRECT_FEEDTHROUGH = True
_INPUT_NAMES = tuple(CHANNELS)
_ROW = tuple(var.name for var in OUTPUTS)


def sensor_parameters(values: dict) -> SensorParameters:
    """The model's parameters from the FMU's parameter values by name."""
    channels = {name: ChannelErrors(float(values[f"{name}_offset"]), float(values[f"{name}_gain_error"]),
                                    float(values[f"{name}_noise"]), float(values[f"{name}_resolution"]), int(values[f"{name}_delay"]))
                for name in CHANNELS}
    return SensorParameters(channels, int(values["seed"]), int(values["encoder_counts"]), bool(values["rates_from_positions"]))


class Sensors(support.FastAccess):
    """The robot's sensors: offset, gain error, seeded white noise, quantization and delay per channel."""

    author = "hopper-cosim"
    description = "Sensors between the hopper's measurement outputs and a controller: offset, gain, noise, quantization, delay"
    default_experiment = support.Experiment(start_time=0.0, stop_time=1.0989935, step_size=1e-3)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._sensors = SensorModel(SensorParameters())
        self._start = self._time = 0.0
        self._held: tuple | None = None  # what the outputs show once the first step is made
        self._preview_key = self._preview = None
        getters = {name: (lambda index=index: self._row()[index]) for index, name in enumerate(_ROW)}
        support.register_table(self, VARIABLES, getters, clock=lambda: self._time)
        self.index_variables(self._row, _ROW, feedthrough=DIRECT_FEEDTHROUGH)

    def _inputs(self) -> tuple[float, float, float, float]:
        return (self.spring_deflection, self.spring_deflection_rate, self.motor_angle, self.motor_velocity)

    def _row(self) -> tuple:
        if self._held is not None:
            return self._held
        # Before the first step the outputs follow the inputs: the sample at the start time.
        key = (self._time, *self._inputs())
        if key != self._preview_key:
            self._preview_key = key
            self._preview = (*self._sensors.preview(self._time, self._inputs()), self._sensors.count + 1)
        return self._preview

    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        self._start = self._time = float(start_time)

    def exit_initialization_mode(self) -> None:
        try:
            self._parameters = sensor_parameters({var.name: getattr(self, var.name) for var in PARAMETERS})
            if not (math.isfinite(self.sample_period) and self.sample_period >= 0):
                raise ValueError(f"sample_period = {self.sample_period!r} must be a finite number of seconds >= 0")
        except ValueError as error:
            support.log_error(self, self._time, f"invalid parameter: {error}")
            raise
        self._sensors = SensorModel(self._parameters)
        self._held, self._preview_key = None, None

    def _due(self, end: float) -> bool:
        """Whether a sample instant falls at ``end`` (the first point at or after k * period)."""
        if self.sample_period == 0.0:
            return True
        instant = math.floor((end - self._start) / self.sample_period * (1 + 1e-12) + 1e-9)
        return instant >= self._sensors.count

    def do_step(self, current_time: float, step_size: float) -> bool:
        bad = support.check_finite_inputs(self, _INPUT_NAMES)
        if bad:
            support.log_error(self, current_time, "invalid input, step refused: " + ", ".join(bad))
            return False
        if self.sample_period and step_size > self.sample_period * (1 + 1e-9):
            support.log_error(self, current_time, f"step refused: the communication step {step_size!r} s is longer than "
                                                  f"sample_period = {self.sample_period!r} s, which would lose samples")
            return False
        if self._held is None:
            # The start time's sample is the one shown before this step (a Gauss-Seidel master
            # has set the next point's inputs by now).
            if self._preview_key is not None and self._preview_key[0] == current_time:
                inputs = self._preview_key[1:]
            else:
                inputs = self._inputs()
            self._held = (*self._sensors.sample(current_time, inputs), self._sensors.count)
        end = current_time + step_size
        if self._due(end):
            self._held = (*self._sensors.sample(end, self._inputs()), self._sensors.count)
        self._time = end
        return True

    def _get_fmu_state(self) -> dict:
        return {
            "parameters": {var.name: getattr(self, var.name) for var in PARAMETERS},
            "inputs": {var.name: getattr(self, var.name) for var in INPUTS},
            "time": self._time, "start": self._start, "held": self._held, "sensors": self._sensors.state(),
        }

    def _set_fmu_state(self, saved: dict) -> None:
        for name, value in {**saved["parameters"], **saved["inputs"]}.items():
            setattr(self, name, value)
        self._sensors = SensorModel(sensor_parameters(saved["parameters"]))
        self._sensors.restore(saved["sensors"])
        self._time, self._start, self._held = saved["time"], saved["start"], saved["held"]
        self._preview_key = None
