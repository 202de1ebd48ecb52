"""FMU adapter of the ground model (``Ground.fmu``): FMI glue around :mod:`ground`.

The surface at a communication point is a function of the schedule's history and of the
current inputs (``in_contact``, ``toe_height``): direct feedthrough, so a Gauss-Seidel master
steps the ground after the plant. Liftoffs are counted at every ``do_step`` and whenever an
output is read (idempotent for the same inputs), so no sample of the contact state is lost.
"""

from __future__ import annotations

from ground import SCENARIO_NAMES, GroundModel, random_terrain, scenario

try:
    from . import hopper_fmu_support as support
except ImportError:  # pragma: no cover - exercised inside built FMUs
    import hopper_fmu_support as support

Var = support.Var

PARAMETERS = [
    Var("scenario", "String", "parameter", "Ground schedule: undisturbed, drop, soft or random", "undisturbed"),
    Var("scenario_number", "Integer", "parameter",
        "Ground schedule as a number, for tools that set numbers only: 0 undisturbed, 1 drop, 2 soft, 3 random; "
        "-1 (default) takes scenario", -1),
    Var("drop_depth", "Real", "parameter", "drop: how far the ground is lower for the second hop [m]", 0.05),
    Var("soft_compliance", "Real", "parameter", "soft: compliance after the first liftoff; 1e-4 is 10 kN/m [m/N]", 1.0e-4),
    Var("terrain_seed", "Integer", "parameter", "random: seed of the terrain generator", 0),
    Var("terrain_hops", "Integer", "parameter", "random: number of hops with a new surface (one per liftoff)", 10),
    Var("terrain_height_min", "Real", "parameter", "random: lowest surface height [m]", -0.05),
    Var("terrain_height_max", "Real", "parameter", "random: highest surface height [m]", 0.05),
    Var("terrain_compliance_min", "Real", "parameter", "random: lowest compliance [m/N]", 0.0),
    Var("terrain_compliance_max", "Real", "parameter", "random: highest compliance [m/N]", 1.0e-4),
]
INPUTS = [
    Var("in_contact", "Boolean", "input", "The toe is on the ground; a fall to false counts a liftoff", False),
    Var("toe_height", "Real", "input", "Toe height; a raised surface waits until the toe is above it (unconnected: far above) [m]", 1.0e6),
]
OUTPUTS = [
    Var("ground_height", "Real", "output", "Ground surface height y_g [m]"),
    Var("ground_compliance", "Real", "output", "Ground compliance c_g [m/N]"),
    Var("liftoff_count", "Integer", "output", "Liftoffs seen by the ground"),
]
VARIABLES = PARAMETERS + INPUTS + OUTPUTS
DIRECT_FEEDTHROUGH = True


def scenario_name(values: dict) -> str:
    """The scenario the parameters select: ``scenario_number`` when it is 0 or more, else the
    String ``scenario``. Both set to different scenarios is an error, never a silent choice
    (the String at its default counts as not set)."""
    number, name = int(values.get("scenario_number", -1)), values["scenario"]
    if number == -1:
        return name
    if not 0 <= number < len(SCENARIO_NAMES):
        raise ValueError(f"scenario_number = {number} is not -1 or one of "
                         + ", ".join(f"{i} ({n})" for i, n in enumerate(SCENARIO_NAMES)))
    chosen = SCENARIO_NAMES[number]
    if name not in (chosen, PARAMETERS[0].start):
        raise ValueError(f"scenario = {name!r} and scenario_number = {number} ({chosen}) disagree: set one of them")
    return chosen


def schedule_from(values: dict):
    """The :class:`ground.GroundSchedule` that the parameter values describe."""
    name = scenario_name(values)
    if name == "drop":
        return scenario("drop", drop_depth=values["drop_depth"])
    if name == "soft":
        return scenario("soft", soft_compliance=values["soft_compliance"])
    if name == "undisturbed":
        return scenario("undisturbed")
    if name == "random":
        return random_terrain(
            int(values["terrain_seed"]), int(values["terrain_hops"]),
            (values["terrain_height_min"], values["terrain_height_max"]),
            (values["terrain_compliance_min"], values["terrain_compliance_max"]),
        )
    raise ValueError(f"scenario = {name!r} is not one of {', '.join(SCENARIO_NAMES)}")


class Ground(support.FastAccess):
    """Ground surface height and compliance, switched by liftoffs or by time."""

    author = "hopper-cosim"
    description = "Ground under the hopper: height and compliance, disturbance schedules, random terrain"
    default_experiment = support.Experiment(start_time=0.0, stop_time=1.0989935, step_size=1e-3)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._model = GroundModel(scenario("undisturbed"))
        self._time = 0.0
        self._memo_key = self._memo = None
        getters = {
            "ground_height": lambda: self._output_row()[0],
            "ground_compliance": lambda: self._output_row()[1],
            "liftoff_count": lambda: self._output_row()[2],
        }
        support.register_table(self, VARIABLES, getters, clock=lambda: self._time)
        self.index_variables(self._output_row, [var.name for var in OUTPUTS], feedthrough=DIRECT_FEEDTHROUGH)

    def _output_row(self) -> tuple:
        # The surface for the current (time, inputs), sampled once per distinct (time, inputs)
        # however many outputs are read (the sample is idempotent anyway).
        key = (self._time, bool(self.in_contact), float(self.toe_height))
        if key != self._memo_key:
            surface = self._model.update(*key)
            self._memo_key, self._memo = key, (surface.height, surface.compliance, self._model.liftoff_count)
        return self._memo

    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        self._time = float(start_time)

    def exit_initialization_mode(self) -> None:
        values = {var.name: getattr(self, var.name) for var in PARAMETERS}
        self._memo_key = None
        try:
            self._model = GroundModel(schedule_from(values))
        except ValueError as error:
            support.log_error(self, self._time, f"invalid parameter: {error}")
            raise

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._time = current_time + step_size
        self._output_row()  # sample the contact state at every step, read or not
        return True

    def _get_fmu_state(self) -> dict:
        surface, *counters = self._model.snapshot()
        return {
            "parameters": {var.name: getattr(self, var.name) for var in PARAMETERS},
            "inputs": {var.name: getattr(self, var.name) for var in INPUTS},
            "surface": [surface.height, surface.compliance],
            "counters": counters,
            "time": self._time,
        }

    def _set_fmu_state(self, saved: dict) -> None:
        from ground import GroundSurface

        for name, value in {**saved["parameters"], **saved["inputs"]}.items():
            setattr(self, name, value)
        self._model = GroundModel(schedule_from(saved["parameters"]))
        self._model.restore((GroundSurface(*saved["surface"]), *saved["counters"]))
        self._time = saved["time"]
        self._memo_key = None
