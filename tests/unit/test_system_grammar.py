"""The system grammar as a user types it: ``--set`` values, system tables, overrides.

Each bad input must come back with every problem at once, each naming where it is (the file,
the component or connection, the option) and the value typed; each good input must mean exactly
one thing. The expected messages are written out here, not taken from the code.
"""

from pathlib import Path

import pytest

from cosim.errors import SystemDescriptionError
from cosim.system.assignments import parse_fmu_swaps, parse_start_values, parse_value, split_assignment
from cosim.system.overrides import Overrides
from cosim.system.spec import ComponentSpec, ConnectionSpec, Experiment, SystemSpec, parse_system


def problems_of(call, *args, **kwargs) -> list[str]:
    with pytest.raises(SystemDescriptionError) as caught:
        call(*args, **kwargs)
    return caught.value.problems


# --- --set values ---------------------------------------------------------------------------

@pytest.mark.parametrize("text, value", [
    ("[1, 2.5, true]", [1, 2.5, True]),
    ("[[1, 2], [3, 4]]", [[1, 2], [3, 4]]),
    ("[]", []),
    ("[a, b]", ["a", "b"]),
    ("TRUE", True),
    (" false ", False),
    ("7", 7),
    ("-2.5e-3", -2.5e-3),
    ("rough", "rough"),
    # Only a whole bracketed text is a list; one bracket alone is a string.
    ("[1, 2", "[1, 2"),
    ("1, 2]", "1, 2]"),
])
def test_a_value_means_one_thing(text, value):
    parsed = parse_value(text)
    assert parsed == value and type(parsed) is type(value)


@pytest.mark.parametrize("text, name, message", [
    ("nan", "plant.body_mass", "plant.body_mass: value 'nan' is not finite"),
    ("inf", None, "value 'inf' is not finite"),
    ("[1, -inf]", "ground.heights", "ground.heights: value '-inf' is not finite"),
])
def test_a_value_that_is_not_finite_is_named(text, name, message):
    assert problems_of(parse_value, text, name) == [message]


@pytest.mark.parametrize("text", ["plant.body_mass", "=3", "plant=3", ".mass=3", "plant.=3"])
def test_an_assignment_missing_a_part_names_the_option_and_the_text(text):
    assert problems_of(split_assignment, text, "--grid", "V1,V2") == [f"--grid {text!r}: expected instance.variable=V1,V2"]


def test_an_assignment_is_split_and_stripped():
    assert split_assignment(" plant . body_mass = 12 ") == ("plant", "body_mass", "12")


def test_set_values_keep_what_the_user_typed():
    assert parse_start_values(["plant.body_mass=12", "ground.heights=[0, 0.05]"]) == {
        "plant.body_mass": (12, "--set plant.body_mass=12"),
        "ground.heights": ([0, 0.05], "--set ground.heights=[0, 0.05]"),
    }
    assert parse_start_values(["plant.body_mass=12"], "--grid") == {"plant.body_mass": (12, "--grid plant.body_mass=12")}


def test_every_bad_set_value_is_reported_at_once():
    assert problems_of(parse_start_values, ["plant", "plant.body_mass=nan", "ground.x=1", "body=2"]) == [
        "--set 'plant': expected instance.variable=VALUE",
        "plant.body_mass: value 'nan' is not finite",
        "--set 'body=2': expected instance.variable=VALUE",
    ]
    assert problems_of(parse_start_values, ["plant"], "--grid") == ["--grid 'plant': expected instance.variable=VALUE"]


def test_fmu_swaps_keep_what_the_user_typed_and_report_every_bad_one():
    assert parse_fmu_swaps([" controller = c.fmu "]) == {"controller": ("c.fmu", "--fmu controller=c.fmu")}
    assert problems_of(parse_fmu_swaps, ["controller", "ground"]) == [
        "--fmu 'controller': expected instance=VALUE", "--fmu 'ground': expected instance=VALUE"]


# --- system tables ----------------------------------------------------------------------------

def parse(data: dict) -> SystemSpec:
    return parse_system(data, Path("/systems"), "s.toml")


