/* The FMI 2.0 co-simulation API over instance.c: argument types, the host's callbacks and the
 * functions FMI 2 has and this FMU does not support. No variable of the model is named here.
 *
 * token.h (written by the build) holds the GUID; value references are the table indices of
 * variables.h.
 */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "instance.h"
#include "token.h"

/* The host's logger gets the message as its format with every '%' doubled: hosts that apply
 * printf formatting (C and C++ engines) print it as is, and hosts that do not (fmpy) get no
 * stray "%s". */
static void log_to(fmi2CallbackLogger logger, fmi2ComponentEnvironment environment, fmi2String name, int status,
                   const char *category, const char *message) {
    char escaped[2048];
    size_t i, j = 0;
    if (!logger) return;
    for (i = 0; message[i] && j < sizeof escaped - 2; i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = 0;
    logger(environment, name, (fmi2Status)status, category, escaped);
}

static void emit(const Instance *c, int status, const char *category, const char *message) {
    log_to((fmi2CallbackLogger)c->logger, c->environment, c->name, status, category, message);
}

static void log_before_instance(const fmi2CallbackFunctions *f, fmi2String name, const char *format, ...) {
    char message[1024];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    log_to(f->logger, f->componentEnvironment, name ? name : "?", fmi2Error, "logStatusError", message);
}

#define CHECKED(function, allowed)                              \
    Instance *c = instance_checked(component, function, allowed); \
    if (!c) return fmi2Error

/* ---- inquiry -------------------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    CHECKED("fmi2SetDebugLogging", ANY_STATE);
    (void)n; (void)categories;
    c->logging_on = on;
    return fmi2OK;
}

/* ---- life cycle ----------------------------------------------------------------------------- */
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    Host host;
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
    host.first_value_reference = 0;
    host.stepping_state = "StepComplete";
    host.allocate = functions->allocateMemory;
    host.release = functions->freeMemory;
    host.emit = emit;
    return instance_new(name, logging, &host, functions->componentEnvironment, (void (*)(void))functions->logger);
}

void fmi2FreeInstance(fmi2Component component) { instance_free(component); }

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    CHECKED("fmi2SetupExperiment", IN_INSTANTIATED);
    (void)tolerance_defined; (void)tolerance;
    return (fmi2Status)instance_set_time_range(c, "fmi2SetupExperiment", start, stop_defined, stop);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component) {
    CHECKED("fmi2EnterInitializationMode", IN_INSTANTIATED);
    return (fmi2Status)instance_enter_initialization(c);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component) {
    CHECKED("fmi2ExitInitializationMode", IN_INITIALIZATION);
    return (fmi2Status)instance_exit_initialization(c);
}

fmi2Status fmi2Terminate(fmi2Component component) {
    CHECKED("fmi2Terminate", IN_STEPPING | IN_ERROR);
    return (fmi2Status)instance_terminate(c);
}

fmi2Status fmi2Reset(fmi2Component component) {
    CHECKED("fmi2Reset", ANY_STATE);
    return (fmi2Status)instance_reset(c);
}

/* ---- values --------------------------------------------------------------------------------- */
#define SETTABLE (IN_INSTANTIATED | IN_INITIALIZATION | IN_STEPPING)

fmi2Status fmi2GetReal(fmi2Component component, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    CHECKED("fmi2GetReal", READABLE_STATES);
    return (fmi2Status)instance_get_reals(c, "fmi2GetReal", "Real", vr, n, value);
}

fmi2Status fmi2GetInteger(fmi2Component component, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    CHECKED("fmi2GetInteger", READABLE_STATES);
    return (fmi2Status)instance_get_integers(c, "fmi2GetInteger", "Integer", vr, n, value);
}

fmi2Status fmi2SetReal(fmi2Component component, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    CHECKED("fmi2SetReal", SETTABLE);
    return (fmi2Status)instance_set_reals(c, "fmi2SetReal", vr, n, value);
}

fmi2Status fmi2SetInteger(fmi2Component component, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    CHECKED("fmi2SetInteger", SETTABLE);
    (void)value;
    return (fmi2Status)instance_set_none(c, "fmi2SetInteger", "Integer", vr, n);
}

/* This FMU has no Boolean or String variables: an empty call is fine, any other an error. */
static fmi2Status no_such(fmi2Component component, const char *function, size_t n) {
    CHECKED(function, ANY_STATE);
    if (n == 0) return fmi2OK;
    instance_log(c, STATUS_ERROR, "%s: the FMU has no variables of this type", function);
    return fmi2Error;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    (void)vr; (void)value; return no_such(c, "fmi2GetBoolean", n);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    (void)vr; (void)value; return no_such(c, "fmi2GetString", n);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    (void)vr; (void)value; return no_such(c, "fmi2SetBoolean", n);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    (void)vr; (void)value; return no_such(c, "fmi2SetString", n);
}

/* ---- stepping ------------------------------------------------------------------------------- */
fmi2Status fmi2DoStep(fmi2Component component, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior) {
    CHECKED("fmi2DoStep", IN_STEPPING);
    (void)no_set_prior;
    return (fmi2Status)instance_do_step(c, "fmi2DoStep", t, h);
}

fmi2Status fmi2CancelStep(fmi2Component c) { return no_such(c, "fmi2CancelStep (doStep never runs asynchronously)", 1); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value; return no_such(c, "fmi2GetStatus", 1);
}
fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real *value) {
    CHECKED("fmi2GetRealStatus", READABLE_STATES);
    if (!value) return fmi2Error;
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

/* ---- FMU state ------------------------------------------------------------------------------ */
fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate *state) {
    CHECKED("fmi2GetFMUstate", ANY_STATE);
    return (fmi2Status)instance_get_state(c, "fmi2GetFMUstate", state);
}

fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate state) {
    CHECKED("fmi2SetFMUstate", ANY_STATE);
    return (fmi2Status)instance_set_state(c, "fmi2SetFMUstate", state);
}

fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate *state) {
    CHECKED("fmi2FreeFMUstate", ANY_STATE);
    return (fmi2Status)instance_free_state(c, "fmi2FreeFMUstate", state);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate state, size_t *size) {
    CHECKED("fmi2SerializedFMUstateSize", ANY_STATE);
    (void)state;
    if (!size) return fmi2Error;
    *size = instance_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    CHECKED("fmi2SerializeFMUstate", ANY_STATE);
    return (fmi2Status)instance_serialize(c, "fmi2SerializeFMUstate", state, (unsigned char *)bytes, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    CHECKED("fmi2DeSerializeFMUstate", ANY_STATE);
    return (fmi2Status)instance_deserialize(c, "fmi2DeSerializeFMUstate", (const unsigned char *)bytes, size, state);
}
