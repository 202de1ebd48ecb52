/*
 * hopper-cosim host-check: a native (C) FMI host with nothing of Python in it, run in a bare
 * environment, as the ecos command line or the FMU Compliance Checker would run an FMU.
 *
 *   host_check 2|3 BINARY RESOURCES TOKEN INSTANCE STEPS STEP
 *
 * loads the binary, instantiates (FMI 2: RESOURCES is the resource folder's file: URI; FMI 3
 * its path), initializes from 0, makes STEPS doSteps of STEP seconds, terminates and frees.
 * The FMU's log goes to standard output; the last line says what happened: "stepped N", or
 * "failed: CALL ..." (exit 4), "no instance" (3), "cannot load: ..." (2).
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

static void log2(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category, fmi2String message, ...) {
    (void)env; (void)instance;
    va_list arguments;
    va_start(arguments, message);
    printf("log [%d] %s: ", (int)status, category ? category : "");
    vprintf(message, arguments);
    printf("\n");
    va_end(arguments);
}

static void log3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    printf("log [%d] %s: %s\n", (int)status, category ? category : "", message ? message : "");
}

#define SYMBOL(type, name) type *name = (type *)dlsym(library, #name); \
    if (!name) { printf("cannot load: no %s in the binary\n", #name); return 2; }
#define CALL(call) do { int s_ = (int)(call); if (s_ > 1) { printf("failed: %s returned status %d\n", #call, s_); return 4; } } while (0)

static int fmi2(void *library, char **argv, int steps, double step) {
    SYMBOL(fmi2InstantiateTYPE, fmi2Instantiate) SYMBOL(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    SYMBOL(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    SYMBOL(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode) SYMBOL(fmi2DoStepTYPE, fmi2DoStep)
    SYMBOL(fmi2TerminateTYPE, fmi2Terminate) SYMBOL(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    fmi2CallbackFunctions callbacks = {log2, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate(argv[5], fmi2CoSimulation, argv[4], argv[3], &callbacks, fmi2False, fmi2True);
    if (!c) { printf("no instance: fmi2Instantiate returned NULL\n"); return 3; }
    CALL(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CALL(fmi2EnterInitializationMode(c));
    CALL(fmi2ExitInitializationMode(c));
    for (int n = 0; n < steps; n++) CALL(fmi2DoStep(c, n * step, step, fmi2True));
    CALL(fmi2Terminate(c));
    fmi2FreeInstance(c);
    return 0;
}

static int fmi3(void *library, char **argv, int steps, double step) {
    SYMBOL(fmi3InstantiateCoSimulationTYPE, fmi3InstantiateCoSimulation)
    SYMBOL(fmi3EnterInitializationModeTYPE, fmi3EnterInitializationMode)
    SYMBOL(fmi3ExitInitializationModeTYPE, fmi3ExitInitializationMode) SYMBOL(fmi3DoStepTYPE, fmi3DoStep)
    SYMBOL(fmi3TerminateTYPE, fmi3Terminate) SYMBOL(fmi3FreeInstanceTYPE, fmi3FreeInstance)
    fmi3Instance c = fmi3InstantiateCoSimulation(argv[5], argv[4], argv[3], fmi3False, fmi3True, fmi3False, fmi3False,
                                                 NULL, 0, NULL, log3, NULL);
    if (!c) { printf("no instance: fmi3InstantiateCoSimulation returned NULL\n"); return 3; }
    CALL(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    CALL(fmi3ExitInitializationMode(c));
    for (int n = 0; n < steps; n++) {
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 last = 0.0;
        CALL(fmi3DoStep(c, n * step, step, fmi3True, &event, &terminate, &early, &last));
    }
    CALL(fmi3Terminate(c));
    fmi3FreeInstance(c);
    return 0;
}

int main(int argc, char **argv) {
    if (argc != 8) {
        printf("cannot load: usage: %s 2|3 BINARY RESOURCES TOKEN INSTANCE STEPS STEP\n", argv[0]);
        return 2;
    }
    void *library = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
    if (!library) { printf("cannot load: %s\n", dlerror()); return 2; }
    int steps = atoi(argv[6]);
    int code = strcmp(argv[1], "3") == 0 ? fmi3(library, argv, steps, atof(argv[7])) : fmi2(library, argv, steps, atof(argv[7]));
    if (code == 0) printf("stepped %d\n", steps);
    fflush(stdout);
    return code;
}
