/*
 * The binary of this project's Python FMUs: it brings in the CPython the FMU was built with,
 * then forwards every FMI 2.0 call to pythonfmu's own library.
 *
 * pythonfmu's library calls into Python but does not link libpython. Inside a Python process
 * (fmpy, our master) the interpreter is there; in a native host (the ecos command line, the FMU
 * Compliance Checker, OMSimulator) loading it fails on an undefined Python symbol. So at the
 * first fmi2Instantiate of a process this library:
 *
 *   1. uses the interpreter already in the process, if there is one (a Python host, or another
 *      of our FMUs that brought one in);
 *   2. otherwise loads the CPython shared library (RTLD_GLOBAL, so pythonfmu's library resolves
 *      its symbols against it): $HOPPER_COSIM_LIBPYTHON, else the one recorded at build time in
 *      resources/python-host.txt, else the recorded soname on the system's library path; checks
 *      its version against the recorded one; sets its home (recorded, or
 *      $HOPPER_COSIM_PYTHONHOME) and initializes it without signal handlers; adds the recorded
 *      folders of the packages the FMU needs besides its own resources (numpy for the ground)
 *      and $HOPPER_COSIM_PYTHONPATH at the end of sys.path; checks that those packages import;
 *      and releases the interpreter lock, which pythonfmu takes around every call from any
 *      thread;
 *   3. loads pythonfmu's library (binaries/<platform>/pythonfmu/<model>.so) and resolves its
 *      FMI functions.
 *
 * Every failure is logged through the host's logger with the reason and what to set, and
 * fmi2Instantiate returns NULL. The interpreter this library starts is never finalized: at
 * process exit the system reclaims it. (pythonfmu finalizes an interpreter it started itself
 * from an exit-time destructor that can read freed memory; it never starts one here, since
 * one is always running when its library loads.)
 *
 * Compiled by fmus/packaging/python_fmu.py with MODEL_IDENTIFIER defined; links libdl and
 * libpthread only.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <wchar.h>

#include "fmi2Functions.h"

#ifndef MODEL_IDENTIFIER
#error "compile with -DMODEL_IDENTIFIER=name"
#endif
#define STRINGIFY_(x) #x
#define STRINGIFY(x) STRINGIFY_(x)
#define MODEL STRINGIFY(MODEL_IDENTIFIER)

#define TEXT 4096

/* ---- what the build recorded (resources/python-host.txt, key=value lines) ----------------- */
typedef struct {
    char library[TEXT];  /* absolute path of the CPython shared library of the build */
    char soname[256];    /* its soname, to search the library path with */
    char version[32];    /* major.minor */
    char home[TEXT];     /* its sys.base_prefix */
    char modules[TEXT];  /* packages the FMU imports besides its resources, comma-separated */
    char paths[TEXT];    /* where the build found them, colon-separated */
} Recorded;

/* ---- the CPython functions used here, looked up once the library is in the process --------- */
typedef struct {
    int (*IsInitialized)(void);
    const char *(*GetVersion)(void);
    void (*SetPythonHome)(const wchar_t *);
    void (*InitializeEx)(int);
    int (*RunSimpleString)(const char *);
    void *(*ImportModule)(const char *);
    void (*DecRef)(void *);
    void (*ErrClear)(void);
    int (*GILStateEnsure)(void);
    void (*GILStateRelease)(int);
    void *(*SaveThread)(void);
} Python;

/* ---- pythonfmu's FMI functions, resolved from its library ---------------------------------- */
static struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *GetRealOutputDerivatives;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} forward;

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static int ready = 0; /* pythonfmu's library is loaded and its functions resolved */

/* ---- messages through the host's logger (stderr when it gives none) ------------------------ */
static void say(const fmi2CallbackFunctions *callbacks, fmi2String instance, const char *format, ...) {
    char message[3 * TEXT];
    va_list arguments;
    va_start(arguments, format);
    vsnprintf(message, sizeof message, format, arguments);
    va_end(arguments);
    if (callbacks && callbacks->logger) {
        /* The logger takes a printf format: the message goes in as an argument, never as one. */
        callbacks->logger(callbacks->componentEnvironment, instance ? instance : MODEL, fmi2Error, "logError", "%s", message);
    } else {
        fprintf(stderr, "%s: %s\n", instance ? instance : MODEL, message);
    }
}

/* A file: URI (file:///a/b, file:/a/b, file://localhost/a/b) as a path, %XX decoded. */
static int uri_to_path(const char *uri, char *path, size_t size) {
    const char *p = uri;
    if (strncmp(p, "file://localhost/", 17) == 0) p += 16;
    else if (strncmp(p, "file:///", 8) == 0) p += 7;
    else if (strncmp(p, "file:/", 6) == 0) p += 5;
    else if (strncmp(p, "file:", 5) == 0) return -1;
    size_t n = 0;
    for (; *p && n + 1 < size; p++) {
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            path[n++] = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            path[n++] = *p;
        }
    }
    path[n] = 0;
    while (n > 1 && path[n - 1] == '/') path[--n] = 0;
    return 0;
}

