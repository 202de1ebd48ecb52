/*
 * A plain native FMI 3.0 co-simulation host for the tests, as fmi2_host.c is for FMI 2.0: no
 * Python anywhere in the process.
 *
 *   fmi3_host BINARY RESOURCE_PATH TOKEN INSTANCE STEP STOP FLOAT64S INT32S BOOLEANS [VR=VALUE | iVR=VALUE ...]
 *
 * loads BINARY, calls fmi3InstantiateCoSimulation (no event mode, no early return), sets the
 * Float64 start values given as VR=VALUE (Int32 ones as iVR=VALUE), enters initialization with the start and stop time,
 * leaves it, and calls fmi3DoStep from 0 to STOP at STEP (the last step shortened to land on
 * STOP); terminates and frees. FLOAT64S, INT32S and BOOLEANS are comma-separated value
 * references ("-" for none), printed after initialization and after every step exactly as
 * fmi2_host prints them. Exit codes as fmi2_host's: 0 when every call returned fmi3OK or
 * fmi3Warning; 3 when the instantiation returned NULL; 4 when another call failed (or the FMU
 * asked to terminate or returned early); 2 for bad arguments or a binary that does not load.
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

static void logger(fmi3InstanceEnvironment environment, fmi3Status status, fmi3String category, fmi3String message) {
    (void)environment;
    fprintf(stderr, "[fmi3] %d %s: %s\n", (int)status, category ? category : "", message ? message : "");
}

static size_t parse_list(const char *text, fmi3ValueReference *out, size_t most) {
    size_t n = 0;
    if (!strcmp(text, "-")) return 0;
    for (const char *p = text; *p && n < most; ) {
        out[n++] = (fmi3ValueReference)strtoul(p, (char **)&p, 10);
        if (*p == ',') p++;
    }
    return n;
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(library, #name); \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }
#define CHECK(call) do { fmi3Status s_ = (call); if (s_ > fmi3Warning) { \
    fprintf(stderr, "%s returned %d at t = %.17g\n", #call, (int)s_, time); return 4; } } while (0)

int main(int argc, char **argv) {
    if (argc < 10) {
        fprintf(stderr, "usage: %s BINARY RESOURCE_PATH TOKEN INSTANCE STEP STOP FLOAT64S INT32S BOOLEANS [VR=VALUE ...]\n", argv[0]);
        return 2;
    }
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "%s\n", dlerror());
        return 2;
    }
    LOAD(fmi3InstantiateCoSimulation) LOAD(fmi3EnterInitializationMode) LOAD(fmi3ExitInitializationMode)
    LOAD(fmi3DoStep) LOAD(fmi3GetFloat64) LOAD(fmi3GetInt32) LOAD(fmi3GetBoolean) LOAD(fmi3SetFloat64) LOAD(fmi3SetInt32) LOAD(fmi3Terminate)
    LOAD(fmi3FreeInstance)
    double step = atof(argv[5]), stop = atof(argv[6]), time = 0.0;
    fmi3ValueReference reals[256], integers[256], booleans[256];
    size_t n_reals = parse_list(argv[7], reals, 256), n_integers = parse_list(argv[8], integers, 256),
           n_booleans = parse_list(argv[9], booleans, 256);
    fmi3Instance c = fmi3InstantiateCoSimulation(argv[4], argv[3], argv[2], fmi3False, fmi3True, fmi3False, fmi3False,
                                                 NULL, 0, NULL, logger, NULL);
    if (!c) {
        fprintf(stderr, "fmi3InstantiateCoSimulation returned NULL\n");
        return 3;
    }
    for (int i = 10; i < argc; i++) {
        int integer = argv[i][0] == 'i';
        fmi3ValueReference vr = (fmi3ValueReference)strtoul(argv[i] + integer, NULL, 10);
        const char *text = strchr(argv[i], '=') + 1;
        if (integer) {
            fmi3Int32 value = atoi(text);
            CHECK(fmi3SetInt32(c, &vr, 1, &value, 1));
        } else {
            fmi3Float64 value = atof(text);
            CHECK(fmi3SetFloat64(c, &vr, 1, &value, 1));
        }
    }
    CHECK(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3True, stop));
    CHECK(fmi3ExitInitializationMode(c));
    long steps = (long)((stop / step) - 1e-9 * (stop / step));
    if (steps * step < stop - 1e-12 * stop) steps++;
    for (long n = 0; ; n++) {
        fmi3Float64 r[256];
        fmi3Int32 k[256];
        fmi3Boolean b[256];
        if (n_reals) CHECK(fmi3GetFloat64(c, reals, n_reals, r, n_reals));
        if (n_integers) CHECK(fmi3GetInt32(c, integers, n_integers, k, n_integers));
        if (n_booleans) CHECK(fmi3GetBoolean(c, booleans, n_booleans, b, n_booleans));
        printf("%.17g", time);
        for (size_t i = 0; i < n_reals; i++) printf(",%.17g", r[i]);
        for (size_t i = 0; i < n_integers; i++) printf(",%d", (int)k[i]);
        for (size_t i = 0; i < n_booleans; i++) printf(",%d", b[i] ? 1 : 0);
        printf("\n");
        if (n >= steps) break;
        double next = n + 1 >= steps ? stop : (n + 1) * step;
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 reached = time;
        CHECK(fmi3DoStep(c, time, next - time, fmi3True, &event, &terminate, &early, &reached));
        if (terminate || early) {
            fprintf(stderr, "fmi3DoStep at t = %.17g: terminate %d, early return %d (reached %.17g)\n", time, terminate, early, reached);
            return 4;
        }
        time = next;
    }
    CHECK(fmi3Terminate(c));
    fmi3FreeInstance(c);
    return 0;
}
