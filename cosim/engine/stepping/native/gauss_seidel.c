/* The master's passes in C, Gauss-Seidel and Jacobi, single- and multi-rate, for FMI 2.0 and
 * FMI 3.0 co-simulation FMUs.
 *
 * It does what the general Python pass (cosim/engine/stepping/general.py) does per base step,
 * in the same order and with the same arithmetic: for each component in order (Gauss-Seidel's,
 * or the declaration order for Jacobi) that is due to step, set the inputs from the values
 * published so far (Jacobi: published at the start of the step), times factor plus offset
 * where a connection scales, doStep, get the outputs, check that the Real outputs are finite;
 * then record a row (time, then every component's published outputs in declaration order).
 *
 * Multi-rate: a component with multiple m steps every m base steps. Without direct
 * feedthrough it steps at the start of its step (from base step n to n + m) and its outputs
 * are published at the end of base step n + m - 1; with direct feedthrough (Gauss-Seidel
 * only) it steps when its step ends, from its last end to n + 1, and publishes at once. Doing this in C removes the Python glue and the
 * ctypes conversion around each of the FMI calls, which is most of the master's cost per step.
 *
 * The FMU functions are called through the pointers the FMU's own library exports, with the
 * instance it returned; nothing here knows about Python. A call returning Discard or worse, a
 * warning, an FMI 3 request to terminate, or a non-finite output ends hc_run early with a
 * report; the caller (the Python master) turns it into the same error or warning as its
 * Python pass.
 *
 * Compiled at first use by cosim/engine/stepping/native/__init__.py; links libc and libm only.
 */

#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

typedef unsigned int hc_vr;
/* fmi2Get/Set*: (instance, vrs, nvr, values); fmi3Get/Set*: the same and nValues. */
typedef int (*hc_access2)(void *, const hc_vr *, size_t, void *);
typedef int (*hc_access3)(void *, const hc_vr *, size_t, void *, size_t);
typedef int (*hc_do_step2)(void *, double, double, int);
typedef int (*hc_do_step3)(void *, double, double, bool, bool *, bool *, bool *, double *);

/* Element types of the FMU-side buffers. */
enum { HC_F64 = 0, HC_F32, HC_I8, HC_I16, HC_I32, HC_U8, HC_U16, HC_U32, HC_BOOL_INT, HC_BOOL_C };
enum { HC_DONE = 0, HC_FAILED = 1, HC_WARNING = 2, HC_NON_FINITE = 3, HC_TERMINATE = 4 };
enum { HC_CALL_SET = 0, HC_CALL_DO_STEP = 1, HC_CALL_GET = 2 };

/* One get or set call: values of one element type, scattered to or gathered from positions
 * of the component's output (get) or input (set) vector. */
typedef struct {
    int type; /* HC_F64 ... HC_BOOL_C */
    void *function;
    const hc_vr *vrs;
    size_t count;
    const int *positions;
    void *buffer; /* count elements of the type */
    void *last;   /* set: the values of the last call that went through */
    int held;     /* set: whether the FMU holds exactly those (cleared by the caller on a Master.set) */
} hc_group;

typedef struct {
    int version; /* 2 or 3: the FMI calling convention */
    void *instance;
    void *do_step;
    int n_outputs;
    double *outputs; /* published outputs; integers and Booleans as exact doubles */
    int n_inputs;
    double *inputs;  /* this step's input values */
    const int *source_component;
    const int *source_output;
    const double *factor;
    const double *offset;
    const int *scaled;
    int n_get;
    const hc_group *get;
    int n_set;
    hc_group *set; /* writable: each set group remembers what the FMU holds */
    int n_reals;
    const int *reals; /* positions of the Real outputs, for the finite check */
    int multiple;      /* steps every multiple base steps */
    int steps_at_end;  /* direct feedthrough: (Gauss-Seidel) stepped when its step ends */
    long last_end;     /* base step its last completed step ended at */
    long pending_end;  /* base step at whose end pending is published; -1 when none waits */
    double *pending;   /* outputs of a step that ends after the current base step */
} hc_component;

typedef struct {
    int code;      /* HC_DONE, HC_FAILED, HC_WARNING, HC_NON_FINITE, HC_TERMINATE */
    int component; /* index in the components array */
    int call;      /* HC_CALL_* */
    int status;    /* the FMI status returned */
    long steps;    /* base steps completed and recorded */
    long begin;    /* the failing (or warning) component's step: from base step begin ... */
    long end;      /* ... to end */
    double last;   /* HC_TERMINATE: the FMU's last successful time [s] */
} hc_report;

static size_t element_size(int type)
{
    switch (type) {
    case HC_F64: return sizeof(double);
    case HC_F32: return sizeof(float);
    case HC_I8: case HC_U8: return 1;
    case HC_I16: case HC_U16: return 2;
    case HC_I32: case HC_U32: return 4;
    case HC_BOOL_INT: return sizeof(int);
    case HC_BOOL_C: return sizeof(bool);
    }
    return 0;
}

