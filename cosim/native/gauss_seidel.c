/* The master's single-rate Gauss-Seidel pass in C, for FMI 2.0 co-simulation FMUs.
 *
 * It does what cosim/master.py does per base step, in the same order and with the same
 * arithmetic: for each component in Gauss-Seidel order, set the inputs from the values
 * published so far (times factor plus offset where a connection scales), doStep, get the
 * outputs, check that the Real outputs are finite; then record a row (time, then every
 * component's outputs in declaration order). Doing this in C removes the Python glue and the
 * ctypes conversion around each of the FMI calls, which is most of the master's cost per step.
 *
 * The FMU functions are called through the pointers the FMU's own library exports, with the
 * fmi2Component it returned; nothing here knows about Python. A call returning fmi2Discard or
 * worse, a warning, or a non-finite output ends hc_run early with a report; the caller (the
 * Python master) turns it into the same error or warning as its Python pass.
 *
 * Compiled at first use by cosim/native/__init__.py; links libc and libm only.
 */

#include <math.h>
#include <stddef.h>
#include <string.h>

typedef unsigned int hc_vr;
typedef int (*hc_get_real)(void *, const hc_vr *, size_t, double *);
typedef int (*hc_get_int)(void *, const hc_vr *, size_t, int *);
typedef int (*hc_set_real)(void *, const hc_vr *, size_t, const double *);
typedef int (*hc_set_int)(void *, const hc_vr *, size_t, const int *);
typedef int (*hc_do_step)(void *, double, double, int);

enum { HC_REAL = 0, HC_INTEGER = 1, HC_BOOLEAN = 2 };
enum { HC_DONE = 0, HC_FAILED = 1, HC_WARNING = 2, HC_NON_FINITE = 3 };
enum { HC_CALL_SET = 0, HC_CALL_DO_STEP = 1, HC_CALL_GET = 2 };

/* One fmi2Get or fmi2Set call: values of one type, scattered to or gathered from positions
 * of the component's output (get) or input (set) vector. */
typedef struct {
    int kind;
    void *function;
    const hc_vr *vrs;
    size_t count;
    const int *positions;
    void *buffer; /* count doubles (Real) or ints (Integer, Boolean) */
} hc_group;

typedef struct {
    void *instance;
    void *do_step;
    int n_outputs;
    double *outputs; /* published outputs; Integer and Boolean as exact doubles */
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
    const hc_group *set;
    int n_reals;
    const int *reals; /* positions of the Real outputs, for the finite check */
} hc_component;

typedef struct {
    int code;      /* HC_DONE, HC_FAILED, HC_WARNING, HC_NON_FINITE */
    int component; /* index in the components array */
    int call;      /* HC_CALL_* */
    int status;    /* the FMI status returned */
    long steps;    /* base steps completed and recorded */
} hc_report;

static int set_inputs(const hc_component *c, const hc_component *all)
{
    for (int i = 0; i < c->n_inputs; i++) {
        double value = all[c->source_component[i]].outputs[c->source_output[i]];
        c->inputs[i] = c->scaled[i] ? value * c->factor[i] + c->offset[i] : value;
    }
    for (int g = 0; g < c->n_set; g++) {
        const hc_group *group = &c->set[g];
        int status;
        if (group->kind == HC_REAL) {
            double *buffer = group->buffer;
            for (size_t j = 0; j < group->count; j++)
                buffer[j] = c->inputs[group->positions[j]];
            status = ((hc_set_real)group->function)(c->instance, group->vrs, group->count, buffer);
        } else {
            int *buffer = group->buffer;
            for (size_t j = 0; j < group->count; j++) {
                double value = c->inputs[group->positions[j]];
                buffer[j] = group->kind == HC_BOOLEAN ? value != 0.0 : (int)value;
            }
            status = ((hc_set_int)group->function)(c->instance, group->vrs, group->count, buffer);
        }
        if (status > 1)
            return status;
    }
    return 0;
}

static int get_outputs(const hc_component *c)
{
    for (int g = 0; g < c->n_get; g++) {
        const hc_group *group = &c->get[g];
        int status;
        if (group->kind == HC_REAL) {
            double *buffer = group->buffer;
            status = ((hc_get_real)group->function)(c->instance, group->vrs, group->count, buffer);
            if (status > 1)
                return status;
            for (size_t j = 0; j < group->count; j++)
                c->outputs[group->positions[j]] = buffer[j];
        } else {
            int *buffer = group->buffer;
            status = ((hc_get_int)group->function)(c->instance, group->vrs, group->count, buffer);
            if (status > 1)
                return status;
            for (size_t j = 0; j < group->count; j++)
                c->outputs[group->positions[j]] = group->kind == HC_BOOLEAN ? (buffer[j] != 0) : (double)buffer[j];
        }
    }
    return 0;
}

static int all_finite(const hc_component *c)
{
    for (int i = 0; i < c->n_reals; i++)
        if (!isfinite(c->outputs[c->reals[i]]))
            return 0;
    return 1;
}

/* Step base steps first .. first + count - 1 of a grid of total steps (sample n at
 * start + n * step, the last at stop), recording one row per step into rows (width doubles
 * each: time, then the outputs of components 0 .. n_components - 1).
 *
 * order: the Gauss-Seidel order, as indices into components.
 * stop_on_warning: end at a doStep returning fmi2Warning (before its outputs are read).
 *   Otherwise the step is completed and recorded, warned[i] is set for each component i that
 *   warned in it, and hc_run returns HC_WARNING so the caller can record the warnings.
 * Returns report->code; report->steps is the number of steps completed and recorded.
 */
int hc_run(hc_component *components, int n_components, const int *order, double start, double step,
           double stop, long total, long first, long count, int stop_on_warning, double *rows, int width,
           int *warned, hc_report *report)
{
    memset(report, 0, sizeof *report);
    memset(warned, 0, sizeof(int) * (size_t)n_components);
    for (long k = 0; k < count; k++) {
        long n = first + k;
        double time = start + (double)n * step;
        double end = n + 1 >= total ? stop : start + (double)(n + 1) * step;
        double length = end - time;
        for (int o = 0; o < n_components; o++) {
            int index = order[o];
            hc_component *c = &components[index];
            int status = set_inputs(c, components);
            if (status > 1) {
                report->code = HC_FAILED, report->component = index, report->call = HC_CALL_SET, report->status = status;
                return report->code;
            }
            status = ((hc_do_step)c->do_step)(c->instance, time, length, 1);
            if (status > 1) {
                report->code = HC_FAILED, report->component = index, report->call = HC_CALL_DO_STEP, report->status = status;
                return report->code;
            }
            if (status == 1) {
                report->code = HC_WARNING, report->component = index, report->call = HC_CALL_DO_STEP, report->status = 1;
                if (stop_on_warning)
                    return report->code;
                warned[index] = 1;
            }
            status = get_outputs(c);
            if (status > 1) {
                report->code = HC_FAILED, report->component = index, report->call = HC_CALL_GET, report->status = status;
                return report->code;
            }
            if (!all_finite(c)) {
                report->code = HC_NON_FINITE, report->component = index, report->call = HC_CALL_GET, report->status = 0;
                return report->code;
            }
        }
        double *row = rows + k * (long)width;
        row[0] = end;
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
