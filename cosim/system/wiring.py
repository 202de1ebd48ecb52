"""Open a system's components and check the system against their model descriptions.

Pure checks over the system description and the components' declared variables (nothing is
instantiated): start values, connections, and the Gauss-Seidel order. The master runs them
before anything is instantiated, and :func:`cosim.system.ssp.export_ssp` runs the same ones
before it writes an archive, so a system that exports is a system that runs.
"""

from __future__ import annotations

import math
from pathlib import Path

from cosim.errors import ConnectionCheckError, SystemDescriptionError, did_you_mean
from cosim.fmi import Component, open_fmu_component
from cosim.fmi.builtin import BUILTIN_PREFIX, resolve_builtin
from cosim.fmi.data_source import DATA_PREFIX, DataSource
from cosim.fmi.isolation import IsolatedComponent
from cosim.system.spec import ConnectionSpec, SystemSpec, flat_items

__all__ = ["TYPE_GROUPS", "SETTABLE", "LOOP_RULES", "open_components", "check_start_values", "check_connections", "derive_order", "algebraic_loops",
           "resolve_order", "check_capabilities", "check_system", "expanded_start", "expand_array_connections"]

# The master's exchange groups, by FMI 2 type (FMI 3 components report their types in these terms).
TYPE_GROUPS = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean", "String": "String",
               "Binary": "Binary"}  # FMI 3 Binary: start values as hex text, outputs recorded as hex
SETTABLE = {"parameter", "input"}


def open_components(system: SystemSpec, build_dir: Path | None = None, self_contained: bool = False) -> dict[str, Component]:
    """Every component of ``system``, its FMU opened (``builtin:`` FMUs built when missing or
    stale; ``self_contained``: carrying their CPython, as an export may ask).

    Raises
    ------
    SystemDescriptionError
        Listing every FMU that cannot be opened, with its component.
    """
    components, problems = {}, []
    for spec in system.components:
        reference = system.resolve_fmu(spec)
        try:
            if reference.startswith(DATA_PREFIX):
                if spec.isolate:
                    raise SystemDescriptionError("isolate = true hosts an FMU in a process of its own; recorded signals "
                                                 "(fmu = \"data:...\") are read in process")
                components[spec.name] = DataSource(spec.name, Path(reference[len(DATA_PREFIX):]))
                continue
            path = (resolve_builtin(reference, build_dir, self_contained) if reference.startswith(BUILTIN_PREFIX)
                    else Path(reference))
            components[spec.name] = IsolatedComponent(spec.name, path) if spec.isolate else open_fmu_component(spec.name, path)
        except SystemDescriptionError as error:
            where = system.origin(f"fmu:{spec.name}", f"{system.source}: component {spec.name!r}")
            problems += [f"{where}: {p}" for p in error.problems]
    if problems:
        raise SystemDescriptionError(problems)
    return components


def _is_hex(text: str) -> bool:
    try:
        bytes.fromhex(text)
    except ValueError:
        return False
    return True


def expanded_start(start: dict, component: Component) -> dict:
    """Start values with each whole-array value (a list, nested for more dimensions, in
    row-major order) spread over the array's elements ``name[i]``, ``name[i,j]``; anything
    else as given (a list of the wrong length stays whole, for the check to name)."""
    arrays = component.arrays
    expanded = {}
    for name, value in start.items():
        if name in arrays and isinstance(value, (list, tuple)) and len(flat_items(value)) == len(arrays[name][1]):
            expanded.update(zip(arrays[name][1], flat_items(value)))
        else:
            expanded[name] = value
    return expanded


