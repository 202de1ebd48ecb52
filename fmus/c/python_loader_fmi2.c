/*
 * The FMI 2.0 API of the Python FMUs' binary (python_loader.c brings CPython and pythonfmu's
 * library in): fmi2Instantiate brings them in at its first call. The instance a host holds is
 * ours: pythonfmu's, and the table of values its adapter shares (python_shared.c), from which
 * a get or set of inputs and published outputs is served in C; doStep calls the adapter's step
 * directly. Every other call goes to pythonfmu's, and tells the table first that Python may
 * change the outputs.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"
#include "python_loader.h"
#include "python_shared.h"

/* What a host holds: pythonfmu's instance and the values its adapter shares (NULL: none). */
typedef struct {
    fmi2Component inner;
    Shared *shared;
    int stepped_here;      /* the last doStep was made here (shared_step), not by pythonfmu */
    fmi2Real last_success; /* then: its fmi2LastSuccessfulTime, as pythonfmu keeps it */
} Instance;

/* ---- pythonfmu's FMI functions, resolved from its library ---------------------------------- */
static struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *GetRealOutputDerivatives;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} forward;

static int ready = 0; /* pythonfmu's library is loaded and its functions resolved (python_loader.c) */

/* ---- messages through the host's logger (stderr when it gives none) ------------------------ */
static void say(const fmi2CallbackFunctions *callbacks, fmi2String instance, fmi2Status status, const char *format, ...) {
    char message[3 * TEXT];
    va_list arguments;
    va_start(arguments, format);
    vsnprintf(message, sizeof message, format, arguments);
    va_end(arguments);
    if (callbacks && callbacks->logger) {
        /* The logger takes a printf format: the message goes in as an argument, never as one. */
        callbacks->logger(callbacks->componentEnvironment, instance ? instance : loader_model(), status,
                          status == fmi2Error ? "logStatusError" : "logStatusWarning", "%s", message);
    } else {
        fprintf(stderr, "%s: %s\n", instance ? instance : loader_model(), message);
    }
}

/* pythonfmu's FMI 2 functions from its library; 0, or -1 with the reason. */
static int resolve(void *library, char *why, size_t size) {
#define RESOLVE(field) if (!(*(void **)&forward.field = dlsym(library, "fmi2" #field))) { \
        snprintf(why, size, "pythonfmu's library has no fmi2" #field); return -1; }
    RESOLVE(Instantiate) RESOLVE(FreeInstance) RESOLVE(SetDebugLogging) RESOLVE(SetupExperiment)
    RESOLVE(EnterInitializationMode) RESOLVE(ExitInitializationMode) RESOLVE(Terminate) RESOLVE(Reset)
    RESOLVE(GetReal) RESOLVE(GetInteger) RESOLVE(GetBoolean) RESOLVE(GetString)
    RESOLVE(SetReal) RESOLVE(SetInteger) RESOLVE(SetBoolean) RESOLVE(SetString)
    RESOLVE(GetFMUstate) RESOLVE(SetFMUstate) RESOLVE(FreeFMUstate) RESOLVE(SerializedFMUstateSize)
    RESOLVE(SerializeFMUstate) RESOLVE(DeSerializeFMUstate) RESOLVE(GetDirectionalDerivative)
    RESOLVE(SetRealInputDerivatives) RESOLVE(GetRealOutputDerivatives) RESOLVE(DoStep) RESOLVE(CancelStep)
    RESOLVE(GetStatus) RESOLVE(GetRealStatus) RESOLVE(GetIntegerStatus) RESOLVE(GetBooleanStatus) RESOLVE(GetStringStatus)
#undef RESOLVE
    return 0;
}

/* ---- the FMI 2.0 API ------------------------------------------------------------------------ */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID, fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean loggingOn) {
    char why[3 * TEXT] = "", notes[3 * TEXT] = "";
    if (!ready) ready = loader_ready(fmuResourceLocation, resolve, why, sizeof why, notes, sizeof notes);
    if (notes[0]) say(functions, instanceName, fmi2Warning, "%s", notes);
    if (!ready) {
        say(functions, instanceName, fmi2Error, "%s", why);
        return NULL;
    }
    Instance *instance = calloc(1, sizeof *instance);
    if (!instance) {
        say(functions, instanceName, fmi2Error, "out of memory");
        return NULL;
    }
    int offered = shared_offer();
    instance->inner = forward.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible, loggingOn);
    instance->shared = shared_take(offered);
    if (!instance->inner) {
        shared_free(instance->shared);
        free(instance);
        return NULL;
    }
    loader_instantiated();
    return instance;
}

/* pythonfmu's instance, once the shared values know that a call may change the outputs. */
static fmi2Component forwarding(fmi2Component c) {
    Instance *instance = c;
    if (!instance) return NULL;
    shared_forwarding(instance->shared);
    return instance->inner;
}

static fmi2Component inner(fmi2Component c) {
    return c ? ((Instance *)c)->inner : NULL;
}

/* fmi2OK, once what the adapter logged in a call made here is passed on to the host by
 * pythonfmu: a get of no strings reads its log queue, as each of its calls does at the end. */
