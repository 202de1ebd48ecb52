/* One FMU instance, whatever the FMI version (see instance.h). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "instance.h"

#define MAGIC 0x48435446       /* "HCTF": guards against pointers that are not our instances */
#define STATE_MAGIC 0x48435453 /* "HCTS": the same for saved states */

typedef struct {
    unsigned magic;
    InstanceData data;
} SavedState;

static const double START_VALUES_[NUMBER_OF_STORED] = START_VALUES;

static const char *state_name(const Instance *c) {
    switch (c->data.state) {
        case IN_INSTANTIATED: return "Instantiated";
        case IN_INITIALIZATION: return "InitializationMode";
        case IN_STEPPING: return c->host.stepping_state;
        case IN_TERMINATED: return "Terminated";
        default: return "Error";
    }
}

void instance_log(const Instance *c, int status, const char *format, ...) {
    char buffer[1024];
    va_list args;
    if (!c || (status == STATUS_OK && !c->logging_on)) return;
    va_start(args, format);
    vsnprintf(buffer, sizeof buffer, format, args);
    va_end(args);
    c->host.emit(c, status, status == STATUS_OK ? "logAll" : "logStatusError", buffer);
}

static void start_over(Instance *c) {
    memcpy(c->data.stored, START_VALUES_, sizeof START_VALUES_);
    c->data.time = 0.0;
    c->data.initialized = 0;
    c->data.state = IN_INSTANTIATED;
}

Instance *instance_new(const char *name, int logging_on, const Host *host, void *environment, void (*logger)(void)) {
    Instance *c = (Instance *)host->allocate(1, sizeof(Instance));
    if (!c) return NULL;
    c->name = (char *)host->allocate(strlen(name) + 1, 1);
    if (!c->name) {
        host->release(c);
        return NULL;
    }
    strcpy(c->name, name);
    c->magic = MAGIC;
    c->logging_on = logging_on;
    c->host = *host;
    c->environment = environment;
    c->logger = logger;
    start_over(c);
    return c;
}

void instance_free(void *pointer) {
    Instance *c = (Instance *)pointer;
    if (!c || c->magic != MAGIC) return;
    c->magic = 0;
    c->host.release(c->name);
    c->host.release(c);
}

Instance *instance_checked(void *pointer, const char *function, int allowed) {
    Instance *c = (Instance *)pointer;
    if (!c || c->magic != MAGIC) return NULL;
    if (!(c->data.state & allowed)) {
        instance_log(c, STATUS_ERROR, "%s: not allowed in state %s", function, state_name(c));
        return NULL;
    }
    return c;
}

/* ---- life cycle ----------------------------------------------------------------------------- */
int instance_set_time_range(Instance *c, const char *function, double start, int stop_defined, double stop) {
    if (!isfinite(start) || (stop_defined && !(stop > start))) {
        instance_log(c, STATUS_ERROR, "%s: invalid time range start = %.17g, stop = %.17g", function, start, stop);
        return STATUS_ERROR;
    }
    c->data.time = start;
    return STATUS_OK;
}

int instance_enter_initialization(Instance *c) {
    c->data.state = IN_INITIALIZATION;
    return STATUS_OK;
}

int instance_exit_initialization(Instance *c) {
    char message[512];
    if (!model_initialize(&c->model, c->data.stored, message, sizeof message)) {
        instance_log(c, STATUS_ERROR, "%s at t = %.17g s: invalid parameter: %s", c->name, c->data.time, message);
        c->data.state = IN_ERROR;
        return STATUS_ERROR;
    }
    c->data.initialized = 1;
    c->data.state = IN_STEPPING;
    return STATUS_OK;
}

int instance_terminate(Instance *c) {
    c->data.state = IN_TERMINATED;
    return STATUS_OK;
}

int instance_reset(Instance *c) {
    start_over(c);
    return STATUS_OK;
}

/* ---- values --------------------------------------------------------------------------------- */
/* The table index of `vr`, or -1 for the time (value reference 0 when the table starts at 1)
 * and -2 for a value reference below the table. */
static long table_index(const Instance *c, unsigned vr) {
    if (vr >= (unsigned)c->host.first_value_reference) return (long)(vr - (unsigned)c->host.first_value_reference);
    return vr == 0 ? -1 : -2;
}

