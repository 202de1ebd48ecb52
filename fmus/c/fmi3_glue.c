/* FMI 3.0 co-simulation glue of ForceControllerC3: the same model.c behind the FMI 3 API.
 *
 * config3.h (written by the build) holds the value references (0 is the independent variable
 * time) and start values; fmi3_unsupported.c (also generated, from the FMI 3 header) defines
 * every other FMI 3 function as a logged fmi3Error, so the library exports the whole API.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "config3.h"
#include "model.h"

typedef enum { S_INSTANTIATED = 1, S_INITIALIZATION = 2, S_STEP = 4, S_TERMINATED = 8, S_ERROR = 16 } State3;

static const char *state3_name(int s) {
    switch (s) {
        case S_INSTANTIATED: return "Instantiated";
        case S_INITIALIZATION: return "InitializationMode";
        case S_STEP: return "StepMode";
        case S_TERMINATED: return "Terminated";
        default: return "Error";
    }
}

#define MAGIC3 0x48435433 /* "HCT3" */

typedef struct {
    double reals[NUMBER_OF_REALS]; /* parameters then inputs, index = value reference - 1 */
    double time;
    int state;
    int initialized;
} ModelData3;

typedef struct {
    unsigned magic;
    char *name;
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback logger;
    int logging_on;
    ModelData3 data;
    Parameters parameters;
    Nominal nominal;
} Instance3;

static void log3(const Instance3 *c, fmi3Status status, const char *format, ...) {
    char buffer[1024];
    va_list args;
    if (!c || !c->logger || (status == fmi3OK && !c->logging_on)) return;
    va_start(args, format);
    vsnprintf(buffer, sizeof buffer, format, args);
    va_end(args);
    c->logger(c->environment, status, status == fmi3OK ? "logAll" : "logStatusError", buffer);
}

static Instance3 *checked3(fmi3Instance instance, const char *function, int allowed) {
    Instance3 *c = (Instance3 *)instance;
    if (!c || c->magic != MAGIC3) return NULL;
    if (!(c->data.state & allowed)) {
        log3(c, fmi3Error, "%s: not allowed in state %s", function, state3_name(c->data.state));
        return NULL;
    }
    return c;
}

/* Used by the generated fmi3_unsupported.c. */
fmi3Status fmi3_unsupported(fmi3Instance instance, const char *function) {
    Instance3 *c = (Instance3 *)instance;
    if (c && c->magic == MAGIC3) log3(c, fmi3Error, "%s: not supported by this FMU (co-simulation only)", function);
    return fmi3Error;
}

static void load3(Instance3 *c) {
    const double *r = c->data.reals;
    Parameters *p = &c->parameters;
#define R(name) r[VR_##name - 1]
    p->body_mass = R(body_mass); p->gravity = R(gravity); p->spring_stiffness = R(spring_stiffness);
    p->spring_rest_length = R(spring_rest_length); p->actuator_rest_length = R(actuator_rest_length);
    p->initial_body_height = R(initial_body_height); p->initial_motor_angle = R(initial_motor_angle);
    p->output_radius = R(output_radius); p->gear_ratio = R(gear_ratio); p->reflected_inertia = R(reflected_inertia);
    p->motor_torque_limit = R(motor_torque_limit); p->force_kp = R(force_kp); p->force_kd = R(force_kd);
    p->retract_kp = R(retract_kp); p->retract_kd = R(retract_kd);
#undef R
}

static int inputs_finite3(const Instance3 *c) {
    int i;
    for (i = FIRST_INPUT; i < FIRST_INPUT + NUMBER_OF_INPUTS; i++)
        if (!isfinite(c->data.reals[i])) return 0;
    return 1;
}