static fmi2Status passed_on(fmi2Component c, int messages) {
    if (messages) forward.GetString(inner(c), NULL, 0, NULL);
    return fmi2OK;
}

/* Every other function goes to pythonfmu's; before a successful fmi2Instantiate there is no
 * instance to call them on. */
#define FORWARD(name, parameters, ...) \
    fmi2Status fmi2##name parameters { return ready ? forward.name(forwarding(c), __VA_ARGS__) : fmi2Error; }
#define FORWARD_ALONE(name) \
    fmi2Status fmi2##name(fmi2Component c) { return ready ? forward.name(forwarding(c)) : fmi2Error; }
/* A get or a set the shared values serve, else pythonfmu's (a get changes nothing). */
#define SERVED(name, type, array) \
    fmi2Status fmi2Get##name(fmi2Component c, const fmi2ValueReference vr[], size_t n, type value[]) { \
        if (!ready) return fmi2Error; \
        int messages; \
        if (c && shared_get(((Instance *)c)->shared, array, vr, n, value, &messages)) return passed_on(c, messages); \
        return forward.Get##name(inner(c), vr, n, value); \
    } \
    fmi2Status fmi2Set##name(fmi2Component c, const fmi2ValueReference vr[], size_t n, const type value[]) { \
        if (!ready) return fmi2Error; \
        if (c && shared_set(((Instance *)c)->shared, array, vr, n, value)) return fmi2OK; \
        return forward.Set##name(forwarding(c), vr, n, value); \
    }

void fmi2FreeInstance(fmi2Component c) {
    if (!ready || !c) return;
    Instance *instance = c;
    forward.FreeInstance(instance->inner);
    shared_free(instance->shared);
    free(instance);
}

/* pythonfmu makes the adapter anew: it shares a new table. */
fmi2Status fmi2Reset(fmi2Component c) {
    if (!ready || !c) return fmi2Error;
    Instance *instance = c;
    int offered = shared_offer();
    fmi2Status status = forward.Reset(forwarding(c));
    Shared *fresh = shared_take(offered);
    shared_free(instance->shared);
    instance->shared = fresh;
    return status;
}

FORWARD(SetDebugLogging, (fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[]), loggingOn, n, categories)
FORWARD(SetupExperiment, (fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                          fmi2Boolean stopTimeDefined, fmi2Real stopTime), toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)
FORWARD_ALONE(EnterInitializationMode)
FORWARD_ALONE(ExitInitializationMode)
FORWARD_ALONE(Terminate)
SERVED(Real, fmi2Real, VALUES_FLOAT64)
SERVED(Integer, fmi2Integer, VALUES_INT32)
SERVED(Boolean, fmi2Boolean, VALUES_BOOLEAN_INT)
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    return ready ? forward.GetString(inner(c), vr, n, value) : fmi2Error;
}
FORWARD(SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]), vr, n, value)
FORWARD(GetFMUstate, (fmi2Component c, fmi2FMUstate *state), state)
FORWARD(SetFMUstate, (fmi2Component c, fmi2FMUstate state), state)
/* The standard sets the caller's pointer to NULL once the state is freed; pythonfmu leaves it. */
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (!ready) return fmi2Error;
    fmi2Status status = forward.FreeFMUstate(inner(c), state);
    if (status == fmi2OK && state) *state = NULL;
    return status;
}
FORWARD(SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate state, size_t *size), state, size)
FORWARD(SerializeFMUstate, (fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size), state, bytes, size)
FORWARD(DeSerializeFMUstate, (fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state), bytes, size, state)
FORWARD(GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference unknown[], size_t nUnknown,
                                   const fmi2ValueReference known[], size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]),
        unknown, nUnknown, known, nKnown, dvKnown, dvUnknown)
FORWARD(SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
                                  const fmi2Real value[]), vr, n, order, value)
FORWARD(GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
                                   fmi2Real value[]), vr, n, order, value)
/* Made here when the adapter can be stepped directly, with pythonfmu's statuses: fmi2OK when it
 * stepped, fmi2Discard when it refused; else pythonfmu's. */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real time, fmi2Real step, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    if (!ready) return fmi2Error;
    Instance *instance = c;
    int stepped, messages;
    if (instance && shared_step(instance->shared, time, step, &stepped, &messages)) {
        passed_on(c, messages);
        if (stepped < 0) return fmi2Error;
        instance->stepped_here = 1;
        instance->last_success = stepped ? time + step : time;
        return stepped ? fmi2OK : fmi2Discard;
    }
    if (instance) instance->stepped_here = 0;
    return forward.DoStep(forwarding(c), time, step, noSetFMUStatePriorToCurrentPoint);
}
FORWARD_ALONE(CancelStep)
FORWARD(GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *value), s, value)
/* The last successful time of a step made here is ours; of one pythonfmu made, its own. */
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (!ready) return fmi2Error;
    if (c && s == fmi2LastSuccessfulTime && ((Instance *)c)->stepped_here && value) {
        *value = ((Instance *)c)->last_success;
        return fmi2OK;
    }
    return forward.GetRealStatus(inner(c), s, value);
}
FORWARD(GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *value), s, value)
FORWARD(GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value), s, value)
FORWARD(GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *value), s, value)
