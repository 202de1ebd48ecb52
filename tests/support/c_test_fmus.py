"""Test FMUs written in C, as another tool would make them: every FMI variable type, no units.

``build_types_fmu(version, folder)`` writes the C source of an FMU from the variable table
below, compiles it with the system's C compiler against fmpy's FMI headers and packs it with a
hand-written model description. It uses what the standard allows and our own FMUs do not:

- FMI 3: Float32, Float64, Int8 to UInt64, Boolean, String, Binary and an Enumeration with its
  type definition; FMI 2: Real, Integer, Boolean, String and an Enumeration.
- No units anywhere (a controller from a tool that gives none).
- FMI 3 arrays with fixed dimensions: ``vector_in`` and ``vector_out`` (3 Float64,
  ``vector_out = gain * vector_in``), ``matrix_out`` (2 x 2 Int32, ``10 steps + 2 i + j``).
- A request to end the simulation: from the step starting at ``stop_after`` on, FMI 3's
  doStep sets ``terminateSimulation``, FMI 2's returns ``fmi2Discard`` with
  ``fmi2Terminated`` true. With ``finish_stop`` non-zero the FMU first completes that step
  (its last successful time is the step's end), as the Modelica Reference-FMUs' Stair does.

Each output is a function of its input of the same type, computed in doStep from the inputs
set before it (no direct feedthrough): ``Float64_out = gain * Float64_in + time``, integers
``in + steps``, ``Boolean_out = not Boolean_in``, the enumeration cycles 1, 2, 3,
``String_out = label/String_in#steps``, ``Binary_out`` is ``Binary_in`` reversed. ``steps``
counts the steps and ``clock`` is the time reached.

``build_pass_through_fmu(folder)``: an FMI 2 FMU whose output ``y`` is its input ``u``, with
direct feedthrough, to put between two components.
"""

from __future__ import annotations

import subprocess
import textwrap
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

# (FMI 3 type, C storage type, FMI 3 C type, FMI 2 type or None)
_TYPES = [
    ("Float64", "double", "fmi3Float64", "Real"),
    ("Float32", "float", "fmi3Float32", None),
    ("Int8", "int8_t", "fmi3Int8", None),
    ("UInt8", "uint8_t", "fmi3UInt8", None),
    ("Int16", "int16_t", "fmi3Int16", None),
    ("UInt16", "uint16_t", "fmi3UInt16", None),
    ("Int32", "int32_t", "fmi3Int32", "Integer"),
    ("UInt32", "uint32_t", "fmi3UInt32", None),
    ("Int64", "int64_t", "fmi3Int64", None),
    ("UInt64", "uint64_t", "fmi3UInt64", None),
    ("Boolean", "bool", "fmi3Boolean", "Boolean"),
    ("Enumeration", "int64_t", "fmi3Int64", "Enumeration"),
    ("String", "string", "fmi3String", "String"),
    ("Binary", "binary", "fmi3Binary", None),
]
INPUT_STARTS = {"Float64": 1.5, "Float32": 0.25, "Int8": -3, "UInt8": 7, "Int16": -300, "UInt16": 600, "Int32": -70000,
                "UInt32": 70000, "Int64": -(2**40), "UInt64": 2**40, "Boolean": True, "Enumeration": 2,
                "String": "in, \"quoted\"", "Binary": "0a0b0c"}


def _variables(version: int) -> list[tuple[str, str, str, object]]:
    """(name, type, causality, start) in value-reference order (FMI 3: 0 is time)."""
    table = [("time", "Float64", "independent", None)] if version == 3 else []
    table += [("gain", "Float64", "parameter", 2.0), ("stop_after", "Float64", "parameter", 1e300),
              ("finish_stop", "Float64", "parameter", 0.0),
              ("label", "String", "parameter", "label")]
    for kind, _, _, fmi2 in _TYPES:
        if version == 3 or fmi2:
            table += [(f"{kind}_in", kind, "input", INPUT_STARTS[kind]), (f"{kind}_out", kind, "output", None)]
    table += [("steps", "Int32", "output", None), ("clock", "Float64", "output", None)]
    if version == 3:
        table += [("vector_in", "Float64", "input", (1.0, 2.0, 3.0)), ("vector_out", "Float64", "output", None),
                  ("matrix_out", "Int32", "output", None)]
    return table


# Array variables (FMI 3): their shapes. vector_out = gain * vector_in; matrix_out[i][j] = 10 * steps + 2 * i + j.
SHAPES = {"vector_in": (3,), "vector_out": (3,), "matrix_out": (2, 2)}


def _storage(kind: str) -> str:
    return next(storage for k, storage, _, _ in _TYPES if k == kind)


def _c_literal(kind: str, value) -> str:
    if kind == "Boolean":
        return "1" if value else "0"
    if kind in ("Int64",):
        return f"INT64_C({value})"
    if kind in ("UInt64",):
        return f"UINT64_C({value})"
    return repr(float(value)) if kind in ("Float64", "Float32") else str(int(value))


def _model_c(version: int, token: str) -> str:
    """The model: variables as struct fields, start values, the doStep computation, and the
    get/set dispatch by value reference."""
    table = _variables(version)
    fields, starts, computations = [], [], []
    for name, kind, _causality, start in table:
        storage = _storage(kind)
        if name in SHAPES:
            size = 1
            for n in SHAPES[name]:
                size *= n
            fields.append(f"{storage} {name}[{size}];")
            if start is not None:
                starts += [f"m->{name}[{k}] = {_c_literal(kind, v)};" for k, v in enumerate(start)]
            continue
        if storage == "string":
            fields.append(f"char {name}[256];")
            if start is not None:
                text = str(start).replace("\\", "\\\\").replace('"', '\\"')
                starts.append(f'snprintf(m->{name}, sizeof m->{name}, "%s", "{text}");')
        elif storage == "binary":
            fields.append(f"unsigned char {name}[64]; size_t {name}_size;")
            if start is not None:
                data = bytes.fromhex(start)
                starts += [f"m->{name}[{i}] = {b};" for i, b in enumerate(data)] + [f"m->{name}_size = {len(data)};"]
        else:
            fields.append(f"{storage} {name};")
            if start is not None:
                starts.append(f"m->{name} = {_c_literal(kind, start)};")
    for kind, storage, _, fmi2 in _TYPES:
        if version == 2 and not fmi2:
            continue
        i, o = f"m->{kind}_in", f"m->{kind}_out"
        if kind in ("Float64",):
            computations.append(f"{o} = m->gain * {i} + t;")
        elif kind == "Float32":
            computations.append(f"{o} = (float)(m->gain * {i});")
        elif kind == "Boolean":
            computations.append(f"{o} = !{i};")
        elif kind == "Enumeration":
            computations.append(f"{o} = {i} % 3 + 1;")
        elif kind == "String":
            computations.append(f'snprintf({o}, sizeof {o}, "%s/%s#%d", m->label, {i}, (int)m->steps);')
        elif kind == "Binary":
            computations.append(f"for (size_t k = 0; k < {i}_size; k++) {o}[k] = {i}[{i}_size - 1 - k]; {o}_size = {i}_size;")
        else:
            computations.append(f"{o} = ({storage})({i} + m->steps);")
    if version == 3:
        computations += ["for (int k = 0; k < 3; k++) m->vector_out[k] = m->gain * m->vector_in[k];",
                         "for (int k = 0; k < 4; k++) m->matrix_out[k] = 10 * m->steps + k;"]
    cases: dict[str, list[str]] = {}
    for vr, (name, kind, causality, _) in enumerate(table):
        if name == "time":  # FMI 3: value reference 0 is the time, stored in clock
            cases.setdefault("Float64", []).append((vr, "clock", causality))
            continue
        group = "Int64" if kind == "Enumeration" and version == 3 else ("Integer" if kind == "Enumeration" else kind)
        cases.setdefault(group, []).append((vr, name, causality))
    return textwrap.dedent("""\
        /* Generated by tests/support/c_test_fmus.py: a test FMU of every type. */
        #include <stdbool.h>
        #include <stdint.h>
        #include <stdio.h>
        #include <string.h>

        #define TOKEN "{token}"
        typedef struct {{
            {fields}
        }} Model;

        static void model_start(Model *m) {{
            memset(m, 0, sizeof *m);
            {starts}
        }}

        static void model_compute(Model *m, double t) {{
            {computations}
        }}
        """).format(token=token, fields="\n    ".join(fields), starts="\n    ".join(starts),
                    computations="\n    ".join(computations)), cases