/* The outputs now, or zeros before initialization (then only which index is which is asked). */
static ControlOutput outputs_now(const Instance *c) {
    ControlOutput none = {0.0, 0.0, 0};
    return c->data.initialized ? model_outputs(&c->model, c->data.stored, c->data.time) : none;
}

int instance_get_reals(Instance *c, const char *function, const char *type, const unsigned vr[], size_t n, double values[]) {
    size_t i;
    ControlOutput out;
    if (n && (!vr || !values)) {
        instance_log(c, STATUS_ERROR, "%s: NULL argument", function);
        return STATUS_ERROR;
    }
    out = outputs_now(c);
    for (i = 0; i < n; i++) {
        long index = table_index(c, vr[i]);
        if (index == -1) values[i] = c->data.time;
        else if (index >= 0 && index < NUMBER_OF_STORED) values[i] = c->data.stored[index];
        else if (index < 0 || !model_real_output(&out, (int)index, &values[i])) {
            instance_log(c, STATUS_ERROR, "%s: no %s variable with value reference %u", function, type, vr[i]);
            return STATUS_ERROR;
        } else if (!c->data.initialized) {
            instance_log(c, STATUS_ERROR, "%s: output %u before the end of initialization", function, vr[i]);
            return STATUS_ERROR;
        }
    }
    return STATUS_OK;
}

int instance_get_integers(Instance *c, const char *function, const char *type, const unsigned vr[], size_t n, int values[]) {
    size_t i;
    ControlOutput out;
    if (n && (!vr || !values)) {
        instance_log(c, STATUS_ERROR, "%s: NULL argument", function);
        return STATUS_ERROR;
    }
    out = outputs_now(c);
    for (i = 0; i < n; i++) {
        long index = table_index(c, vr[i]);
        if (index < NUMBER_OF_STORED || !model_integer_output(&out, (int)index, &values[i])) {
            instance_log(c, STATUS_ERROR, "%s: no %s variable with value reference %u", function, type, vr[i]);
            return STATUS_ERROR;
        }
        if (!c->data.initialized) {
            instance_log(c, STATUS_ERROR, "%s: output %u before the end of initialization", function, vr[i]);
            return STATUS_ERROR;
        }
    }
    return STATUS_OK;
}

int instance_set_reals(Instance *c, const char *function, const unsigned vr[], size_t n, const double values[]) {
    size_t i;
    if (n && (!vr || !values)) {
        instance_log(c, STATUS_ERROR, "%s: NULL argument", function);
        return STATUS_ERROR;
    }
    /* All checked before any is written: a refused call changes nothing. */
    for (i = 0; i < n; i++) {
        long index = table_index(c, vr[i]);
        if (index < 0 || index >= NUMBER_OF_STORED) {
            instance_log(c, STATUS_ERROR, "%s: value reference %u is not a parameter or an input", function, vr[i]);
            return STATUS_ERROR;
        }
        if (index < FIRST_INPUT && c->data.state == IN_STEPPING) {
            instance_log(c, STATUS_ERROR, "%s: parameter %u is fixed after initialization", function, vr[i]);
            return STATUS_ERROR;
        }
    }
    for (i = 0; i < n; i++) c->data.stored[table_index(c, vr[i])] = values[i];
    return STATUS_OK;
}

int instance_set_none(Instance *c, const char *function, const char *type, const unsigned vr[], size_t n) {
    if (n == 0) return STATUS_OK;
    instance_log(c, STATUS_ERROR, "%s: value reference %u is not a %s parameter or input (the FMU has none)", function,
                 vr ? vr[0] : 0u, type);
    return STATUS_ERROR;
}

