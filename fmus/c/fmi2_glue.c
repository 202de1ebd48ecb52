/* FMI 2.0 co-simulation glue of ForceControllerC: instance, call sequence, variables, state.
 *
 * The model itself is model.c; config.h (written by the build from the Python variable table)
 * holds the value references and start values. Every call checks its instance, its state and
 * its arguments; a wrong call is logged and returns fmi2Error, never crashes.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "config.h"
#include "model.h"

typedef enum { ST_INSTANTIATED = 1, ST_INITIALIZATION = 2, ST_STEP_COMPLETE = 4, ST_TERMINATED = 8, ST_ERROR = 16 } State;
static const char *state_name(int s) {
    switch (s) {
        case ST_INSTANTIATED: return "Instantiated";
        case ST_INITIALIZATION: return "InitializationMode";
        case ST_STEP_COMPLETE: return "StepComplete";
        case ST_TERMINATED: return "Terminated";
        default: return "Error";
    }
}

#define MAGIC 0x48435446 /* "HCTF": guards against pointers that are not our instances */

typedef struct {
    double reals[NUMBER_OF_REALS]; /* parameters then inputs, by value reference */
    double time;
    int state;
    int initialized;
} ModelData;

typedef struct {
    unsigned magic;
    char *name;
    fmi2CallbackFunctions callbacks;
    int logging_on;
    ModelData data;
    Parameters parameters;
    Nominal nominal;
} Instance;

/* Formats the message here and passes it as the logger's format with every '%' doubled:
 * hosts that apply printf formatting (C and C++ engines) print it as is, and hosts that do not
 * (fmpy) get no stray "%s". */
static void emit(const fmi2CallbackFunctions *f, fmi2String name, fmi2Status status, const char *category,
                 const char *format, va_list args) {
    char buffer[1024], escaped[2048];
    size_t i, j = 0;
    if (!f || !f->logger) return;
    vsnprintf(buffer, sizeof buffer, format, args);
    for (i = 0; buffer[i] && j < sizeof escaped - 2; i++) {
        if (buffer[i] == '%') escaped[j++] = '%';
        escaped[j++] = buffer[i];
    }
    escaped[j] = 0;
    f->logger(f->componentEnvironment, name, status, category, escaped);
}

static void logf_(const Instance *c, fmi2Status status, const char *category, const char *format, ...) {
    va_list args;
    if (!c || (status == fmi2OK && !c->logging_on)) return;
    va_start(args, format);
    emit(&c->callbacks, c->name, status, category, format, args);
    va_end(args);
}

static void log_before_instance(const fmi2CallbackFunctions *f, fmi2String name, const char *format, ...) {
    va_list args;
    va_start(args, format);
    emit(f, name ? name : "?", fmi2Error, "logStatusError", format, args);
    va_end(args);
}

static Instance *checked(fmi2Component component, const char *function, int allowed) {
    Instance *c = (Instance *)component;
    if (!c || c->magic != MAGIC) return NULL;
    if (!(c->data.state & allowed)) {
        logf_(c, fmi2Error, "logStatusError", "%s: not allowed in state %s", function, state_name(c->data.state));
        return NULL;
    }
    return c;
}

static void load_parameters(Instance *c) {
    const double *r = c->data.reals;
    Parameters *p = &c->parameters;
    p->body_mass = r[VR_body_mass]; p->gravity = r[VR_gravity]; p->spring_stiffness = r[VR_spring_stiffness];
    p->spring_rest_length = r[VR_spring_rest_length]; p->actuator_rest_length = r[VR_actuator_rest_length];
    p->initial_body_height = r[VR_initial_body_height]; p->initial_motor_angle = r[VR_initial_motor_angle];
    p->output_radius = r[VR_output_radius]; p->gear_ratio = r[VR_gear_ratio];
    p->reflected_inertia = r[VR_reflected_inertia]; p->motor_torque_limit = r[VR_motor_torque_limit];
    p->force_kp = r[VR_force_kp]; p->force_kd = r[VR_force_kd]; p->retract_kp = r[VR_retract_kp];
    p->retract_kd = r[VR_retract_kd];
}

static int inputs_finite(const Instance *c) {
    int i;
    for (i = FIRST_INPUT; i < FIRST_INPUT + NUMBER_OF_INPUTS; i++)
        if (!isfinite(c->data.reals[i])) return 0;
    return 1;
}