def check_start_values(system: SystemSpec, components: dict[str, Component]) -> None:
    """Every start value names a parameter or input of its component and fits its type.

    Raises
    ------
    SystemDescriptionError
        Listing every problem.
    """
    problems = []
    for spec in system.components:
        component = components[spec.name]
        variables = component.variables
        # The file's start values that an FMU swapped in with --fmu lacks: one problem, in the
        # words the user typed, not one line per value naming a file they never opened.
        swapped = f"fmu:{spec.name}" in system.origins
        unmatched = []
        for name, value in expanded_start(spec.start, component).items():
            if name in component.structural:
                problems.append(f"{system.origin(f'start:{spec.name}.{name}', system.source)}: {spec.name}.{name} fixes the "
                                f"size of an array; changing it is not supported (arrays keep the dimensions of the "
                                f"model description)")
                continue
            where = system.origin(f"start:{spec.name}.{name}", f"{system.source}: start value {spec.name}.{name} = {value!r}")
            info = variables.get(name)
            if info is None and name in component.arrays:  # a whole array of the wrong size (expanded_start left it whole)
                shape, elements = component.arrays[name]
                given = len(flat_items(value)) if isinstance(value, (list, tuple)) else 1
                problems.append(f"{where}: {name} is an array of shape {'x'.join(map(str, shape))} ({len(elements)} values); "
                                f"the value has {given}")
                continue
            if info is None:
                if swapped and f"start:{spec.name}.{name}" not in system.origins:
                    unmatched.append(f"{name}{did_you_mean(name, variables)}")
                else:
                    problems.append(f"{where}: {spec.name} has no variable {name!r}{did_you_mean(name, variables)}")
                continue
            if info.causality not in SETTABLE:
                problems.append(f"{where}: {name} is an {info.causality}, only parameters and inputs take start values")
                continue
            kind = TYPE_GROUPS.get(info.type)
            ok = (
                (kind == "Real" and isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value))
                or (kind == "Integer" and isinstance(value, int) and not isinstance(value, bool))
                or (kind == "Boolean" and isinstance(value, bool))
                or (kind == "String" and isinstance(value, str))
                or (kind == "Binary" and isinstance(value, str) and _is_hex(value))
            )
            if not ok:
                hint = " (give its bytes as hex, 0a0b0c)" if kind == "Binary" else ""
                problems.append(f"{where}: {name} is {info.type}; the value does not fit{hint}")
        if unmatched:
            problems.append(f"{system.origin(f'fmu:{spec.name}', spec.name)}: the FMU has no variable of {len(unmatched)} "
                            f"name(s) the system ({Path(system.source).name}) gives {spec.name} a start value: "
                            f"{', '.join(unmatched)}; is it the FMU of {spec.name}?")
    if problems:
        raise SystemDescriptionError(problems)


_INTEGER_RANGES = {"Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1), "Int16": (-2**15, 2**15 - 1),
                   "UInt16": (0, 2**16 - 1), "Int32": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1),
                   "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1)}


def _integer_type(component: Component, name: str) -> str:
    """The FMI integer type of a variable: FMI 3's own (an enumeration is Int64), FMI 2's Int32."""
    kind = component.fmi3_types.get(name)
    if kind is None:
        return "Int32"
    return "Int64" if kind == "Enumeration" else kind


def _integer_range(component: Component, name: str) -> tuple[int, int]:
    return _INTEGER_RANGES.get(_integer_type(component, name), _INTEGER_RANGES["Int64"])


def expand_array_connections(system: SystemSpec, components: dict[str, Component]) -> SystemSpec:
    """``a.vector -> b.vector`` between two FMI 3 arrays of the same shape as one connection
    per element (``a.vector[1] -> b.vector[1]``, ...); a shape mismatch is left whole, for
    :func:`check_connections` to report the unknown name."""
    from dataclasses import replace

    connections, changed = [], False
    for connection in system.connections:
        source, target = components.get(connection.source_instance), components.get(connection.target_instance)
        out = source.arrays.get(connection.source_variable) if source is not None else None
        into = target.arrays.get(connection.target_variable) if target is not None else None
        if out is None or into is None or out[0] != into[0]:
            connections.append(connection)
            continue
        changed = True
        connections += [replace(connection, source=f"{connection.source_instance}.{a}", target=f"{connection.target_instance}.{b}")
                        for a, b in zip(out[1], into[1])]
    return replace(system, connections=tuple(connections)) if changed else system