def _cases_c(cases: dict, kind: str, getter: bool, version: int) -> str:
    """The switch over value references of one type's getter or setter; ``j`` counts values
    (an array takes as many as it has elements)."""
    lines = []
    x = "j" if version == 3 else "i"  # FMI 3 counts values apart from value references
    for vr, name, causality in cases.get(kind, []):
        storage = "string" if kind == "String" else "binary" if kind == "Binary" else "value"
        if name in SHAPES:
            size = 1
            for n in SHAPES[name]:
                size *= n
            check = f"if (j + {size} > nv) return BAD; "
            if getter:
                lines.append(f"case {vr}: {check}for (int k = 0; k < {size}; k++) values[j++] = m->{name}[k]; continue;")
            elif causality in ("parameter", "input"):
                lines.append(f"case {vr}: {check}for (int k = 0; k < {size}; k++) m->{name}[k] = values[j++]; continue;")
            continue
        if getter:
            if storage == "string":
                lines.append(f"case {vr}: values[{x}] = m->{name}; break;")
            elif storage == "binary":
                lines.append(f"case {vr}: values[{x}] = m->{name}; sizes[{x}] = m->{name}_size; break;")
            else:
                lines.append(f"case {vr}: values[{x}] = m->{name}; break;")
        elif causality in ("parameter", "input"):
            if storage == "string":
                lines.append(f'case {vr}: snprintf(m->{name}, sizeof m->{name}, "%s", values[{x}] ? values[{x}] : ""); break;')
            elif storage == "binary":
                lines.append(f"case {vr}: if (sizes[{x}] > sizeof m->{name}) return BAD; memcpy(m->{name}, values[{x}], sizes[{x}]); "
                             f"m->{name}_size = sizes[{x}]; break;")
            else:
                lines.append(f"case {vr}: m->{name} = values[{x}]; break;")
    return "\n            ".join(lines)


_FMI3_API = """
typedef struct {{ Model m; fmi3InstanceEnvironment env; fmi3LogMessageCallback log; int state; double time; }} Instance;
#define BAD fmi3Error
static void say(Instance *c, const char *what) {{ if (c->log) c->log(c->env, fmi3Error, "logStatusError", what); }}

const char *fmi3GetVersion(void) {{ return fmi3Version; }}
fmi3Status fmi3SetDebugLogging(fmi3Instance i, fmi3Boolean on, size_t n, const fmi3String c[]) {{ return fmi3OK; }}
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
        fmi3Boolean logging, fmi3Boolean event_mode, fmi3Boolean early_return, const fmi3ValueReference required[],
        size_t n_required, fmi3InstanceEnvironment env, fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update) {{
    Instance *c;
    if (!token || strcmp(token, TOKEN) != 0 || event_mode) return NULL;
    c = (Instance *)calloc(1, sizeof *c);
    if (!c) return NULL;
    c->env = env; c->log = log;
    model_start(&c->m);
    return c;
}}
{_FMI3_OTHER_INTERFACES}fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean td, fmi3Float64 tol, fmi3Float64 start, fmi3Boolean sd,
        fmi3Float64 stop) {{ Instance *c = i; c->time = start; c->m.clock = start; return fmi3OK; }}
fmi3Status fmi3ExitInitializationMode(fmi3Instance i) {{ Instance *c = i; model_compute(&c->m, c->time); return fmi3OK; }}
fmi3Status fmi3Terminate(fmi3Instance i) {{ return fmi3OK; }}
fmi3Status fmi3Reset(fmi3Instance i) {{ Instance *c = i; model_start(&c->m); c->time = 0; return fmi3OK; }}
fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_prior, fmi3Boolean *event,
        fmi3Boolean *terminate, fmi3Boolean *early, fmi3Float64 *last) {{
    Instance *c = i;
    *event = fmi3False; *early = fmi3False; *terminate = fmi3False;
    if (t >= c->m.stop_after - 1e-12) {{
        if (c->m.finish_stop != 0.0) {{ c->time = t + h; c->m.clock = c->time; c->m.steps += 1; model_compute(&c->m, c->time); }}
        *terminate = fmi3True; *last = c->time; return fmi3OK; }}
    c->time = t + h; c->m.clock = c->time; c->m.steps += 1;
    model_compute(&c->m, c->time);
    *last = c->time;
    return fmi3OK;
}}
{getters}
{setters}
"""

_FMI3_GETTER = """
fmi3Status fmi3Get{kind}(fmi3Instance inst, const fmi3ValueReference vr[], size_t n, {extra}{ctype} values[], size_t nv) {{
    Instance *c = inst; Model *m = &c->m;
    size_t j = 0;
    for (size_t i = 0; i < n; i++) {{
        if (j >= nv) {{ say(c, "fmi3Get{kind}: fewer values than value references"); return fmi3Error; }}
        switch (vr[i]) {{
            {cases}
            default: say(c, "fmi3Get{kind}: unknown value reference"); return fmi3Error;
        }}
        j++;
    }}
    return fmi3OK;
}}
"""

_FMI3_SETTER = """
fmi3Status fmi3Set{kind}(fmi3Instance inst, const fmi3ValueReference vr[], size_t n, {extra}const {ctype} values[], size_t nv) {{
    Instance *c = inst; Model *m = &c->m;
    size_t j = 0;
    for (size_t i = 0; i < n; i++) {{
        if (j >= nv) {{ say(c, "fmi3Set{kind}: fewer values than value references"); return fmi3Error; }}
        switch (vr[i]) {{
            {cases}
            default: say(c, "fmi3Set{kind}: not a parameter or an input"); return fmi3Error;
        }}
        j++;
    }}
    return fmi3OK;
}}
"""