static ControlOutput evaluate(const Instance *c) {
    const double *r = c->data.reals;
    ControlOutput out;
    if (!inputs_finite(c)) { /* never a number computed from garbage; doStep reports it */
        out.motor_torque = NAN;
        out.desired_force = 0.0;
        out.mode = 0;
        return out;
    }
    return control_law(&c->parameters, &c->nominal, c->data.time, r[VR_spring_deflection],
                       r[VR_spring_deflection_rate], r[VR_motor_angle], r[VR_motor_velocity]);
}

/* ---- inquiry ----------------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    Instance *c = checked(component, "fmi2SetDebugLogging", ~0);
    (void)n; (void)categories;
    if (!c) return fmi2Error;
    c->logging_on = on;
    return fmi2OK;
}

/* ---- life cycle -------------------------------------------------------------------------- */
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c;
    (void)resources; (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    if (!name || !*name) {
        log_before_instance(functions, name, "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (type != fmi2CoSimulation) {
        log_before_instance(functions, name, "fmi2Instantiate: only co-simulation is supported");
        return NULL;
    }
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        log_before_instance(functions, name, "fmi2Instantiate: wrong GUID %s, expected %s", guid ? guid : "(null)", MODEL_GUID);
        return NULL;
    }
    c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (!c) return NULL;
    c->name = (char *)functions->allocateMemory(strlen(name) + 1, 1);
    if (!c->name) { functions->freeMemory(c); return NULL; }
    strcpy(c->name, name);
    c->magic = MAGIC;
    c->callbacks = *functions;
    c->logging_on = logging;
    {
        static const double starts[NUMBER_OF_REALS] = START_VALUES;
        memcpy(c->data.reals, starts, sizeof starts);
    }
    c->data.time = 0.0;
    c->data.state = ST_INSTANTIATED;
    c->data.initialized = 0;
    return c;
}

void fmi2FreeInstance(fmi2Component component) {
    Instance *c = (Instance *)component;
    if (!c || c->magic != MAGIC) return;
    c->magic = 0;
    c->callbacks.freeMemory(c->name);
    c->callbacks.freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    Instance *c = checked(component, "fmi2SetupExperiment", ST_INSTANTIATED);
    (void)tolerance_defined; (void)tolerance;
    if (!c) return fmi2Error;
    if (!isfinite(start) || (stop_defined && !(stop > start))) {
        logf_(c, fmi2Error, "logStatusError", "fmi2SetupExperiment: invalid time range start = %.17g, stop = %.17g", start, stop);
        return fmi2Error;
    }
    c->data.time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component) {
    Instance *c = checked(component, "fmi2EnterInitializationMode", ST_INSTANTIATED);
    if (!c) return fmi2Error;
    c->data.state = ST_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component) {
    char message[512];
    Instance *c = checked(component, "fmi2ExitInitializationMode", ST_INITIALIZATION);
    if (!c) return fmi2Error;
    load_parameters(c);
    if (!parameters_valid(&c->parameters, message, sizeof message)) {
        logf_(c, fmi2Error, "logStatusError", "%s at t = %.17g s: invalid parameter: %s", c->name, c->data.time, message);
        c->data.state = ST_ERROR;
        return fmi2Error;
    }
    c->nominal = nominal_from(&c->parameters);
    c->data.initialized = 1;
    c->data.state = ST_STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component component) {
    Instance *c = checked(component, "fmi2Terminate", ST_STEP_COMPLETE | ST_ERROR);
    if (!c) return fmi2Error;
    c->data.state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component component) {
    static const double starts[NUMBER_OF_REALS] = START_VALUES;
    Instance *c = checked(component, "fmi2Reset", ~0);
    if (!c) return fmi2Error;
    memcpy(c->data.reals, starts, sizeof starts);
    c->data.time = 0.0;
    c->data.initialized = 0;
    c->data.state = ST_INSTANTIATED;
    return fmi2OK;
}

/* ---- values ------------------------------------------------------------------------------ */
#define GET_STATES (ST_INITIALIZATION | ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR)