static int exchange(const hc_component *c, const hc_group *group)
{
    if (c->version == 3)
        return ((hc_access3)group->function)(c->instance, group->vrs, group->count, group->buffer, group->count);
    return ((hc_access2)group->function)(c->instance, group->vrs, group->count, group->buffer);
}

/* Integers go through long long first: out of range they wrap, as ctypes does. */
static void store(const hc_group *group, size_t j, double value)
{
    void *b = group->buffer;
    switch (group->type) {
    case HC_F64: ((double *)b)[j] = value; break;
    case HC_F32: ((float *)b)[j] = (float)value; break;
    case HC_I8: ((int8_t *)b)[j] = (int8_t)(long long)value; break;
    case HC_I16: ((int16_t *)b)[j] = (int16_t)(long long)value; break;
    case HC_I32: ((int32_t *)b)[j] = (int32_t)(long long)value; break;
    case HC_U8: ((uint8_t *)b)[j] = (uint8_t)(long long)value; break;
    case HC_U16: ((uint16_t *)b)[j] = (uint16_t)(long long)value; break;
    case HC_U32: ((uint32_t *)b)[j] = (uint32_t)(long long)value; break;
    case HC_BOOL_INT: ((int *)b)[j] = value != 0.0; break;
    case HC_BOOL_C: ((bool *)b)[j] = value != 0.0; break;
    }
}

static double load(const hc_group *group, size_t j)
{
    const void *b = group->buffer;
    switch (group->type) {
    case HC_F64: return ((const double *)b)[j];
    case HC_F32: return ((const float *)b)[j];
    case HC_I8: return ((const int8_t *)b)[j];
    case HC_I16: return ((const int16_t *)b)[j];
    case HC_I32: return ((const int32_t *)b)[j];
    case HC_U8: return ((const uint8_t *)b)[j];
    case HC_U16: return ((const uint16_t *)b)[j];
    case HC_U32: return ((const uint32_t *)b)[j];
    case HC_BOOL_INT: return ((const int *)b)[j] != 0;
    case HC_BOOL_C: return ((const bool *)b)[j] != 0;
    }
    return NAN;
}

/* snapshot: NULL (Gauss-Seidel: the values published so far) or, for Jacobi, every
 * component's outputs at the start of the step, component i's from offsets[i] on. */
static int set_inputs(const hc_component *c, const hc_component *all, const double *snapshot, const int *offsets)
{
    for (int i = 0; i < c->n_inputs; i++) {
        int source = c->source_component[i];
        double value = snapshot ? snapshot[offsets[source] + c->source_output[i]] : all[source].outputs[c->source_output[i]];
        c->inputs[i] = c->scaled[i] ? value * c->factor[i] + c->offset[i] : value;
    }
    for (int g = 0; g < c->n_set; g++) {
        hc_group *group = &c->set[g];
        for (size_t j = 0; j < group->count; j++)
            store(group, j, c->inputs[group->positions[j]]);
        /* An FMU holds its inputs between calls: a set of the very bits it holds is skipped
         * (in the hopper the ground's contact flag, unchanged at 99 % of the steps). */
        size_t bytes = group->count * element_size(group->type);
        if (group->held && memcmp(group->buffer, group->last, bytes) == 0)
            continue;
        group->held = 0;
        int status = exchange(c, group);
        if (status > 1)
            return status;
        memcpy(group->last, group->buffer, bytes);
        group->held = 1;
    }
    return 0;
}

/* The FMU holds these input values (set by the master before the pass took over): a first
 * set of the same bits is skipped. */
void hc_hold(hc_component *c, const double *values)
{
    for (int g = 0; g < c->n_set; g++) {
        hc_group *group = &c->set[g];
        for (size_t j = 0; j < group->count; j++)
            store(group, j, values[group->positions[j]]);
        memcpy(group->last, group->buffer, group->count * element_size(group->type));
        group->held = 1;
    }
}

static int get_outputs(const hc_component *c, double *into)
{
    for (int g = 0; g < c->n_get; g++) {
        const hc_group *group = &c->get[g];
        int status = exchange(c, group);
        if (status > 1)
            return status;
        for (size_t j = 0; j < group->count; j++)
            into[group->positions[j]] = load(group, j);
    }
    return 0;
}

/* doStep; *terminate is set when an FMI 3 FMU asks to end the simulation, *last to the time it
 * got to (the step's start unless the FMU says otherwise). */
static int do_step(const hc_component *c, double time, double length, bool *terminate, double *last)
{
    *terminate = false;
    *last = time;
    if (c->version == 3) {
        bool event = false, early = false;
        return ((hc_do_step3)c->do_step)(c->instance, time, length, true, &event, terminate, &early, last);
    }
    return ((hc_do_step2)c->do_step)(c->instance, time, length, 1);
}

static int all_finite(const hc_component *c, const double *values)
{
    for (int i = 0; i < c->n_reals; i++)
        if (!isfinite(values[c->reals[i]]))
            return 0;
    return 1;
}

