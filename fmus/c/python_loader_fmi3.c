/*
 * The FMI 3.0 API of the Python FMUs' binary, as python_loader_fmi2.c is for FMI 2.0: the first
 * fmi3InstantiateCoSimulation brings CPython and pythonfmu3's library in (python_loader.c);
 * every other function goes straight to pythonfmu3's.
 *
 * The forwarding functions are in fmi3_forwards.h, which the build writes from the standard's
 * fmi3FunctionTypes.h (every function that returns an fmi3Status, with its exact signature).
 * These FMUs are co-simulation only: the other two instantiation functions log and return NULL.
 */
#include <dlfcn.h>
#include <stdio.h>

#include "fmi3Functions.h"
#include "python_loader.h"

static int ready = 0; /* pythonfmu3's library is loaded and its functions resolved (python_loader.c) */
static fmi3InstantiateCoSimulationTYPE *instantiate_co_simulation;
static fmi3FreeInstanceTYPE *free_instance;

#include "fmi3_forwards.h"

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
    fmi3Instance instance = instantiate_co_simulation(instanceName, instantiationToken, resourcePath, visible, loggingOn,
                                                      eventModeUsed, earlyReturnAllowed, requiredIntermediateVariables,
                                                      nRequiredIntermediateVariables, instanceEnvironment, logMessage,
                                                      intermediateUpdate);
    if (instance) loader_instantiated();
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
    if (ready && instance) free_instance(instance);
}
