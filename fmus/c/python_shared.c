/*
 * The values our loader serves without entering Python (see python_shared.h).
 *
 * The table is a bytearray the adapter makes and leaves, during pythonfmu's instantiation, in
 * a list the loader put just before in the dict sys.hopper_cosim_shared_values, under the key
 * of its thread (threading.get_ident()), so that an instantiation in another thread finds its
 * own. Its layout, in the byte
 * order of the machine (both sides are one process), written by the adapter's SharedValues:
 *
 *   0  uint32 magic "HCSV"      12 uint32 where the kinds are     20 uint8 inputs changed (C sets)
 *   4  uint32 layout version    16 uint32 where the slots are     21 uint8 outputs known  (both)
 *   8  uint32 capacity: value references 0 .. capacity-1 are described   22 uint8 direct feedthrough
 *   kinds[capacity]  uint8: 0 not served, 1 Real, 2 Integer, 3 Boolean; + 0x10 an output
 *   slots[capacity]  uint32: where the value is: a float64, an int32, a byte 0 or 1
 *
 * The loader copies the kinds and slots once, after checking that every value lies inside the
 * bytes, and holds a memoryview of the bytearray for the instance's life: Python then cannot
 * resize it, so its address stays valid, and it outlives the instance's Python object if need
 * be. After the table the adapter leaves its step and refresh entries (bound methods), which the
 * loader calls directly for doStep and for outputs a get needs computed. CPython is reached
 * through dlsym (this library links no libpython; see python_loader.c).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "python_shared.h"

#define OFFER_NAME "hopper_cosim_shared_values"
#define MAGIC 0x56534348u /* "HCSV" read as a little-endian uint32 */
#define LAYOUT 1u
#define HEADER 32u
#define DIRTY 20
#define VALID 21
#define FEEDTHROUGH 22
#define OUTPUT 0x10
#define MOST_REFERENCES 65536u

enum { REAL = 1, INTEGER = 2, BOOLEAN = 3 };

struct Shared {
    void *owner;          /* a memoryview of the adapter's bytearray */
    void *step;           /* the adapter's _loader_step and _loader_refresh (NULL: none) */
    void *refresh;
    unsigned char *bytes; /* the bytearray's bytes */
    uint32_t capacity;
    unsigned char *kinds; /* checked copies of the adapter's table */
    uint32_t *slots;
    int feedthrough;
};

/* ---- CPython, found in the process ---------------------------------------------------------- */
static struct {
    int (*IsInitialized)(void);
    int (*GILStateEnsure)(void);
    void (*GILStateRelease)(int);
    int (*SysSetObject)(const char *, void *);
    void *(*SysGetObject)(const char *);
    void *(*ListNew)(long);
    long (*ListSize)(void *);
    void *(*ListGetItem)(void *, long);
    int (*IsInstance)(void *, void *);
    char *(*ByteArrayAsString)(void *);
    long (*ByteArraySize)(void *);
    void *(*MemoryViewFromObject)(void *);
    void (*IncRef)(void *);
    void (*DecRef)(void *);
    void (*ErrClear)(void);
    void (*ErrPrint)(void);
    void *(*CallFunction)(void *, const char *, ...);
    void *(*CallNoArgs)(void *);
    long (*LongAsLong)(void *);
    int (*CallableCheck)(void *);
    void *ByteArrayType;
    void *ListType;
    void *DictType;
    void *(*DictNew)(void);
    int (*DictSetItem)(void *, void *, void *);
    void *(*DictGetItem)(void *, void *);
    int (*DictDelItem)(void *, void *);
    void *(*LongFromUnsignedLong)(unsigned long);
    unsigned long (*ThreadIdent)(void);
} py;
static int bound = 0;
static pthread_once_t binding = PTHREAD_ONCE_INIT;