static int read_recorded(const char *resources, Recorded *recorded, char *why, size_t size) {
    char name[TEXT + 64];
    snprintf(name, sizeof name, "%s/python-host.txt", resources);
    FILE *file = fopen(name, "r");
    memset(recorded, 0, sizeof *recorded);
    if (!file) {
        snprintf(why, size, "cannot read %s (the FMU's record of its Python)", name);
        return -1;
    }
    char line[TEXT + 64];
    while (fgets(line, sizeof line, file)) {
        line[strcspn(line, "\r\n")] = 0;
        char *equals = strchr(line, '=');
        if (!equals) continue;
        *equals = 0;
        const char *key = line, *value = equals + 1;
        if (!strcmp(key, "library")) snprintf(recorded->library, sizeof recorded->library, "%s", value);
        else if (!strcmp(key, "soname")) snprintf(recorded->soname, sizeof recorded->soname, "%s", value);
        else if (!strcmp(key, "version")) snprintf(recorded->version, sizeof recorded->version, "%s", value);
        else if (!strcmp(key, "home")) snprintf(recorded->home, sizeof recorded->home, "%s", value);
        else if (!strcmp(key, "modules")) snprintf(recorded->modules, sizeof recorded->modules, "%s", value);
        else if (!strcmp(key, "paths")) snprintf(recorded->paths, sizeof recorded->paths, "%s", value);
    }
    fclose(file);
    return 0;
}

static int bind_python(Python *py, void *scope) {
#define BIND(field, symbol) if (!(*(void **)&py->field = dlsym(scope, symbol))) return -1
    BIND(IsInitialized, "Py_IsInitialized");
    BIND(GetVersion, "Py_GetVersion");
    BIND(SetPythonHome, "Py_SetPythonHome");
    BIND(InitializeEx, "Py_InitializeEx");
    BIND(RunSimpleString, "PyRun_SimpleString");
    BIND(ImportModule, "PyImport_ImportModule");
    BIND(DecRef, "Py_DecRef");
    BIND(ErrClear, "PyErr_Clear");
    BIND(GILStateEnsure, "PyGILState_Ensure");
    BIND(GILStateRelease, "PyGILState_Release");
    BIND(SaveThread, "PyEval_SaveThread");
#undef BIND
    return 0;
}

/* Appends 'text' to a Python list literal of strings in 'code' (paths with quotes are skipped). */
static void add_paths(char *code, size_t size, const char *paths) {
    char copy[TEXT];
    snprintf(copy, sizeof copy, "%s", paths ? paths : "");
    for (char *saved = NULL, *part = strtok_r(copy, ":", &saved); part; part = strtok_r(NULL, ":", &saved)) {
        if (!*part || strpbrk(part, "'\\\n")) continue;
        strncat(code, "'", size - strlen(code) - 1);
        strncat(code, part, size - strlen(code) - 1);
        strncat(code, "',", size - strlen(code) - 1);
    }
}

/* The packages the FMU needs import; else a message naming the first that does not. */
static int check_modules(Python *py, const Recorded *recorded, char *why, size_t size) {
    char copy[TEXT];
    snprintf(copy, sizeof copy, "%s", recorded->modules);
    for (char *saved = NULL, *module = strtok_r(copy, ",", &saved); module; module = strtok_r(NULL, ",", &saved)) {
        void *imported = py->ImportModule(module);
        if (!imported) {
            py->ErrClear();
            snprintf(why, size, "this FMU needs the Python package %s, which the CPython in this process cannot import; "
                     "install it for that Python (python%s -m pip install %s) or set HOPPER_COSIM_PYTHONPATH to a folder "
                     "that has it", module, recorded->version, module);
            return -1;
        }
        py->DecRef(imported);
    }
    return 0;
}

/* With the interpreter lock held: the recorded folders and $HOPPER_COSIM_PYTHONPATH at the end
 * of sys.path (each once), then the packages the FMU needs must import. 0, or -1 with the reason. */
static int prepare_modules(Python *py, const Recorded *recorded, char *why, size_t size) {
    static char code[3 * TEXT];
    snprintf(code, sizeof code, "import sys\nsys.path.extend(p for p in [");
    add_paths(code, sizeof code, recorded->paths);
    add_paths(code, sizeof code, getenv("HOPPER_COSIM_PYTHONPATH"));
    strncat(code, "] if p not in sys.path)\n", sizeof code - strlen(code) - 1);
    if (py->RunSimpleString(code) != 0) {
        snprintf(why, size, "setting up the module search path of the CPython in this process failed");
        return -1;
    }
    return check_modules(py, recorded, why, size);
}

