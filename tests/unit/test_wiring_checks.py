"""The checks a run makes before it instantiates anything, on components that only declare.

A component here is its variables, arrays and capability flags, nothing more: the checks read
only those. Every problem must come back at once, naming the connection or start value and what
would fit; the expected texts are written out here.
"""

from types import MappingProxyType

import pytest

from cosim.errors import ConnectionCheckError, SystemDescriptionError
from cosim.fmi.component import Component, VariableInfo
from cosim.system.spec import ComponentSpec, ConnectionSpec, Experiment, SystemSpec
from cosim.system.wiring import (
    algebraic_loops,
    check_capabilities,
    check_connections,
    check_start_values,
    derive_order,
    expand_array_connections,
)


class Declared(Component):
    """A component of declared variables: ``variables`` as (type, causality, unit) by name."""

    def __init__(self, variables: dict, *, depends: dict | None = None, arrays: dict | None = None, fmi3_types=None,
                 flags: dict | None = None, data: bool = False):
        self.variables = {name: VariableInfo(name, i, kind, causality, "continuous", unit)
                          for i, (name, (kind, causality, unit)) in enumerate(variables.items())}
        self.depends = depends or {}
        self.arrays = MappingProxyType(arrays or {})
        self.fmi3_types = MappingProxyType(fmi3_types or {})
        self.flags = flags or {}
        self.is_data_source = data

    def output_dependencies(self):
        return {name: self.depends.get(name, set()) for name, info in self.variables.items() if info.causality == "output"}

    def capability(self, flag):
        return self.flags.get(flag)

    def _touched(self, *args):  # pragma: no cover - the checks call none of these
        raise AssertionError("a check used the component beyond its declarations")

    instantiate = setup = exit_initialization = terminate = free = reader = writer = do_step = _touched


ONE_SECOND = Experiment(stop=1.0)


def system(connections=(), starts=None, experiment=ONE_SECOND, multiples=None, names=("a", "b")):
    starts, multiples = starts or {}, multiples or {}
    components = tuple(ComponentSpec(n, f"{n}.fmu", starts.get(n, {}), multiples.get(n, 1)) for n in names)
    return SystemSpec(components, tuple(ConnectionSpec(*c) for c in connections), experiment, source="s.toml")


A = {"x": ("Real", "output", "m"), "f": ("Real", "output", "N"), "n": ("Integer", "output", None),
     "label": ("String", "output", None), "flag": ("Boolean", "output", None), "u": ("Real", "input", "m")}
B = {"u": ("Real", "input", "m"), "v": ("Real", "input", "m"), "i": ("Integer", "input", None), "s": ("String", "input", None),
     "w": ("Real", "input", None), "y": ("Real", "output", None), "k": ("Real", "parameter", None),
     "data": ("Binary", "parameter", None)}


def test_every_connection_problem_is_named_at_once():
    components = {"a": Declared(A), "b": Declared(B)}
    connections = [
        ("c.x", "b.u"),                # no instance c
        ("a.speed", "b.u"),            # no variable
        ("a.u", "b.v"),                # from an input
        ("a.x", "b.y"),                # to an output
        ("a.flag", "b.w"),             # Boolean into Real
        ("a.label", "b.s"),            # Strings
        ("a.n", "b.i", 2.0),           # a factor on an Integer
        ("a.f", "b.u"),                # N into m, unconverted
        ("a.x", "b.u"),                # b.u fed twice
    ]
    with pytest.raises(ConnectionCheckError) as caught:
        check_connections(system(connections), components)
    assert caught.value.problems == [
        "s.toml: connection c.x -> b.u: unknown instance 'c'",
        "s.toml: connection a.speed -> b.u: a has no variable 'speed'",
        "s.toml: connection a.speed -> b.u: b.u already has a source, c.x",
        "s.toml: connection a.u -> b.v: a.u is an input, a connection goes from an output",
        "s.toml: connection a.x -> b.y: b.y is an output, a connection goes to an input",
        "s.toml: connection a.flag -> b.w: type Boolean does not match Real",
        "s.toml: connection a.label -> b.s: String variables cannot be connected",
        "s.toml: connection a.n -> b.i: factor and offset apply to Real connections only, not Integer",
        "s.toml: connection a.f -> b.u: unit N does not match m; give factor/offset to convert",
        "s.toml: connection a.f -> b.u: b.u already has a source, c.x",
        "s.toml: connection a.x -> b.u: b.u already has a source, c.x",
    ]


def test_a_converted_connection_and_the_inputs_left_alone():
    components = {"a": Declared(A), "b": Declared(B)}
    warnings = check_connections(system([("a.f", "b.u", 1e-3)], starts={"b": {"v": 1.0}}), components)
    assert warnings == [f"s.toml: input {key} is not connected and has no start value in the system; it keeps the FMU's default"
                        for key in ("a.u", "b.i", "b.s", "b.w")]


