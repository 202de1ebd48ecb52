/*
 * The binary of this project's Python FMUs: it brings in the CPython the FMU was built with,
 * serves the gets and sets of inputs and outputs from a table the adapter shares with it
 * (python_shared.c), and forwards every other FMI call to pythonfmu's (or pythonfmu3's) own
 * library. This file is the part both FMI versions share; python_loader_fmi2.c and
 * python_loader_fmi3.c are the APIs.
 *
 * pythonfmu's library calls into Python but does not link libpython. Inside a Python process
 * (fmpy, our master) the interpreter is there; in a native host (the ecos command line, the FMU
 * Compliance Checker, OMSimulator) loading it fails on an undefined Python symbol. So at the
 * first instantiation (fmi2Instantiate, fmi3InstantiateCoSimulation) of a process this library,
 * holding a lock that every copy of it in the process shares (process_lock: two FMUs
 * instantiated at once in two threads must not both start the interpreter):
 *
 *   1. uses the interpreter already in the process, if there is one (a Python host, or another
 *      of our FMUs that brought one in);
 *   2. otherwise loads the CPython shared library (RTLD_GLOBAL, so pythonfmu's library resolves
 *      its symbols against it): $HOPPER_COSIM_LIBPYTHON, else the one recorded at build time in
 *      resources/python-host.txt, else the recorded soname on the system's library path; checks
 *      its version against the recorded one; sets its home (recorded, or
 *      $HOPPER_COSIM_PYTHONHOME) and its program (the interpreter of the build, a virtualenv's
 *      included, so that the environment is the build's whatever the host's PATH says: CPython
 *      otherwise looks for "python3" on PATH and adopts the virtualenv it finds there); then
 *      initializes it without signal handlers; adds the recorded folders of the packages the FMU
 *      needs besides its own resources (numpy for the ground) and $HOPPER_COSIM_PYTHONPATH at
 *      the end of sys.path; checks that those packages import; and releases the interpreter
 *      lock, which pythonfmu takes around every call from any thread;
 *   3. loads pythonfmu's library (binaries/<platform>/pythonfmu/<model>.so) and resolves its
 *      FMI functions.
 *
 * A self-contained FMU (hopper-cosim build --self-contained) records its CPython inside itself:
 * paths in the record that are not absolute are inside resources/, and its interpreter is
 * isolated from the host (no environment variables, user site or site module, no bytecode
 * written), so that it reads nothing of the host's but the system's C libraries.
 *
 * Every failure is logged through the host's logger with the reason and what to set, and the
 * instantiation returns NULL; a fallback (the build's interpreter or a recorded folder gone) is
 * logged as a warning. The interpreter this library starts is never finalized: at
 * process exit the system reclaims it. (pythonfmu finalizes an interpreter it started itself
 * from an exit-time destructor that can read freed memory; it never starts one here, since
 * one is always running when its library loads.)
 *
 * Compiled by fmus/packaging/python_host.py with one API file, once per FMI version; links
 * libdl and libpthread only.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <pthread.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>
#include <wchar.h>

#include "python_loader.h"


/* ---- what the build recorded (resources/python-host.txt, key=value lines) ----------------- */
typedef struct {
    char library[TEXT];  /* absolute path of the CPython shared library of the build */
    char soname[256];    /* its soname, to search the library path with */
    char version[32];    /* major.minor */
    char home[TEXT];     /* its sys.base_prefix */
    char executable[TEXT]; /* the build's interpreter (sys.executable: a virtualenv's, if built in one) */
    char modules[TEXT];  /* packages the FMU imports besides its resources, comma-separated */
    char paths[TEXT];    /* where the build found them, colon-separated */
    int self_contained;  /* the CPython is inside the FMU: isolate it from the host */
} Recorded;