_FMI2_API = """
typedef struct {{ Model m; fmi2CallbackFunctions cb; double time; int terminated; }} Instance;
#define BAD fmi2Error
static void say(Instance *c, const char *what) {{ if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, "t", fmi2Error, "logStatusError", what); }}

const char *fmi2GetTypesPlatform(void) {{ return fmi2TypesPlatform; }}
const char *fmi2GetVersion(void) {{ return fmi2Version; }}
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String k[]) {{ return fmi2OK; }}
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
        const fmi2CallbackFunctions *f, fmi2Boolean visible, fmi2Boolean logging) {{
    Instance *c;
    if (!guid || strcmp(guid, TOKEN) != 0 || type != fmi2CoSimulation) return NULL;
    c = (Instance *)calloc(1, sizeof *c);
    if (!c) return NULL;
    c->cb = *f;
    model_start(&c->m);
    return c;
}}
void fmi2FreeInstance(fmi2Component c) {{ free(c); }}
fmi2Status fmi2SetupExperiment(fmi2Component i, fmi2Boolean td, fmi2Real tol, fmi2Real start, fmi2Boolean sd, fmi2Real stop) {{
    Instance *c = i; c->time = start; c->m.clock = start; return fmi2OK; }}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) {{ return fmi2OK; }}
fmi2Status fmi2ExitInitializationMode(fmi2Component i) {{ Instance *c = i; model_compute(&c->m, c->time); return fmi2OK; }}
fmi2Status fmi2Terminate(fmi2Component c) {{ return fmi2OK; }}
fmi2Status fmi2Reset(fmi2Component i) {{ Instance *c = i; model_start(&c->m); c->time = 0; c->terminated = 0; return fmi2OK; }}
fmi2Status fmi2DoStep(fmi2Component i, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {{
    Instance *c = i;
    if (t >= c->m.stop_after - 1e-12) {{
        if (c->m.finish_stop != 0.0) {{ c->time = t + h; c->m.clock = c->time; c->m.steps += 1; model_compute(&c->m, c->time); }}
        c->terminated = 1; return fmi2Discard; }}
    c->time = t + h; c->m.clock = c->time; c->m.steps += 1;
    model_compute(&c->m, c->time);
    return fmi2OK;
}}
fmi2Status fmi2CancelStep(fmi2Component c) {{ return fmi2Error; }}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {{ return fmi2Error; }}
fmi2Status fmi2GetRealStatus(fmi2Component i, const fmi2StatusKind s, fmi2Real *v) {{
    Instance *c = i; if (s != fmi2LastSuccessfulTime) return fmi2Error; *v = c->time; return fmi2OK; }}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {{ return fmi2Error; }}
fmi2Status fmi2GetBooleanStatus(fmi2Component i, const fmi2StatusKind s, fmi2Boolean *v) {{
    Instance *c = i; if (s != fmi2Terminated) return fmi2Error; *v = c->terminated; return fmi2OK; }}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {{ return fmi2Error; }}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
        const fmi2Real v[]) {{ return fmi2Error; }}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
        fmi2Real v[]) {{ return fmi2Error; }}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
        size_t nz, const fmi2Real du[], fmi2Real dz[]) {{ return fmi2Error; }}
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {{ return fmi2Error; }}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {{ return fmi2Error; }}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {{ return fmi2Error; }}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {{ return fmi2Error; }}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {{ return fmi2Error; }}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {{ return fmi2Error; }}
{getters}
{setters}
"""

_FMI2_GETTER = """
fmi2Status fmi2Get{kind}(fmi2Component inst, const fmi2ValueReference vr[], size_t n, {ctype} values[]) {{
    Instance *c = inst; Model *m = &c->m;
    for (size_t i = 0; i < n; i++) {{
        switch (vr[i]) {{
            {cases}
            default: say(c, "fmi2Get{kind}: unknown value reference"); return fmi2Error;
        }}
    }}
    return fmi2OK;
}}
"""

_FMI2_SETTER = """
fmi2Status fmi2Set{kind}(fmi2Component inst, const fmi2ValueReference vr[], size_t n, const {ctype} values[]) {{
    Instance *c = inst; Model *m = &c->m;
    for (size_t i = 0; i < n; i++) {{
        switch (vr[i]) {{
            {cases}
            default: say(c, "fmi2Set{kind}: not a parameter or an input"); return fmi2Error;
        }}
    }}
    return fmi2OK;
}}
"""


def _unsupported_fmi3(header: Path, implemented: set[str]) -> str:
    import re

    lines = []
    for name, parameters in re.findall(r"typedef\s+fmi3Status\s+(fmi3\w+)TYPE\s*\((.*?)\);", header.read_text(), re.S):
        if name not in implemented:
            lines.append(f"fmi3Status {name}({' '.join(parameters.split())}) {{ return fmi3Error; }}")
    return "\n".join(lines)

# FMI 3's other two interfaces, which the test FMUs do not offer, and freeing an instance.
_FMI3_OTHER_INTERFACES = """fmi3Instance fmi3InstantiateModelExchange(fmi3String a, fmi3String b, fmi3String c, fmi3Boolean d, fmi3Boolean e,
        fmi3InstanceEnvironment f, fmi3LogMessageCallback g) { return NULL; }
fmi3Instance fmi3InstantiateScheduledExecution(fmi3String a, fmi3String b, fmi3String c, fmi3Boolean d, fmi3Boolean e,
        fmi3InstanceEnvironment f, fmi3LogMessageCallback g, fmi3ClockUpdateCallback h, fmi3LockPreemptionCallback k,
        fmi3UnlockPreemptionCallback l) { return NULL; }
void fmi3FreeInstance(fmi3Instance i) { free(i); }
"""


def _fmi3_instances(start: str) -> str:
    """The FMI 3 functions every test FMU has alike: version, logging, instantiation (co-simulation
    only, its ``Instance`` zeroed and then ``start``, C statements on ``m``) and freeing."""
    return f"""const char *fmi3GetVersion(void) {{ return fmi3Version; }}
fmi3Status fmi3SetDebugLogging(fmi3Instance i, fmi3Boolean on, size_t n, const fmi3String c[]) {{ return fmi3OK; }}
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
        fmi3Boolean logging, fmi3Boolean event_mode, fmi3Boolean early_return, const fmi3ValueReference required[],
        size_t n_required, fmi3InstanceEnvironment env, fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update) {{
    if (!token || strcmp(token, TOKEN) != 0 || event_mode) return NULL;
    Instance *m = calloc(1, sizeof(Instance)); {start} return m; }}
{_FMI3_OTHER_INTERFACES}"""


def _source(version: int, token: str) -> str:
    import fmpy

    model, cases = _model_c(version, token)
    if version == 3:
        kinds = [(k, ctype) for k, _, ctype, _ in _TYPES if k != "Enumeration"]
        getters = "".join(_FMI3_GETTER.format(kind=k, ctype=ctype, cases=_cases_c(cases, k, True, 3),
                                              extra="size_t sizes[], " if k == "Binary" else "")
                          for k, ctype in kinds)
        setters = "".join(_FMI3_SETTER.format(kind=k, ctype=ctype, cases=_cases_c(cases, k, False, 3),
                                              extra="const size_t sizes[], " if k == "Binary" else "")
                          for k, ctype in kinds)
        implemented = {"fmi3SetDebugLogging", "fmi3EnterInitializationMode", "fmi3ExitInitializationMode", "fmi3Terminate",
                       "fmi3Reset", "fmi3DoStep"} | {f"fmi3Get{k}" for k, _ in kinds} | {f"fmi3Set{k}" for k, _ in kinds}
        header = Path(fmpy.__file__).parent / "c-code" / "fmi3FunctionTypes.h"
        api = _FMI3_API.format(getters=getters, setters=setters, _FMI3_OTHER_INTERFACES=_FMI3_OTHER_INTERFACES) + _unsupported_fmi3(header, implemented)
        return '#include <stdlib.h>\n#include "fmi3Functions.h"\n' + model + api
    kinds = [("Real", "fmi2Real"), ("Integer", "fmi2Integer"), ("Boolean", "fmi2Boolean"), ("String", "fmi2String")]
    getters = "".join(_FMI2_GETTER.format(kind=k, ctype=ctype, cases=_cases_c(_fmi2_cases(cases), k, True, 2)) for k, ctype in kinds)
    setters = "".join(_FMI2_SETTER.format(kind=k, ctype=ctype, cases=_cases_c(_fmi2_cases(cases), k, False, 2)) for k, ctype in kinds)
    return '#include <stdlib.h>\n#include "fmi2Functions.h"\n' + model + _FMI2_API.format(getters=getters, setters=setters)


