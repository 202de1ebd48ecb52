"""FMU adapter of the hopper plant (``HopperPlant.fmu``): FMI glue around :mod:`plant`.

Holds no equations: it registers the interface variables, builds the physics object when the
parameters are final (exit of initialization mode), feeds the held inputs to the exact stepper
in ``do_step`` and publishes its outputs. The outputs after ``doStep(t, h)`` are the state at
t + h computed with the inputs held over the step, so they do not depend on inputs set later
(no direct feedthrough): a Gauss-Seidel master steps the plant first.
"""

from __future__ import annotations

import math
import operator

from plant import HopperPlant as PlantModel
from plant import PlantOutputs, PlantParameters, PlantState

try:  # inside the FMU the support module is top level; in a checkout it sits in the package
    from . import hopper_fmu_support as support
except ImportError:  # pragma: no cover - exercised inside built FMUs
    import hopper_fmu_support as support

Var = support.Var

PARAMETERS = [
    Var("body_mass", "Real", "parameter", "Body mass m [kg]", 10.0),
    Var("gravity", "Real", "parameter", "Gravitational acceleration g, along -y [m/s2]", 9.81),
    Var("spring_stiffness", "Real", "parameter", "Leg spring stiffness k [N/m]", 1.0e4),
    Var("spring_rest_length", "Real", "parameter", "Unstretched leg spring length l_s [m]", 0.10),
    Var("actuator_rest_length", "Real", "parameter", "Actuator length l_a at motor angle 0 [m]", 0.05),
    Var("reflected_inertia", "Real", "parameter", "Motor and transmission inertia I reflected to the output; rotor J = I/G^2 [kg.m2]", 1.0),
    Var("output_radius", "Real", "parameter", "Transmission output radius r [m]", 0.40),
    Var("gear_ratio", "Real", "parameter", "Transmission ratio G, motor : output [1]", 17.25),
    Var("motor_torque_limit", "Real", "parameter", "Symmetric motor torque limit tau_lim, applied by the plant [N.m]", 25.0),
    Var("initial_body_height", "Real", "parameter", "Body height y0 at the start, at rest [m]", 0.2275),
    Var("initial_motor_angle", "Real", "parameter", "Motor angle theta0 at the start [rad]", 0.0),
    Var("actuator_max_length", "Real", "parameter", "Longest actuator length; beyond it (or below 0) the state is flagged out of travel [m]", 0.30),
    Var("motor_locked", "Boolean", "parameter", "Lock the motor: the passive spring-mass baseline", False),
]
INPUTS = [
    Var("motor_torque", "Real", "input", "Motor torque command, motor side, clipped to the limit [N.m]", 0.0),
    Var("ground_height", "Real", "input", "Ground surface height y_g [m]", 0.0),
    Var("ground_compliance", "Real", "input", "Ground compliance c_g = 1/k_g, 0 is rigid [m/N]", 0.0),
]
OUTPUTS = [
    Var("body_height", "Real", "output", "Body height y [m]"),
    Var("body_velocity", "Real", "output", "Body velocity y' [m/s]"),
    Var("motor_angle", "Real", "output", "Motor angle theta, motor side [rad]"),
    Var("motor_velocity", "Real", "output", "Motor velocity theta' [rad/s]"),
    Var("spring_deflection", "Real", "output", "Leg spring compression x = F/k [m]"),
    Var("spring_deflection_rate", "Real", "output", "Rate of the spring compression x' [m/s]"),
    Var("spring_force", "Real", "output", "Toe force = spring force = ground force F [N]"),
    Var("toe_height", "Real", "output", "Toe height: free toe in flight, y_g - F c_g in contact [m]"),
    Var("in_contact", "Boolean", "output", "The toe is on the ground (stance)"),
    Var("applied_motor_torque", "Real", "output", "Torque at the motor shaft after the limit; with a locked motor the torque the lock holds [N.m]"),
    Var("motor_power", "Real", "output", "Motor power tau_a theta' [W]"),
    Var("spring_power", "Real", "output", "Rate of energy stored in the leg spring F x' [W]"),
    Var("spring_bottomed", "Boolean", "output", "The spring was at full compression (x >= l_s) during the last step"),
    Var("ground_deflection", "Real", "output", "Ground deflection F c_g [m]"),
    Var("mechanical_energy", "Real", "output", "Kinetic, gravitational (y = 0), spring and ground-spring energy [J]"),
    Var("motor_work", "Real", "output", "Net motor work since the start, exact [J]"),
    Var("actuator_length", "Real", "output", "Actuator length l_a + (r/G) theta [m]"),
    Var("actuator_out_of_travel", "Boolean", "output", "The actuator is below zero length or beyond actuator_max_length"),
    Var("body_below_ground", "Boolean", "output", "The body is below the ground surface (physically invalid)"),
    Var("stance_peak_force", "Real", "output", "Largest toe force of the current (or last) stance, exact inside steps [N]"),
    Var("touchdown_count", "Integer", "output", "Touchdowns since the start"),
    Var("liftoff_count", "Integer", "output", "Liftoffs since the start"),
    Var("apex_count", "Integer", "output", "Apexes (y' crossing 0 downward in flight) since the start"),
    Var("last_touchdown_time", "Real", "output", "Time of the last touchdown, located exactly inside the step (0 before the first) [s]"),
    Var("last_liftoff_time", "Real", "output", "Time of the last liftoff (0 before the first) [s]"),
    Var("last_apex_time", "Real", "output", "Time of the last apex (0 before the first) [s]"),
    Var("last_apex_height", "Real", "output", "Body height at the last apex [m]"),
]
VARIABLES = PARAMETERS + INPUTS + OUTPUTS
DIRECT_FEEDTHROUGH = False  # read by the build when it writes ModelStructure
_INPUT_NAMES = tuple(var.name for var in INPUTS)
_EVENT_FIELDS = ("touchdown_count", "liftoff_count", "apex_count", "last_touchdown_time", "last_liftoff_time",
                 "last_apex_time", "last_apex_height")