/* ---- the CPython functions used here, looked up once the library is in the process --------- */
typedef struct {
    int (*IsInitialized)(void);
    const char *(*GetVersion)(void);
    void (*SetPythonHome)(const wchar_t *);
    void (*SetProgramName)(const wchar_t *);
    void (*InitializeEx)(int);
    int (*RunSimpleString)(const char *);
    void *(*ImportModule)(const char *);
    void (*DecRef)(void *);
    void (*ErrClear)(void);
    int (*GILStateEnsure)(void);
    void (*GILStateRelease)(int);
    void *(*SaveThread)(void);
} Python;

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

/* 'value' as a path: as it is when absolute (or empty), else inside the FMU's 'resources' folder. */
static void inside(const char *resources, const char *value, char *path, size_t size) {
    if (!*value || *value == '/') snprintf(path, size, "%s", value);
    else snprintf(path, size, "%s/%s", resources, value);
}

/* The colon-separated 'value', each folder as inside() makes it. */
static void each_inside(const char *resources, const char *value, char *paths, size_t size) {
    char copy[TEXT];
    snprintf(copy, sizeof copy, "%s", value);
    paths[0] = 0;
    for (char *saved = NULL, *part = strtok_r(copy, ":", &saved); part; part = strtok_r(NULL, ":", &saved)) {
        char path[TEXT];
        inside(resources, part, path, sizeof path);
        if (paths[0]) strncat(paths, ":", size - strlen(paths) - 1);
        strncat(paths, path, size - strlen(paths) - 1);
    }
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
        if (!strcmp(key, "library")) inside(resources, value, recorded->library, sizeof recorded->library);
        else if (!strcmp(key, "soname")) snprintf(recorded->soname, sizeof recorded->soname, "%s", value);
        else if (!strcmp(key, "version")) snprintf(recorded->version, sizeof recorded->version, "%s", value);
        else if (!strcmp(key, "home")) inside(resources, value, recorded->home, sizeof recorded->home);
        else if (!strcmp(key, "executable")) inside(resources, value, recorded->executable, sizeof recorded->executable);
        else if (!strcmp(key, "modules")) snprintf(recorded->modules, sizeof recorded->modules, "%s", value);
        else if (!strcmp(key, "paths")) each_inside(resources, value, recorded->paths, sizeof recorded->paths);
        else if (!strcmp(key, "self_contained")) recorded->self_contained = !strcmp(value, "1");
    }
    fclose(file);
    return 0;
}