/* An interpreter in this process, started here if need be; 0, or -1 with the reason in 'why'. */
static int ensure_python(const Recorded *recorded, char *why, size_t size) {
    Python py;
    if (bind_python(&py, RTLD_DEFAULT) == 0 && py.IsInitialized()) {
        /* A Python host, or another of our FMUs brought one in: use it, with this FMU's folders
         * added (appended: a host's own packages come first). */
        int state = py.GILStateEnsure();
        int prepared = prepare_modules(&py, recorded, why, size);
        py.GILStateRelease(state);
        return prepared;
    }
    const char *given = getenv("HOPPER_COSIM_LIBPYTHON");
    const char *candidates[3] = {given && *given ? given : NULL, recorded->library[0] ? recorded->library : NULL,
                                 recorded->soname[0] ? recorded->soname : NULL};
    void *library = NULL;
    const char *used = NULL;
    char errors[2 * TEXT] = "";
    for (int i = 0; i < 3 && !library; i++) {
        if (!candidates[i]) continue;
        library = dlopen(candidates[i], RTLD_NOW | RTLD_GLOBAL);
        if (library) {
            used = candidates[i];
        } else {
            strncat(errors, candidates[i], sizeof errors - strlen(errors) - 1);
            strncat(errors, "; ", sizeof errors - strlen(errors) - 1);
        }
        if (i == 0 && given && *given && !library) break; /* what the user set must be what is used */
    }
    if (!library) {
        snprintf(why, size, "this FMU runs Python code and needs the CPython %s shared library it was built with; not found "
                 "(tried: %s). Install CPython %s (with its shared library), or set HOPPER_COSIM_LIBPYTHON to the path of "
                 "libpython%s.so", recorded->version, errors[0] ? errors : "nothing recorded", recorded->version, recorded->version);
        return -1;
    }
    if (bind_python(&py, library) != 0) {
        snprintf(why, size, "%s is not a CPython shared library (a Python C API function is missing)", used);
        return -1;
    }
    const char *version = py.GetVersion();
    size_t length = strlen(recorded->version);
    if (length && (strncmp(version, recorded->version, length) != 0 || (version[length] != '.' && version[length] != ' '))) {
        snprintf(why, size, "%s is CPython %.*s, but this FMU was built for CPython %s; install %s or set "
                 "HOPPER_COSIM_LIBPYTHON to a libpython%s.so", used, (int)strcspn(version, " "), version, recorded->version,
                 recorded->version, recorded->version);
        return -1;
    }
    if (py.IsInitialized()) return 0;
    const char *home = getenv("HOPPER_COSIM_PYTHONHOME");
    if (!(home && *home) && used != candidates[2]) home = recorded->home; /* the recorded library: its own home */
    static wchar_t wide_home[TEXT];
    if (home && *home && mbstowcs(wide_home, home, TEXT - 1) != (size_t)-1) py.SetPythonHome(wide_home);
    py.InitializeEx(0); /* 0: the host keeps its signal handlers */
    if (!py.IsInitialized()) {
        snprintf(why, size, "CPython at %s did not initialize (home %s)", used, home ? home : "its default");
        return -1;
    }
    int prepared = prepare_modules(&py, recorded, why, size);
    py.SaveThread(); /* release the lock; pythonfmu takes it around every call, from any thread */
    return prepared;
}

/* pythonfmu's library beside this one (pythonfmu/<model>.so); 0, or -1 with the reason. */
static int load_pythonfmu(char *why, size_t size) {
    Dl_info self;
    if (!dladdr((void *)&load_pythonfmu, &self) || !self.dli_fname) {
        snprintf(why, size, "cannot tell where this FMU's binary is");
        return -1;
    }
    char path[TEXT];
    snprintf(path, sizeof path, "%s", self.dli_fname);
    char *slash = strrchr(path, '/');
    if (slash) *slash = 0;
    else snprintf(path, sizeof path, ".");
    strncat(path, "/pythonfmu/" MODEL ".so", sizeof path - strlen(path) - 1);
    void *library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        snprintf(why, size, "cannot load pythonfmu's library: %s", dlerror());
        return -1;
    }
