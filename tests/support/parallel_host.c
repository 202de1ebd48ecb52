/*
 * A native host that instantiates two FMUs at the same moment in two threads, then steps both
 * in parallel: what a multi-threaded master does, and what FMI allows for distinct instances.
 *
 *   parallel_host VERSION BINARY RESOURCES TOKEN NAME  VERSION BINARY RESOURCES TOKEN NAME  STEPS
 *
 * VERSION is 2 or 3; RESOURCES a file: URI (FMI 2) or the resources folder with its trailing
 * slash (FMI 3). Both threads wait at a barrier, then call fmi2Instantiate or
 * fmi3InstantiateCoSimulation, initialize and take STEPS steps of 1 ms. Exit code 0 when every
 * call of both succeeded, 3 when an instantiation returned NULL, 4 when another call failed,
 * 2 for bad arguments or a binary that does not load. Messages of the FMUs go to stderr.
 */
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

typedef struct {
    int version, steps, result;
    const char *binary, *resources, *token, *name;
} Job;

static pthread_barrier_t barrier;

static void log2(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status, fmi2String category,
                 fmi2String message, ...) {
    (void)environment; (void)status; (void)category;
    va_list arguments;
    va_start(arguments, message);
    fprintf(stderr, "[%s] ", instance ? instance : "?");
    vfprintf(stderr, message, arguments);
    fprintf(stderr, "\n");
    va_end(arguments);
}

static void log3(fmi3InstanceEnvironment environment, fmi3Status status, fmi3String category, fmi3String message) {
    (void)status; (void)category;
    fprintf(stderr, "[%s] %s\n", (const char *)environment, message);
}

#define BIND(name) name##TYPE *name = (name##TYPE *)dlsym(library, #name); if (!name) return 2;
#define CALL(call) if ((call) > 1) return 4; /* above OK and Warning */

static int run2(void *library, Job *job) {
    BIND(fmi2Instantiate) BIND(fmi2SetupExperiment) BIND(fmi2EnterInitializationMode) BIND(fmi2ExitInitializationMode)
    BIND(fmi2DoStep) BIND(fmi2Terminate) BIND(fmi2FreeInstance)
    static const fmi2CallbackFunctions callbacks = {log2, calloc, free, NULL, NULL};
    pthread_barrier_wait(&barrier);
    fmi2Component c = fmi2Instantiate(job->name, fmi2CoSimulation, job->token, job->resources, &callbacks, fmi2False, fmi2False);
    if (!c) return 3;
    CALL(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
    CALL(fmi2EnterInitializationMode(c))
    CALL(fmi2ExitInitializationMode(c))
    for (int k = 0; k < job->steps; k++) CALL(fmi2DoStep(c, k * 1e-3, 1e-3, fmi2True))
    CALL(fmi2Terminate(c))
    fmi2FreeInstance(c);
    return 0;
}

static int run3(void *library, Job *job) {
    BIND(fmi3InstantiateCoSimulation) BIND(fmi3EnterInitializationMode) BIND(fmi3ExitInitializationMode) BIND(fmi3DoStep)
    BIND(fmi3Terminate) BIND(fmi3FreeInstance)
    pthread_barrier_wait(&barrier);
    fmi3Instance c = fmi3InstantiateCoSimulation(job->name, job->token, job->resources, fmi3False, fmi3False, fmi3False,
                                                 fmi3False, NULL, 0, (fmi3InstanceEnvironment)job->name, log3, NULL);
    if (!c) return 3;
    CALL(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0))
    CALL(fmi3ExitInitializationMode(c))
    for (int k = 0; k < job->steps; k++) {
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 reached = 0.0;
        CALL(fmi3DoStep(c, k * 1e-3, 1e-3, fmi3True, &event, &terminate, &early, &reached))
    }
    CALL(fmi3Terminate(c))
    fmi3FreeInstance(c);
    return 0;
}

static void *run(void *argument) {
    Job *job = argument;
    void *library = dlopen(job->binary, RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "%s\n", dlerror());
        pthread_barrier_wait(&barrier);
        job->result = 2;
        return NULL;
    }
    job->result = job->version == 3 ? run3(library, job) : run2(library, job);
    return NULL;
}

int main(int argc, char **argv) {
    if (argc != 12) {
        fprintf(stderr, "usage: %s VERSION BINARY RESOURCES TOKEN NAME VERSION BINARY RESOURCES TOKEN NAME STEPS\n", argv[0]);
        return 2;
    }
    int steps = atoi(argv[11]);
    Job jobs[2];
    for (int i = 0; i < 2; i++) {
        char **a = argv + 1 + 5 * i;
        jobs[i] = (Job){atoi(a[0]), steps, 0, a[1], a[2], a[3], a[4]};
    }
    pthread_barrier_init(&barrier, NULL, 2);
    pthread_t threads[2];
    for (int i = 0; i < 2; i++) pthread_create(&threads[i], NULL, run, &jobs[i]);
    for (int i = 0; i < 2; i++) pthread_join(threads[i], NULL);
    printf("%s %d, %s %d\n", jobs[0].name, jobs[0].result, jobs[1].name, jobs[1].result);
    return jobs[0].result > jobs[1].result ? jobs[0].result : jobs[1].result;
}