def test_an_integer_connection_must_not_narrow():
    wide = Declared({"n": ("Integer", "output", None)}, fmi3_types={"n": "Int64"})
    narrow = Declared({"i": ("Integer", "input", None)}, fmi3_types={"i": "Int16"})
    with pytest.raises(ConnectionCheckError) as caught:
        check_connections(system([("a.n", "b.i")]), {"a": wide, "b": narrow})
    assert caught.value.problems == ["s.toml: connection a.n -> b.i: Int64 values may not fit Int16; "
                                     "connect an integer to one at least as wide"]
    assert check_connections(system([("b.n", "a.i")], names=("b", "a")),
                             {"a": Declared({"i": ("Integer", "input", None)}, fmi3_types={"i": "Enumeration"}), "b": wide}) == []


def test_start_values_that_do_not_fit_say_what_would():
    components = {"a": Declared(A), "b": Declared(B)}
    starts = {"b": {"k": "high", "data": "xyz", "i": 1.5, "nothing": 1}, "a": {"x": 1.0}}
    with pytest.raises(SystemDescriptionError) as caught:
        check_start_values(system(starts=starts), components)
    assert caught.value.problems == [
        "s.toml: start value a.x = 1.0: x is an output, only parameters and inputs take start values",
        "s.toml: start value b.k = 'high': k is Real; the value does not fit",
        "s.toml: start value b.data = 'xyz': data is Binary; the value does not fit (give its bytes as hex, 0a0b0c)",
        "s.toml: start value b.i = 1.5: i is Integer; the value does not fit",
        "s.toml: start value b.nothing = 1: b has no variable 'nothing'",
    ]
    check_start_values(system(starts={"b": {"k": 2, "data": "0a0b0c", "i": 3, "s": "text"}}), components)


def test_array_connections_are_spread_over_their_elements_when_the_shapes_agree():
    elements = ["v[1]", "v[2]", "v[3]"]
    vector = {name: ("Real", "output", None) for name in elements}
    into = {name.replace("v", "w"): ("Real", "input", None) for name in elements}
    components = {"a": Declared(vector, arrays={"v": ((3,), elements)}),
                  "b": Declared(into, arrays={"w": ((3,), [n.replace("v", "w") for n in elements]), "m": ((1, 3), [])})}
    spread = expand_array_connections(system([("a.v", "b.w", 2.0)]), components)
    assert spread.connections == tuple(ConnectionSpec(f"a.v[{i}]", f"b.w[{i}]", 2.0) for i in (1, 2, 3))
    left = system([("a.v", "b.m"), ("a.v", "c.w"), ("a.x", "b.w")])
    assert expand_array_connections(left, components) is left


def test_a_whole_array_start_value_must_have_the_arrays_size():
    elements = ["m[1,1]", "m[1,2]", "m[2,1]", "m[2,2]"]
    matrix = Declared({n: ("Real", "parameter", None) for n in elements} | {"k": ("Real", "parameter", None)},
                      arrays={"m": ((2, 2), elements)})
    with pytest.raises(SystemDescriptionError) as caught:
        check_start_values(system(starts={"a": {"m": [[1.0, 2.0], [3.0]], "k": [1.0, 2.0]}}, names=("a",)), {"a": matrix})
    assert caught.value.problems == [
        "s.toml: start value a.m = [[1.0, 2.0], [3.0]]: m is an array of shape 2x2 (4 values); the value has 3",
        "s.toml: start value a.k = [1.0, 2.0]: k is Real; the value does not fit",
    ]
    with pytest.raises(SystemDescriptionError, match=r"m is an array of shape 2x2 \(4 values\); the value has 1$"):
        check_start_values(system(starts={"a": {"m": 1.0}}, names=("a",)), {"a": matrix})
    check_start_values(system(starts={"a": {"m": [[1.0, 2.0], [3.0, 4.0]], "m[2,1]": 5.0}}, names=("a",)), {"a": matrix})


def test_integer_connections_by_range_fmi2_integers_being_int32():
    def one(out_type, in_type):
        source = Declared({"n": ("Integer", "output", None)}, fmi3_types={"n": out_type} if out_type else None)
        target = Declared({"i": ("Integer", "input", None)}, fmi3_types={"i": in_type} if in_type else None)
        try:
            return check_connections(system([("a.n", "b.i")]), {"a": source, "b": target})
        except ConnectionCheckError as error:
            return error.problems

    assert one(None, "Int32") == [] and one("Int32", None) == [] and one("UInt16", "Int32") == []
    assert one(None, "Int16") == ["s.toml: connection a.n -> b.i: Int32 values may not fit Int16; connect an integer to one "
                                  "at least as wide"]
    assert one("UInt32", "Int32") == ["s.toml: connection a.n -> b.i: UInt32 values may not fit Int32; connect an integer to "
                                      "one at least as wide"]  # too high only
    assert one("Int8", "UInt64") == ["s.toml: connection a.n -> b.i: Int8 values may not fit UInt64; connect an integer to "
                                     "one at least as wide"]  # too low only