static void bind(void) {
#define BIND(field, symbol) if (!(*(void **)&py.field = dlsym(RTLD_DEFAULT, symbol))) return
    BIND(IsInitialized, "Py_IsInitialized");
    BIND(GILStateEnsure, "PyGILState_Ensure");
    BIND(GILStateRelease, "PyGILState_Release");
    BIND(SysSetObject, "PySys_SetObject");
    BIND(SysGetObject, "PySys_GetObject");
    BIND(ListNew, "PyList_New");
    BIND(ListSize, "PyList_Size");
    BIND(ListGetItem, "PyList_GetItem");
    BIND(IsInstance, "PyObject_IsInstance");
    BIND(ByteArrayAsString, "PyByteArray_AsString");
    BIND(ByteArraySize, "PyByteArray_Size");
    BIND(MemoryViewFromObject, "PyMemoryView_FromObject");
    BIND(IncRef, "Py_IncRef");
    BIND(DecRef, "Py_DecRef");
    BIND(ErrClear, "PyErr_Clear");
    BIND(ErrPrint, "PyErr_Print");
    BIND(CallFunction, "PyObject_CallFunction");
    BIND(CallNoArgs, "PyObject_CallNoArgs");
    BIND(LongAsLong, "PyLong_AsLong");
    BIND(CallableCheck, "PyCallable_Check");
    BIND(ByteArrayType, "PyByteArray_Type");
    BIND(ListType, "PyList_Type");
    BIND(DictType, "PyDict_Type");
    BIND(DictNew, "PyDict_New");
    BIND(DictSetItem, "PyDict_SetItem");
    BIND(DictGetItem, "PyDict_GetItem");
    BIND(DictDelItem, "PyDict_DelItem");
    BIND(LongFromUnsignedLong, "PyLong_FromUnsignedLong");
    BIND(ThreadIdent, "PyThread_get_thread_ident");
#undef BIND
    bound = 1;
}

static int python_here(void) {
    pthread_once(&binding, bind);
    return bound && py.IsInitialized();
}

/* ---- the offer ------------------------------------------------------------------------------ */
/* The offers in progress, by thread: sys.hopper_cosim_shared_values, a dict made at the first
 * offer (borrowed; NULL when it cannot be had). With the interpreter lock. */
static void *offers(void) {
    void *all = py.SysGetObject(OFFER_NAME);
    if (all && py.IsInstance(all, py.DictType) == 1) return all;
    py.ErrClear();
    all = py.DictNew();
    if (!all || py.SysSetObject(OFFER_NAME, all) != 0) {
        py.ErrClear();
        if (all) py.DecRef(all);
        return NULL;
    }
    py.DecRef(all); /* sys holds it */
    return py.SysGetObject(OFFER_NAME);
}

/* This thread's key among the offers: what threading.get_ident() gives its Python code. Each
 * thread has its own offer, because the interpreter hands its lock to other threads while the
 * adapter's code runs, even though the loader holds the lock's state across the instantiation:
 * an offer of one name for every thread was taken by the instantiation in another thread (one
 * run in 1,320 of two FMUs instantiated at once, in test_parallel_instantiation). */
static void *thread_key(void) {
    return py.LongFromUnsignedLong(py.ThreadIdent());
}

int shared_offer(void) {
    if (!python_here()) return -1;
    int state = py.GILStateEnsure();
    void *all = offers(), *key = all ? thread_key() : NULL, *box = key ? py.ListNew(0) : NULL;
    int offered = box && py.DictSetItem(all, key, box) == 0;
    if (key) py.DecRef(key);
    if (box) py.DecRef(box); /* the dict holds it */
    if (!offered) {
        py.ErrClear();
        py.GILStateRelease(state);
        return -1;
    }
    return state;
}

static uint32_t word(const unsigned char *bytes, size_t at) {
    uint32_t value;
    memcpy(&value, bytes + at, sizeof value);
    return value;
}

static size_t width(unsigned char kind) {
    return (kind & 0x0f) == REAL ? 8 : (kind & 0x0f) == INTEGER ? 4 : 1;
}