fmi2Status fmi2GetReal(fmi2Component component, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    size_t i;
    ControlOutput out;
    Instance *c = checked(component, "fmi2GetReal", GET_STATES);
    if (!c) return fmi2Error;
    if (n && (!vr || !value)) { logf_(c, fmi2Error, "logStatusError", "fmi2GetReal: NULL argument"); return fmi2Error; }
    if (c->data.initialized) out = evaluate(c);
    for (i = 0; i < n; i++) {
        if (vr[i] < NUMBER_OF_REALS) value[i] = c->data.reals[vr[i]];
        else if (vr[i] == VR_motor_torque || vr[i] == VR_desired_force) {
            if (!c->data.initialized) {
                logf_(c, fmi2Error, "logStatusError", "fmi2GetReal: output %u before the end of initialization", (unsigned)vr[i]);
                return fmi2Error;
            }
            value[i] = vr[i] == VR_motor_torque ? out.motor_torque : out.desired_force;
        } else {
            logf_(c, fmi2Error, "logStatusError", "fmi2GetReal: no Real variable with value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component component, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    size_t i;
    Instance *c = checked(component, "fmi2GetInteger", GET_STATES);
    if (!c) return fmi2Error;
    if (n && (!vr || !value)) { logf_(c, fmi2Error, "logStatusError", "fmi2GetInteger: NULL argument"); return fmi2Error; }
    for (i = 0; i < n; i++) {
        if (vr[i] != VR_mode) {
            logf_(c, fmi2Error, "logStatusError", "fmi2GetInteger: no Integer variable with value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        if (!c->data.initialized) {
            logf_(c, fmi2Error, "logStatusError", "fmi2GetInteger: output mode before the end of initialization");
            return fmi2Error;
        }
        value[i] = evaluate(c).mode;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component component, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    size_t i;
    Instance *c = checked(component, "fmi2SetReal", ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP_COMPLETE);
    if (!c) return fmi2Error;
    if (n && (!vr || !value)) { logf_(c, fmi2Error, "logStatusError", "fmi2SetReal: NULL argument"); return fmi2Error; }
    for (i = 0; i < n; i++) {
        if (vr[i] >= NUMBER_OF_REALS) {
            logf_(c, fmi2Error, "logStatusError", "fmi2SetReal: value reference %u is not a parameter or an input", (unsigned)vr[i]);
            return fmi2Error;
        }
        if (vr[i] < FIRST_INPUT && c->data.state == ST_STEP_COMPLETE) {
            logf_(c, fmi2Error, "logStatusError", "fmi2SetReal: parameter %u is fixed after initialization", (unsigned)vr[i]);
            return fmi2Error;
        }
    }
    for (i = 0; i < n; i++) c->data.reals[vr[i]] = value[i];
    return fmi2OK;
}

static fmi2Status no_such(fmi2Component component, const char *function, size_t n) {
    Instance *c = checked(component, function, ~0);
    if (!c) return fmi2Error;
    if (n == 0) return fmi2OK;
    logf_(c, fmi2Error, "logStatusError", "%s: the FMU has no variables of this type", function);
    return fmi2Error;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    (void)vr; (void)value; return no_such(c, "fmi2GetBoolean", n);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    (void)vr; (void)value; return no_such(c, "fmi2GetString", n);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    (void)vr; (void)value; return no_such(c, "fmi2SetInteger (mode is an output)", n);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    (void)vr; (void)value; return no_such(c, "fmi2SetBoolean", n);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    (void)vr; (void)value; return no_such(c, "fmi2SetString", n);
}

/* ---- stepping ---------------------------------------------------------------------------- */
fmi2Status fmi2DoStep(fmi2Component component, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior) {
    Instance *c = checked(component, "fmi2DoStep", ST_STEP_COMPLETE);
    int i;
    (void)no_set_prior;
    if (!c) return fmi2Error;
    if (!isfinite(t) || !isfinite(h) || !(h > 0.0)) {
        logf_(c, fmi2Error, "logStatusError", "fmi2DoStep: invalid step from t = %.17g with h = %.17g", t, h);
        return fmi2Error;
    }
    if (!inputs_finite(c)) {
        char names[512] = "";
        static const char *input_names[NUMBER_OF_INPUTS] = INPUT_NAMES;
        for (i = 0; i < NUMBER_OF_INPUTS; i++) {
            double v = c->data.reals[FIRST_INPUT + i];
            if (!isfinite(v)) {
                char part[128];
                snprintf(part, sizeof part, "%s%s = %s", names[0] ? ", " : "", input_names[i], isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf"));
                strncat(names, part, sizeof names - strlen(names) - 1);
            }
        }
        logf_(c, fmi2Error, "logStatusError", "%s at t = %.17g s: invalid input, step refused: %s", c->name, t, names);
        return fmi2Discard;
    }
    c->data.time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return no_such(c, "fmi2CancelStep (doStep never runs asynchronously)", 1); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value; return no_such(c, "fmi2GetStatus", 1);
}
fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = checked(component, "fmi2GetRealStatus", GET_STATES);
    if (!c || !value) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return no_such(component, "fmi2GetRealStatus", 1);
    *value = c->data.time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value; return no_such(c, "fmi2GetIntegerStatus", 1);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value; return no_such(c, "fmi2GetBooleanStatus", 1);
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value; return no_such(c, "fmi2GetStringStatus", 1);
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)order; (void)value; return no_such(c, "fmi2SetRealInputDerivatives (canInterpolateInputs is false)", n ? n : 1);
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)order; (void)value; return no_such(c, "fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder is 0)", n ? n : 1);
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
                                        size_t nz, const fmi2Real du[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz;
    return no_such(c, "fmi2GetDirectionalDerivative (not provided)", 1);
}

/* ---- FMU state --------------------------------------------------------------------------- */
#define STATE_STATES (ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR)
#define STATE_MAGIC 0x48435453 /* "HCTS" */

typedef struct {
    unsigned magic;
    ModelData data;
} SavedState;

fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate *state) {
    Instance *c = checked(component, "fmi2GetFMUstate", STATE_STATES);
    SavedState *saved;
    if (!c) return fmi2Error;
    if (!state) { logf_(c, fmi2Error, "logStatusError", "fmi2GetFMUstate: NULL argument"); return fmi2Error; }
    saved = (SavedState *)(*state ? *state : c->callbacks.allocateMemory(1, sizeof(SavedState)));
    if (!saved) { logf_(c, fmi2Error, "logStatusError", "fmi2GetFMUstate: out of memory"); return fmi2Error; }
    if (*state && saved->magic != STATE_MAGIC) {
        logf_(c, fmi2Error, "logStatusError", "fmi2GetFMUstate: the state to overwrite is not one of this FMU's");
        return fmi2Error;
    }
    saved->magic = STATE_MAGIC;
    saved->data = c->data;
    *state = saved;
    return fmi2OK;
}

static fmi2Status restore(Instance *c, const ModelData *data) {
    c->data = *data;
    if (c->data.initialized) {
        load_parameters(c);
        c->nominal = nominal_from(&c->parameters);
    }
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate state) {
    Instance *c = checked(component, "fmi2SetFMUstate", STATE_STATES);
    SavedState *saved = (SavedState *)state;
    if (!c) return fmi2Error;
    if (!saved || saved->magic != STATE_MAGIC) {
        logf_(c, fmi2Error, "logStatusError", "fmi2SetFMUstate: not a state of this FMU");
        return fmi2Error;
    }
    return restore(c, &saved->data);
}

fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate *state) {
    Instance *c = checked(component, "fmi2FreeFMUstate", STATE_STATES);
    if (!c) return fmi2Error;
    if (!state || !*state) return fmi2OK;
    if (((SavedState *)*state)->magic != STATE_MAGIC) {
        logf_(c, fmi2Error, "logStatusError", "fmi2FreeFMUstate: not a state of this FMU");
        return fmi2Error;
    }
    ((SavedState *)*state)->magic = 0;
    c->callbacks.freeMemory(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate state, size_t *size) {
    Instance *c = checked(component, "fmi2SerializedFMUstateSize", STATE_STATES);
    (void)state;
    if (!c || !size) return fmi2Error;
    *size = sizeof(unsigned) + sizeof(ModelData);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    Instance *c = checked(component, "fmi2SerializeFMUstate", STATE_STATES);
    SavedState *saved = (SavedState *)state;
    unsigned magic = STATE_MAGIC;
    if (!c) return fmi2Error;
    if (!saved || saved->magic != STATE_MAGIC || !bytes || size < sizeof(unsigned) + sizeof(ModelData)) {
        logf_(c, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: invalid state or buffer of %u bytes", (unsigned)size);
        return fmi2Error;
    }
    memcpy(bytes, &magic, sizeof magic);
    memcpy(bytes + sizeof magic, &saved->data, sizeof(ModelData));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    Instance *c = checked(component, "fmi2DeSerializeFMUstate", STATE_STATES);
    SavedState *saved;
    unsigned magic;
    if (!c) return fmi2Error;
    if (!bytes || !state || size != sizeof(unsigned) + sizeof(ModelData)) {
        logf_(c, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: %u bytes are not a serialized state of this FMU", (unsigned)size);
        return fmi2Error;
    }
    memcpy(&magic, bytes, sizeof magic);
    if (magic != STATE_MAGIC) {
        logf_(c, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: not a serialized state of this FMU");
        return fmi2Error;
    }
    saved = (SavedState *)c->callbacks.allocateMemory(1, sizeof(SavedState));
    if (!saved) return fmi2Error;
    saved->magic = STATE_MAGIC;
    memcpy(&saved->data, bytes + sizeof magic, sizeof(ModelData));
    *state = saved;
    return fmi2OK;
}