static int bind_python(Python *py, void *scope) {
#define BIND(field, symbol) if (!(*(void **)&py->field = dlsym(scope, symbol))) return -1
    BIND(IsInitialized, "Py_IsInitialized");
    BIND(GetVersion, "Py_GetVersion");
    BIND(SetPythonHome, "Py_SetPythonHome");
    BIND(SetProgramName, "Py_SetProgramName");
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

/* Which CPython runs the FMU's code, for messages: the host's, or the library loaded here. */
typedef struct {
    const char *library; /* NULL: the interpreter was already in the process (a Python host) */
    const char *home;    /* its prefix, NULL when not known */
} Which;

/* How to give the CPython of 'which' the package 'module', in words that work on that system. */
static void install_advice(const Which *which, const char *version, const char *module, char *advice, size_t size) {
    if (!which->library) {
        snprintf(advice, size, "install it into the host's Python environment, or set HOPPER_COSIM_PYTHONPATH to a folder "
                 "that has it");
        return;
    }
    char marker[TEXT + 64];
    snprintf(marker, sizeof marker, "%s/lib/python%s/EXTERNALLY-MANAGED", which->home ? which->home : "", version);
    FILE *managed = which->home ? fopen(marker, "r") : NULL;
    if (managed) { /* Debian's and Ubuntu's system Python: pip refuses to install into it */
        fclose(managed);
        char package[256];
        snprintf(package, sizeof package, "%s", module);
        for (char *c = package; *c; c++) *c = (*c == '_') ? '-' : (char)((*c >= 'A' && *c <= 'Z') ? *c - 'A' + 'a' : *c);
        snprintf(advice, size, "that Python is the system's (%s: pip refuses to install into it): install the system's package "
                 "(Debian, Ubuntu: apt install python3-%s), or set HOPPER_COSIM_PYTHONPATH to a folder that has it, such as "
                 "a virtualenv's site-packages", marker, package);
        return;
    }
    snprintf(advice, size, "install it for that Python (%s%spython%s -m pip install %s), or set HOPPER_COSIM_PYTHONPATH to "
             "a folder that has it", which->home ? which->home : "", which->home ? "/bin/" : "", version, module);
}

/* The packages the FMU needs import; else a message naming the first that does not, the
 * CPython that tried, and how to give it the package there. */
static int check_modules(Python *py, const Recorded *recorded, const Which *which, char *why, size_t size) {
    char copy[TEXT];
    snprintf(copy, sizeof copy, "%s", recorded->modules);
    for (char *saved = NULL, *module = strtok_r(copy, ",", &saved); module; module = strtok_r(NULL, ",", &saved)) {
        void *imported = py->ImportModule(module);
        if (!imported) {
            py->ErrClear();
            char advice[2 * TEXT], python[2 * TEXT + 64];
            install_advice(which, recorded->version, module, advice, sizeof advice);
            if (which->library)
                snprintf(python, sizeof python, "CPython %s (%s, home %s)", recorded->version, which->library,
                         which->home ? which->home : "its default");
            else
                snprintf(python, sizeof python, "the Python of this process (the host's)");
            snprintf(why, size, "this FMU needs the Python package %s, which %s cannot import; %s", module, python, advice);
            return -1;
        }
        py->DecRef(imported);
    }
    return 0;
}

/* 'text' added to the warnings of the bring-up ("; " between two). */
static void add_note(char *notes, size_t size, const char *text) {
    if (notes[0]) strncat(notes, "; ", size - strlen(notes) - 1);
    strncat(notes, text, size - strlen(notes) - 1);
}

/* With the interpreter lock held: the recorded folders and $HOPPER_COSIM_PYTHONPATH at the end
 * of sys.path (each once), then the packages the FMU needs must import. 0, or -1 with the
 * reason; a recorded folder that is gone is a note. */
static int prepare_modules(Python *py, const Recorded *recorded, const Which *which, char *why, size_t size, char *notes,
                           size_t notes_size) {
    char copy[TEXT];
    snprintf(copy, sizeof copy, "%s", recorded->paths);
    for (char *saved = NULL, *part = strtok_r(copy, ":", &saved); part; part = strtok_r(NULL, ":", &saved)) {
        if (access(part, F_OK) == 0) continue;
        char note[TEXT + 256];
        snprintf(note, sizeof note, "the folder %s, where the build found %s, is gone: looking for %s where the Python of this "
                 "process looks", part, recorded->modules, recorded->modules);
        add_note(notes, notes_size, note);
    }
    static char code[3 * TEXT];
    snprintf(code, sizeof code, "import sys\nsys.path.extend(p for p in [");
    add_paths(code, sizeof code, recorded->paths);
    add_paths(code, sizeof code, getenv("HOPPER_COSIM_PYTHONPATH"));
    strncat(code, "] if p not in sys.path)\n", sizeof code - strlen(code) - 1);
    if (py->RunSimpleString(code) != 0) {
        snprintf(why, size, "setting up the module search path of the CPython in this process failed");
        return -1;
    }
    return check_modules(py, recorded, which, why, size);
}

/* Sets the int flag 'name' of the CPython 'library' (a Py_*Flag global) to 1, if it has it. */
static void set_flag(void *library, const char *name) {
    int *flag = (int *)dlsym(library, name);
    if (flag) *flag = 1;
}

/* Before initialization: the program CPython takes itself to be, which decides its environment.
 * Without one it searches PATH for "python3" and adopts the virtualenv it finds there; so the
 * build's interpreter (its virtualenv's, if it was built in one), else, when that is gone (a
 * note) or another home was given, the home's own interpreter: a path, never a PATH search. */
static void set_program(Python *py, const Recorded *recorded, const char *home, int recorded_home, char *notes, size_t notes_size) {
    static char program[TEXT];
    if (recorded_home && recorded->executable[0] && access(recorded->executable, F_OK) == 0) {
        snprintf(program, sizeof program, "%s", recorded->executable);
    } else {
        snprintf(program, sizeof program, "%s/bin/python%s", home, recorded->version);
        if (recorded_home && recorded->executable[0] && !recorded->self_contained) {
            char note[3 * TEXT];
            snprintf(note, sizeof note, "the interpreter this FMU was built with, %s, is gone: running the CPython of home %s "
                     "without that interpreter's environment", recorded->executable, home);
            add_note(notes, notes_size, note);
        }
    }
    static wchar_t wide[TEXT];
    if (mbstowcs(wide, program, TEXT - 1) != (size_t)-1) py->SetProgramName(wide);
}

/* An interpreter in this process, started here if need be; 0, or -1 with the reason in 'why'
 * (fallbacks taken are notes). */
static int ensure_python(const Recorded *recorded, char *why, size_t size, char *notes, size_t notes_size) {
    Python py;
    if (bind_python(&py, RTLD_DEFAULT) == 0 && py.IsInitialized()) {
        /* A Python host, or another of our FMUs brought one in: use it, with this FMU's folders
         * added (appended: a host's own packages come first). */
        int state = py.GILStateEnsure();
        Which host = {NULL, NULL};
        int prepared = prepare_modules(&py, recorded, &host, why, size, notes, notes_size);
        py.GILStateRelease(state);
        return prepared;
    }
    const char *given = getenv("HOPPER_COSIM_LIBPYTHON");
    /* A self-contained FMU never falls back to a CPython of the system's. */
    const char *candidates[3] = {given && *given ? given : NULL, recorded->library[0] ? recorded->library : NULL,
                                 recorded->soname[0] && !recorded->self_contained ? recorded->soname : NULL};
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
    int recorded_home = !(home && *home) && used != candidates[2];
    if (recorded_home) home = recorded->home; /* the recorded library: its own home */
    static wchar_t wide_home[TEXT];
    if (home && *home && mbstowcs(wide_home, home, TEXT - 1) != (size_t)-1) {
        py.SetPythonHome(wide_home);
        set_program(&py, recorded, home, recorded_home, notes, notes_size);
    }
    if (recorded->self_contained) { /* read nothing of the host's: environment, user site, site-packages */
        set_flag(library, "Py_IgnoreEnvironmentFlag");
        set_flag(library, "Py_NoUserSiteDirectory");
        set_flag(library, "Py_NoSiteFlag");
        set_flag(library, "Py_DontWriteBytecodeFlag"); /* its bytecode is compiled in; the FMU's folder may be read-only */
    }
    py.InitializeEx(0); /* 0: the host keeps its signal handlers */
    if (!py.IsInitialized()) {
        snprintf(why, size, "CPython at %s did not initialize (home %s)", used, home ? home : "its default");
        return -1;
    }
    Which loaded = {used, home && *home ? home : NULL};
    int prepared = prepare_modules(&py, recorded, &loaded, why, size, notes, notes_size);
    py.SaveThread(); /* release the lock; pythonfmu takes it around every call, from any thread */
    return prepared;
}

/* This library's own path, or "" when the system cannot tell. */
static const char *own_path(void) {
    static Dl_info self;
    return dladdr((void *)&own_path, &self) && self.dli_fname ? self.dli_fname : "";
}

const char *loader_model(void) {
    static char model[256];
    if (!model[0]) {
        const char *path = own_path(), *slash = strrchr(path, '/');
        snprintf(model, sizeof model, "%s", slash ? slash + 1 : path);
        char *dot = strrchr(model, '.');
        if (dot && dot != model) *dot = 0;
        if (!model[0]) snprintf(model, sizeof model, "%s", "(unknown model)");
    }
    return model;
}

/* pythonfmu's library beside this one (pythonfmu/<model>.so); its handle, or NULL with the reason. */
static void *load_pythonfmu(char *why, size_t size) {
    const char *self = own_path();
    if (!*self) {
        snprintf(why, size, "cannot tell where this FMU's binary is");
        return NULL;
    }
    char path[TEXT];
    snprintf(path, sizeof path, "%s", self);
    char *slash = strrchr(path, '/');
    if (slash) *slash = 0;
    else snprintf(path, sizeof path, ".");
    size_t used = strlen(path);
    snprintf(path + used, sizeof path - used, "/pythonfmu/%s.so", loader_model());
    void *library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!library) snprintf(why, size, "cannot load pythonfmu's library: %s", dlerror());
    return library;
}

