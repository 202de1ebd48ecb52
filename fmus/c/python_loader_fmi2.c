/*
 * The FMI 2.0 API of the Python FMUs' binary (python_loader.c brings CPython and pythonfmu's
 * library in): fmi2Instantiate brings them in at its first call, every other function goes
 * straight to pythonfmu's.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>

#include "fmi2Functions.h"
#include "python_loader.h"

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
    fmi2Component instance = forward.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible, loggingOn);
    if (instance) loader_instantiated();
    return instance;
}

/* Every other function goes straight to pythonfmu's; before a successful fmi2Instantiate there
 * is no instance to call them on. */
#define FORWARD(name, parameters, arguments) \
    fmi2Status fmi2##name parameters { return ready ? forward.name arguments : fmi2Error; }

void fmi2FreeInstance(fmi2Component c) { if (ready && c) forward.FreeInstance(c); }
FORWARD(SetDebugLogging, (fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[]), (c, loggingOn, n, categories))
FORWARD(SetupExperiment, (fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                          fmi2Boolean stopTimeDefined, fmi2Real stopTime), (c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime))
FORWARD(EnterInitializationMode, (fmi2Component c), (c))
FORWARD(ExitInitializationMode, (fmi2Component c), (c))
FORWARD(Terminate, (fmi2Component c), (c))
FORWARD(Reset, (fmi2Component c), (c))
FORWARD(GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]), (c, vr, n, value))
FORWARD(GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]), (c, vr, n, value))
FORWARD(GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]), (c, vr, n, value))
FORWARD(GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]), (c, vr, n, value))
FORWARD(SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]), (c, vr, n, value))
FORWARD(SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]), (c, vr, n, value))
FORWARD(SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]), (c, vr, n, value))
FORWARD(SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]), (c, vr, n, value))
FORWARD(GetFMUstate, (fmi2Component c, fmi2FMUstate *state), (c, state))
FORWARD(SetFMUstate, (fmi2Component c, fmi2FMUstate state), (c, state))
/* The standard sets the caller's pointer to NULL once the state is freed; pythonfmu leaves it. */
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (!ready) return fmi2Error;
    fmi2Status status = forward.FreeFMUstate(c, state);
    if (status == fmi2OK && state) *state = NULL;
    return status;
}
FORWARD(SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate state, size_t *size), (c, state, size))
FORWARD(SerializeFMUstate, (fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size), (c, state, bytes, size))
FORWARD(DeSerializeFMUstate, (fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state), (c, bytes, size, state))
FORWARD(GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference unknown[], size_t nUnknown,
                                   const fmi2ValueReference known[], size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]),
        (c, unknown, nUnknown, known, nKnown, dvKnown, dvUnknown))
FORWARD(SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
                                  const fmi2Real value[]), (c, vr, n, order, value))
FORWARD(GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
                                   fmi2Real value[]), (c, vr, n, order, value))
FORWARD(DoStep, (fmi2Component c, fmi2Real time, fmi2Real step, fmi2Boolean noSetFMUStatePriorToCurrentPoint),
        (c, time, step, noSetFMUStatePriorToCurrentPoint))
FORWARD(CancelStep, (fmi2Component c), (c))
FORWARD(GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *value), (c, s, value))
FORWARD(GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real *value), (c, s, value))
FORWARD(GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *value), (c, s, value))
FORWARD(GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value), (c, s, value))
FORWARD(GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *value), (c, s, value))