def _fmi2_cases(cases: dict) -> dict:
    """FMI 3 type groups as FMI 2's: Float64 is Real, Int32 and the enumeration Integer."""
    return {"Real": cases.get("Float64", []), "Integer": cases.get("Int32", []) + cases.get("Integer", []),
            "Boolean": cases.get("Boolean", []), "String": cases.get("String", [])}


def _description(version: int, name: str, token: str) -> bytes:
    table = _variables(version)
    if version == 3:
        root = ET.Element("fmiModelDescription", {"fmiVersion": "3.0", "modelName": name, "instantiationToken": token})
        ET.SubElement(root, "CoSimulation", {"modelIdentifier": name, "canHandleVariableCommunicationStepSize": "true"})
    else:
        root = ET.Element("fmiModelDescription", {"fmiVersion": "2.0", "modelName": name, "guid": token,
                                                  "variableNamingConvention": "flat"})
        ET.SubElement(root, "CoSimulation", {"modelIdentifier": name, "canHandleVariableCommunicationStepSize": "true"})
    types = ET.SubElement(root, "TypeDefinitions")
    if version == 3:
        enum = ET.SubElement(types, "EnumerationType", name="Mode")
    else:
        enum = ET.SubElement(ET.SubElement(types, "SimpleType", name="Mode"), "Enumeration")
    for value, item in enumerate(("one", "two", "three"), 1):
        ET.SubElement(enum, "Item", name=item, value=str(value))
    ET.SubElement(root, "DefaultExperiment", startTime="0", stopTime="1", stepSize="0.1")
    variables = ET.SubElement(root, "ModelVariables")
    outputs = []
    for vr, (var, kind, causality, start) in enumerate(table):
        variability = ("fixed" if causality == "parameter" else
                       "continuous" if kind in ("Float64", "Float32") else "discrete")
        attributes = {"name": var, "valueReference": str(vr), "causality": causality, "variability": variability}
        if causality == "output":
            outputs.append(vr)
        if version == 3:
            element = ET.SubElement(variables, kind, attributes)
            if kind == "Enumeration":
                element.set("declaredType", "Mode")
            if start is not None:
                if kind in ("String", "Binary"):
                    ET.SubElement(element, "Start", value=str(start))
                elif var in SHAPES:
                    element.set("start", " ".join(repr(v) for v in start))
                else:
                    element.set("start", ("true" if start else "false") if kind == "Boolean" else repr(start))
            for size in SHAPES.get(var, ()):
                ET.SubElement(element, "Dimension", start=str(size))
        else:
            element = ET.SubElement(variables, "ScalarVariable", attributes)
            fmi2 = {"Float64": "Real", "Int32": "Integer"}.get(kind, kind)
            typed = ET.SubElement(element, fmi2)
            if kind == "Enumeration":
                typed.set("declaredType", "Mode")
            if start is not None:
                typed.set("start", ("true" if start else "false") if kind == "Boolean" else str(start))
    structure = ET.SubElement(root, "ModelStructure")
    if version == 3:
        for vr in outputs:
            ET.SubElement(structure, "Output", valueReference=str(vr), dependencies="")
        for vr in outputs:
            ET.SubElement(structure, "InitialUnknown", valueReference=str(vr), dependencies="")
    else:
        for group in ("Outputs", "InitialUnknowns"):
            listed = ET.SubElement(structure, group)
            for vr in outputs:
                ET.SubElement(listed, "Unknown", index=str(vr + 1), dependencies="")
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def _compile_and_pack(name: str, version: int, source: str, description: bytes, folder: Path) -> Path:
    import fmpy

    from toolchain.compiler import c_compiler

    folder.mkdir(parents=True, exist_ok=True)
    c_file = folder / f"{name}.c"
    c_file.write_text(source)
    library = folder / f"{name}.so"
    headers = Path(fmpy.__file__).parent / "c-code"
    compiled = subprocess.run([c_compiler(), "-shared", "-fPIC", "-O1", "-std=c99", f"-I{headers}", str(c_file), "-o", str(library)],
                              capture_output=True, text=True)
    if compiled.returncode != 0:
        raise RuntimeError(f"compiling {c_file} failed:\n{compiled.stderr}")
    platform = fmpy.platform_tuple if version == 3 else fmpy.platform
    fmu = folder / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("modelDescription.xml", description)
        archive.write(library, f"binaries/{platform}/{name}.so")
        archive.write(c_file, f"sources/{name}.c")
    return fmu


def build_types_fmu(version: int, folder: Path) -> Path:
    """``AllTypes2.fmu`` (FMI 2) or ``AllTypes3.fmu`` (FMI 3) in ``folder``."""
    name = f"AllTypes{version}"
    token = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"hopper-cosim/tests/{name}")) + "}"
    return _compile_and_pack(name, version, _source(version, token), _description(version, name, token), folder)


# The functions the small FMI 2 test FMUs below do not implement: each answers fmi2Error.
_UNSUPPORTED = """
#define NONE(F, ...) fmi2Status F(__VA_ARGS__) { return fmi2Error; }
NONE(fmi2GetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
NONE(fmi2GetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
NONE(fmi2GetString, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
NONE(fmi2SetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
NONE(fmi2SetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
NONE(fmi2SetString, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
NONE(fmi2CancelStep, fmi2Component c)
NONE(fmi2GetStatus, fmi2Component c, const fmi2StatusKind s, fmi2Status *v)
NONE(fmi2GetRealStatus, fmi2Component c, const fmi2StatusKind s, fmi2Real *v)
NONE(fmi2GetIntegerStatus, fmi2Component c, const fmi2StatusKind s, fmi2Integer *v)
NONE(fmi2GetBooleanStatus, fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v)
NONE(fmi2GetStringStatus, fmi2Component c, const fmi2StatusKind s, fmi2String *v)
NONE(fmi2SetRealInputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[])
NONE(fmi2GetRealOutputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[])
NONE(fmi2GetDirectionalDerivative, fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
     size_t nz, const fmi2Real du[], fmi2Real dz[])
NONE(fmi2GetFMUstate, fmi2Component c, fmi2FMUstate *s)
NONE(fmi2SetFMUstate, fmi2Component c, fmi2FMUstate s)
NONE(fmi2FreeFMUstate, fmi2Component c, fmi2FMUstate *s)
NONE(fmi2SerializedFMUstateSize, fmi2Component c, fmi2FMUstate s, size_t *n)
NONE(fmi2SerializeFMUstate, fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
NONE(fmi2DeSerializeFMUstate, fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s)
"""

_PASS_THROUGH = """
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
typedef struct { double u; } Instance;
#define TOKEN "{6a1f2b38-5c1e-4d7f-9e2a-0c3b4d5e6f70}"
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String k[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
        const fmi2CallbackFunctions *f, fmi2Boolean visible, fmi2Boolean logging) {
    return guid && strcmp(guid, TOKEN) == 0 ? calloc(1, sizeof(Instance)) : NULL; }
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real d, fmi2Boolean e, fmi2Real f) { return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { ((Instance *)c)->u = 0; return fmi2OK; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean p) { return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] > 1) return fmi2Error; v[i] = ((Instance *)c)->u; } return fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 0) return fmi2Error; ((Instance *)c)->u = v[i]; } return fmi2OK; }
""" + _UNSUPPORTED

