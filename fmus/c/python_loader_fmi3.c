/*
 * The FMI 3.0 API of the Python FMUs' binary, as python_loader_fmi2.c is for FMI 2.0: the first
 * fmi3InstantiateCoSimulation brings CPython and pythonfmu3's library in (python_loader.c); the
 * instance a host holds is ours, pythonfmu3's and the values its adapter shares
 * (python_shared.c), from which scalar gets and sets of Float64, Int32 and Boolean inputs and
 * published outputs are served in C; every other function goes to pythonfmu3's.
 *
 * The forwarding functions are in fmi3_forwards.h, which the build writes from the standard's
 * fmi3FunctionTypes.h (every function that returns an fmi3Status, with its exact signature).
 * These FMUs are co-simulation only: the other two instantiation functions log and return NULL.
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi3Functions.h"
#include "python_loader.h"
#include "python_shared.h"

static int ready = 0; /* pythonfmu3's library is loaded and its functions resolved (python_loader.c) */
static fmi3InstantiateCoSimulationTYPE *instantiate_co_simulation;
static fmi3FreeInstanceTYPE *free_instance;

/* What a host holds: pythonfmu3's instance and the values its adapter shares (NULL: none). */
typedef struct {
    fmi3Instance inner;
    Shared *shared;
} Instance;

/* pythonfmu3's instance, once the shared values know that a call may change the outputs. */
static fmi3Instance forwarding(fmi3Instance instance) {
    if (!instance) return NULL;
    shared_forwarding(((Instance *)instance)->shared);
    return ((Instance *)instance)->inner;
}

static fmi3Instance inner(fmi3Instance instance) {
    return instance ? ((Instance *)instance)->inner : NULL;
}

#include "fmi3_forwards.h"

/* fmi3OK, once what the adapter logged in a call made here is passed on to the host by
 * pythonfmu3: a get of no strings reads its log queue, as each of its calls does at the end. */
static fmi3Status passed_on(fmi3Instance instance, int messages) {
    if (messages && forward_fmi3GetString) forward_fmi3GetString(inner(instance), NULL, 0, NULL, 0);
    return fmi3OK;
}

/* Made here when the adapter can be stepped directly, as pythonfmu3 0.3 makes it: fmi3OK and
 * the step's end as the last successful time when it stepped, fmi3Discard and its start when it
 * refused; the event, terminate and early-return flags untouched. Else pythonfmu3's. */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    if (!ready || !forward_fmi3DoStep) return fmi3Error;
    int stepped, messages;
    if (instance && shared_step(((Instance *)instance)->shared, currentCommunicationPoint, communicationStepSize, &stepped,
                                &messages)) {
        passed_on(instance, messages);
        if (stepped < 0) return fmi3Error;
        if (lastSuccessfulTime) *lastSuccessfulTime = stepped ? currentCommunicationPoint + communicationStepSize
                                                              : currentCommunicationPoint;
        return stepped ? fmi3OK : fmi3Discard;
    }
    return forward_fmi3DoStep(forwarding(instance), currentCommunicationPoint, communicationStepSize,
                              noSetFMUStatePriorToCurrentPoint, eventHandlingNeeded, terminateSimulation, earlyReturn,
                              lastSuccessfulTime);
}

/* A scalar get or set the shared values serve (one value per reference), else pythonfmu3's. */
#define SERVED(name, type, array) \
    fmi3Status fmi3Get##name(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, type values[], size_t nValues) { \
        if (!ready || !forward_fmi3Get##name) return fmi3Error; \
        int messages; \
        if (instance && n == nValues && shared_get(((Instance *)instance)->shared, array, vr, n, values, &messages)) \
            return passed_on(instance, messages); \
        return forward_fmi3Get##name(inner(instance), vr, n, values, nValues); \
    } \
    fmi3Status fmi3Set##name(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const type values[], size_t nValues) { \
        if (!ready || !forward_fmi3Set##name) return fmi3Error; \
        if (instance && n == nValues && shared_set(((Instance *)instance)->shared, array, vr, n, values)) return fmi3OK; \
        return forward_fmi3Set##name(forwarding(instance), vr, n, values, nValues); \
    }

SERVED(Float64, fmi3Float64, VALUES_FLOAT64)
SERVED(Int32, fmi3Int32, VALUES_INT32)
SERVED(Boolean, fmi3Boolean, VALUES_BOOLEAN_BYTE)

/* pythonfmu3 makes the adapter anew: it shares a new table. */
fmi3Status fmi3Reset(fmi3Instance instance) {
    if (!ready || !forward_fmi3Reset || !instance) return fmi3Error;
    Instance *ours = instance;
    int offered = shared_offer();
    fmi3Status status = forward_fmi3Reset(forwarding(instance));
    Shared *fresh = shared_take(offered);
    shared_free(ours->shared);
    ours->shared = fresh;
    return status;
}

static void say(fmi3InstanceEnvironment environment, fmi3LogMessageCallback logger, fmi3Status status, const char *message) {
    if (logger) logger(environment, status, status == fmi3Error ? "logStatusError" : "logStatusWarning", message);
    else fprintf(stderr, "%s: %s\n", loader_model(), message);
}

/* pythonfmu3's instantiation and the forwarded functions from its library; 0, or -1 with the reason. */
static int resolve(void *library, char *why, size_t size) {
    *(void **)&instantiate_co_simulation = dlsym(library, "fmi3InstantiateCoSimulation");
    *(void **)&free_instance = dlsym(library, "fmi3FreeInstance");
    if (!instantiate_co_simulation || !free_instance) {
        snprintf(why, size, "pythonfmu3's library has no fmi3InstantiateCoSimulation or fmi3FreeInstance");
        return -1;
    }
    resolve_forwards(library);
    return 0;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    char why[3 * TEXT] = "", notes[3 * TEXT] = "";
    if (!ready) ready = loader_ready(resourcePath, resolve, why, sizeof why, notes, sizeof notes);
    if (notes[0]) say(instanceEnvironment, logMessage, fmi3Warning, notes);
    if (!ready) {
        say(instanceEnvironment, logMessage, fmi3Error, why);
        return NULL;
    }
    Instance *instance = calloc(1, sizeof *instance);
    if (!instance) {
        say(instanceEnvironment, logMessage, fmi3Error, "out of memory");
        return NULL;
    }
    int offered = shared_offer();
    instance->inner = instantiate_co_simulation(instanceName, instantiationToken, resourcePath, visible, loggingOn, eventModeUsed,
                                                earlyReturnAllowed, requiredIntermediateVariables, nRequiredIntermediateVariables,
                                                instanceEnvironment, logMessage, intermediateUpdate);
    instance->shared = shared_take(offered);
    if (!instance->inner) {
        shared_free(instance->shared);
        free(instance);
        return NULL;
    }
    loader_instantiated();
    return instance;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    char message[512];
    snprintf(message, sizeof message, "%s is a co-simulation FMU (no model exchange)", loader_model());
    say(instanceEnvironment, logMessage, fmi3Error, message);
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    char message[512];
    snprintf(message, sizeof message, "%s is a co-simulation FMU (no scheduled execution)", loader_model());
    say(instanceEnvironment, logMessage, fmi3Error, message);
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (!ready || !instance) return;
    Instance *ours = instance;
    free_instance(ours->inner);
    shared_free(ours->shared);
    free(ours);
}
