/* The FMI 3.0 co-simulation API over instance.c, as fmi2_glue.c is for FMI 2.0.
 *
 * Value reference 0 is the independent variable time; the table of variables.h starts at 1.
 * token.h (written by the build) holds the instantiation token; fmi3_unsupported.c (also
 * generated, from the FMI 3 header) defines every other FMI 3 function as a logged fmi3Error,
 * so the library exports the whole API. No variable of the model is named here.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "instance.h"
#include "token.h"

static void emit(const Instance *c, int status, const char *category, const char *message) {
    fmi3LogMessageCallback logger = (fmi3LogMessageCallback)c->logger;
    if (logger) logger(c->environment, (fmi3Status)status, category, message);
}

static void *allocate(size_t count, size_t size) { return calloc(count, size); }

#define CHECKED(function, allowed)                             \
    Instance *c = instance_checked(instance, function, allowed); \
    if (!c) return fmi3Error

/* Used by the generated fmi3_unsupported.c. */
fmi3Status fmi3_unsupported(fmi3Instance instance, const char *function) {
    Instance *c = instance_checked(instance, function, ANY_STATE);
    if (c) instance_log(c, STATUS_ERROR, "%s: not supported by this FMU (co-simulation only)", function);
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean on, size_t n, const fmi3String categories[]) {
    CHECKED("fmi3SetDebugLogging", ANY_STATE);
    (void)n; (void)categories;
    c->logging_on = on;
    return fmi3OK;
}

/* ---- life cycle ----------------------------------------------------------------------------- */
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
                                         fmi3Boolean logging, fmi3Boolean event_mode, fmi3Boolean early_return,
                                         const fmi3ValueReference required[], size_t n_required,
                                         fmi3InstanceEnvironment environment, fmi3LogMessageCallback logger,
                                         fmi3IntermediateUpdateCallback intermediate) {
    Host host;
    (void)resources; (void)visible; (void)required; (void)n_required; (void)intermediate; (void)early_return;
    if (!name || !*name || !token || strcmp(token, MODEL_GUID) != 0 || event_mode) {
        if (logger) logger(environment, fmi3Error, "logStatusError",
                           event_mode ? "fmi3InstantiateCoSimulation: event mode is not supported"
                                      : "fmi3InstantiateCoSimulation: missing instance name or wrong instantiation token");
        return NULL;
    }
    host.first_value_reference = 1;
    host.stepping_state = "StepMode";
    host.allocate = allocate;
    host.release = free;
    host.emit = emit;
    return instance_new(name, logging, &host, environment, (void (*)(void))logger);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
                                          fmi3Boolean logging, fmi3InstanceEnvironment environment, fmi3LogMessageCallback logger) {
    (void)name; (void)token; (void)resources; (void)visible; (void)logging;
    if (logger) logger(environment, fmi3Error, "logStatusError", "model exchange is not supported (co-simulation only)");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
                                               fmi3Boolean logging, fmi3InstanceEnvironment environment,
                                               fmi3LogMessageCallback logger, fmi3ClockUpdateCallback clock,
                                               fmi3LockPreemptionCallback lock, fmi3UnlockPreemptionCallback unlock) {
    (void)name; (void)token; (void)resources; (void)visible; (void)logging; (void)clock; (void)lock; (void)unlock;
    if (logger) logger(environment, fmi3Error, "logStatusError", "scheduled execution is not supported (co-simulation only)");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { instance_free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean tolerance_defined, fmi3Float64 tolerance,
                                       fmi3Float64 start, fmi3Boolean stop_defined, fmi3Float64 stop) {
    CHECKED("fmi3EnterInitializationMode", IN_INSTANTIATED);
    (void)tolerance_defined; (void)tolerance;
    if (instance_set_time_range(c, "fmi3EnterInitializationMode", start, stop_defined, stop) != STATUS_OK) return fmi3Error;
    return (fmi3Status)instance_enter_initialization(c);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    CHECKED("fmi3ExitInitializationMode", IN_INITIALIZATION);
    return (fmi3Status)instance_exit_initialization(c);
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    CHECKED("fmi3Terminate", IN_STEPPING | IN_ERROR);
    return (fmi3Status)instance_terminate(c);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    CHECKED("fmi3Reset", ANY_STATE);
    return (fmi3Status)instance_reset(c);
}

/* ---- values --------------------------------------------------------------------------------- */
/* FMI 3 passes the length of the value array too; for scalars it must cover every reference. */
#define VALUES_COVERED(function)                                                           \
    if (n && nv < n) {                                                                     \
        instance_log(c, STATUS_ERROR, "%s: %u values for %u value references", function, \
                     (unsigned)nv, (unsigned)n);                                          \
        return fmi3Error;                                                                  \
    }

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 values[], size_t nv) {
    CHECKED("fmi3GetFloat64", READABLE_STATES);
    VALUES_COVERED("fmi3GetFloat64");
    return (fmi3Status)instance_get_reals(c, "fmi3GetFloat64", "Float64", vr, n, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 values[], size_t nv) {
    CHECKED("fmi3SetFloat64", IN_INSTANTIATED | IN_INITIALIZATION | IN_STEPPING);
    VALUES_COVERED("fmi3SetFloat64");
    return (fmi3Status)instance_set_reals(c, "fmi3SetFloat64", vr, n, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Int32 values[], size_t nv) {
    CHECKED("fmi3GetInt32", READABLE_STATES);
    VALUES_COVERED("fmi3GetInt32");
    return (fmi3Status)instance_get_integers(c, "fmi3GetInt32", "Int32", vr, n, (int *)values);
}

/* ---- stepping ------------------------------------------------------------------------------- */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_set_prior,
                      fmi3Boolean *event_needed, fmi3Boolean *terminate, fmi3Boolean *early_return, fmi3Float64 *last_time) {
    int status;
    CHECKED("fmi3DoStep", IN_STEPPING);
    (void)no_set_prior;
    if (!event_needed || !terminate || !early_return || !last_time) {
        instance_log(c, STATUS_ERROR, "fmi3DoStep: NULL output argument");
        return fmi3Error;
    }
    *event_needed = fmi3False;
    *terminate = fmi3False;
    *early_return = fmi3False;
    status = instance_do_step(c, "fmi3DoStep", t, h);
    *last_time = c->data.time;
    return (fmi3Status)status;
}

/* ---- FMU state ------------------------------------------------------------------------------ */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    CHECKED("fmi3GetFMUState", ANY_STATE);
    return (fmi3Status)instance_get_state(c, "fmi3GetFMUState", state);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    CHECKED("fmi3SetFMUState", ANY_STATE);
    return (fmi3Status)instance_set_state(c, "fmi3SetFMUState", state);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    CHECKED("fmi3FreeFMUState", ANY_STATE);
    return (fmi3Status)instance_free_state(c, "fmi3FreeFMUState", state);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size) {
    CHECKED("fmi3SerializedFMUStateSize", ANY_STATE);
    (void)state;
    if (!size) return fmi3Error;
    *size = instance_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    CHECKED("fmi3SerializeFMUState", ANY_STATE);
    return (fmi3Status)instance_serialize(c, "fmi3SerializeFMUState", state, bytes, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    CHECKED("fmi3DeserializeFMUState", ANY_STATE);
    return (fmi3Status)instance_deserialize(c, "fmi3DeserializeFMUState", bytes, size, state);
}