/* One lock for every copy of this library in the process. Each of our FMUs has its own copy
 * (its own binary), with statics of its own, so a mutex here would only order one FMU's
 * threads: two FMUs instantiated at once in two threads would both start the interpreter
 * (SIGSEGV, "Fatal Python error"). The process's one name is an abstract Unix socket named
 * after its pid: whoever binds it holds the lock, the others wait; it vanishes when closed or
 * when the process ends, leaving no file. Returns the socket, or -1 when sockets are not to be
 * had (then only this copy's own mutex orders the threads, as before). */
static int process_lock(void) {
    struct sockaddr_un address;
    memset(&address, 0, sizeof address);
    address.sun_family = AF_UNIX;
    int length = snprintf(address.sun_path + 1, sizeof address.sun_path - 1, "hopper-cosim-python-%ld", (long)getpid());
    socklen_t size = (socklen_t)(offsetof(struct sockaddr_un, sun_path) + 1 + (size_t)length);
    for (;;) {
        int held = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (held < 0) return -1;
        if (bind(held, (struct sockaddr *)&address, size) == 0) return held;
        int error = errno;
        close(held);
        if (error != EADDRINUSE) return -1;
        struct timespec pause = {0, 1000000}; /* 1 ms: the holder is starting CPython, some 20 ms */
        nanosleep(&pause, NULL);
    }
}

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static int ready = 0;