def check_connections(system: SystemSpec, components: dict[str, Component]) -> list[str]:
    """Both ends exist, output to input, same type group, one source per input, units equal or
    converted by factor/offset.

    Returns
    -------
    list of str
        Warnings: the inputs that no connection feeds.

    Raises
    ------
    ConnectionCheckError
        Listing every problem.
    """
    problems, fed = [], {}
    source = system.source
    # A swapped FMU (--fmu) that lacks names the system connects: one problem for that FMU.
    swapped = {instance for instance in components if f"fmu:{instance}" in system.origins}
    lacking: dict[str, list[str]] = {}
    for connection in system.connections:
        where = f"{source}: connection {connection.source} -> {connection.target}"
        out, into = (_connection_end(where, role, instance, variable, causality, components, swapped, lacking, problems)
                     for role, instance, variable, causality in (
                         ("from", connection.source_instance, connection.source_variable, "output"),
                         ("to", connection.target_instance, connection.target_variable, "input")))
        if out is not None and into is not None:
            problems += _value_problems(where, connection, out, into, components)
        if connection.target in fed:
            problems.append(f"{where}: {connection.target} already has a source, {fed[connection.target]}")
        fed.setdefault(connection.target, connection.source)
    for instance, names in lacking.items():
        problems.append(_lacking_names(system, instance, components[instance], names))
    given = {f"{spec.name}.{variable}" for spec in system.components for variable in spec.start}
    # An input given a start value in the system is held there on purpose (the locked motor's
    # torque in passive.toml); only one left to the FMU's default is suspicious.
    warnings = [f"{source}: input {name}.{info.name} is not connected and has no start value in the system; "
                f"it keeps the FMU's default"
                for name, component in components.items() for info in component.variables.values()
                if info.causality == "input" and f"{name}.{info.name}" not in fed and f"{name}.{info.name}" not in given]
    if problems:
        raise ConnectionCheckError(problems)
    return warnings


def _connection_end(where: str, role: str, instance: str, variable: str, causality: str, components: dict[str, Component],
                    swapped: set[str], lacking: dict[str, list[str]], problems: list[str]):
    """The variable at one end of a connection, or None when it does not exist (a name a
    swapped FMU lacks goes to ``lacking``, to be said once per FMU); a wrong causality is a
    problem, and the variable is still returned."""
    component = components.get(instance)
    if component is None:
        problems.append(f"{where}: unknown instance {instance!r}{did_you_mean(instance, components)}")
        return None
    info = component.variables.get(variable)
    if info is None:
        if instance in swapped:
            lacking.setdefault(instance, []).append(f"{variable}{did_you_mean(variable, component.variables)}")
        else:
            problems.append(f"{where}: {instance} has no variable {variable!r}{did_you_mean(variable, component.variables)}")
        return None
    if info.causality != causality:
        problems.append(f"{where}: {instance}.{variable} is an {info.causality}, a connection goes {role} an {causality}")
    return info


def _value_problems(where: str, connection: ConnectionSpec, out, into, components: dict[str, Component]) -> list[str]:
    """What stops the values of ``out`` reaching ``into``: type groups, integer widths, scaling
    of a non-Real, units without a conversion."""
    problems = []
    kinds = (TYPE_GROUPS.get(out.type), TYPE_GROUPS.get(into.type))
    if kinds[0] != kinds[1]:
        problems.append(f"{where}: type {out.type} does not match {into.type}")
    elif kinds[0] == "String":
        problems.append(f"{where}: String variables cannot be connected")
    elif kinds[0] == "Integer":
        source, target = components[connection.source_instance], components[connection.target_instance]
        low, high = _integer_range(source, connection.source_variable)
        low_in, high_in = _integer_range(target, connection.target_variable)
        if low < low_in or high > high_in:
            problems.append(f"{where}: {_integer_type(source, connection.source_variable)} "
                            f"values may not fit {_integer_type(target, connection.target_variable)}; "
                            f"connect an integer to one at least as wide")
    scaled = connection.factor != 1.0 or connection.offset != 0.0
    if scaled and kinds[0] != "Real":
        problems.append(f"{where}: factor and offset apply to Real connections only, not {out.type}")
    if out.unit and into.unit and out.unit != into.unit and not scaled:
        problems.append(f"{where}: unit {out.unit} does not match {into.unit}; give factor/offset to convert")
    return problems


def _lacking_names(system: SystemSpec, instance: str, component: Component, names: list[str]) -> str:
    """One problem for a swapped FMU without variables the system connects to its instance:
    each name with the nearest one it has, and the names it has."""
    has = {causality: [v.name for v in component.variables.values() if v.causality == causality] for causality in ("input", "output")}
    return (f"{system.origin(f'fmu:{instance}', instance)}: the FMU has no variable of {len(names)} name(s) the system connects "
            f"to {instance}: {', '.join(names)}; its inputs are {', '.join(has['input']) or 'none'}, its outputs "
            f"{', '.join(has['output']) or 'none'}. Rename them in the FMU, or wire its own names in a system file "
            f"(docs/own-controller.md, 'A controller from another tool')")