#define RESOLVE(field) if (!(*(void **)&forward.field = dlsym(library, "fmi2" #field))) { \
        snprintf(why, size, "pythonfmu's library %s has no fmi2" #field, path); return -1; }
    RESOLVE(Instantiate) RESOLVE(FreeInstance) RESOLVE(SetDebugLogging) RESOLVE(SetupExperiment)
    RESOLVE(EnterInitializationMode) RESOLVE(ExitInitializationMode) RESOLVE(Terminate) RESOLVE(Reset)
    RESOLVE(GetReal) RESOLVE(GetInteger) RESOLVE(GetBoolean) RESOLVE(GetString)
    RESOLVE(SetReal) RESOLVE(SetInteger) RESOLVE(SetBoolean) RESOLVE(SetString)
    RESOLVE(GetFMUstate) RESOLVE(SetFMUstate) RESOLVE(FreeFMUstate) RESOLVE(SerializedFMUstateSize)
    RESOLVE(SerializeFMUstate) RESOLVE(DeSerializeFMUstate) RESOLVE(GetDirectionalDerivative)
    RESOLVE(SetRealInputDerivatives) RESOLVE(GetRealOutputDerivatives) RESOLVE(DoStep) RESOLVE(CancelStep)
    RESOLVE(GetStatus) RESOLVE(GetRealStatus) RESOLVE(GetIntegerStatus) RESOLVE(GetBooleanStatus) RESOLVE(GetStringStatus)
#undef RESOLVE
    return 0;
}

/* ---- the FMI 2.0 API ------------------------------------------------------------------------ */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID, fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean loggingOn) {
    char why[3 * TEXT] = "";
    pthread_mutex_lock(&lock);
    if (!ready) {
        char resources[TEXT];
        Recorded recorded;
        if (!fmuResourceLocation || uri_to_path(fmuResourceLocation, resources, sizeof resources) != 0) {
            snprintf(why, sizeof why, "the resource location %s is not a file: URI", fmuResourceLocation ? fmuResourceLocation : "(none)");
        } else if (read_recorded(resources, &recorded, why, sizeof why) == 0 && ensure_python(&recorded, why, sizeof why) == 0
                   && load_pythonfmu(why, sizeof why) == 0) {
            ready = 1;
        }
    }
    pthread_mutex_unlock(&lock);
    if (!ready) {
        say(functions, instanceName, "%s", why);
        return NULL;
    }
    return forward.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible, loggingOn);
}

/* Every other function goes straight to pythonfmu's; before a successful fmi2Instantiate there
 * is no instance to call them on. */
#define FORWARD(name, parameters, arguments) \
    fmi2Status fmi2##name parameters { return ready ? forward.name arguments : fmi2Error; }

void fmi2FreeInstance(fmi2Component c) { if (ready && c) forward.FreeInstance(c); }
FORWARD(SetDebugLogging, (fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[]), (c, loggingOn, n, categories))
FORWARD(SetupExperiment, (fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                          fmi2Boolean stopTimeDefined, fmi2Real stopTime), (c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime))
FORWARD(EnterInitializationMode, (fmi2Component c), (c))
FORWARD(ExitInitializationMode, (fmi2Component c), (c))
FORWARD(Terminate, (fmi2Component c), (c))
FORWARD(Reset, (fmi2Component c), (c))
FORWARD(GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]), (c, vr, n, value))
FORWARD(GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]), (c, vr, n, value))
FORWARD(GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]), (c, vr, n, value))
FORWARD(GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]), (c, vr, n, value))
FORWARD(SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]), (c, vr, n, value))
FORWARD(SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]), (c, vr, n, value))
FORWARD(SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]), (c, vr, n, value))
FORWARD(SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]), (c, vr, n, value))
FORWARD(GetFMUstate, (fmi2Component c, fmi2FMUstate *state), (c, state))
FORWARD(SetFMUstate, (fmi2Component c, fmi2FMUstate state), (c, state))
FORWARD(FreeFMUstate, (fmi2Component c, fmi2FMUstate *state), (c, state))
FORWARD(SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate state, size_t *size), (c, state, size))
FORWARD(SerializeFMUstate, (fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size), (c, state, bytes, size))
FORWARD(DeSerializeFMUstate, (fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state), (c, bytes, size, state))
FORWARD(GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference unknown[], size_t nUnknown,
                                   const fmi2ValueReference known[], size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]),
        (c, unknown, nUnknown, known, nKnown, dvKnown, dvUnknown))
FORWARD(SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
                                  const fmi2Real value[]), (c, vr, n, order, value))
FORWARD(GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
                                   fmi2Real value[]), (c, vr, n, order, value))
FORWARD(DoStep, (fmi2Component c, fmi2Real time, fmi2Real step, fmi2Boolean noSetFMUStatePriorToCurrentPoint),
        (c, time, step, noSetFMUStatePriorToCurrentPoint))
FORWARD(CancelStep, (fmi2Component c), (c))
FORWARD(GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *value), (c, s, value))
FORWARD(GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real *value), (c, s, value))
FORWARD(GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *value), (c, s, value))
FORWARD(GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value), (c, s, value))
FORWARD(GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *value), (c, s, value))