_PASS_THROUGH_XML = b"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="PassThrough" guid="{6a1f2b38-5c1e-4d7f-9e2a-0c3b4d5e6f70}"
    variableNamingConvention="flat">
  <CoSimulation modelIdentifier="PassThrough" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies="1" dependenciesKind="fixed"/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies="1"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def build_pass_through_fmu(folder: Path) -> Path:
    """``PassThrough.fmu``: FMI 2, ``y = u`` with direct feedthrough, no units."""
    return _compile_and_pack("PassThrough", 2, _PASS_THROUGH, _PASS_THROUGH_XML, folder)


# An FMI 2 FMU that behaves as one tool's FMUs do: fmi2SetupExperiment resets every variable to
# its default, so a start value set before it is lost. It also reports the tolerance it was
# given (-1 for none); its model description's default experiment gives 1e-6.
_RESETTER = """
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
typedef struct { double k, y, tolerance; } Instance;
#define TOKEN "{3d8c1f52-7a4b-4e0c-9b1d-2f6e8a9c0b13}"
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String k[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
        const fmi2CallbackFunctions *f, fmi2Boolean visible, fmi2Boolean logging) {
    if (!guid || strcmp(guid, TOKEN) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance)); m->k = 1.0; m->tolerance = -2.0; return m; }
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean defined, fmi2Real tolerance, fmi2Real t0, fmi2Boolean e, fmi2Real t1) {
    Instance *m = c; m->k = 1.0; m->tolerance = defined ? tolerance : -1.0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { Instance *m = c; m->y = m->k; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean p) { Instance *m = c; m->y = m->k * (t + h + 1.0); return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = c;
    for (size_t i = 0; i < n; i++) { if (vr[i] > 2) return fmi2Error; v[i] = vr[i] == 0 ? m->k : vr[i] == 1 ? m->y : m->tolerance; }
    return fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 0) return fmi2Error; ((Instance *)c)->k = v[i]; } return fmi2OK; }
""" + _UNSUPPORTED

_RESETTER_XML = b"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Resetter" guid="{3d8c1f52-7a4b-4e0c-9b1d-2f6e8a9c0b13}"
    variableNamingConvention="flat">
  <CoSimulation modelIdentifier="Resetter" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="1" tolerance="1e-6"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="tolerance" valueReference="2" causality="output" variability="discrete"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies=""/><Unknown index="3" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies=""/><Unknown index="3" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


# Its FMI 3 twin: FMI 3 has no setupExperiment; fmi3EnterInitializationMode is given the
# tolerance and the stop time, which the FMU reports (-1 for none given).
_RESETTER3 = """
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"
typedef struct { double k, y, tolerance, stop; } Instance;
#define TOKEN "{3d8c1f52-7a4b-4e0c-9b1d-2f6e8a9c0b14}"
""" + _fmi3_instances("m->k = 1.0; m->tolerance = -2.0; m->stop = -2.0;") + """
fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean td, fmi3Float64 tol, fmi3Float64 start, fmi3Boolean sd,
        fmi3Float64 stop) {
    Instance *m = i; m->tolerance = td ? tol : -1.0; m->stop = sd ? stop : -1.0; return fmi3OK; }
fmi3Status fmi3ExitInitializationMode(fmi3Instance i) { Instance *m = i; m->y = m->k; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance i) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance i) { return fmi3OK; }
fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_prior, fmi3Boolean *event,
        fmi3Boolean *terminate, fmi3Boolean *early, fmi3Float64 *last) {
    Instance *m = i;
    *event = fmi3False; *early = fmi3False; *terminate = fmi3False;
    m->y = m->k * (t + h + 1.0); *last = t + h; return fmi3OK; }
fmi3Status fmi3GetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[], size_t nv) {
    Instance *m = i;
    for (size_t k = 0; k < n; k++) { if (vr[k] == 0 || vr[k] > 4) return fmi3Error;
        v[k] = vr[k] == 1 ? m->k : vr[k] == 2 ? m->y : vr[k] == 3 ? m->tolerance : m->stop; }
    return fmi3OK; }
fmi3Status fmi3SetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[], size_t nv) {
    for (size_t k = 0; k < n; k++) { if (vr[k] != 1) return fmi3Error; ((Instance *)i)->k = v[k]; } return fmi3OK; }
"""

_RESETTER3_XML = b"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Resetter3" instantiationToken="{3d8c1f52-7a4b-4e0c-9b1d-2f6e8a9c0b14}">
  <CoSimulation modelIdentifier="Resetter3" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="1" tolerance="1e-6"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="k" valueReference="1" causality="parameter" variability="fixed" start="1"/>
    <Float64 name="y" valueReference="2" causality="output" variability="continuous"/>
    <Float64 name="tolerance" valueReference="3" causality="output" variability="discrete"/>
    <Float64 name="stop" valueReference="4" causality="output" variability="discrete"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="3" dependencies=""/>
    <Output valueReference="4" dependencies=""/>
    <InitialUnknown valueReference="2" dependencies=""/>
    <InitialUnknown valueReference="3" dependencies=""/>
    <InitialUnknown valueReference="4" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
"""


def build_resetter_fmu(folder: Path, version: int = 2) -> Path:
    """``Resetter.fmu``: FMI 2; ``fmi2SetupExperiment`` resets ``k`` to 1 and records the
    tolerance (``tolerance`` output, -1 for none; the default experiment's is 1e-6); ``y`` is
    ``k`` after initialization and ``k * (t + 1)`` after a step ending at t.

    ``version=3``: ``Resetter3.fmu``, the same outputs, the tolerance and the stop time (output
    ``stop``) as ``fmi3EnterInitializationMode`` was given them; it resets nothing."""
    if version == 3:
        import fmpy

        header = Path(fmpy.__file__).parent / "c-code" / "fmi3FunctionTypes.h"
        implemented = {"fmi3SetDebugLogging", "fmi3EnterInitializationMode", "fmi3ExitInitializationMode", "fmi3Terminate",
                       "fmi3Reset", "fmi3DoStep", "fmi3GetFloat64", "fmi3SetFloat64"}
        return _compile_and_pack("Resetter3", 3, _RESETTER3 + _unsupported_fmi3(header, implemented), _RESETTER3_XML, folder)
    return _compile_and_pack("Resetter", 2, _RESETTER, _RESETTER_XML, folder)


# An FMI 2 FMU whose output depends directly on its input: ``y = gain * u + time`` read live
# (time is the end of its last step). Two of them feeding each other form an algebraic loop,
# as a crane and its controller from one tool do.
_MIXER = """
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
typedef struct { double gain, u, time; } Instance;
#define TOKEN "{8e2b6c4a-1f3d-4a5e-8c7b-5d9e0f1a2b3c}"
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String k[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
        const fmi2CallbackFunctions *f, fmi2Boolean visible, fmi2Boolean logging) {
    if (!guid || strcmp(guid, TOKEN) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance)); m->gain = 0.5; return m; }
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean d, fmi2Real tol, fmi2Real t0, fmi2Boolean e, fmi2Real t1) {
    ((Instance *)c)->time = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean p) { ((Instance *)c)->time = t + h; return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = c;
    for (size_t i = 0; i < n; i++) { if (vr[i] > 2) return fmi2Error;
        v[i] = vr[i] == 0 ? m->gain : vr[i] == 1 ? m->u : m->gain * m->u + m->time; }
    return fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *m = c;
    for (size_t i = 0; i < n; i++) { if (vr[i] == 0) m->gain = v[i]; else if (vr[i] == 1) m->u = v[i]; else return fmi2Error; }
    return fmi2OK; }