/* The table in 'table' (a bytearray), checked and copied; NULL when it does not hold up. */
static Shared *checked(void *table) {
    long size = py.ByteArraySize(table);
    unsigned char *bytes = (unsigned char *)py.ByteArrayAsString(table);
    if (!bytes || size < (long)HEADER || word(bytes, 0) != MAGIC || word(bytes, 4) != LAYOUT) return NULL;
    uint32_t capacity = word(bytes, 8), kinds_at = word(bytes, 12), slots_at = word(bytes, 16);
    if (capacity > MOST_REFERENCES || kinds_at < HEADER || (size_t)kinds_at + capacity > (size_t)size || slots_at < HEADER ||
        (size_t)slots_at + 4u * (size_t)capacity > (size_t)size)
        return NULL;
    Shared *shared = calloc(1, sizeof *shared);
    if (!shared) return NULL;
    shared->kinds = malloc(capacity ? capacity : 1);
    shared->slots = malloc(4u * (capacity ? capacity : 1));
    if (!shared->kinds || !shared->slots) goto refused;
    memcpy(shared->kinds, bytes + kinds_at, capacity);
    memcpy(shared->slots, bytes + slots_at, 4u * (size_t)capacity);
    for (uint32_t vr = 0; vr < capacity; vr++) {
        unsigned char kind = shared->kinds[vr];
        if (!kind) continue;
        if ((kind & ~(unsigned char)OUTPUT) < REAL || (kind & ~(unsigned char)OUTPUT) > BOOLEAN) goto refused;
        if (shared->slots[vr] < HEADER || (size_t)shared->slots[vr] + width(kind) > (size_t)size) goto refused;
    }
    shared->owner = py.MemoryViewFromObject(table); /* an export: the bytearray cannot be resized now */
    if (!shared->owner) goto refused;
    shared->bytes = bytes;
    shared->capacity = capacity;
    shared->feedthrough = bytes[FEEDTHROUGH] != 0;
    return shared;
refused:
    free(shared->kinds);
    free(shared->slots);
    free(shared);
    return NULL;
}

Shared *shared_take(int offered) {
    if (offered < 0) return NULL;
    Shared *shared = NULL;
    void *all = offers(), *key = all ? thread_key() : NULL;
    void *box = key ? py.DictGetItem(all, key) : NULL; /* borrowed */
    long items = box && py.IsInstance(box, py.ListType) == 1 ? py.ListSize(box) : 0;
    if (items == 1 || items == 3) { /* the table, and maybe the adapter's step and refresh */
        void *table = py.ListGetItem(box, 0);
        if (table && py.IsInstance(table, py.ByteArrayType) == 1) shared = checked(table);
        void *step = items == 3 ? py.ListGetItem(box, 1) : NULL, *refresh = items == 3 ? py.ListGetItem(box, 2) : NULL;
        if (shared && step && refresh && py.CallableCheck(step) && py.CallableCheck(refresh)) {
            py.IncRef(step);
            py.IncRef(refresh);
            shared->step = step;
            shared->refresh = refresh;
        }
    }
    py.ErrClear();
    if (key) { /* withdrawn: a later instantiation in this thread by another loader finds none */
        py.DictDelItem(all, key);
        py.DecRef(key);
    }
    py.ErrClear();
    py.GILStateRelease(offered);
    return shared;
}

void shared_free(Shared *shared) {
    if (!shared) return;
    if (python_here()) { /* at exit, after the interpreter is gone, the system takes it all back */
        int state = py.GILStateEnsure();
        py.DecRef(shared->owner);
        if (shared->step) py.DecRef(shared->step);
        if (shared->refresh) py.DecRef(shared->refresh);
        py.GILStateRelease(state);
    }
    free(shared->kinds);
    free(shared->slots);
    free(shared);
}

/* ---- serving -------------------------------------------------------------------------------- */
static int group_of(ValueArray type) {
    return type == VALUES_FLOAT64 ? REAL : type == VALUES_INT32 ? INTEGER : BOOLEAN;
}

/* What the adapter's entries return (SharedValues._loader_step and _loader_refresh in
 * fmus/adapters/hopper_fmu_support.py): done (stepped, or outputs published), replay (the call
 * must go to pythonfmu, which replays what the entry met), and whether the adapter logged. */
