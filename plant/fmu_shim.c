/* ThrowingArm.fmu's binary (binaries/linux64/ThrowingArm.so): a loader in front of pythonfmu's.

   pythonfmu's binary (shipped beside this one as libpythonfmu-export.so) runs the slave in the
   Python interpreter of the process that loads it, but is not linked against libpython: a C host
   (fmusim, the FMU Compliance Checker, a libcosim or Ecos C program) cannot load it. This shim
   needs nothing but libc: on the first fmi2Instantiate it

   1. uses the host's interpreter when the process already runs Python (fmpy, libcosimpy,
      ecospy: exactly what happened before the shim existed);
   2. otherwise takes the first of
        $THROWING_ARM_PYTHON   a Python executable (the one documented variable);
        $VIRTUAL_ENV/bin/python the activated virtual environment;
        resources/python_host.txt  the interpreter the FMU was built with;
      finds its libpython (the venv's base installation, its lib/ and multiarch lib/, the
      recorded one, the loader's search path), dlopens it with RTLD_GLOBAL, checks the standard
      library is there (a missing one would abort the host inside Py_Initialize), initialises
      the interpreter with that executable as its program name (so its venv, site-packages and
      .pth files are found as when it runs a script, without touching the host's environment;
      no signal handlers), checks that numpy and exudyn can be found, releases the GIL;
   3. dlopens pythonfmu's binary and forwards every fmi2 call to it.

   When no usable Python is found, fmi2Instantiate logs why (every candidate and what it lacks)
   through the host's logger and returns NULL; nothing aborts the host.

   It also mends what pythonfmu 0.7.0's binary lacks or breaks: a call during which the slave
   logged an fmi2Error message returns fmi2Error (pythonfmu can only return fmi2OK, fmi2Discard
   for a refused doStep, or fmi2Fatal for an exception), so a bad parameter is an fmi2Error;
   warnings and errors reach the host also with logging off (pythonfmu then drops every
   message); its exit-time double release of its interpreter state is avoided
   (release_pythonfmu_state); fmi2GetTypesPlatform/fmi2GetVersion answer without loading Python.

   Built by plant/fmu.py (cc, FMI headers from fmpy); plant/README.md says what a host needs. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <wchar.h>

#include "fmi2Functions.h"

#define REAL_LIBRARY "libpythonfmu-export.so"
#define HOST_RECORD "python_host.txt"
#define PYTHON_VARIABLE "THROWING_ARM_PYTHON"
#define ERR_MAX 8192

#if defined(__x86_64__)
#define MULTIARCH "x86_64-linux-gnu"
#elif defined(__aarch64__)
#define MULTIARCH "aarch64-linux-gnu"
#else
#define MULTIARCH ""
#endif

/* ---------------------------------------------------------------- the real (pythonfmu) binary */
#define FMI2_FUNCTIONS(X) \
    X(Instantiate) X(FreeInstance) X(SetDebugLogging) X(SetupExperiment) \
    X(EnterInitializationMode) X(ExitInitializationMode) X(Terminate) X(Reset) \
    X(GetReal) X(GetInteger) X(GetBoolean) X(GetString) \
    X(SetReal) X(SetInteger) X(SetBoolean) X(SetString) \
    X(GetFMUstate) X(SetFMUstate) X(FreeFMUstate) X(SerializedFMUstateSize) \
    X(SerializeFMUstate) X(DeSerializeFMUstate) X(GetDirectionalDerivative) \
    X(SetRealInputDerivatives) X(GetRealOutputDerivatives) X(DoStep) X(CancelStep) \
    X(GetStatus) X(GetRealStatus) X(GetIntegerStatus) X(GetBooleanStatus) X(GetStringStatus)

static struct {
#define X(name) fmi2##name##TYPE *name;
    FMI2_FUNCTIONS(X)
#undef X
} real;

static void (*finalize_real)(void); /* pythonfmu's finalizePythonInterpreter */
static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static int load_state;              /* 0 not tried, 1 loaded, -1 failed (load_error says why) */
static char load_error[ERR_MAX];
static wchar_t *program_name;       /* kept for the interpreter's lifetime */