LOOP_RULES = ("refuse", "declaration", "blocks")
"""How an ordering may treat an algebraic loop (:func:`derive_order`); each coupling names one."""


def derive_order(components: dict[str, Component], connections: tuple[ConnectionSpec, ...], declared: list[str],
                 loops: str = "refuse") -> list[str]:
    """Gauss-Seidel order: a source comes before every component whose outputs depend on the
    input it feeds. Ties keep the declaration order. An algebraic loop is treated as the
    coupling says (its ``loop_rule``, :class:`cosim.engine.coupling.base.Coupling`): ``refuse``
    (Gauss-Seidel: there is no order), ``declaration`` (Jacobi, where it is no obstacle: its
    components follow in declaration order) or ``blocks`` (the iterative coupling: each loop,
    :func:`algebraic_loops`, takes its place as one block, its members in declaration order,
    and is iterated at each step).

    Raises
    ------
    SystemDescriptionError
        Under ``refuse``, when direct feedthrough closes a loop (an algebraic loop), naming the
        two ways out; for a rule not among the three.
    """
    if loops not in LOOP_RULES:
        raise SystemDescriptionError(f"loop rule {loops!r}: expected one of {', '.join(LOOP_RULES)}")
    after: dict[str, set[str]] = {name: set() for name in declared}
    fed: dict[str, set[str]] = {name: set() for name in declared}  # inputs each component is given
    for connection in connections:
        source, target = connection.source_instance, connection.target_instance
        fed[target].add(connection.target_variable)
        if source == target:
            continue
        dependencies = components[target].output_dependencies()
        if any(deps is None or connection.target_variable in deps for deps in dependencies.values()):
            after[target].add(source)
    # Recorded data steps after the components whose outputs depend on none of their inputs, so
    # that these take from it the values at the start of their step, as they took them from the
    # component that was recorded, and before the rest, which take those at its end.
    plain = [name for name in declared if not components[name].is_data_source
             and not any(deps is None or deps & fed[name] for deps in components[name].output_dependencies().values())]
    for name in declared:
        if components[name].is_data_source:
            after[name] |= set(plain)
    if loops == "blocks":
        return [name for block in _blocks(after, declared) for name in block]
    order: list[str] = []
    remaining = list(declared)
    while remaining:
        ready = [name for name in remaining if after[name] <= set(order)]
        if not ready:
            if loops == "declaration":
                # Jacobi takes every input from the start of the step, so a loop needs no order;
                # the order only settles the start values, here the loop in declaration order.
                return order + remaining
            raise SystemDescriptionError(
                f"algebraic loop: {', '.join(remaining)} feed each other through direct feedthrough, so Gauss-Seidel "
                "has no order to step them in: run with --coupling jacobi (every input from the start of the step), "
                "or give the order ([experiment] order = [...] in a system file, or --order A,B,... for any system, an SSP too)"
            )
        order.append(ready[0])
        remaining.remove(ready[0])
    return order


def _feedthrough_graph(components: dict[str, Component], connections, declared: list[str]) -> dict[str, set[str]]:
    """For each component, the components it must step after (their outputs feed an input its
    outputs depend on directly)."""
    after: dict[str, set[str]] = {name: set() for name in declared}
    for connection in connections:
        source, target = connection.source_instance, connection.target_instance
        dependencies = components[target].output_dependencies()
        if any(deps is None or connection.target_variable in deps for deps in dependencies.values()):
            after[target].add(source)
    return after


def _blocks(after: dict[str, set[str]], declared: list[str]) -> list[list[str]]:
    """The strongly connected components of the feedthrough graph in a stepping order: a block
    after every block it depends on, ties by declaration order; members in declaration order."""
    # Which components reach which (the graphs are a handful of components: a closure is enough).
    reach = {name: set(after[name]) for name in declared}
    changed = True
    while changed:
        changed = False
        for name in declared:
            grown = reach[name].union(*(reach[other] for other in reach[name]))
            if grown != reach[name]:
                reach[name], changed = grown, True
    blocks: list[list[str]] = []
    seen: set[str] = set()
    for name in declared:
        if name not in seen:
            block = [other for other in declared if other == name or (other in reach[name] and name in reach[other])]
            blocks.append(block)
            seen.update(block)
    ordered: list[list[str]] = []
    while blocks:
        done = {name for block in ordered for name in block}
        ready = next(block for block in blocks if all(after[m] - set(block) <= done for m in block))
        ordered.append(ready)
        blocks.remove(ready)
    return ordered