/* pythonfmu's (and pythonfmu3's) library keeps its interpreter state in a function-local static
 * shared pointer, made at its first instantiation, and also releases it from a library
 * destructor (finalizePythonInterpreter). At exit the C++ runtime destroys the static first
 * (its exit handler was registered at that first instantiation), then the destructor resets
 * the destroyed pointer: a use after free that corrupts the heap, so that a later free aborts
 * ("free(): corrupted unsorted chunks"; every run of the Ground's random terrain in a C host).
 * The cure: an exit handler of ours, registered after that first instantiation and so run
 * before the static is destroyed, releases the state through the library's own function; the
 * pointer is then empty when both of pythonfmu's clean-ups run. Releasing is safe: the
 * interpreter was running before pythonfmu's state was made, so that state never finalizes it. */
static void (*release_pythonfmu_state)(void);

static void release_state_at_exit(void) {
    if (release_pythonfmu_state) release_pythonfmu_state();
}

void loader_instantiated(void) {
    static int registered = 0;
    pthread_mutex_lock(&lock);
    if (!registered && release_pythonfmu_state) registered = atexit(release_state_at_exit) == 0;
    pthread_mutex_unlock(&lock);
}

int loader_ready(const char *resource_location, Resolver resolve, char *why, size_t size, char *notes, size_t notes_size) {
    pthread_mutex_lock(&lock);
    if (!ready) {
        int held = process_lock(); /* exactly one copy starts the interpreter; the others find it started */
        char resources[TEXT];
        Recorded recorded;
        if (!resource_location || uri_to_path(resource_location, resources, sizeof resources) != 0) {
            snprintf(why, size, "the resource location %s is not a file: URI or a path", resource_location ? resource_location : "(none)");
        } else if (read_recorded(resources, &recorded, why, size) == 0 && ensure_python(&recorded, why, size, notes, notes_size) == 0) {
            void *library = load_pythonfmu(why, size);
            ready = library && resolve(library, why, size) == 0;
            if (ready) *(void **)&release_pythonfmu_state = dlsym(library, "finalizePythonInterpreter");
        }
        if (held >= 0) close(held);
    }
    int result = ready;
    pthread_mutex_unlock(&lock);
    return result;
}
