/* One FMU instance, whatever the FMI version: the call-sequence state machine, the variable
 * table, logging, stepping and saved states. The fmi2 and fmi3 glue files translate their API
 * to these calls; neither they nor this file know any variable of the model by name.
 *
 * Every function checks its instance and its arguments; a wrong call is logged and returns
 * STATUS_ERROR, never crashes. Status codes have FMI's numbers (OK 0, Warning 1, Discard 2,
 * Error 3), the same in FMI 2 and FMI 3, so the glue casts them.
 */
#ifndef HOPPER_INSTANCE_H
#define HOPPER_INSTANCE_H

#include <stddef.h>

#include "model.h"

enum { STATUS_OK = 0, STATUS_WARNING = 1, STATUS_DISCARD = 2, STATUS_ERROR = 3 };

/* States as bit flags, so a function names the states it is allowed in with one mask. */
enum { IN_INSTANTIATED = 1, IN_INITIALIZATION = 2, IN_STEPPING = 4, IN_TERMINATED = 8, IN_ERROR = 16 };
#define ANY_STATE (~0)
#define READABLE_STATES (IN_INITIALIZATION | IN_STEPPING | IN_TERMINATED | IN_ERROR)

/* What a saved state holds: everything that changes after instantiation. */
typedef struct {
    double stored[NUMBER_OF_STORED]; /* parameters then inputs, by table index */
    double time;
    int state;
    int initialized;
} InstanceData;

typedef struct Instance Instance;

/* Hands a formatted message to the host's logger (the glue knows the logger's signature). */
typedef void (*Emit)(const Instance *instance, int status, const char *category, const char *message);

typedef struct {
    int first_value_reference;    /* value reference of table index 0; 1 when 0 is the time */
    const char *stepping_state;   /* what the standard calls the stepping state */
    void *(*allocate)(size_t count, size_t size); /* zeroed, as calloc */
    void (*release)(void *memory);
    Emit emit;
} Host;

struct Instance {
    unsigned magic;
    char *name;
    int logging_on;
    Host host;
    void *environment;          /* the host's, passed back to its logger */
    void (*logger)(void);       /* the host's logger, cast back by `emit` */
    InstanceData data;
    Model model;
};

/* A new instance with the start values, or NULL when out of memory. */
Instance *instance_new(const char *name, int logging_on, const Host *host, void *environment, void (*logger)(void));
void instance_free(void *instance);

/* The instance behind `pointer` when it is one of ours and in one of the `allowed` states;
 * otherwise logs (when it can) and returns NULL. */
Instance *instance_checked(void *pointer, const char *function, int allowed);

void instance_log(const Instance *c, int status, const char *format, ...);

/* ---- life cycle (each logs under `function`) ---------------------------------------------- */
int instance_set_time_range(Instance *c, const char *function, double start, int stop_defined, double stop);
int instance_enter_initialization(Instance *c);
int instance_exit_initialization(Instance *c);
int instance_terminate(Instance *c);
int instance_reset(Instance *c);

/* ---- values by value reference ------------------------------------------------------------ */
int instance_get_reals(Instance *c, const char *function, const char *type, const unsigned vr[], size_t n, double values[]);
int instance_get_integers(Instance *c, const char *function, const char *type, const unsigned vr[], size_t n, int values[]);
int instance_set_reals(Instance *c, const char *function, const unsigned vr[], size_t n, const double values[]);
int instance_set_none(Instance *c, const char *function, const char *type, const unsigned vr[], size_t n);

/* ---- stepping ----------------------------------------------------------------------------- */
/* STATUS_OK, or STATUS_DISCARD (inputs not finite, named in the log) or STATUS_ERROR. */
int instance_do_step(Instance *c, const char *function, double t, double h);

/* ---- saved states ------------------------------------------------------------------------- */
int instance_get_state(Instance *c, const char *function, void **state);
int instance_set_state(Instance *c, const char *function, const void *state);
int instance_free_state(Instance *c, const char *function, void **state);
size_t instance_serialized_size(void);
int instance_serialize(Instance *c, const char *function, const void *state, unsigned char bytes[], size_t size);
int instance_deserialize(Instance *c, const char *function, const unsigned char bytes[], size_t size, void **state);

#endif