def algebraic_loops(system: SystemSpec, components: dict[str, Component]) -> list[list[str]]:
    """The algebraic loops of ``system``: groups of components that feed each other through
    direct feedthrough (a component feeding itself is a loop of one), in stepping order."""
    declared = [c.name for c in system.components]
    after = _feedthrough_graph(components, system.connections, declared)
    return [block for block in _blocks(after, declared) if len(block) > 1 or block[0] in after[block[0]]]


def resolve_order(system: SystemSpec, components: dict[str, Component], loops: str = "refuse") -> list[str]:
    """``[experiment] order`` when given (each instance once), else :func:`derive_order` under
    the loop rule ``loops``."""
    declared = [c.name for c in system.components]
    if system.experiment.order is None:
        return derive_order(components, system.connections, declared, loops)
    order = list(system.experiment.order)
    if sorted(order) != sorted(declared):
        raise SystemDescriptionError(
            f"{system.source}: [experiment] order {order!r} must list each instance once: {', '.join(declared)}"
        )
    return order


def check_system(system: SystemSpec, components: dict[str, Component], loops: str | None = "refuse") -> tuple[list[str], list[str]]:
    """All the checks, in the order a run makes them (``loops``: the coupling's loop rule, see
    :func:`derive_order`; None: no stepping order is derived, and the declaration order is
    returned, for a system handed to another tool, which orders it by its own algorithm).

    Returns
    -------
    order : list of str
        The Gauss-Seidel order.
    warnings : list of str
        Unconnected inputs.
    """
    check_start_values(system, components)
    warnings = check_connections(system, components)
    check_capabilities(system, components)
    return (resolve_order(system, components, loops) if loops is not None else [c.name for c in system.components]), warnings


def _whole(ratio: float) -> bool:
    return abs(ratio - round(ratio)) <= 1e-9 * max(1.0, abs(ratio))


def check_capabilities(system: SystemSpec, components: dict[str, Component]) -> None:
    """What the FMUs' capability flags forbid, refused before anything is instantiated.

    - ``needsExecutionTool``: the FMU needs the tool that made it running beside it.
    - ``canHandleVariableCommunicationStepSize = false``: every step of that component must have
      the same length, so its step (the base step times its ``step_multiple``) must divide the
      interval: the master otherwise shortens the last step to land on the stop time.
    - ``canBeInstantiatedOnlyOncePerProcess``: two components of such an FMU in one system.

    Raises
    ------
    SystemDescriptionError
        Listing every problem, with what would do instead.
    """
    problems, once = [], {}
    experiment = system.experiment
    for spec in system.components:
        component = components[spec.name]
        where = f"{system.source}: component {spec.name!r}"
        if component.capability("needsExecutionTool"):
            problems.append(f"{where}: the FMU needs its execution tool (needsExecutionTool = true), the tool that "
                            f"made it, running beside it; hopper-cosim cannot provide it")
        if component.capability("canHandleVariableCommunicationStepSize") is False and experiment.stop is not None:
            own = experiment.step * spec.step_multiple
            if not _whole((experiment.stop - experiment.start) / own):
                whole = experiment.start + math.floor((experiment.stop - experiment.start) / own) * own
                problems.append(f"{where}: the FMU cannot handle a variable communication step size "
                                f"(canHandleVariableCommunicationStepSize = false), and a step of {own:g} s does not "
                                f"divide the interval {experiment.start:g} .. {experiment.stop!r} s (the last step would be "
                                f"shortened); a stop time of {whole!r} s would do")
        if component.capability("canBeInstantiatedOnlyOncePerProcess"):
            key = component.capability("identity")
            if key in once:
                problems.append(f"{where}: its FMU can be instantiated only once per process "
                                f"(canBeInstantiatedOnlyOncePerProcess = true), and {once[key]!r} uses it already")
            once.setdefault(key, spec.name)
    if problems:
        raise SystemDescriptionError(problems)
