/* A controller FMU in plain C (FMI 2.0 co-simulation): the template of docs/own-controller.md.
 *
 * It holds the motor still, so that the leg is the passive hopper's: the spring's torque on the
 * motor, (r/G) k d at the deflection expected half a step on, fed forward, and a PD loop on the
 * motor angle for what is left. Write your law in control_law() below; keep the variable table,
 * the value references and modelDescription.xml in step when you add a variable. Everything
 * else is the FMI 2 plumbing any co-simulation FMU needs, and stays as it is.
 *
 * Build: sh build.sh (gcc and the FMI 2 headers that fmpy ships; no other dependency).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MODEL_GUID "{5f0c2a8e-4b1d-4e7a-9c3f-6d2b8a1e0f47}"

/* ---- the variable table: value reference = index ------------------------------------------- */
enum {
    VR_SPRING_STIFFNESS, VR_OUTPUT_RADIUS, VR_GEAR_RATIO, VR_KP, VR_KD, /* parameters */
    VR_SPRING_DEFLECTION, VR_SPRING_DEFLECTION_RATE, VR_MOTOR_ANGLE, VR_MOTOR_VELOCITY, /* inputs */
    VR_MOTOR_TORQUE, /* output */
    NUMBER_OF_REALS
};
static const double START[NUMBER_OF_REALS] = {
    10000.0, 0.4, 17.25, /* [N/m], [m], [-] */
    100.0, 1.2,          /* [N.m/rad], [N.m.s/rad]: J w^2 and 2 J w on J = 3.36e-3 kg.m2, w = 172 rad/s */
    0.0, 0.0, 0.0, 0.0, 0.0,
};

/* ---- the law -------------------------------------------------------------------------------- */
/* The torque command [N.m] from the inputs of this communication point; the plant holds it over
 * the next step of `h` seconds. */
static double control_law(const double v[], double h) {
    double deflection = v[VR_SPRING_DEFLECTION] + 0.5 * h * v[VR_SPRING_DEFLECTION_RATE];
    double spring_torque = v[VR_OUTPUT_RADIUS] / v[VR_GEAR_RATIO] * v[VR_SPRING_STIFFNESS] * deflection;
    return spring_torque - v[VR_KP] * v[VR_MOTOR_ANGLE] - v[VR_KD] * v[VR_MOTOR_VELOCITY];
}

/* ---- one instance ---------------------------------------------------------------------------- */
typedef struct {
    double values[NUMBER_OF_REALS];
    double time;
} State;

typedef struct {
    State state;
    fmi2CallbackFunctions callbacks;
    fmi2String name;
    fmi2Boolean logging;
} Instance;

static void log_error(Instance *c, const char *message) {
    if (c->callbacks.logger)
        c->callbacks.logger(c->callbacks.componentEnvironment, c->name, fmi2Error, "logStatusError", "%s", message);
}

static fmi2Status bad_reference(Instance *c, fmi2ValueReference vr) {
    (void)vr;
    log_error(c, "unknown value reference");
    return fmi2Error;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *callbacks, fmi2Boolean visible, fmi2Boolean logging) {
    (void)resources; (void)visible;
    if (type != fmi2CoSimulation || guid == NULL || strcmp(guid, MODEL_GUID) != 0) return NULL;
    Instance *c = calloc(1, sizeof *c);
    if (c == NULL) return NULL;
    memcpy(c->state.values, START, sizeof START);
    if (callbacks) c->callbacks = *callbacks;
    c->name = name;
    c->logging = logging;
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    (void)n; (void)categories;
    ((Instance *)c)->logging = on;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance, fmi2Real start,
                               fmi2Boolean stop_defined, fmi2Real stop) {
    (void)tolerance_defined; (void)tolerance; (void)stop_defined; (void)stop;
    ((Instance *)c)->state.time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *i = c;
    memcpy(i->state.values, START, sizeof START);
    i->state.time = 0.0;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NUMBER_OF_REALS) return bad_reference(c, vr[k]);
        value[k] = ((Instance *)c)->state.values[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NUMBER_OF_REALS || vr[k] == VR_MOTOR_TORQUE) return bad_reference(c, vr[k]);
        ((Instance *)c)->state.values[vr[k]] = value[k];
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real time, fmi2Real h, fmi2Boolean no_set_prior_state) {
    (void)no_set_prior_state;
    Instance *i = c;
    double torque = control_law(i->state.values, h);
    if (!isfinite(torque)) {
        log_error(i, "the torque is not finite: an input is NaN or infinite");
        return fmi2Error;
    }
    i->state.values[VR_MOTOR_TORQUE] = torque;
    i->state.time = time + h;
    return fmi2OK;
}

/* Saved states: a copy of the instance's state, so that hosts may retry or iterate a step. */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *saved) {
    State *copy = *saved != NULL ? *saved : malloc(sizeof *copy);
    if (copy == NULL) return fmi2Error;
    *copy = ((Instance *)c)->state;
    *saved = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate saved) {
    if (saved == NULL) return fmi2Error;
    ((Instance *)c)->state = *(State *)saved;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *saved) {
    (void)c;
    free(*saved);
    *saved = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate saved, size_t *size) {
    (void)c; (void)saved;
    *size = sizeof(State);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate saved, fmi2Byte bytes[], size_t size) {
    (void)c;
    if (size < sizeof(State)) return fmi2Error;
    memcpy(bytes, saved, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *saved) {
    if (size != sizeof(State)) return fmi2Error;
    if (fmi2GetFMUstate(c, saved) != fmi2OK) return fmi2Error;
    memcpy(*saved, bytes, sizeof(State));
    return fmi2OK;
}

/* ---- what this FMU does not have: no Integer, Boolean or String variables, no derivatives ---- */
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)v; return n ? bad_reference(c, vr[0]) : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)v; return n ? bad_reference(c, vr[0]) : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)v; return n ? bad_reference(c, vr[0]) : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)v; return n ? bad_reference(c, vr[0]) : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)v; return n ? bad_reference(c, vr[0]) : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)v; return n ? bad_reference(c, vr[0]) : fmi2OK;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
                                        size_t nz, const fmi2Real du[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz;
    log_error(c, "no directional derivatives (providesDirectionalDerivative is false)");
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    log_error(c, "no input derivatives (canInterpolateInputs is false)");
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    log_error(c, "no output derivatives (maxOutputDerivativeOrder is 0)");
    return fmi2Error;
}
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)c; (void)s; (void)value; return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *i = c;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = i->state.time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)c; (void)s; (void)value; return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)c; (void)s; (void)value; return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)c; (void)s; (void)value; return fmi2Discard;
}