""" + _UNSUPPORTED

_MIXER_XML = b"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Mixer" guid="{8e2b6c4a-1f3d-4a5e-8c7b-5d9e0f1a2b3c}"
    variableNamingConvention="flat">
  <CoSimulation modelIdentifier="Mixer" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="gain" valueReference="0" causality="parameter" variability="fixed"><Real start="0.5"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output" variability="continuous"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="3" dependencies="2" dependenciesKind="fixed"/></Outputs>
    <InitialUnknowns><Unknown index="3" dependencies="2"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def build_mixer_fmu(folder: Path) -> Path:
    """``Mixer.fmu``: FMI 2, ``y = gain * u + time`` with direct feedthrough (``gain`` 0.5 by default)."""
    return _compile_and_pack("Mixer", 2, _MIXER, _MIXER_XML, folder)


def build_stateless_fmu(folder: Path) -> Path:
    """``Stateless.fmu``: the pass-through FMU whose binary does not export the six FMU-state
    functions, while its model description claims ``canGetAndSetFMUstate`` (as some tools'
    binaries do): it loads only where optional functions are bound when used."""
    state = ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
             "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate")
    source = "\n".join(line for line in _PASS_THROUGH.replace("PassThrough", "Stateless").splitlines()
                       if not any(f"NONE({name}," in line for name in state))
    description = _PASS_THROUGH_XML.replace(b'modelName="PassThrough"', b'modelName="Stateless"').replace(
        b'modelIdentifier="PassThrough"', b'modelIdentifier="Stateless" canGetAndSetFMUstate="true"')
    return _compile_and_pack("Stateless", 2, source, description, folder)


# The Modelica Reference-FMUs' Stair, in small: a counter that steps by one each step; the step
# that reaches ``stop_at`` is completed, then the FMU asks to end (fmi2Discard, fmi2Terminated,
# fmi2LastSuccessfulTime at the step's end). No String output, so the compiled pass runs it.
_STAIR = """
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
typedef struct { double stop_at, counter, time; int terminated; } Instance;
#define TOKEN "{5b7d9e1f-3a2c-4b6d-8e0f-1a3c5e7b9d2f}"
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String k[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
        const fmi2CallbackFunctions *f, fmi2Boolean visible, fmi2Boolean logging) {
    if (!guid || strcmp(guid, TOKEN) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance)); m->stop_at = 0.5; return m; }
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean d, fmi2Real tol, fmi2Real t0, fmi2Boolean e, fmi2Real t1) {
    ((Instance *)c)->time = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean p) {
    Instance *m = c; m->counter += 1.0; m->time = t + h;
    if (m->time >= m->stop_at - 1e-12) { m->terminated = 1; return fmi2Discard; }
    return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = c;
    for (size_t i = 0; i < n; i++) { if (vr[i] > 1) return fmi2Error; v[i] = vr[i] == 0 ? m->stop_at : m->counter; }
    return fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 0) return fmi2Error; ((Instance *)c)->stop_at = v[i]; } return fmi2OK; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    if (s != fmi2LastSuccessfulTime) return fmi2Error; *v = ((Instance *)c)->time; return fmi2OK; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    if (s != fmi2Terminated) return fmi2Error; *v = ((Instance *)c)->terminated; return fmi2OK; }
""" + "\n".join(line for line in _UNSUPPORTED.splitlines()
                if "NONE(fmi2GetRealStatus," not in line and "NONE(fmi2GetBooleanStatus," not in line)

_STAIR_XML = b"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Stair" guid="{5b7d9e1f-3a2c-4b6d-8e0f-1a3c5e7b9d2f}"
    variableNamingConvention="flat">
  <CoSimulation modelIdentifier="Stair" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="stop_at" valueReference="0" causality="parameter" variability="fixed"><Real start="0.5"/></ScalarVariable>
    <ScalarVariable name="counter" valueReference="1" causality="output" variability="discrete"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def build_stair_fmu(folder: Path) -> Path:
    """``Stair.fmu``: FMI 2; ``counter`` rises by one each step; the step that reaches
    ``stop_at`` (0.5 s) is completed, then it asks to end the simulation."""
    return _compile_and_pack("Stair", 2, _STAIR, _STAIR_XML, folder)


# An FMU that fails on purpose, as native code does: from the step that reaches ``fail_at`` on,
# doStep segfaults (mode 1), aborts (2), hangs (3, sleeping forever) or calls exit(3) (4);
# mode 0 never fails. ``counter`` rises by one each step. FMI 2 and FMI 3, the same behaviour.
_FAULT = """
static void fail(int mode) {
    if (mode == 1) { volatile int *nowhere = NULL; *nowhere = 1; }
    if (mode == 2) abort();
    if (mode == 3) for (;;) sleep(1);
    if (mode == 4) exit(3);
}
"""

_FAULTY2 = """
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "fmi2Functions.h"
typedef struct { double fail_at, counter, time; int mode; } Instance;
#define TOKEN "{0c4e6a8b-2d1f-4e3a-9b5c-7d8e9f0a1b2c}"
""" + _FAULT + """
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String k[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
        const fmi2CallbackFunctions *f, fmi2Boolean visible, fmi2Boolean logging) {
    if (!guid || strcmp(guid, TOKEN) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance)); m->fail_at = 1e300; return m; }
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean d, fmi2Real tol, fmi2Real t0, fmi2Boolean e, fmi2Real t1) {
    ((Instance *)c)->time = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean p) {
    Instance *m = c;
    if (t + h >= m->fail_at - 1e-12) fail(m->mode);
    m->counter += 1.0; m->time = t + h; return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = c;
    for (size_t i = 0; i < n; i++) { if (vr[i] > 1) return fmi2Error; v[i] = vr[i] == 0 ? m->fail_at : m->counter; }
    return fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 0) return fmi2Error; ((Instance *)c)->fail_at = v[i]; } return fmi2OK; }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 2) return fmi2Error; v[i] = ((Instance *)c)->mode; } return fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 2) return fmi2Error; ((Instance *)c)->mode = v[i]; } return fmi2OK; }
""" + "\n".join(line for line in _UNSUPPORTED.splitlines()
                if "NONE(fmi2GetInteger," not in line and "NONE(fmi2SetInteger," not in line)

_FAULTY3 = """
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "fmi3Functions.h"
typedef struct { double fail_at, counter, time; int mode; } Instance;
#define TOKEN "{0c4e6a8b-2d1f-4e3a-9b5c-7d8e9f0a1b2d}"
""" + _FAULT + """
""" + _fmi3_instances("m->fail_at = 1e300;") + """
fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean td, fmi3Float64 tol, fmi3Float64 start, fmi3Boolean sd,
        fmi3Float64 stop) { ((Instance *)i)->time = start; return fmi3OK; }
fmi3Status fmi3ExitInitializationMode(fmi3Instance i) { return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance i) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance i) { return fmi3OK; }
fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_prior, fmi3Boolean *event,
        fmi3Boolean *terminate, fmi3Boolean *early, fmi3Float64 *last) {
    Instance *m = i;
    *event = fmi3False; *early = fmi3False; *terminate = fmi3False;
    if (t + h >= m->fail_at - 1e-12) fail(m->mode);
    m->counter += 1.0; m->time = t + h; *last = m->time; return fmi3OK; }