/* ---------------------------------------------------------------- the Python C API, by dlsym */
typedef void PyObj;
static struct {
    int (*IsInitialized)(void);
    void (*SetProgramName)(const wchar_t *);
    void (*InitializeEx)(int);
    void *(*SaveThread)(void);
    const char *(*GetVersion)(void);
    wchar_t *(*DecodeLocale)(const char *, size_t *);
    PyObj *(*ImportModule)(const char *);
    PyObj *(*CallMethod)(PyObj *, const char *, const char *, ...);
    PyObj *(*SysGetObject)(const char *);
    const char *(*AsUTF8)(PyObj *);
    void (*DecRef)(PyObj *);
    void (*ErrClear)(void);
    PyObj *None;
} py;

static void append(char *buf, size_t size, const char *fmt, ...) {
    size_t len = strlen(buf);
    if (len + 1 >= size) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf + len, size - len, fmt, ap);
    va_end(ap);
}

static int is_file(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

static void dir_of(const char *path, char *out, size_t size) {
    snprintf(out, size, "%s", path);
    char *slash = strrchr(out, '/');
    if (slash == out) out[1] = '\0';
    else if (slash) *slash = '\0';
    else snprintf(out, size, ".");
}

/* The folder this library was loaded from (binaries/linux64). */
static int own_dir(char *out, size_t size) {
    Dl_info info;
    if (!dladdr((void *)&fmi2Instantiate, &info) || !info.dli_fname) return -1;
    char resolved[PATH_MAX];
    if (!realpath(info.dli_fname, resolved)) snprintf(resolved, sizeof resolved, "%s", info.dli_fname);
    dir_of(resolved, out, size);
    return 0;
}

/* Value of `key = value` in a pyvenv.cfg or python_host.txt style file ("" if absent). */
static int read_key(const char *file, const char *key, char *out, size_t size) {
    FILE *f = fopen(file, "r");
    out[0] = '\0';
    if (!f) return -1;
    char line[PATH_MAX + 64];
    size_t klen = strlen(key);
    while (fgets(line, sizeof line, f)) {
        char *p = line;
        while (*p == ' ' || *p == '\t') p++;
        if (strncmp(p, key, klen) != 0) continue;
        p += klen;
        while (*p == ' ' || *p == '\t') p++;
        if (*p != '=') continue;
        p++;
        while (*p == ' ' || *p == '\t') p++;
        size_t n = strcspn(p, "\r\n");
        while (n > 0 && (p[n - 1] == ' ' || p[n - 1] == '\t')) n--;
        snprintf(out, size, "%.*s", (int)n, p);
        break;
    }
    fclose(f);
    return out[0] ? 0 : -1;
}

/* "3.11" from "3.11.7" or "python3.11"; -1 if none. */
static int major_minor(const char *text, char *out, size_t size) {
    const char *p = text;
    while (*p && !(p[0] >= '0' && p[0] <= '9' && p[1] == '.')) p++;
    if (!*p) return -1;
    size_t n = 2;
    while (p[n] >= '0' && p[n] <= '9') n++;
    if (n == 2) return -1;
    snprintf(out, size, "%.*s", (int)n, p);
    return 0;
}

typedef struct {
    const char *origin;       /* where the candidate came from, for the messages */
    char exe[PATH_MAX];       /* the executable, as given (a venv's bin/python, not resolved) */
    char prefix[PATH_MAX];    /* the base installation holding the standard library */
    char version[16];         /* "3.11" */
} Candidate;

/* Fill prefix and version of an interpreter from its executable; 0 or -1 with `why`. */
static int describe(Candidate *c, char *why, size_t size) {
    if (access(c->exe, X_OK) != 0) {
        append(why, size, "%s = %s: no such executable", c->origin, c->exe);
        return -1;
    }
    char dir[PATH_MAX], cfg[PATH_MAX + 16], home[PATH_MAX], text[256];
    dir_of(c->exe, dir, sizeof dir);
    snprintf(cfg, sizeof cfg, "%s/pyvenv.cfg", dir);
    if (!is_file(cfg)) {
        char up[PATH_MAX];
        dir_of(dir, up, sizeof up);
        snprintf(cfg, sizeof cfg, "%s/pyvenv.cfg", up);
    }
    if (is_file(cfg) && read_key(cfg, "home", home, sizeof home) == 0) {
        /* a virtual environment: the standard library and libpython are its base's */
        dir_of(home, c->prefix, sizeof c->prefix);
        if ((read_key(cfg, "version", text, sizeof text) == 0 ||
             read_key(cfg, "version_info", text, sizeof text) == 0) &&
            major_minor(text, c->version, sizeof c->version) == 0)
            return 0;
    } else {
        char real_exe[PATH_MAX], bin[PATH_MAX];
        if (!realpath(c->exe, real_exe)) snprintf(real_exe, sizeof real_exe, "%s", c->exe);
        dir_of(real_exe, bin, sizeof bin);
        dir_of(bin, c->prefix, sizeof c->prefix);
        const char *base = strrchr(real_exe, '/');
        if (major_minor(base ? base + 1 : real_exe, c->version, sizeof c->version) == 0) return 0;
    }
    /* no version in the names: the one standard library under the prefix */
    for (int minor = 40; minor >= 6; minor--) {
        char landmark[PATH_MAX + 32];
        snprintf(landmark, sizeof landmark, "%s/lib/python3.%d/os.py", c->prefix, minor);
        if (is_file(landmark)) {
            snprintf(c->version, sizeof c->version, "3.%d", minor);
            return 0;
        }
    }
    append(why, size, "%s = %s: cannot tell its Python version (no pyvenv.cfg version, no "
           "python3.N in its name, no %s/lib/python3.N/os.py)", c->origin, c->exe, c->prefix);
    return -1;
}

/* dlopen the candidate's libpython with RTLD_GLOBAL; the handle or NULL with `why`. */
static void *open_libpython(const Candidate *c, const char *recorded_lib, char *why, size_t size) {
    char names[6][PATH_MAX + 64];
    int n = 0;
    snprintf(names[n++], sizeof names[0], "%s/lib/libpython%s.so.1.0", c->prefix, c->version);
    snprintf(names[n++], sizeof names[0], "%s/lib/libpython%s.so", c->prefix, c->version);
    if (MULTIARCH[0])
        snprintf(names[n++], sizeof names[0], "%s/lib/%s/libpython%s.so.1.0", c->prefix, MULTIARCH, c->version);
    if (recorded_lib && recorded_lib[0])
        snprintf(names[n++], sizeof names[0], "%s", recorded_lib);
    snprintf(names[n++], sizeof names[0], "libpython%s.so.1.0", c->version);
    for (int i = 0; i < n; i++) {
        if (names[i][0] == '/' && !is_file(names[i])) continue;
        void *h = dlopen(names[i], RTLD_NOW | RTLD_GLOBAL);
        if (!h) continue;
        const char *(*version)(void) = (const char *(*)(void))dlsym(h, "Py_GetVersion");
        char got[16] = "";
        if (version) major_minor(version(), got, sizeof got);
        if (strcmp(got, c->version) == 0) return h;
        dlclose(h);
    }
    append(why, size, "%s = %s (Python %s, installation %s): no libpython%s.so.1.0 in %s/lib, "
           "%s/lib/%s, nor on the loader's path (a C host needs a Python built with a shared "
           "libpython, e.g. --enable-shared, or Debian's libpython%s package)", c->origin, c->exe,
           c->version, c->prefix, c->version, c->prefix, c->prefix, MULTIARCH, c->version);
    return NULL;
}

#define NEED(field, name) \
    do { *(void **)(&py.field) = dlsym(lib, name); \
         if (!py.field) { append(why, size, "%s has no %s", lib_name, name); return -1; } } while (0)

/* Start the interpreter of candidate c in libpython `lib`; 0 or -1 with `why`. */
static int start_python(void *lib, const char *lib_name, const Candidate *c, char *why, size_t size) {
    NEED(IsInitialized, "Py_IsInitialized");
    NEED(SetProgramName, "Py_SetProgramName");
    NEED(InitializeEx, "Py_InitializeEx");
    NEED(SaveThread, "PyEval_SaveThread");
    NEED(GetVersion, "Py_GetVersion");
    NEED(DecodeLocale, "Py_DecodeLocale");
    NEED(ImportModule, "PyImport_ImportModule");
    NEED(CallMethod, "PyObject_CallMethod");
    NEED(SysGetObject, "PySys_GetObject");
    NEED(AsUTF8, "PyUnicode_AsUTF8");
    NEED(DecRef, "Py_DecRef");
    NEED(ErrClear, "PyErr_Clear");
    NEED(None, "_Py_NoneStruct");
    if (py.IsInitialized()) return 0;   /* someone in this process started it already */
    /* Py_Initialize aborts the process when it cannot find the standard library: check first */
    const char *home = getenv("PYTHONHOME");
    char landmark[PATH_MAX + 64];
    snprintf(landmark, sizeof landmark, "%s/lib/python%s/os.py", home && home[0] ? home : c->prefix,
             c->version);
    if (!is_file(landmark)) {
        append(why, size, "%s = %s: no standard library at %s%s", c->origin, c->exe, landmark,
               home && home[0] ? " (from PYTHONHOME)" : "");
        return -1;
    }
    program_name = py.DecodeLocale(c->exe, NULL);
    if (!program_name) {
        append(why, size, "%s = %s: the path cannot be decoded", c->origin, c->exe);
        return -1;
    }
    py.SetProgramName(program_name);
    py.InitializeEx(0);                 /* 0: the host's signal handlers stay */
    if (!py.IsInitialized()) {
        append(why, size, "%s = %s: Py_InitializeEx failed", c->origin, c->exe);
        return -1;
    }
    /* the plant needs numpy and exudyn: say so now rather than as a traceback at instantiation
       (find_spec does not import them: plant/__init__.py picks the Exudyn module first) */
    int missing = 0;
    PyObj *util = py.ImportModule("importlib.util");
    for (const char *const *m = (const char *const[]){ "numpy", "exudyn", NULL }; util && *m; m++) {
        PyObj *spec = py.CallMethod(util, "find_spec", "s", *m);
        if (!spec || spec == py.None) {
            PyObj *prefix = py.SysGetObject("prefix");
            const char *where = prefix ? py.AsUTF8(prefix) : NULL;
            append(why, size, "%s = %s (Python %s, sys.prefix %s) cannot import %s; install the "
                   "plant's dependencies into it (pip install numpy exudyn) or set %s to a Python "
                   "that has them", c->origin, c->exe, c->version, where ? where : "?", *m,
                   PYTHON_VARIABLE);
            missing = 1;
            py.ErrClear();
        }
        if (spec) py.DecRef(spec);
        if (missing) break;
    }
    if (util) py.DecRef(util);
    else py.ErrClear();
    py.SaveThread();                    /* pythonfmu takes the GIL in every call */
    return missing ? -1 : 0;
}

/* pythonfmu's binary keeps its interpreter state (a PyState) in a static shared_ptr. The
   shared_ptr's destructor is an exit handler, and a destructor function of the same library
   (finalizePythonInterpreter, run when the library is finalised) resets that shared_ptr again:
   at exit() without a dlclose -- the library is NODELETE, so dlclose does not unload it -- the
   second one wrote into the freed state, and in a C host that had freed an instance this
   aborted the process at exit ("free(): corrupted unsorted chunks", in libgfortran's
   finaliser). This exit handler, registered after the library was loaded and so run before its
   own, calls finalizePythonInterpreter first, as an unloading would: the state is released once,
   and both later calls find the shared_ptr empty. (The interpreter itself is left running.) */
static void release_pythonfmu_state(void) {
    if (finalize_real) finalize_real();
}

/* Load the interpreter (unless the host runs one) and pythonfmu's binary; 0 or -1. */
static int load(void) {
    char *why = load_error;
    const size_t size = sizeof load_error;
    char dir[PATH_MAX];
    if (own_dir(dir, sizeof dir) != 0) {
        append(why, size, "cannot find the folder of ThrowingArm.so (dladdr failed)");
        return -1;
    }
    int (*host_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (!(host_initialized && host_initialized())) {
        char record[PATH_MAX + 64], recorded_lib[PATH_MAX] = "";
        snprintf(record, sizeof record, "%s/../../resources/%s", dir, HOST_RECORD);
        read_key(record, "libpython", recorded_lib, sizeof recorded_lib);
        Candidate cands[3];
        int n = 0;
        const char *given = getenv(PYTHON_VARIABLE), *venv = getenv("VIRTUAL_ENV");
        append(why, size, "no usable Python for the plant FMU: ");
        if (given && given[0]) {
            cands[n].origin = PYTHON_VARIABLE;
            snprintf(cands[n++].exe, PATH_MAX, "%s", given);
        } else {
            if (venv && venv[0]) {
                cands[n].origin = "VIRTUAL_ENV (the active virtual environment): $VIRTUAL_ENV/bin/python";
                snprintf(cands[n++].exe, PATH_MAX, "%s/bin/python", venv);
            }
            cands[n].origin = "the interpreter the FMU was built with (resources/" HOST_RECORD ")";
            if (read_key(record, "executable", cands[n].exe, PATH_MAX) == 0) n++;
            else append(why, size, "%s names no executable, and neither %s nor VIRTUAL_ENV is "
                        "set", record, PYTHON_VARIABLE);
        }
        int started = 0;
        for (int i = 0; i < n && !started; i++) {
            Candidate *c = &cands[i];
            if (i > 0) append(why, size, "; ");
            if (describe(c, why, size) != 0) continue;
            void *lib = open_libpython(c, recorded_lib, why, size);
            if (!lib) continue;
            char lib_name[PATH_MAX];
            Dl_info info;
            snprintf(lib_name, sizeof lib_name, "libpython%s", c->version);
            if (dladdr(dlsym(lib, "Py_GetVersion"), &info) && info.dli_fname)
                snprintf(lib_name, sizeof lib_name, "%s", info.dli_fname);
            if (start_python(lib, lib_name, c, why, size) != 0) {
                if (py.IsInitialized && py.IsInitialized()) {
                    if (i + 1 < n)
                        append(why, size, " (the next candidate cannot be tried: this interpreter "
                               "stays loaded in the host process)");
                    return -1;          /* a second interpreter cannot be started */
                }
                continue;
            }
            started = 1;
        }
        if (!started) {
            append(why, size, ". Set %s to a Python executable that has numpy and exudyn and a "
                   "shared libpython, or activate a virtual environment of one", PYTHON_VARIABLE);
            return -1;
        }
        why[0] = '\0';
    }
    char path[PATH_MAX + 64];
    snprintf(path, sizeof path, "%s/%s", dir, REAL_LIBRARY);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        append(why, size, "cannot load pythonfmu's binary: %s", dlerror());
        return -1;
    }
#define X(name) \
    *(void **)(&real.name) = dlsym(lib, "fmi2" #name); \
    if (!real.name) { append(why, size, "%s has no fmi2%s", path, #name); return -1; }
    FMI2_FUNCTIONS(X)
#undef X
    *(void **)(&finalize_real) = dlsym(lib, "finalizePythonInterpreter");
    if (finalize_real) atexit(release_pythonfmu_state);
    return 0;
}

/* ---------------------------------------------------------------- instances */
typedef struct {
    fmi2Component real;
    fmi2CallbackFunctions host;     /* what the host gave */
    fmi2CallbackFunctions mine;     /* what pythonfmu gets: our logger, this instance */
    fmi2Status worst;               /* worst status the slave logged during the current call */
    fmi2Boolean logging_on;         /* the host's loggingOn / fmi2SetDebugLogging */
    char **categories;              /* the host's categories (none: all) */
    size_t n_categories;
} Instance;

/* pythonfmu's binary drops every message, errors too, unless debug logging is on; so it always
   gets it on, and the shim filters: warnings and errors always reach the host, other messages
   when the host turned logging on (for its categories, if it named any). */
static int wanted(const Instance *inst, fmi2Status status, fmi2String category) {
    if (status >= fmi2Warning) return 1;
    if (!inst->logging_on) return 0;
    if (inst->n_categories == 0) return 1;
    for (size_t i = 0; i < inst->n_categories; i++)
        if (!strcmp(inst->categories[i], "logAll") || (category && !strcmp(inst->categories[i], category)))
            return 1;
    return 0;
}

static void forward_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                           fmi2String category, fmi2String message, ...) {
    Instance *inst = (Instance *)env;
    if (status > inst->worst) inst->worst = status;
    /* pythonfmu passes the finished text as the message, without arguments */
    if (inst->host.logger && wanted(inst, status, category))
        inst->host.logger(inst->host.componentEnvironment, name, status, category, message);
}

static void free_categories(Instance *inst) {
    for (size_t i = 0; i < inst->n_categories; i++) free(inst->categories[i]);
    free(inst->categories);
    inst->categories = NULL;
    inst->n_categories = 0;
}

/* A message of ours for a printf-style logger: '%' doubled. */
static void log_own(const fmi2CallbackFunctions *f, fmi2String name, fmi2Status status,
                    const char *category, const char *text) {
    if (!f || !f->logger) return;
    size_t n = strlen(text);
    char *safe = (char *)malloc(2 * n + 1);
    if (!safe) {
        f->logger(f->componentEnvironment, name, status, category, "ThrowingArm: out of memory");
        return;
    }
    char *q = safe;
    for (const char *p = text; *p; p++) {
        *q++ = *p;
        if (*p == '%') *q++ = '%';
    }
    *q = '\0';
    f->logger(f->componentEnvironment, name, status, category, safe);
    free(safe);
}

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn) {
    if (!functions) return NULL;
    pthread_mutex_lock(&load_lock);
    if (load_state == 0) load_state = load() == 0 ? 1 : -1;
    int state = load_state;
    pthread_mutex_unlock(&load_lock);
    if (state < 0) {
        char text[ERR_MAX + 32];
        snprintf(text, sizeof text, "ThrowingArm: %s", load_error);
        log_own(functions, instanceName, fmi2Error, "logStatusError", text);
        return NULL;
    }
    Instance *inst = (Instance *)calloc(1, sizeof *inst);
    if (!inst) {
        log_own(functions, instanceName, fmi2Error, "logStatusError", "ThrowingArm: out of memory");
        return NULL;
    }
    inst->host = *functions;
    inst->mine = *functions;
    inst->mine.logger = forward_logger;
    inst->mine.componentEnvironment = inst;
    inst->logging_on = loggingOn;
    inst->real = real.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &inst->mine,
                                  visible, fmi2True);
    if (!inst->real) {
        free(inst);
        return NULL;
    }
    return inst;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    real.FreeInstance(inst->real);
    free_categories(inst);
    free(inst);
}

/* The call, then fmi2Error if the slave logged an error meanwhile and the call says less. */
#define FORWARD(name, ...) \
    Instance *inst = (Instance *)c; \
    if (!inst) return fmi2Error; \
    inst->worst = fmi2OK; \
    fmi2Status s = real.name(inst->real, __VA_ARGS__); \
    if (inst->worst == fmi2Error && s < fmi2Error) s = fmi2Error; \
    return s;
#define FORWARD0(name) \
    Instance *inst = (Instance *)c; \
    if (!inst) return fmi2Error; \
    inst->worst = fmi2OK; \
    fmi2Status s = real.name(inst->real); \
    if (inst->worst == fmi2Error && s < fmi2Error) s = fmi2Error; \
    return s;

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    if (n > 0 && !cat) return fmi2Error;
    char **copy = n ? (char **)calloc(n, sizeof *copy) : NULL;
    if (n && !copy) return fmi2Error;
    for (size_t i = 0; i < n; i++) {
        copy[i] = strdup(cat[i] ? cat[i] : "");
        if (!copy[i]) {
            for (size_t j = 0; j < i; j++) free(copy[j]);
            free(copy);
            return fmi2Error;
        }
    }
    free_categories(inst);
    inst->categories = copy;
    inst->n_categories = n;
    inst->logging_on = on;
    return fmi2OK;          /* pythonfmu's binary keeps logging everything to the shim */
}
FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop) { FORWARD(SetupExperiment, tolDefined, tol, start, stopDefined, stop) }
FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD0(EnterInitializationMode) }
FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD0(ExitInitializationMode) }
FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) { FORWARD0(Terminate) }
FMI2_Export fmi2Status fmi2Reset(fmi2Component c) { FORWARD0(Reset) }
FMI2_Export fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) { FORWARD(GetReal, vr, n, v) }
FMI2_Export fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { FORWARD(GetInteger, vr, n, v) }
FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { FORWARD(GetBoolean, vr, n, v) }
FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { FORWARD(GetString, vr, n, v) }
FMI2_Export fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) { FORWARD(SetReal, vr, n, v) }
FMI2_Export fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { FORWARD(SetInteger, vr, n, v) }
FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { FORWARD(SetBoolean, vr, n, v) }
FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { FORWARD(SetString, vr, n, v) }
FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) { FORWARD(GetFMUstate, st) }
FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) { FORWARD(SetFMUstate, st) }
FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) { FORWARD(FreeFMUstate, st) }
FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *size) { FORWARD(SerializedFMUstateSize, st, size) }
FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[], size_t size) { FORWARD(SerializeFMUstate, st, b, size) }
FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *st) { FORWARD(DeSerializeFMUstate, b, size, st) }
FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz, const fmi2Real du[], fmi2Real dz[]) { FORWARD(GetDirectionalDerivative, u, nu, z, nz, du, dz) }
FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], const fmi2Real v[]) { FORWARD(SetRealInputDerivatives, vr, n, order, v) }
FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], fmi2Real v[]) { FORWARD(GetRealOutputDerivatives, vr, n, order, v) }
FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) { FORWARD(DoStep, t, h, noSetPrior) }
FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD0(CancelStep) }
FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { FORWARD(GetStatus, k, v) }
FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { FORWARD(GetRealStatus, k, v) }
FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { FORWARD(GetIntegerStatus, k, v) }
FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { FORWARD(GetBooleanStatus, k, v) }
FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { FORWARD(GetStringStatus, k, v) }
