/*
 * Times each FMI 2 call of one co-simulation FMU from C, as a native host (and our master's
 * compiled pass) makes them: fmi_call_timer BINARY RESOURCES_URI GUID STEPS < CYCLE
 *
 * CYCLE is one call per line, the calls of one communication step in the order a master makes
 * them: "set_real VR,VR,... VALUE,VALUE,...", "set_boolean VR,... 0|1,...", "get_real VR,...",
 * "get_integer VR,...", "get_boolean VR,...", "do_step". The cycle is run STEPS times (1 ms steps
 * from t = 0) after initialization; each line's mean wall time per call [ns] is printed, one per
 * line, in the order of CYCLE. Written for benchmarks/bench_fmi_call_costs.py.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#define MOST_CALLS 32
#define MOST_VALUES 64

typedef enum { SET_REAL, SET_BOOLEAN, GET_REAL, GET_INTEGER, GET_BOOLEAN, DO_STEP } Kind;

typedef struct {
    Kind kind;
    size_t count;
    fmi2ValueReference vr[MOST_VALUES];
    fmi2Real reals[MOST_VALUES];
    fmi2Integer integers[MOST_VALUES];
    fmi2Boolean booleans[MOST_VALUES];
    double nanoseconds;
} Call;

static void logger(fmi2ComponentEnvironment environment, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)environment;
    (void)category;
    if (status >= fmi2Error) fprintf(stderr, "%s: %s\n", name, message);
}

static size_t numbers(char *text, double *values) {
    size_t n = 0;
    for (char *saved = NULL, *part = strtok_r(text, ",", &saved); part && n < MOST_VALUES; part = strtok_r(NULL, ",", &saved))
        values[n++] = strtod(part, NULL);
    return n;
}

static int parse(char *line, Call *call) {
    char name[32] = "", references[1024] = "", given[1024] = "";
    if (sscanf(line, "%31s %1023s %1023s", name, references, given) < 1) return -1;
    static const char *names[] = {"set_real", "set_boolean", "get_real", "get_integer", "get_boolean", "do_step"};
    int kind = -1;
    for (int i = 0; i < 6; i++)
        if (!strcmp(name, names[i])) kind = i;
    if (kind < 0) return -1;
    memset(call, 0, sizeof *call);
    call->kind = (Kind)kind;
    double values[MOST_VALUES];
    call->count = references[0] ? numbers(references, values) : 0;
    for (size_t i = 0; i < call->count; i++) call->vr[i] = (fmi2ValueReference)values[i];
    size_t n = given[0] ? numbers(given, values) : 0;
    for (size_t i = 0; i < n; i++) {
        call->reals[i] = values[i];
        call->booleans[i] = values[i] != 0.0;
    }
    return 0;
}

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: %s BINARY RESOURCES_URI GUID STEPS < CYCLE\n", argv[0]);
        return 2;
    }
    Call calls[MOST_CALLS];
    size_t ncalls = 0;
    char line[4096];
    while (ncalls < MOST_CALLS && fgets(line, sizeof line, stdin))
        if (parse(line, &calls[ncalls]) == 0) ncalls++;
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "%s\n", dlerror());
        return 1;
    }
#define FIND(type, name) type *name = (type *)dlsym(library, #name)
    FIND(fmi2InstantiateTYPE, fmi2Instantiate);
    FIND(fmi2SetupExperimentTYPE, fmi2SetupExperiment);
    FIND(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode);
    FIND(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode);
    FIND(fmi2SetRealTYPE, fmi2SetReal);
    FIND(fmi2SetBooleanTYPE, fmi2SetBoolean);
    FIND(fmi2GetRealTYPE, fmi2GetReal);
    FIND(fmi2GetIntegerTYPE, fmi2GetInteger);
    FIND(fmi2GetBooleanTYPE, fmi2GetBoolean);
    FIND(fmi2DoStepTYPE, fmi2DoStep);
    FIND(fmi2TerminateTYPE, fmi2Terminate);
    FIND(fmi2FreeInstanceTYPE, fmi2FreeInstance);
#undef FIND
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("timed", fmi2CoSimulation, argv[3], argv[2], &callbacks, fmi2False, fmi2False);
    if (!c || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning ||
        fmi2EnterInitializationMode(c) > fmi2Warning || fmi2ExitInitializationMode(c) > fmi2Warning) {
        fprintf(stderr, "could not instantiate and initialize %s\n", argv[1]);
        return 1;
    }
    long steps = strtol(argv[4], NULL, 10);
    fmi2Real reals[MOST_VALUES];
    fmi2Integer integers[MOST_VALUES];
    fmi2Boolean booleans[MOST_VALUES];
    double time = 0.0;
    for (long step = 0; step < steps; step++) {
        for (size_t i = 0; i < ncalls; i++) {
            Call *call = &calls[i];
            fmi2Status status = fmi2OK;
            double started = now();
            switch (call->kind) {
            case SET_REAL: status = fmi2SetReal(c, call->vr, call->count, call->reals); break;
            case SET_BOOLEAN: status = fmi2SetBoolean(c, call->vr, call->count, call->booleans); break;
            case GET_REAL: status = fmi2GetReal(c, call->vr, call->count, reals); break;
            case GET_INTEGER: status = fmi2GetInteger(c, call->vr, call->count, integers); break;
            case GET_BOOLEAN: status = fmi2GetBoolean(c, call->vr, call->count, booleans); break;
            case DO_STEP: status = fmi2DoStep(c, time, 1e-3, fmi2True); break;
            }
            call->nanoseconds += now() - started;
            if (status > fmi2Discard) {
                fprintf(stderr, "call %zu failed at step %ld (status %d)\n", i, step, (int)status);
                return 1;
            }
        }
        time += 1e-3;
    }
    for (size_t i = 0; i < ncalls; i++) printf("%.1f\n", calls[i].nanoseconds / (double)steps);
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    return 0;
}
