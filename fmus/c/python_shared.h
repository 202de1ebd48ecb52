/*
 * The values our loader serves without entering Python (python_shared.c): the inputs and the
 * outputs of a Python FMU instance, kept in memory its adapter shares with the loader, so that
 * a get or a set of them is a copy in C and only doStep (and the calls that must) runs Python.
 *
 * The adapter (fmus/adapters/hopper_fmu_support.py, SharedValues) lays the table out and says
 * which value references it holds; the loader checks the layout once and then serves:
 *   - a set of inputs only (all of one type): copied in, marked for the adapter to read at its
 *     next call; an FMU with direct feedthrough then no longer knows its outputs;
 *   - a get of inputs, and of outputs while the adapter has published them for the present
 *     time and inputs (after each of its calls if it has no direct feedthrough, after a get
 *     that computed them if it has);
 * and forwards everything else to pythonfmu, as before. doStep, and the computing of outputs a
 * get needs, call the adapter's own entries directly (shared_step, shared_get).
 */
#ifndef HOPPER_PYTHON_SHARED_H
#define HOPPER_PYTHON_SHARED_H

#include <stddef.h>

typedef struct Shared Shared;

/* What a host's array holds: FMI 2 and FMI 3 agree but for the width of a Boolean. */
typedef enum { VALUES_FLOAT64, VALUES_INT32, VALUES_BOOLEAN_INT, VALUES_BOOLEAN_BYTE } ValueArray;

/* Just before pythonfmu's instantiation (or reset) makes the adapter: the interpreter lock is
 * taken and held until shared_take, and the adapter is offered a place to leave its table.
 * Returns the lock's state for shared_take, or -1 when the process's Python cannot be reached
 * (then nothing is shared). */
__attribute__((visibility("hidden"))) int shared_offer(void);

/* Just after: the table the adapter left, checked (NULL when it left none or one that does not
 * hold up: then every call is forwarded); the offer withdrawn and the lock released. */
__attribute__((visibility("hidden"))) Shared *shared_take(int offered);

/* Lets the adapter's table go (NULL is fine). */
__attribute__((visibility("hidden"))) void shared_free(Shared *shared);

/* Serves a get (1), or 0: forward it. 'count' values of the array type 'type'. Outputs not
 * known are computed first by the adapter's refresh, called directly; '*messages' then says
 * whether the adapter logged, for the caller to pass on (shared_step). */
__attribute__((visibility("hidden"))) int shared_get(Shared *shared, ValueArray type, const unsigned int vr[], size_t count,
                                                     void *values, int *messages);

/* Serves a set (1), or 0: forward it. */
__attribute__((visibility("hidden"))) int shared_set(Shared *shared, ValueArray type, const unsigned int vr[], size_t count,
                                                     const void *values);

/* A doStep made by calling the adapter's step directly, past pythonfmu's C++ (the lock, a method
 * looked up by name, its log queue read at every call). 1 when made: '*stepped' is 1 (the
 * adapter stepped), 0 (it refused: a discard) or -1 (the call itself failed: an error), and
 * '*messages' says whether the adapter logged: the caller then has pythonfmu pass the messages
 * on to the host (a get of no strings does, as pythonfmu does after every call). 0 when the step
 * must go to pythonfmu: the adapter has none, or it raised or returned something else than True
 * or False, which pythonfmu's doStep then replays and reports as it always did. */
__attribute__((visibility("hidden"))) int shared_step(Shared *shared, double time, double step, int *stepped, int *messages);

/* A call other than a get is about to enter Python: the outputs may change. */
__attribute__((visibility("hidden"))) void shared_forwarding(Shared *shared);

#endif