#define ENTRY_DONE 1
#define ENTRY_REPLAY 2
#define ENTRY_MESSAGES 4

/* The code an adapter entry returned (called with the interpreter lock), or -1 when the call
 * failed. The entries catch what the adapter raises, so a failure is the entry's own: its
 * traceback goes to stderr (sys.stderr), as CPython prints an uncaught exception. */
static long entry_code(void *result) {
    if (!result) {
        py.ErrPrint();
        return -1;
    }
    long code = py.LongAsLong(result);
    py.DecRef(result);
    if (code == -1) py.ErrClear();
    return code;
}

/* The outputs computed and published by the adapter's refresh; 1 when they are known now. */
static int refreshed(Shared *shared, int *messages) {
    if (!shared->refresh) return 0;
    int state = py.GILStateEnsure();
    long code = entry_code(py.CallNoArgs(shared->refresh));
    py.GILStateRelease(state);
    if (code < 0) return 0; /* pythonfmu's get then computes and reports, as before */
    *messages = (code & ENTRY_MESSAGES) != 0;
    return (code & ENTRY_DONE) && !(code & ENTRY_REPLAY) && shared->bytes[VALID];
}

int shared_step(Shared *shared, double time, double step, int *stepped, int *messages) {
    *stepped = 0;
    *messages = 0;
    if (!shared || !shared->step) return 0;
    shared->bytes[VALID] = 0;
    int state = py.GILStateEnsure();
    long code = entry_code(py.CallFunction(shared->step, "dd", time, step));
    py.GILStateRelease(state);
    if (code < 0) {
        *stepped = -1;
        return 1;
    }
    *messages = (code & ENTRY_MESSAGES) != 0;
    if (code & ENTRY_REPLAY) return 0;
    *stepped = (code & ENTRY_DONE) != 0;
    return 1;
}

int shared_get(Shared *shared, ValueArray type, const unsigned int vr[], size_t count, void *values, int *messages) {
    *messages = 0;
    if (!shared) return 0;
    int group = group_of(type), outputs = 0;
    for (size_t i = 0; i < count; i++) {
        if (vr[i] >= shared->capacity) return 0;
        unsigned char kind = shared->kinds[vr[i]];
        if ((kind & 0x0f) != group) return 0;
        outputs |= kind & OUTPUT;
    }
    if (outputs && !shared->bytes[VALID] && !refreshed(shared, messages)) return 0;
    for (size_t i = 0; i < count; i++) {
        const unsigned char *value = shared->bytes + shared->slots[vr[i]];
        switch (type) {
        case VALUES_FLOAT64: memcpy((double *)values + i, value, 8); break;
        case VALUES_INT32: memcpy((int32_t *)values + i, value, 4); break;
        case VALUES_BOOLEAN_INT: ((int *)values)[i] = *value != 0; break;
        case VALUES_BOOLEAN_BYTE: ((unsigned char *)values)[i] = *value != 0; break;
        }
    }
    return 1;
}

int shared_set(Shared *shared, ValueArray type, const unsigned int vr[], size_t count, const void *values) {
    if (!shared) return 0;
    int group = group_of(type);
    for (size_t i = 0; i < count; i++)
        if (vr[i] >= shared->capacity || shared->kinds[vr[i]] != group) return 0; /* inputs only */
    for (size_t i = 0; i < count; i++) {
        unsigned char *value = shared->bytes + shared->slots[vr[i]];
        switch (type) {
        case VALUES_FLOAT64: memcpy(value, (const double *)values + i, 8); break;
        case VALUES_INT32: memcpy(value, (const int32_t *)values + i, 4); break;
        case VALUES_BOOLEAN_INT: *value = ((const int *)values)[i] != 0; break;
        case VALUES_BOOLEAN_BYTE: *value = ((const unsigned char *)values)[i] != 0; break;
        }
    }
    shared->bytes[DIRTY] = 1;
    if (shared->feedthrough) shared->bytes[VALID] = 0;
    return 1;
}

void shared_forwarding(Shared *shared) {
    if (shared) shared->bytes[VALID] = 0;
}