def test_a_full_table_means_what_it_says():
    spec = parse({
        "components": [
            {"name": "plant", "fmu": "p.fmu"},
            {"name": "ctl", "fmu": "builtin:ForceController", "start": {"gain": 2.0, "table": [1, 2]},
             "step_multiple": 4, "tolerance": 1e-8, "isolate": True},
        ],
        "connections": [{"from": "plant.x", "to": "ctl.u"},
                        {"from": "ctl.y[2]", "to": "plant.f", "factor": 1e-3, "offset": 0.5}],
        "experiment": {"start": 0.5, "stop": 2.0, "step": 2e-3, "coupling": "jacobi", "order": ["ctl", "plant"],
                       "tolerance": 1e-6},
    })
    assert spec.components == (
        ComponentSpec("plant", "p.fmu", {}, 1, None, False),
        ComponentSpec("ctl", "builtin:ForceController", {"gain": 2.0, "table": [1, 2]}, 4, 1e-8, True),
    )
    assert spec.connections == (ConnectionSpec("plant.x", "ctl.u", 1.0, 0.0), ConnectionSpec("ctl.y[2]", "plant.f", 1e-3, 0.5))
    assert spec.experiment == Experiment(0.5, 2.0, 2e-3, "jacobi", ("ctl", "plant"), 1e-6)
    assert isinstance(spec.components[1].tolerance, float)
    assert spec.base_dir == Path("/systems") and spec.source == "s.toml"


def test_the_defaults_of_a_minimal_table():
    spec = parse({"components": [{"name": "plant", "fmu": "p.fmu"}]})
    assert spec.components == (ComponentSpec("plant", "p.fmu", {}, 1, None, False),)
    assert spec.components[0].start == {} and spec.connections == ()
    assert spec.experiment == Experiment(0.0, None, 1e-3, "gauss-seidel", None, None)


def test_every_problem_of_a_table_is_reported_at_once_with_where_and_what():
    problems = problems_of(parse, {
        "extra": 1,
        "components": [
            "plant",
            {"name": "plant", "fmu": "p.fmu", "colour": "red"},
            {"name": "9lives", "fmu": "x.fmu"},
            {"name": "plant", "fmu": "", "start": [1], "step_multiple": 0, "tolerance": -1, "isolate": "yes"},
            {"name": "ctl", "fmu": "c.fmu", "start": {"a": float("nan"), "b": None, "c": []}, "step_multiple": True},
        ],
        "connections": [
            "plant.x -> ctl.u",
            {"from": "plant.x", "to": "ctl", "gain": 2, "factor": "2", "offset": float("inf")},
        ],
        "experiment": {"stop": 0.0, "start": 1.0, "step": 0, "coupling": 7, "order": "plant", "tolerance": 0,
                       "algorithm": "x"},
    })
    assert problems == [
        "s.toml: unknown key 'extra'; allowed: components, connections, experiment",
        "s.toml: components[0]: must be a table",
        "s.toml: components[1]: unknown key 'colour'; allowed: fmu, isolate, name, start, step_multiple, tolerance",
        "s.toml: components[2]: name = '9lives' must be an identifier (letters, digits, _)",
        "s.toml: component 'plant': the name is used twice",
        "s.toml: component 'plant': fmu = '' must be a path or builtin:NAME",
        "s.toml: component 'plant': start must be a table of variable = value",
        "s.toml: component 'plant': step_multiple = 0 must be an integer >= 1",
        "s.toml: component 'plant': tolerance = -1 must be a finite number > 0",
        "s.toml: component 'plant': isolate = 'yes' must be true or false",
        "s.toml: component 'ctl': start value a = nan is not finite",
        "s.toml: component 'ctl': start value b = None must be a number, boolean or string, or a list of them for an array",
        "s.toml: component 'ctl': start value c = [] must be a number, boolean or string, or a list of them for an array",
        "s.toml: component 'ctl': step_multiple = True must be an integer >= 1",
        "s.toml: connections[0]: must be a table with from and to",
        "s.toml: connections[1]: unknown key 'gain'; allowed: factor, from, offset, to",
        "s.toml: connections[1]: to = 'ctl' must be instance.variable",
        "s.toml: connections[1]: factor = '2' must be a finite number",
        "s.toml: connections[1]: offset = inf must be a finite number",
        "s.toml: [experiment]: unknown key 'algorithm'; allowed: coupling, order, start, step, stop, tolerance",
        "s.toml: [experiment] stop = 0.0: must be after start = 1.0",
        "s.toml: [experiment] step = 0: must be a finite number > 0",
        "s.toml: [experiment] tolerance = 0: must be a finite number > 0",
        "s.toml: [experiment] coupling = 7: must be the name of a coupling",
        "s.toml: [experiment] order = 'plant': must be a list of instance names",
    ]