fmi3Status fmi3GetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[], size_t nv) {
    Instance *m = i;
    for (size_t k = 0; k < n; k++) { if (vr[k] == 0) v[k] = m->time; else if (vr[k] == 1) v[k] = m->fail_at;
        else if (vr[k] == 2) v[k] = m->counter; else return fmi3Error; }
    return fmi3OK; }
fmi3Status fmi3SetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[], size_t nv) {
    for (size_t k = 0; k < n; k++) { if (vr[k] != 1) return fmi3Error; ((Instance *)i)->fail_at = v[k]; } return fmi3OK; }
fmi3Status fmi3GetInt32(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Int32 v[], size_t nv) {
    for (size_t k = 0; k < n; k++) { if (vr[k] != 3) return fmi3Error; v[k] = ((Instance *)i)->mode; } return fmi3OK; }
fmi3Status fmi3SetInt32(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Int32 v[], size_t nv) {
    for (size_t k = 0; k < n; k++) { if (vr[k] != 3) return fmi3Error; ((Instance *)i)->mode = v[k]; } return fmi3OK; }
"""

_FAULTY2_XML = b"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Faulty2" guid="{0c4e6a8b-2d1f-4e3a-9b5c-7d8e9f0a1b2c}"
    variableNamingConvention="flat">
  <CoSimulation modelIdentifier="Faulty2" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="fail_at" valueReference="0" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="counter" valueReference="1" causality="output" variability="discrete"><Real/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="2" causality="parameter" variability="fixed"><Integer start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""

_FAULTY3_XML = b"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Faulty3" instantiationToken="{0c4e6a8b-2d1f-4e3a-9b5c-7d8e9f0a1b2d}">
  <CoSimulation modelIdentifier="Faulty3" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="fail_at" valueReference="1" causality="parameter" variability="fixed" start="1e300"/>
    <Float64 name="counter" valueReference="2" causality="output" variability="discrete"/>
    <Int32 name="mode" valueReference="3" causality="parameter" variability="fixed" start="0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <InitialUnknown valueReference="2" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
"""

FAULT_MODES = {"none": 0, "segfault": 1, "abort": 2, "hang": 3, "exit": 4}


def build_faulty_fmu(version: int, folder: Path) -> Path:
    """``Faulty2.fmu`` or ``Faulty3.fmu``: ``counter`` rises by one each step; from the step
    that reaches ``fail_at`` [s] on, doStep fails as ``mode`` says (:data:`FAULT_MODES`:
    segfault, abort, hang, exit(3))."""
    import fmpy

    if version == 3:
        header = Path(fmpy.__file__).parent / "c-code" / "fmi3FunctionTypes.h"
        implemented = {"fmi3SetDebugLogging", "fmi3EnterInitializationMode", "fmi3ExitInitializationMode", "fmi3Terminate",
                       "fmi3Reset", "fmi3DoStep", "fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetInt32", "fmi3SetInt32"}
        return _compile_and_pack("Faulty3", 3, _FAULTY3 + _unsupported_fmi3(header, implemented), _FAULTY3_XML, folder)
    return _compile_and_pack("Faulty2", 2, _FAULTY2, _FAULTY2_XML, folder)


# The two-mass oscillator split into two FMUs, a classic co-simulation benchmark. Mass 1 (FMU
# "Mass": m1 on a wall spring k1 and damper d1) takes the coupling force F and gives x1, v1 and
# its acceleration a1 = (F - k1 x1 - d1 v1) / m1. Mass 2 with the coupling (FMU "Coupler": m2
# on k2, d2, joined to mass 1 by the spring kc and damper dc) takes x1, v1 and a1 and gives x2,
# v2 and the force on mass 1, F = kc (x2 - x1) + dc (v2 - v1) - mc a1: mc is a mass the coupler
# carries rigidly with mass 1. With mc = 0 and a1 unconnected there is no algebraic loop
# (force-displacement coupling); with mc > 0 F depends on a1 and a1 on F: a loop, whose
# monolithic solution is mass 1 of m1 + mc. Each FMU integrates its own mass with its inputs
# held over the step (RK4, 32 sub-steps), so its own error is far below the coupling's.
_OSCILLATOR_HEADER = """
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
"""
_OSCILLATOR_COMMON = """
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String k[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
        const fmi2CallbackFunctions *f, fmi2Boolean visible, fmi2Boolean logging) {
    if (!guid || strcmp(guid, TOKEN) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance)); defaults(m); return m; }
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean d, fmi2Real tol, fmi2Real t0, fmi2Boolean e, fmi2Real t1) { return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { Instance *m = c; m->x = m->x0; m->v = m->v0; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { defaults(c); return fmi2OK; }
static void derivative(const Instance *m, double tau, double x, double v, double *dx, double *dv) {
    *dx = v; *dv = acceleration(m, tau, x, v); }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean p) {
    Instance *m = c; int n = 32; double s = h / n;
    for (int i = 0; i < n; i++) {
        double x = m->x, v = m->v, tau = i * s, k1x, k1v, k2x, k2v, k3x, k3v, k4x, k4v;
        derivative(m, tau, x, v, &k1x, &k1v);
        derivative(m, tau + 0.5 * s, x + 0.5 * s * k1x, v + 0.5 * s * k1v, &k2x, &k2v);
        derivative(m, tau + 0.5 * s, x + 0.5 * s * k2x, v + 0.5 * s * k2v, &k3x, &k3v);
        derivative(m, tau + s, x + s * k3x, v + s * k3v, &k4x, &k4v);
        m->x = x + s / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
        m->v = v + s / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    }
    ramp_to_end(m, h);  /* the inputs are now their values at the step's end; the ramps are spent */
    return fmi2OK; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
        const fmi2Real value[]) {
    for (size_t i = 0; i < n; i++) { if (order[i] != 1 || !set_derivative(c, vr[i], value[i])) return fmi2Error; } return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] >= COUNT) return fmi2Error; v[i] = get(c, vr[i]); } return fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] >= COUNT || !set(c, vr[i], v[i])) return fmi2Error; } return fmi2OK; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    if (!*s) *s = malloc(sizeof(Instance)); memcpy(*s, c, sizeof(Instance)); return fmi2OK; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { memcpy(c, s, sizeof(Instance)); return fmi2OK; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { free(*s); *s = NULL; return fmi2OK; }
""" + "\n".join(line for line in _UNSUPPORTED.splitlines()
                if not any(f"NONE({name}," in line for name in ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
                                                                 "fmi2SetRealInputDerivatives")))

_MASS = """
typedef struct { double m, k, d, x0, v0, F, x, v, dF; } Instance;
#define TOKEN "{7c1d3e5f-9a2b-4c6d-8e0f-2b4d6f8a0c1e}"
#define COUNT 8
static void defaults(Instance *m) { memset(m, 0, sizeof *m); m->m = 1.0; m->k = 10.0; m->d = 0.1; m->x0 = 0.1; m->x = m->x0; }
static double acceleration(const Instance *m, double tau, double x, double v) { return (m->F + m->dF * tau - m->k * x - m->d * v) / m->m; }
static void ramp_to_end(Instance *m, double h) { m->F += m->dF * h; m->dF = 0.0; }
static int set_derivative(Instance *m, fmi2ValueReference r, double value) { if (r != 5) return 0; m->dF = value; return 1; }
/* value references: 0 m1, 1 k1, 2 d1, 3 x0, 4 v0, 5 F, 6 x1, 7 v1, 8 a1 (COUNT covers 0..7, a1 is 8) */
static double get(Instance *m, fmi2ValueReference r) {
    double values[] = {m->m, m->k, m->d, m->x0, m->v0, m->F, m->x, m->v};
    return values[r]; }
static int set(Instance *m, fmi2ValueReference r, double value) {
    switch (r) { case 0: m->m = value; break; case 1: m->k = value; break; case 2: m->d = value; break; case 3: m->x0 = value; break;
                 case 4: m->v0 = value; break; case 5: m->F = value; break; default: return 0; }
    return 1; }
"""