/* ---- stepping ------------------------------------------------------------------------------- */
int instance_do_step(Instance *c, const char *function, double t, double h) {
    static const char *input_names[NUMBER_OF_INPUTS] = INPUT_NAMES;
    char names[512] = "";
    int i;
    if (!isfinite(t) || !isfinite(h) || !(h > 0.0)) {
        instance_log(c, STATUS_ERROR, "%s: invalid step from t = %.17g with h = %.17g", function, t, h);
        return STATUS_ERROR;
    }
    for (i = 0; i < NUMBER_OF_INPUTS; i++) {
        double v = c->data.stored[FIRST_INPUT + i];
        if (!isfinite(v)) {
            char part[128];
            snprintf(part, sizeof part, "%s%s = %s", names[0] ? ", " : "", input_names[i], isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf"));
            strncat(names, part, sizeof names - strlen(names) - 1);
        }
    }
    if (names[0]) {
        instance_log(c, STATUS_ERROR, "%s at t = %.17g s: invalid input, step refused: %s", c->name, t, names);
        return STATUS_DISCARD;
    }
    c->data.time = t + h;
    return STATUS_OK;
}

/* ---- saved states --------------------------------------------------------------------------- */
int instance_get_state(Instance *c, const char *function, void **state) {
    SavedState *saved;
    if (!state) {
        instance_log(c, STATUS_ERROR, "%s: NULL argument", function);
        return STATUS_ERROR;
    }
    if (*state && ((SavedState *)*state)->magic != STATE_MAGIC) {
        instance_log(c, STATUS_ERROR, "%s: the state to overwrite is not one of this FMU's", function);
        return STATUS_ERROR;
    }
    saved = (SavedState *)(*state ? *state : c->host.allocate(1, sizeof(SavedState)));
    if (!saved) {
        instance_log(c, STATUS_ERROR, "%s: out of memory", function);
        return STATUS_ERROR;
    }
    saved->magic = STATE_MAGIC;
    saved->data = c->data;
    *state = saved;
    return STATUS_OK;
}

int instance_set_state(Instance *c, const char *function, const void *state) {
    char message[512];
    const SavedState *saved = (const SavedState *)state;
    if (!saved || saved->magic != STATE_MAGIC) {
        instance_log(c, STATUS_ERROR, "%s: not a state of this FMU", function);
        return STATUS_ERROR;
    }
    c->data = saved->data;
    /* The saved parameters were valid when they were initialized; this only recomputes. */
    if (c->data.initialized) model_initialize(&c->model, c->data.stored, message, sizeof message);
    return STATUS_OK;
}

int instance_free_state(Instance *c, const char *function, void **state) {
    if (!state || !*state) return STATUS_OK;
    if (((SavedState *)*state)->magic != STATE_MAGIC) {
        instance_log(c, STATUS_ERROR, "%s: not a state of this FMU", function);
        return STATUS_ERROR;
    }
    ((SavedState *)*state)->magic = 0;
    c->host.release(*state);
    *state = NULL;
    return STATUS_OK;
}

size_t instance_serialized_size(void) { return sizeof(unsigned) + sizeof(InstanceData); }

int instance_serialize(Instance *c, const char *function, const void *state, unsigned char bytes[], size_t size) {
    const SavedState *saved = (const SavedState *)state;
    unsigned magic = STATE_MAGIC;
    if (!saved || saved->magic != STATE_MAGIC || !bytes || size < instance_serialized_size()) {
        instance_log(c, STATUS_ERROR, "%s: invalid state or buffer of %u bytes", function, (unsigned)size);
        return STATUS_ERROR;
    }
    memcpy(bytes, &magic, sizeof magic);
    memcpy(bytes + sizeof magic, &saved->data, sizeof(InstanceData));
    return STATUS_OK;
}

int instance_deserialize(Instance *c, const char *function, const unsigned char bytes[], size_t size, void **state) {
    SavedState *saved;
    unsigned magic;
    if (!bytes || !state || size != instance_serialized_size()) {
        instance_log(c, STATUS_ERROR, "%s: %u bytes are not a serialized state of this FMU", function, (unsigned)size);
        return STATUS_ERROR;
    }
    memcpy(&magic, bytes, sizeof magic);
    if (magic != STATE_MAGIC) {
        instance_log(c, STATUS_ERROR, "%s: not a serialized state of this FMU", function);
        return STATUS_ERROR;
    }
    saved = (SavedState *)c->host.allocate(1, sizeof(SavedState));
    if (!saved) {
        instance_log(c, STATUS_ERROR, "%s: out of memory", function);
        return STATUS_ERROR;
    }
    saved->magic = STATE_MAGIC;
    memcpy(&saved->data, bytes + sizeof magic, sizeof(InstanceData));
    *state = saved;
    return STATUS_OK;
}