/* Time of sample k: start + k * step, the stop time at the end (Master.time_at). */
static double time_at(long k, double start, double step, double stop, long total)
{
    return k >= total ? stop : start + (double)k * step;
}

/* Whether component c steps in base step n (from sample n to n + 1), and if so over which
 * samples, *begin to *end. */
static int due(const hc_component *c, long n, long total, int jacobi, long *begin, long *end)
{
    long m = c->multiple;
    if (c->steps_at_end && !jacobi) {
        if ((n + 1) % m != 0 && n + 1 != total)
            return 0;
        *begin = c->last_end, *end = n + 1;
        return 1;
    }
    if (n % m != 0)
        return 0;
    *begin = n, *end = n + m < total ? n + m : total;
    return 1;
}

static int failed(hc_report *report, int code, int component, int call, int status, long begin, long end)
{
    report->code = code, report->component = component, report->call = call, report->status = status;
    report->begin = begin, report->end = end;
    return code;
}

/* Step base steps first .. first + count - 1 of a grid of total steps (sample n at
 * start + n * step, the last at stop), recording one row per step into rows (width doubles
 * each: time, then the published outputs of components 0 .. n_components - 1).
 *
 * order: the Gauss-Seidel order, as indices into components.
 * stop_on_warning: end at a doStep returning fmi2Warning (before its outputs are read).
 *   Otherwise the step is completed and recorded, warned[i] is set to 1 + the first sample of
 *   the step in which component i warned, and hc_run returns HC_WARNING so the caller can
 *   record the warnings.
 * snapshot: NULL for Gauss-Seidel; for Jacobi, room for every output.
 * Returns report->code; report->steps is the number of steps completed and recorded.
 */
int hc_run(hc_component *components, int n_components, const int *order, double start, double step,
           double stop, long total, long first, long count, int stop_on_warning, double *rows, int width,
           int *warned, double *snapshot, hc_report *report)
{
    int offsets[n_components > 0 ? n_components : 1];
    for (int i = 0, offset = 0; i < n_components; i++) {
        offsets[i] = offset;
        offset += components[i].n_outputs;
    }
    memset(report, 0, sizeof *report);
    memset(warned, 0, sizeof(int) * (size_t)n_components);
    for (long k = 0; k < count; k++) {
        long n = first + k;
        if (snapshot) /* Jacobi: every input from the values at the start of the step */
            for (int i = 0; i < n_components; i++)
                memcpy(snapshot + offsets[i], components[i].outputs, sizeof(double) * (size_t)components[i].n_outputs);
        for (int o = 0; o < n_components; o++) {
            int index = order[o];
            hc_component *c = &components[index];
            long begin, end;
            if (!due(c, n, total, snapshot != NULL, &begin, &end))
                continue;
            double time = time_at(begin, start, step, stop, total);
            double length = time_at(end, start, step, stop, total) - time;
            int status = set_inputs(c, components, snapshot, offsets);
            if (status > 1)
                return failed(report, HC_FAILED, index, HC_CALL_SET, status, begin, end);
            bool terminate;
            double last;
            status = do_step(c, time, length, &terminate, &last);
            if (status > 1)
                return failed(report, HC_FAILED, index, HC_CALL_DO_STEP, status, begin, end);
            if (terminate) {
                report->last = last;
                return failed(report, HC_TERMINATE, index, HC_CALL_DO_STEP, status, begin, end);
            }
            if (status == 1) {
                failed(report, HC_WARNING, index, HC_CALL_DO_STEP, 1, begin, end);
                if (stop_on_warning)
                    return report->code;
                warned[index] = (int)begin + 1;
            }
            /* Published now if the step ends with this base step, else when it ends. */
            double *into = end == n + 1 ? c->outputs : c->pending;
            status = get_outputs(c, into);
            if (status > 1)
                return failed(report, HC_FAILED, index, HC_CALL_GET, status, begin, end);
            if (!all_finite(c, into))
                return failed(report, HC_NON_FINITE, index, HC_CALL_GET, 0, begin, end);
            c->last_end = end;
            if (into == c->pending)
                c->pending_end = end;
        }
        for (int i = 0; i < n_components; i++) {
            hc_component *c = &components[i];
            if (c->pending_end == n + 1) {
                memcpy(c->outputs, c->pending, sizeof(double) * (size_t)c->n_outputs);
                c->pending_end = -1;
            }
        }
        double *row = rows + k * (long)width;
        row[0] = time_at(n + 1, start, step, stop, total);
        int column = 1;
        for (int i = 0; i < n_components; i++) {
            memcpy(row + column, components[i].outputs, sizeof(double) * (size_t)components[i].n_outputs);
            column += components[i].n_outputs;
        }
        report->steps = k + 1;
        if (report->code == HC_WARNING)
            return report->code; /* the caller records the warnings, then carries on */
    }
    return report->code;
}
