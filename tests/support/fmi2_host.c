/*
 * A plain native FMI 2.0 co-simulation host for the tests: no Python anywhere in the process.
 *
 *   fmi2_host BINARY RESOURCE_URI GUID INSTANCE STEP STOP REALS INTEGERS BOOLEANS [VR=VALUE | iVR=VALUE ...]
 *
 * loads BINARY, instantiates, sets the Real start values given as VR=VALUE (Integer ones as
 * iVR=VALUE), runs setup,
 * initialization and doStep from 0 to STOP at STEP (the last step shortened to land on STOP),
 * terminates and frees. REALS, INTEGERS and BOOLEANS are comma-separated value references
 * ("-" for none) printed after initialization and after every step, one CSV row each: the time,
 * then the values (Reals with %.17g, so they read back exactly). Messages of the FMU's logger go
 * to stderr. Exit code 0 when every call returned fmi2OK or fmi2Warning; 3 when fmi2Instantiate
 * returned NULL; 4 when another call failed; 2 for bad arguments or a binary that does not load.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)environment;
    va_list arguments;
    va_start(arguments, message);
    fprintf(stderr, "[%s] %d %s: ", instance ? instance : "?", (int)status, category ? category : "");
    vfprintf(stderr, message, arguments);
    fprintf(stderr, "\n");
    va_end(arguments);
}

static size_t parse_list(const char *text, fmi2ValueReference *out, size_t most) {
    size_t n = 0;
    if (!strcmp(text, "-")) return 0;
    for (const char *p = text; *p && n < most; ) {
        out[n++] = (fmi2ValueReference)strtoul(p, (char **)&p, 10);
        if (*p == ',') p++;
    }
    return n;
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(library, #name); \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }
#define CHECK(call) do { fmi2Status s_ = (call); if (s_ > fmi2Warning) { \
    fprintf(stderr, "%s returned %d at t = %.17g\n", #call, (int)s_, time); return 4; } } while (0)

int main(int argc, char **argv) {
    if (argc < 10) {
        fprintf(stderr, "usage: %s BINARY RESOURCE_URI GUID INSTANCE STEP STOP REALS INTEGERS BOOLEANS [VR=VALUE ...]\n", argv[0]);
        return 2;
    }
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "%s\n", dlerror());
        return 2;
    }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode) LOAD(fmi2ExitInitializationMode)
    LOAD(fmi2DoStep) LOAD(fmi2GetReal) LOAD(fmi2GetInteger) LOAD(fmi2GetBoolean) LOAD(fmi2SetReal) LOAD(fmi2SetInteger) LOAD(fmi2Terminate)
    LOAD(fmi2FreeInstance)
    double step = atof(argv[5]), stop = atof(argv[6]), time = 0.0;
    fmi2ValueReference reals[256], integers[256], booleans[256];
    size_t n_reals = parse_list(argv[7], reals, 256), n_integers = parse_list(argv[8], integers, 256),
           n_booleans = parse_list(argv[9], booleans, 256);
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate(argv[4], fmi2CoSimulation, argv[3], argv[2], &callbacks, fmi2False, fmi2True);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate returned NULL\n");
        return 3;
    }
    for (int i = 10; i < argc; i++) {
        int integer = argv[i][0] == 'i';
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i] + integer, NULL, 10);
        const char *text = strchr(argv[i], '=') + 1;
        if (integer) {
            fmi2Integer value = atoi(text);
            CHECK(fmi2SetInteger(c, &vr, 1, &value));
        } else {
            fmi2Real value = atof(text);
            CHECK(fmi2SetReal(c, &vr, 1, &value));
        }
    }
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, stop));
    CHECK(fmi2EnterInitializationMode(c));
    CHECK(fmi2ExitInitializationMode(c));
    long steps = (long)((stop / step) - 1e-9 * (stop / step));
    if (steps * step < stop - 1e-12 * stop) steps++;
    for (long n = 0; ; n++) {
        fmi2Real r[256];
        fmi2Integer k[256];
        fmi2Boolean b[256];
        if (n_reals) CHECK(fmi2GetReal(c, reals, n_reals, r));
        if (n_integers) CHECK(fmi2GetInteger(c, integers, n_integers, k));
        if (n_booleans) CHECK(fmi2GetBoolean(c, booleans, n_booleans, b));
        printf("%.17g", time);
        for (size_t i = 0; i < n_reals; i++) printf(",%.17g", r[i]);
        for (size_t i = 0; i < n_integers; i++) printf(",%d", k[i]);
        for (size_t i = 0; i < n_booleans; i++) printf(",%d", b[i] ? 1 : 0);
        printf("\n");
        if (n >= steps) break;
        double next = n + 1 >= steps ? stop : (n + 1) * step;
        CHECK(fmi2DoStep(c, time, next - time, fmi2True));
        time = next;
    }
    CHECK(fmi2Terminate(c));
    fmi2FreeInstance(c);
    return 0;
}