static ControlOutput evaluate3(const Instance3 *c) {
    const double *r = c->data.reals;
    ControlOutput out;
    if (!inputs_finite3(c)) {
        out.motor_torque = NAN; out.desired_force = 0.0; out.mode = 0;
        return out;
    }
    return control_law(&c->parameters, &c->nominal, c->data.time, r[VR_spring_deflection - 1],
                       r[VR_spring_deflection_rate - 1], r[VR_motor_angle - 1], r[VR_motor_velocity - 1]);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean on, size_t n, const fmi3String categories[]) {
    Instance3 *c = checked3(instance, "fmi3SetDebugLogging", ~0);
    (void)n; (void)categories;
    if (!c) return fmi3Error;
    c->logging_on = on;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
                                         fmi3Boolean logging, fmi3Boolean event_mode, fmi3Boolean early_return,
                                         const fmi3ValueReference required[], size_t n_required,
                                         fmi3InstanceEnvironment environment, fmi3LogMessageCallback logger,
                                         fmi3IntermediateUpdateCallback intermediate) {
    Instance3 *c;
    static const double starts[NUMBER_OF_REALS] = START_VALUES;
    (void)resources; (void)visible; (void)required; (void)n_required; (void)intermediate; (void)early_return;
    if (!name || !*name || !token || strcmp(token, MODEL_GUID) != 0 || event_mode) {
        if (logger) logger(environment, fmi3Error, "logStatusError",
                           event_mode ? "fmi3InstantiateCoSimulation: event mode is not supported"
                                      : "fmi3InstantiateCoSimulation: missing instance name or wrong instantiation token");
        return NULL;
    }
    c = (Instance3 *)calloc(1, sizeof(Instance3));
    if (!c) return NULL;
    c->name = (char *)malloc(strlen(name) + 1);
    if (!c->name) { free(c); return NULL; }
    strcpy(c->name, name);
    c->magic = MAGIC3;
    c->environment = environment;
    c->logger = logger;
    c->logging_on = logging;
    memcpy(c->data.reals, starts, sizeof starts);
    c->data.state = S_INSTANTIATED;
    return c;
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

void fmi3FreeInstance(fmi3Instance instance) {
    Instance3 *c = (Instance3 *)instance;
    if (!c || c->magic != MAGIC3) return;
    c->magic = 0;
    free(c->name);
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean tolerance_defined, fmi3Float64 tolerance,
                                       fmi3Float64 start, fmi3Boolean stop_defined, fmi3Float64 stop) {
    Instance3 *c = checked3(instance, "fmi3EnterInitializationMode", S_INSTANTIATED);
    (void)tolerance_defined; (void)tolerance;
    if (!c) return fmi3Error;
    if (!isfinite(start) || (stop_defined && !(stop > start))) {
        log3(c, fmi3Error, "fmi3EnterInitializationMode: invalid time range start = %.17g, stop = %.17g", start, stop);
        return fmi3Error;
    }
    c->data.time = start;
    c->data.state = S_INITIALIZATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    char message[512];
    Instance3 *c = checked3(instance, "fmi3ExitInitializationMode", S_INITIALIZATION);
    if (!c) return fmi3Error;
    load3(c);
    if (!parameters_valid(&c->parameters, message, sizeof message)) {
        log3(c, fmi3Error, "%s at t = %.17g s: invalid parameter: %s", c->name, c->data.time, message);
        c->data.state = S_ERROR;
        return fmi3Error;
    }
    c->nominal = nominal_from(&c->parameters);
    c->data.initialized = 1;
    c->data.state = S_STEP;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Instance3 *c = checked3(instance, "fmi3Terminate", S_STEP | S_ERROR);
    if (!c) return fmi3Error;
    c->data.state = S_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    static const double starts[NUMBER_OF_REALS] = START_VALUES;
    Instance3 *c = checked3(instance, "fmi3Reset", ~0);
    if (!c) return fmi3Error;
    memcpy(c->data.reals, starts, sizeof starts);
    c->data.time = 0.0;
    c->data.initialized = 0;
    c->data.state = S_INSTANTIATED;
    return fmi3OK;
}

#define GET3 (S_INITIALIZATION | S_STEP | S_TERMINATED | S_ERROR)

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 values[], size_t nv) {
    size_t i;
    ControlOutput out;
    Instance3 *c = checked3(instance, "fmi3GetFloat64", GET3);
    if (!c) return fmi3Error;
    if (n && (!vr || !values || nv < n)) { log3(c, fmi3Error, "fmi3GetFloat64: invalid arguments"); return fmi3Error; }
    if (c->data.initialized) out = evaluate3(c);
    for (i = 0; i < n; i++) {
        if (vr[i] == VR_time) values[i] = c->data.time;
        else if (vr[i] >= 1 && vr[i] <= NUMBER_OF_REALS) values[i] = c->data.reals[vr[i] - 1];
        else if (vr[i] == VR_motor_torque || vr[i] == VR_desired_force) {
            if (!c->data.initialized) {
                log3(c, fmi3Error, "fmi3GetFloat64: output %u before the end of initialization", (unsigned)vr[i]);
                return fmi3Error;
            }
            values[i] = vr[i] == VR_motor_torque ? out.motor_torque : out.desired_force;
        } else {
            log3(c, fmi3Error, "fmi3GetFloat64: no Float64 variable with value reference %u", (unsigned)vr[i]);
            return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 values[], size_t nv) {
    size_t i;
    Instance3 *c = checked3(instance, "fmi3SetFloat64", S_INSTANTIATED | S_INITIALIZATION | S_STEP);
    if (!c) return fmi3Error;
    if (n && (!vr || !values || nv < n)) { log3(c, fmi3Error, "fmi3SetFloat64: invalid arguments"); return fmi3Error; }
    for (i = 0; i < n; i++) {
        if (vr[i] < 1 || vr[i] > NUMBER_OF_REALS) {
            log3(c, fmi3Error, "fmi3SetFloat64: value reference %u is not a parameter or an input", (unsigned)vr[i]);
            return fmi3Error;
        }
        if (vr[i] - 1 < FIRST_INPUT && c->data.state == S_STEP) {
            log3(c, fmi3Error, "fmi3SetFloat64: parameter %u is fixed after initialization", (unsigned)vr[i]);
            return fmi3Error;
        }
    }
    for (i = 0; i < n; i++) c->data.reals[vr[i] - 1] = values[i];
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Int32 values[], size_t nv) {
    size_t i;
    Instance3 *c = checked3(instance, "fmi3GetInt32", GET3);
    if (!c) return fmi3Error;
    if (n && (!vr || !values || nv < n)) { log3(c, fmi3Error, "fmi3GetInt32: invalid arguments"); return fmi3Error; }
    for (i = 0; i < n; i++) {
        if (vr[i] != VR_mode || !c->data.initialized) {
            log3(c, fmi3Error, "fmi3GetInt32: no readable Int32 variable with value reference %u", (unsigned)vr[i]);
            return fmi3Error;
        }
        values[i] = evaluate3(c).mode;
    }
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_set_prior,
                      fmi3Boolean *event_needed, fmi3Boolean *terminate, fmi3Boolean *early_return, fmi3Float64 *last_time) {
    Instance3 *c = checked3(instance, "fmi3DoStep", S_STEP);
    (void)no_set_prior;
    if (!c) return fmi3Error;
    if (!event_needed || !terminate || !early_return || !last_time || !isfinite(t) || !isfinite(h) || !(h > 0.0)) {
        log3(c, fmi3Error, "fmi3DoStep: invalid step from t = %.17g with h = %.17g or NULL output argument", t, h);
        return fmi3Error;
    }
    *event_needed = fmi3False;
    *terminate = fmi3False;
    *early_return = fmi3False;
    if (!inputs_finite3(c)) {
        log3(c, fmi3Error, "%s at t = %.17g s: invalid input, step refused (a measurement is not finite)", c->name, t);
        *last_time = c->data.time;
        return fmi3Discard;
    }
    c->data.time = t + h;
    *last_time = c->data.time;
    return fmi3OK;
}

/* ---- FMU state --------------------------------------------------------------------------- */
#define STATE3_MAGIC 0x48435353

typedef struct { unsigned magic; ModelData3 data; } Saved3;

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    Instance3 *c = checked3(instance, "fmi3GetFMUState", ~0);
    Saved3 *saved;
    if (!c || !state) return fmi3Error;
    saved = (Saved3 *)(*state ? *state : malloc(sizeof(Saved3)));
    if (!saved) return fmi3Error;
    saved->magic = STATE3_MAGIC;
    saved->data = c->data;
    *state = saved;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    Instance3 *c = checked3(instance, "fmi3SetFMUState", ~0);
    Saved3 *saved = (Saved3 *)state;
    if (!c) return fmi3Error;
    if (!saved || saved->magic != STATE3_MAGIC) { log3(c, fmi3Error, "fmi3SetFMUState: not a state of this FMU"); return fmi3Error; }
    c->data = saved->data;
    if (c->data.initialized) { load3(c); c->nominal = nominal_from(&c->parameters); }
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    Instance3 *c = checked3(instance, "fmi3FreeFMUState", ~0);
    if (!c) return fmi3Error;
    if (state && *state) { ((Saved3 *)*state)->magic = 0; free(*state); *state = NULL; }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size) {
    Instance3 *c = checked3(instance, "fmi3SerializedFMUStateSize", ~0);
    (void)state;
    if (!c || !size) return fmi3Error;
    *size = sizeof(Saved3);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    Instance3 *c = checked3(instance, "fmi3SerializeFMUState", ~0);
    if (!c || !state || !bytes || size < sizeof(Saved3) || ((Saved3 *)state)->magic != STATE3_MAGIC) return fmi3Error;
    memcpy(bytes, state, sizeof(Saved3));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    Instance3 *c = checked3(instance, "fmi3DeserializeFMUState", ~0);
    Saved3 *saved;
    if (!c || !bytes || !state || size != sizeof(Saved3) || ((const Saved3 *)bytes)->magic != STATE3_MAGIC) {
        if (c) log3(c, fmi3Error, "fmi3DeserializeFMUState: %u bytes are not a serialized state of this FMU", (unsigned)size);
        return fmi3Error;
    }
    saved = (Saved3 *)malloc(sizeof(Saved3));
    if (!saved) return fmi3Error;
    memcpy(saved, bytes, sizeof(Saved3));
    *state = saved;
    return fmi3OK;
}