_COUPLER = """
typedef struct { double m, k, d, kc, dc, mc, x0, v0, x1, v1, a1, x, v, dx1, dv1, da1; } Instance;
#define TOKEN "{8d2e4f6a-0b3c-4d7e-9f1a-3c5e7a9b1d2f}"
#define COUNT 14
static void defaults(Instance *m) { memset(m, 0, sizeof *m); m->m = 1.0; m->k = 10.0; m->d = 0.1; m->kc = 100.0; m->dc = 1.0; }
static double acceleration(const Instance *m, double tau, double x, double v) {
    return (-m->k * x - m->d * v - m->kc * (x - m->x1 - m->dx1 * tau) - m->dc * (v - m->v1 - m->dv1 * tau)) / m->m; }
static void ramp_to_end(Instance *m, double h) {
    m->x1 += m->dx1 * h; m->v1 += m->dv1 * h; m->a1 += m->da1 * h; m->dx1 = m->dv1 = m->da1 = 0.0; }
static int set_derivative(Instance *m, fmi2ValueReference r, double value) {
    if (r == 8) m->dx1 = value; else if (r == 9) m->dv1 = value; else if (r == 10) m->da1 = value; else return 0; return 1; }
/* value references: 0 m2, 1 k2, 2 d2, 3 kc, 4 dc, 5 mc, 6 x0, 7 v0, 8 x1, 9 v1, 10 a1, 11 x2, 12 v2, 13 F */
static double get(Instance *m, fmi2ValueReference r) {
    double values[] = {m->m, m->k, m->d, m->kc, m->dc, m->mc, m->x0, m->v0, m->x1, m->v1, m->a1, m->x, m->v,
                       m->kc * (m->x - m->x1) + m->dc * (m->v - m->v1) - m->mc * m->a1};
    return values[r]; }
static int set(Instance *m, fmi2ValueReference r, double value) {
    double *fields[] = {&m->m, &m->k, &m->d, &m->kc, &m->dc, &m->mc, &m->x0, &m->v0, &m->x1, &m->v1, &m->a1};
    if (r > 10) return 0; *fields[r] = value; return 1; }
"""


def _oscillator_xml(name: str, token: str, variables: list[tuple[str, str, object]], dependencies: dict[str, list[str]]) -> bytes:
    lines = [f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{token}" '
             f'variableNamingConvention="flat">',
             f'  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" '
             f'canInterpolateInputs="true"/>',
             '  <ModelVariables>']
    index = {}
    for vr, (variable, causality, start) in enumerate(variables):
        if causality is None:
            continue
        index[variable] = len(index) + 1
        variability = "fixed" if causality == "parameter" else "continuous"
        typed = f'<Real start="{start}"/>' if start is not None else "<Real/>"
        lines.append(f'    <ScalarVariable name="{variable}" valueReference="{vr}" causality="{causality}" '
                     f'variability="{variability}">{typed}</ScalarVariable>')
    lines.append("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>")
    for variable, causality, _ in variables:
        if causality == "output":
            deps = " ".join(str(index[d]) for d in dependencies.get(variable, []))
            lines.append(f'      <Unknown index="{index[variable]}" dependencies="{deps}"/>')
    lines.append("    </Outputs>\n    <InitialUnknowns>")
    for variable, causality, _ in variables:
        if causality == "output":
            deps = " ".join(str(index[d]) for d in dependencies.get(variable, []))
            lines.append(f'      <Unknown index="{index[variable]}" dependencies="{deps}"/>')
    lines.append("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n")
    return "\n".join(lines).encode()


def build_oscillator_fmus(folder: Path) -> dict[str, Path]:
    """``Mass.fmu`` (x1, v1: no direct feedthrough), ``MassAcc.fmu`` (the same with a1, which
    depends directly on F), ``MassFixed`` (``Mass`` declaring that it cannot vary its step) and
    ``Coupler.fmu`` (F depends directly on x1, v1 and a1): the two-mass oscillator; see the
    comment above for the equations. All save and restore their state and interpolate inputs."""
    mass_vars = [("m1", "parameter", 1.0), ("k1", "parameter", 10.0), ("d1", "parameter", 0.1), ("x0", "parameter", 0.1),
                 ("v0", "parameter", 0.0), ("F", "input", 0.0), ("x1", "output", None), ("v1", "output", None)]
    mass_source = (_OSCILLATOR_HEADER + _MASS + _OSCILLATOR_COMMON).replace(
        "if (vr[i] >= COUNT) return fmi2Error; v[i] = get(c, vr[i]);",
        "if (vr[i] == 8) { Instance *m = c; v[i] = acceleration(m, 0.0, m->x, m->v); continue; } if (vr[i] >= COUNT) return fmi2Error; v[i] = get(c, vr[i]);")
    coupler_vars = [("m2", "parameter", 1.0), ("k2", "parameter", 10.0), ("d2", "parameter", 0.1), ("kc", "parameter", 100.0),
                    ("dc", "parameter", 1.0), ("mc", "parameter", 0.0), ("x0", "parameter", 0.0), ("v0", "parameter", 0.0),
                    ("x1", "input", 0.0), ("v1", "input", 0.0), ("a1", "input", 0.0), ("x2", "output", None),
                    ("v2", "output", None), ("F", "output", None)]
    fmus = {}
    for name, variables, dependencies in (("Mass", mass_vars, {}), ("MassAcc", mass_vars + [("a1", "output", None)], {"a1": ["F"]})):
        token = "{7c1d3e5f-9a2b-4c6d-8e0f-2b4d6f8a0c1e}"
        fmus[name] = _compile_and_pack(name, 2, mass_source, _oscillator_xml(name, token, variables, dependencies), folder / name)
    # The same mass as a fixed-rate component (it declares it cannot vary its step).
    fixed = _oscillator_xml("Mass", "{7c1d3e5f-9a2b-4c6d-8e0f-2b4d6f8a0c1e}", mass_vars, {}).replace(
        b'canHandleVariableCommunicationStepSize="true"', b'canHandleVariableCommunicationStepSize="false"')
    fmus["MassFixed"] = _compile_and_pack("Mass", 2, mass_source, fixed, folder / "MassFixed")
    token = "{8d2e4f6a-0b3c-4d7e-9f1a-3c5e7a9b1d2f}"
    fmus["Coupler"] = _compile_and_pack("Coupler", 2, _OSCILLATOR_HEADER + _COUPLER + _OSCILLATOR_COMMON,
                                        _oscillator_xml("Coupler", token, coupler_vars, {"F": ["x1", "v1", "a1"]}), folder / "Coupler")
    return fmus


# The two-mass oscillator's default parameters, as the FMUs above start (for a monolithic solution).
OSCILLATOR = {"m1": 1.0, "k1": 10.0, "d1": 0.1, "x10": 0.1, "v10": 0.0, "m2": 1.0, "k2": 10.0, "d2": 0.1, "kc": 100.0, "dc": 1.0,
              "mc": 0.0, "x20": 0.0, "v20": 0.0}
