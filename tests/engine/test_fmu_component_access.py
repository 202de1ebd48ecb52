"""An FMU component read and written directly, in any order of names, in both FMI versions.

The master asks for names grouped by type; anyone else (a test, a script, the isolated host)
may ask in any order, and must get each value where it asked, of its type: a Boolean as a bool,
an integer as an int, a String as text, an FMI 3 Binary as hex. And every FMI call our
components name in an error is a real FMI function, so the name can be looked up.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
from support.c_test_fmus import build_types_fmu

from cosim.fmi import open_fmu_component

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("access")
    return {version: build_types_fmu(version, folder / str(version)) for version in (2, 3)}


def started(fmu):
    component = open_fmu_component("m", fmu)
    component.instantiate()
    component.setup(0.0, 1.0)
    component.exit_initialization()
    return component


@pytest.mark.parametrize("version", [2, 3])
def test_values_come_back_where_they_were_asked_and_of_their_type(fmus, version):
    component = started(fmus[version])
    try:
        mixed = ["Boolean_out", "Float64_in", "Int32_out", "gain", "Boolean_in", "steps"]
        component.writer(["Float64_in", "Boolean_in"])([0.75, False])
        assert component.do_step(0.0, 0.1) == 0
        values = component.reader(mixed)()
        assert values == [True, 0.75, -70000 + 1, 2.0, False, 1]
        assert [type(v) for v in values] == [bool, float, int, float, bool, int]
        grouped = component.reader(["gain", "Float64_in", "Boolean_out", "Boolean_in"])()  # in groups: the fast path
        assert grouped == [2.0, 0.75, True, False] and [type(v) for v in grouped[2:]] == [bool, bool]
        texts = component.text_reader(["String_out", "label"] + (["Binary_out"] if version == 3 else []))()
        assert texts[:2] == ['label/in, "quoted"#1', "label"]
        if version == 3:
            assert texts[2] == "0c0b0a"  # the start value 0a0b0c reversed, as hex
        component.set_string("label", "L")
        assert component.text_reader(["label"])() == ["L"]
    finally:
        component.free()


@pytest.mark.parametrize("version", [2, 3])
def test_text_is_not_exchanged_as_numbers(fmus, version):
    from cosim.errors import SystemDescriptionError

    component = open_fmu_component("m", fmus[version])
    expected = "FMI 3 String" if version == 3 else "String"
    with pytest.raises(SystemDescriptionError, match=rf"^m.String_out: {expected} variables cannot be exchanged"):
        component.reader(["Float64_out", "String_out"])
    component.free()


def test_fmi3_arrays_are_read_and_written_by_element_in_any_order(fmus):
    component = started(fmus[3])
    try:
        component.writer(["vector_in[3]", "vector_in[1]"])([30.0, 10.0])
        component.do_step(0.0, 0.1)
        assert component.reader(["vector_out[3]", "gain", "vector_out[1]", "vector_out[2]"])() == [60.0, 2.0, 20.0, 4.0]
        assert component.reader(["matrix_out[2,1]", "matrix_out[1,2]"])() == [12, 11]  # 10 steps + 2 i + j
    finally:
        component.free()


def _fmi_function_names() -> set[str]:
    """Every FMI 2 and FMI 3 function, without its prefix (``doStep``, ``getFloat64``, ...)."""
    import fmpy

    headers = Path(fmpy.__file__).parent / "c-code"
    names = set()
    for header, prefix in (("fmi2FunctionTypes.h", "fmi2"), ("fmi3FunctionTypes.h", "fmi3")):
        for name in re.findall(rf"typedef\s+\w+\s+{prefix}(\w+)TYPE", (headers / header).read_text()):
            names.add(name[0].lower() + name[1:])
    return names


# The get and set of a group of values of any type: no one FMI function (the FMU's log says which).
_OURS = {"get", "set"}


def _calls_outside_mutants(tree):
    """Every node, but inside mutmut's copies of a function (``x_name__mutmut_3``): a checkout
    that mutmut has mutated holds every mutant beside the original, which this test reads."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and re.search(r"__mutmut_\d+$", node.name):
            continue
        yield node
        stack.extend(ast.iter_child_nodes(node))


def test_every_fmi_call_named_in_an_error_is_an_fmi_function():
    known = _fmi_function_names() | _OURS
    assert {"doStep", "getFMUstate", "enterInitializationMode", "getBinary", "instantiate"} <= known
    named = []
    for path in sorted((ROOT / "cosim" / "fmi").glob("*.py")):
        for node in _calls_outside_mutants(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in ("_call", "_failed", "call_failed"):
                first = node.args[0] if node.args else None
                if isinstance(first, ast.Name) and first.id == "call":
                    continue  # a name handed on from a caller, checked there
                assert isinstance(first, ast.Constant) and isinstance(first.value, str), \
                    f"{path.name}:{node.lineno}: {node.func.attr} without a call name"
                named.append((path.name, node.lineno, first.value))
    assert len(named) > 20
    unknown = [f"{name}:{line}: {call!r}" for name, line, call in named if call not in known]
    assert unknown == []


@pytest.mark.parametrize("version", [2, 3])
def test_every_variable_keeps_the_start_value_its_model_description_gives(fmus, version):
    from fmpy import read_model_description

    component = open_fmu_component("m", fmus[version])
    try:
        # (An FMI 3 array is a variable per element here, each with its own start: tested above.)
        described = {v.name: v.start for v in read_model_description(str(fmus[version])).modelVariables
                     if v.name in component.variables}
        assert {name: component.variables[name].start for name in described} == described
        assert len(described) > 10 and sum(start is not None for start in described.values()) > 5
    finally:
        component.free()