def test_a_fixed_step_fmu_needs_its_own_step_to_divide_the_interval():
    fixed = Declared({}, flags={"canHandleVariableCommunicationStepSize": False})
    components = {"a": fixed, "b": Declared({})}
    check_capabilities(system(experiment=Experiment(stop=1.0, step=0.1), multiples={"a": 5}), components)
    with pytest.raises(SystemDescriptionError) as caught:
        check_capabilities(system(experiment=Experiment(stop=0.5, step=0.1), multiples={"a": 2}), components)
    assert caught.value.problems == [
        "s.toml: component 'a': the FMU cannot handle a variable communication step size "
        "(canHandleVariableCommunicationStepSize = false), and a step of 0.2 s does not divide the interval 0 .. 0.5 s "
        "(the last step would be shortened); a stop time of 0.4 s would do"]


def test_capability_flags_that_refuse_a_system():
    tool = Declared({}, flags={"needsExecutionTool": True})
    once = Declared({}, flags={"canBeInstantiatedOnlyOncePerProcess": True, "identity": "guid-1"})
    with pytest.raises(SystemDescriptionError) as caught:
        check_capabilities(system(names=("t", "o1", "o2")), {"t": tool, "o1": once, "o2": once})
    assert caught.value.problems == [
        "s.toml: component 't': the FMU needs its execution tool (needsExecutionTool = true), the tool that made it, "
        "running beside it; hopper-cosim cannot provide it",
        "s.toml: component 'o2': its FMU can be instantiated only once per process "
        "(canBeInstantiatedOnlyOncePerProcess = true), and 'o1' uses it already"]


def feedthrough(*outputs_on_inputs):
    """A component whose output ``y`` depends on input ``u`` directly (or not)."""
    return Declared({"u": ("Real", "input", None), "y": ("Real", "output", None)}, depends={"y": {"u"}} if outputs_on_inputs else {})


def test_the_order_follows_direct_feedthrough_and_recorded_data_steps_after_the_plain_components():
    components = {"a": feedthrough(True), "b": feedthrough(), "c": feedthrough(True), "rec": Declared({"y": ("Real", "output", None)}, data=True)}
    connections = tuple(ConnectionSpec(*c) for c in [("b.y", "a.u"), ("a.y", "c.u")])
    assert derive_order(components, connections, ["a", "b", "c", "rec"]) == ["b", "a", "c", "rec"]
    assert derive_order(components, connections, ["rec", "a", "b", "c"]) == ["b", "rec", "a", "c"]


def test_loops_are_found_as_blocks_in_stepping_order():
    components = {name: feedthrough(True) for name in "abcd"}
    connections = [("a.y", "b.u"), ("b.y", "c.u"), ("c.y", "b.u"), ("d.y", "d.u")]
    spec = system(connections, names=("d", "c", "b", "a"))
    assert algebraic_loops(spec, components) == [["d"], ["c", "b"]]
    # The iterative coupling's rule: each loop one block.
    assert derive_order(components, spec.connections, ["d", "c", "b", "a"], "blocks") == ["d", "a", "c", "b"]
    # Jacobi's: the loop last, in declaration order; a component feeding itself needs no order.
    assert derive_order(components, spec.connections, ["d", "c", "b", "a"], "declaration") == ["d", "a", "c", "b"]
    with pytest.raises(SystemDescriptionError, match="algebraic loop: c, b feed each other"):
        derive_order(components, spec.connections, ["d", "c", "b", "a"])
    with pytest.raises(SystemDescriptionError, match="loop rule 'jacobi': expected one of refuse, declaration, blocks"):
        derive_order(components, spec.connections, ["d", "c", "b", "a"], "jacobi")


def test_each_coupling_names_the_loop_rule_the_order_knows():
    from cosim.engine.coupling import COUPLINGS
    from cosim.system.wiring import LOOP_RULES

    assert {name: coupling.loop_rule for name, coupling in COUPLINGS.items()} == {
        "gauss-seidel": "refuse", "jacobi": "declaration", "iterative": "blocks"}
    assert all(coupling.loop_rule in LOOP_RULES for coupling in COUPLINGS.values())