@pytest.mark.parametrize("experiment, message", [
    ({"start": "0"}, "s.toml: [experiment] start = '0': must be a finite number"),
    ({"stop": float("nan")}, "s.toml: [experiment] stop = nan: must be a finite number"),
    ({"step": "1e-3"}, "s.toml: [experiment] step = '1e-3': must be a finite number > 0"),
    ({"tolerance": "small"}, "s.toml: [experiment] tolerance = 'small': must be a finite number > 0"),
    ({"order": ["plant", 2]}, "s.toml: [experiment] order = ('plant', 2): must be a list of instance names"),
])
def test_each_experiment_field_is_checked(experiment, message):
    assert problems_of(parse, {"components": [{"name": "plant", "fmu": "p.fmu"}], "experiment": experiment}) == [message]


def test_a_coupling_of_no_known_name_is_refused_by_the_one_registry_naming_the_file():
    """The name is looked up where the couplings are (cosim.engine.coupling), before any FMU is
    opened; the file loads, as its name is no grammar's business."""
    from cosim.engine.master import Master

    spec = parse({"components": [{"name": "plant", "fmu": "p.fmu"}], "experiment": {"stop": 1.0, "coupling": "jacobbi"}})
    with pytest.raises(SystemDescriptionError, match=r"^s.toml: \[experiment\] coupling = 'jacobbi': must be one of "
                                                     r"gauss-seidel, jacobi, iterative \(did you mean 'jacobi'\?\)$"):
        Master(spec)


@pytest.mark.parametrize("experiment", [{"tolerance": 0.5}, {"stop": 1.5, "start": 1.0}, {"order": []}])
def test_experiment_values_at_the_edge_are_accepted(experiment):
    parse({"components": [{"name": "plant", "fmu": "p.fmu"}], "experiment": experiment})


@pytest.mark.parametrize("data, message", [
    ({}, "s.toml: needs at least one [[components]] table"),
    ({"components": []}, "s.toml: needs at least one [[components]] table"),
    ({"components": [{"name": "p", "fmu": "p.fmu"}], "connections": {"from": "a.b"}}, "s.toml: connections must be an array of tables"),
    ({"components": [{"name": "p", "fmu": "p.fmu"}], "experiment": [1]}, "s.toml: [experiment] must be a table"),
    ({"components": [{"name": "p", "fmu": "p.fmu", "tolerance": "1e-6"}]},
     "s.toml: component 'p': tolerance = '1e-6' must be a finite number > 0"),
])
def test_a_table_of_the_wrong_shape_is_named(data, message):
    assert problems_of(parse, data) == [message]


# --- overrides ----------------------------------------------------------------------------------

def test_later_overrides_win_key_by_key_in_every_field():
    first = Overrides({"a": ("a.fmu", "1")}, {"a.x": (1, "1"), "a.y": (2, "1")}, {"step": 1e-3, "stop": 1.0}, {"a": "1", "b": "1"})
    later = Overrides({"a": ("b.fmu", "2")}, {"a.y": (3, "2")}, {"stop": 2.0}, {"b": "2"})
    merged = first.merged(later)
    assert merged.fmus == {"a": ("b.fmu", "2")}
    assert merged.starts == {"a.x": (1, "1"), "a.y": (3, "2")}
    assert merged.experiment == {"step": 1e-3, "stop": 2.0}
    assert merged.isolate == {"a": "1", "b": "2"}


def test_start_values_set_from_outside_keep_their_origin_or_none():
    spec = parse({"components": [{"name": "plant", "fmu": "p.fmu", "start": {"a": 1}}]})
    changed = spec.with_start_values({"plant.a": 2, "plant.b": 3}, {"plant.a": "--set plant.a=2"})
    assert changed.components[0].start == {"a": 2, "b": 3}
    assert changed.origins == {"start:plant.a": "--set plant.a=2"}
    assert changed.origin("start:plant.b", "s.toml") == "s.toml"


def test_relative_fmu_paths_are_read_from_the_systems_folder():
    spec = parse({"components": [{"name": "a", "fmu": "p.fmu"}, {"name": "b", "fmu": "/abs/q.fmu"},
                                 {"name": "c", "fmu": "builtin:Ground"}, {"name": "d", "fmu": "data:rec.csv"}]})
    assert [spec.resolve_fmu(c) for c in spec.components] == ["/systems/p.fmu", "/abs/q.fmu", "builtin:Ground",
                                                              "data:/systems/rec.csv"]