_ROW_NAMES = PlantOutputs._fields + _EVENT_FIELDS
_event_values = operator.itemgetter(*_EVENT_FIELDS)  # the event fields' values, in that order, as a tuple
assert sorted(_ROW_NAMES) == sorted(var.name for var in OUTPUTS), "every output comes from the model or the events"


def _no_events() -> dict:
    """The event fields before any event: counts 0, times 0.0 (Real outputs are floats, which
    the fast readers rely on)."""
    return {name: 0 if name.endswith("_count") else 0.0 for name in _EVENT_FIELDS}


class HopperPlant(support.FastAccess):
    """Series-elastic hopper mechanics, exact for inputs held over each communication step."""

    author = "hopper-cosim"
    description = "Vertical series-elastic hopper (Koepl 2009): body, leg spring, geared motor; exact event-locating stepper"
    default_experiment = support.Experiment(start_time=0.0, stop_time=1.0989935, step_size=1e-3)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._model = PlantModel(PlantParameters())
        self._outputs = self._model.outputs()
        self._start_time = 0.0
        self._initialized = False
        self._warned_below_ground = False
        self._events = _no_events()
        self._events["last_apex_height"] = PlantParameters().initial_body_height
        self._row = None
        getters = {var.name: self._output_getter(var.name) for var in OUTPUTS}
        support.register_table(self, VARIABLES, getters, clock=lambda: self._model.state.time)
        self.index_variables(self._output_row, _ROW_NAMES, feedthrough=DIRECT_FEEDTHROUGH)

    def _output_getter(self, name: str):
        position = _ROW_NAMES.index(name)
        return lambda: self._output_row()[position]

    def _output_row(self) -> tuple:
        # Every output in _ROW_NAMES order, built once per step and read by value reference.
        row = self._row
        if row is None:
            row = self._row = self._outputs + _event_values(self._events)
        return row

    # -- FMI hooks -------------------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        self._start_time = float(start_time)

    def exit_initialization_mode(self) -> None:
        values = {var.name: getattr(self, var.name) for var in PARAMETERS}
        try:
            parameters = PlantParameters(**{k: (bool(v) if k == "motor_locked" else v) for k, v in values.items()})
        except ValueError as error:
            support.log_error(self, self._start_time, f"invalid parameter: {error}")
            raise
        self._model = PlantModel(parameters)
        state = self._model.initial_state(self._start_time)
        self._model.reset(state, self.ground_height, self.ground_compliance)
        self._events = _no_events()
        self._events["last_apex_height"] = parameters.initial_body_height
        self._events["last_apex_time"] = self._start_time
        self._outputs, self._row = self._model.outputs(), None
        self._warned_below_ground = False
        self._initialized = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        model = self._model
        if not self._initialized:
            support.log_error(self, current_time, "doStep before the end of initialization")
            return False
        bad = support.check_finite_inputs(self, _INPUT_NAMES)
        if not self.ground_compliance >= 0.0:
            bad.append(f"ground_compliance = {self.ground_compliance!r} (must be >= 0)")
        if not (math.isfinite(step_size) and step_size > 0.0):
            bad.append(f"step_size = {step_size!r} (must be > 0)")
        if bad:
            support.log_error(self, current_time, "invalid input, step refused: " + ", ".join(bad))
            return False
        if abs(current_time - model.state.time) > 1e-9 * max(1.0, abs(current_time)):
            support.log_error(self, current_time, f"doStep from t = {current_time!r} s but the plant is at t = {model.state.time!r} s")
            return False
        saved = model.snapshot()
        try:
            events = model.step(float(step_size), float(self.motor_torque), float(self.ground_height),
                                float(self.ground_compliance))
        except (ValueError, RuntimeError) as error:
            model.restore(saved)
            support.log_error(self, current_time, f"step refused: {error}")
            return False
        state = model.state
        if not math.isfinite(state.body_height + state.body_velocity + state.motor_angle + state.motor_velocity):
            model.restore(saved)
            support.log_error(self, current_time, f"non-finite state after the step: {state!r}; inputs motor_torque = "
                              f"{self.motor_torque!r}, ground_height = {self.ground_height!r}")
            return False
        for event in events:
            if event.kind == "spring_bottomed":
                support.log_warning(self, event.time, f"leg spring bottomed out (compression reached "
                                    f"{model.parameters.spring_rest_length!r} m), body height {event.body_height!r} m")
                continue
            self._events[f"{event.kind}_count"] += 1
            self._events[f"last_{event.kind}_time"] = event.time
            if event.kind == "apex":
                self._events["last_apex_height"] = event.body_height
        self._outputs, self._row = model.outputs(), None
        if model.state.body_height < self.ground_height and not self._warned_below_ground:
            # Once a run: a plant simulated alone (no controller, no ground) falls through the
            # ground without a word otherwise; a host that shows logs then says why.
            self._warned_below_ground = True
            support.log_warning(self, model.state.time, f"the body is below the ground (body_height {model.state.body_height!r} m, "
                                f"ground_height {self.ground_height!r} m): nothing holds it up. Alone, the plant needs "
                                "motor_torque from a controller (or motor_locked = true) and its ground inputs connected; "
                                "see the FMU's documentation/index.html")
        return True

    # -- FMU state (canGetAndSetFMUstate, canSerializeFMUstate) ------------------------------
    def _get_fmu_state(self) -> dict:
        state, inputs, bottomed, peak = self._model.snapshot()
        return {
            "parameters": {var.name: getattr(self, var.name) for var in PARAMETERS},
            "inputs": {var.name: getattr(self, var.name) for var in INPUTS},
            "plant_state": [state.time, state.body_height, state.body_velocity, state.motor_angle,
                            state.motor_velocity, state.in_contact, state.motor_work],
            "held_inputs": list(inputs),
            "bottomed": bottomed,
            "stance_peak_force": peak,
            "events": dict(self._events),
            "start_time": self._start_time,
            "initialized": self._initialized,
        }

    def _set_fmu_state(self, saved: dict) -> None:
        for name, value in {**saved["parameters"], **saved["inputs"]}.items():
            setattr(self, name, value)
        self._start_time = saved["start_time"]
        if saved["initialized"]:
            self._model = PlantModel(PlantParameters(**saved["parameters"]))
        self._model.restore((PlantState(*saved["plant_state"]), tuple(saved["held_inputs"]), saved["bottomed"],
                             saved["stance_peak_force"]))
        self._events = dict(saved["events"])
        self._initialized = saved["initialized"]
        self._outputs, self._row = self._model.outputs(), None
