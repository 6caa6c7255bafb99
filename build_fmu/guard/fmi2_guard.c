/*
 * fmi2_guard.c - an FMI 2.0 co-simulation front for pythonfmu 0.7.0's export library.
 *
 * This project's own code (no pythonfmu code): the FMI 2.0 C API written from the
 * standard's types, a front that the host loads as binaries/linux64/<model>.so and
 * that forwards every call to pythonfmu's stock library, shipped beside it as
 * <model>_pythonfmu.so. It mends, in front of the stock binary, what pythonfmu 0.7.0
 * gets wrong (measured here, see build_fmu/guard.py):
 *
 *  - loggingOn = false drops every message, errors included (the stock logger's
 *    first test is its debug-logging flag): the stock instance always gets
 *    loggingOn = true, and this front forwards a message with status fmi2Error or
 *    fmi2Fatal always, any other one only if the host turned logging on (and, with
 *    categories given to fmi2SetDebugLogging, only those categories);
 *  - a Python slave can only answer fmi2OK or fmi2Discard without a crash (an
 *    exception frees its objects twice): a call during which the slave logged an
 *    error returns fmi2Error, one during which it logged a warning fmi2Warning;
 *  - fmi2Get/Set<Type> with a value reference that is not of that type, or out of
 *    range, reaches Python code that raises (and fmi2GetString then reads a NULL
 *    string): refused here with fmi2Error and a message, from the FMU's own table
 *    of value references and types (GUARD_TYPES), without calling the stock;
 *  - the GUID is not checked, nor the FMU type: refused here at fmi2Instantiate;
 *  - the resource location is used as written after "file://", so a percent-
 *    encoded URI (a folder "Modèle" is file:///.../Mod%C3%A8le/...) names no folder
 *    and the stock library crashes: decoded here (RFC 3986 percent-encoding, file:/,
 *    file:/// and file://localhost/ forms), checked, and passed on as a plain path;
 *  - a host without the Python library cannot load the stock binary: this front
 *    loads without it and fmi2Instantiate fails with the loader's message, logged and
 *    printed on stderr (fmpy's container FMU aborts the host as soon as a component's
 *    fmi2Instantiate fails, before any logged message is passed on).
 *
 * Build (build_fmu.guard): cc -shared -fPIC -O2 -DGUARD_CONFIG='"config.h"' ... -ldl,
 * where config.h defines GUARD_GUID, GUARD_STOCK (file name of the stock library)
 * and GUARD_TYPES (one letter per value reference: R, I, B or S).
 *
 * Windows (binaries/win64, cross-compiled with mingw-w64): the same front, with LoadLibrary
 * for dlopen. pythonfmu's win64 library imports python3.dll, which Windows finds in a Python
 * process or on the PATH; without it fmi2Instantiate fails with a message that says so.
 */
#if defined(_WIN32)
#include <windows.h>
#include <io.h>
#define R_OK 4
#define access _access
#else
#define _GNU_SOURCE
#include <dlfcn.h>
#include <unistd.h>
#endif
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include GUARD_CONFIG

/* --- FMI 2.0: the standard's headers (native/fmi/vendor, the ones the native FMUs are built with):
 * the types, the prototypes of the functions this front defines (so the compiler checks each
 * against the standard) and the function types of those it calls in the stock library. */
#include "fmi2Functions.h"

#define EXPORT FMI2_Export

/* --- one instance: the host's callbacks, the stock instance, what was logged --------- */
typedef struct {
    fmi2CallbackFunctions host;      /* the host's callbacks, as given */
    fmi2CallbackFunctions mine;      /* given to the stock instance: logger = guard_logger */
    fmi2Component stock;             /* the stock library's instance */
    char *name;
    int logging_on;                  /* the host's debug logging */
    size_t n_categories;
    char **categories;
    fmi2Status worst;                /* worst status logged during the present call */
} Guard;

static void *stock_lib = NULL;
static char stock_error[1024] = "";

static void guard_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                         fmi2String category, fmi2String message, ...) {
    /* pythonfmu passes the message as it is, with no arguments: forwarded the same way */
    Guard *g = (Guard *)env;
    if (g == NULL) return;
    if (status > g->worst && status != fmi2Pending) g->worst = status;
    int forward = status >= fmi2Error;
    if (!forward && g->logging_on) {
        forward = g->n_categories == 0;
        for (size_t i = 0; !forward && i < g->n_categories; i++)
            forward = category != NULL && strcmp(category, g->categories[i]) == 0;
    }
    if (forward && g->host.logger != NULL)
        g->host.logger(g->host.componentEnvironment, instance ? instance : g->name, status,
                       category ? category : "", message ? message : "");
}

static void guard_log(Guard *g, fmi2Status status, const char *fmt, ...) {
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    /* a message with no conversion left: hosts that format it see it as written */
    for (char *p = buf; *p; p++)
        if (*p == '%') *p = ' ';
    if (g->host.logger != NULL)
        g->host.logger(g->host.componentEnvironment, g->name, status,
                       status >= fmi2Error ? "logStatusError" : "logStatusWarning", buf);
    if (status > g->worst) g->worst = status;
}

/* The status of a call: the stock's, raised to what the slave logged during it. */
static fmi2Status outcome(Guard *g, fmi2Status s) {
    if (g->worst >= fmi2Error && s < fmi2Error) return fmi2Error;
    if (g->worst == fmi2Warning && s == fmi2OK) return fmi2Warning;
    return s;
}

static char *copy_string(const char *text) {
    size_t n = strlen(text) + 1;
    char *out = malloc(n);
    if (out != NULL) memcpy(out, text, n);
    return out;
}

#if defined(_WIN32)
static void *stock_symbol(const char *name) {
    void *p = NULL;
    FARPROC f = stock_lib ? GetProcAddress((HMODULE)stock_lib, name) : NULL;
    memcpy(&p, &f, sizeof p);
    return p;
}

static int load_stock(void) {
    if (stock_lib != NULL) return 1;
    HMODULE self = NULL;
    char path[MAX_PATH + 64];
    if (!GetModuleHandleExA(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS | GET_MODULE_HANDLE_EX_FLAG_UNCHANGED_REFCOUNT,
                            (LPCSTR)(void *)&load_stock, &self) ||
        GetModuleFileNameA(self, path, MAX_PATH) == 0) {
        snprintf(stock_error, sizeof stock_error, "cannot find the folder of the FMU's library");
        return 0;
    }
    char *slash = strrchr(path, '\\');
    size_t dir = slash ? (size_t)(slash - path + 1) : 0;
    snprintf(path + dir, sizeof path - dir, "%s", GUARD_STOCK);
    stock_lib = (void *)LoadLibraryExA(path, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
    if (stock_lib == NULL) {
        unsigned long code = (unsigned long)GetLastError();
        /* pythonfmu's library imports python3.dll: is there one this process can load? */
        HMODULE python = LoadLibraryA("python3.dll");
        if (python != NULL) FreeLibrary(python);
        snprintf(stock_error, sizeof stock_error,
                 "cannot load pythonfmu's library %s: Windows error %lu%s (a pythonfmu FMU needs a "
                 "64-bit Python 3 with numpy and scipy: it runs in a Python process, e.g. fmpy, or in "
                 "a host whose PATH holds that Python's folder with python3.dll; the project's native "
                 "FMUs, *C.fmu and the container MaglevClosedLoopC.fmu, need no Python)",
                 path, code, python == NULL ? ", no python3.dll found" : "");
        return 0;
    }
    return 1;
}
/* not unloaded at DLL detach (FreeLibrary under the loader lock is not allowed): the process's
   exit unloads it */
#else
static void *stock_symbol(const char *name) {
    return stock_lib ? dlsym(stock_lib, name) : NULL;
}

static int load_stock(void) {
    if (stock_lib != NULL) return 1;
    Dl_info info;
    if (!dladdr((void *)&load_stock, &info) || info.dli_fname == NULL) {
        snprintf(stock_error, sizeof stock_error, "cannot find the folder of the FMU's library");
        return 0;
    }
    char path[4096];
    snprintf(path, sizeof path, "%s", info.dli_fname);
    char *slash = strrchr(path, '/');
    size_t dir = slash ? (size_t)(slash - path + 1) : 0;
    snprintf(path + dir, sizeof path - dir, "%s", GUARD_STOCK);
    stock_lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (stock_lib == NULL) {
        const char *why = dlerror();
        snprintf(stock_error, sizeof stock_error,
                 "cannot load pythonfmu's library %s: %s (a pythonfmu FMU runs in a Python "
                 "process, or in a host started with LD_PRELOAD of the libpython it was built for; "
                 "the project's native FMUs, *C.fmu and the container MaglevClosedLoopC.fmu, need "
                 "no Python)",
                 path, why ? why : "unknown error");
        return 0;
    }
    return 1;
}

__attribute__((destructor)) static void unload_stock(void) {
    /* unloaded with this library, as the host would unload the stock library itself */
    if (stock_lib != NULL) dlclose(stock_lib);
    stock_lib = NULL;
}
#endif

/* --- resource location: a file URI to a plain path ---------------------------------- */
static int hex(int c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The local path of a file URI (decoded), or NULL with *why set. Caller frees. */
static char *uri_to_path(const char *uri, const char **why) {
    if (uri == NULL) { *why = "no resource location given"; return NULL; }
    const char *p = uri;
    if (strncmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "///", 3) == 0) p += 2;                    /* file:///path */
        else if (strncmp(p, "//localhost/", 12) == 0) p += 11;    /* file://localhost/path */
        else if (strncmp(p, "//", 2) == 0) { *why = "a file URI with a remote host"; return NULL; }
        /* else file:/path */
    } else if (p[0] != '/' && !(p[0] != '\0' && p[1] == ':')) {
        *why = "not a file URI";
        return NULL;
    }
#if defined(_WIN32)
    if (p[0] == '/' && p[1] != '\0' && p[2] == ':') p++;         /* file:///C:/path: C:/path */
#endif
    size_t n = strlen(p);
    char *out = malloc(n + 1);
    if (out == NULL) { *why = "out of memory"; return NULL; }
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        if (p[i] == '%' && i + 2 < n + 0 && hex(p[i + 1]) >= 0 && hex(p[i + 2]) >= 0) {
            out[k++] = (char)(hex(p[i + 1]) * 16 + hex(p[i + 2]));
            i += 2;
        } else if (p[i] == '%') {
            free(out);
            *why = "a malformed percent-encoding";
            return NULL;
        } else {
            out[k++] = p[i];
        }
    }
    while (k > 1 && out[k - 1] == '/') k--;
    out[k] = '\0';
    return out;
}

static void free_guard(Guard *g) {
    if (g == NULL) return;
    for (size_t i = 0; i < g->n_categories; i++) free(g->categories[i]);
    free(g->categories);
    free(g->name);
    free(g);
}

/* --- the FMI 2.0 functions ------------------------------------------------------------ */
EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation,
                                     const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                     fmi2Boolean loggingOn) {
    if (functions == NULL) return NULL;
    Guard *g = calloc(1, sizeof *g);
    if (g == NULL) return NULL;
    g->host = *functions;
    g->name = copy_string(instanceName ? instanceName : "");
    g->logging_on = loggingOn == fmi2True;
    if (g->name == NULL) { free_guard(g); return NULL; }
    if (fmuType != fmi2CoSimulation) {
        guard_log(g, fmi2Error, "fmi2Instantiate refused: this FMU is for co-simulation only "
                  "(fmuType = %d, fmi2CoSimulation = 1)", (int)fmuType);
        free_guard(g);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, GUARD_GUID) != 0) {
        guard_log(g, fmi2Error, "fmi2Instantiate refused: the GUID '%s' is not this FMU's, '%s' "
                  "(a model description of another FMU or another build?)",
                  fmuGUID ? fmuGUID : "(null)", GUARD_GUID);
        free_guard(g);
        return NULL;
    }
    const char *why = NULL;
    char *path = uri_to_path(fmuResourceLocation, &why);
    if (path == NULL) {
        guard_log(g, fmi2Error, "fmi2Instantiate refused: the resource location '%s' is %s",
                  fmuResourceLocation ? fmuResourceLocation : "(null)", why);
        free_guard(g);
        return NULL;
    }
    size_t n = strlen(path) + 32;
    char *check = malloc(n), *uri = malloc(n);
    if (check == NULL || uri == NULL) { free(check); free(uri); free(path); free_guard(g); return NULL; }
    snprintf(check, n, "%s/slavemodule.txt", path);
#if defined(_WIN32)
    snprintf(uri, n, "file:///%s", path);
    for (char *q = uri; *q; q++)
        if (*q == '\\') *q = '/';
#else
    snprintf(uri, n, "file://%s", path);
#endif
    if (access(check, R_OK) != 0) {
        guard_log(g, fmi2Error, "fmi2Instantiate refused: the resource location '%s' (the folder "
                  "%s) holds no slavemodule.txt: not this FMU's resources folder",
                  fmuResourceLocation, path);
        free(check); free(uri); free(path); free_guard(g);
        return NULL;
    }
    free(check);
    free(path);
    if (!load_stock()) {
        guard_log(g, fmi2Error, "fmi2Instantiate failed: %s", stock_error);
        /* and on stderr: a host (or a container FMU in it, fmpy's aborts right after a failed
           fmi2Instantiate of a component) may never show the logged message; without
           libpython nothing else can tell the user why */
        fprintf(stderr, "%s: fmi2Instantiate failed: %s\n", g->name, stock_error);
        fflush(stderr);
        free(uri); free_guard(g);
        return NULL;
    }
    fmi2InstantiateTYPE *inst = (fmi2InstantiateTYPE *)stock_symbol("fmi2Instantiate");
    if (inst == NULL) {
        guard_log(g, fmi2Error, "fmi2Instantiate failed: pythonfmu's library has no fmi2Instantiate");
        free(uri); free_guard(g);
        return NULL;
    }
    g->mine = *functions;
    g->mine.logger = guard_logger;
    g->mine.componentEnvironment = g;
    g->worst = fmi2OK;
    g->stock = inst(instanceName, fmuType, fmuGUID, uri, &g->mine, visible, fmi2True);
    free(uri);
    if (g->stock == NULL) {
        guard_log(g, fmi2Error, "fmi2Instantiate failed: pythonfmu could not create the Python slave "
                  "(see the messages before this one)");
        free_guard(g);
        return NULL;
    }
    return g;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Guard *g = (Guard *)c;
    if (g == NULL) return;
    fmi2FreeInstanceTYPE *f = (fmi2FreeInstanceTYPE *)stock_symbol("fmi2FreeInstance");
    if (f != NULL && g->stock != NULL) f(g->stock);
    free_guard(g);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[]) {
    Guard *g = (Guard *)c;
    if (g == NULL) return fmi2Error;
    if (nCategories > 0 && categories == NULL) {
        guard_log(g, fmi2Error, "fmi2SetDebugLogging refused: %zu categories but no array", nCategories);
        return fmi2Error;
    }
    for (size_t i = 0; i < g->n_categories; i++) free(g->categories[i]);
    free(g->categories);
    g->categories = NULL;
    g->n_categories = 0;
    g->logging_on = loggingOn == fmi2True;
    if (nCategories > 0) {
        g->categories = calloc(nCategories, sizeof(char *));
        if (g->categories == NULL) return fmi2Error;
        for (size_t i = 0; i < nCategories; i++)
            g->categories[g->n_categories++] = copy_string(categories[i] ? categories[i] : "");
    }
    return fmi2OK;
}

/* Forward a call returning fmi2Status: look the function up (its type: the standard's
 * NAME##TYPE), clear what was logged, call. CALL_STOCK uses the Guard *g of the caller;
 * FORWARD declares it from c first. */
#define CALL_STOCK(NAME, ...)                                                                \
    do {                                                                                     \
        NAME##TYPE *f_ = (NAME##TYPE *)stock_symbol(#NAME);                                  \
        if (f_ == NULL) {                                                                    \
            guard_log(g, fmi2Error, #NAME " is missing from pythonfmu's library");          \
            return fmi2Error;                                                                \
        }                                                                                    \
        g->worst = fmi2OK;                                                                   \
        fmi2Status status_ = f_(g->stock, ##__VA_ARGS__);                                    \
        return outcome(g, status_);                                                          \
    } while (0)

#define FORWARD(NAME, ...)                                                                   \
    Guard *g = (Guard *)c;                                                                   \
    if (g == NULL) return fmi2Error;                                                         \
    CALL_STOCK(NAME, ##__VA_ARGS__);

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    FORWARD(fmi2SetupExperiment, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD(fmi2EnterInitializationMode) }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD(fmi2ExitInitializationMode) }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { FORWARD(fmi2Terminate) }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { FORWARD(fmi2Reset) }
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD(fmi2CancelStep) }

/* The value references' types: refuse a reference of another type before Python sees it. */
static const char TYPES[] = GUARD_TYPES;

static int check_refs(Guard *g, const char *call, char type, const fmi2ValueReference vr[], size_t nvr) {
    static const char *names[] = {"Real", "Integer", "Boolean", "String"};
    const char *want = type == 'R' ? names[0] : type == 'I' ? names[1] : type == 'B' ? names[2] : names[3];
    if (nvr > 0 && vr == NULL) {
        guard_log(g, fmi2Error, "%s refused: %zu value references but no array", call, nvr);
        return 0;
    }
    for (size_t i = 0; i < nvr; i++) {
        size_t n = sizeof TYPES - 1;
        if (vr[i] >= n) {
            guard_log(g, fmi2Error, "%s refused: value reference %u does not exist (this FMU has 0 .. %zu)",
                      call, vr[i], n - 1);
            return 0;
        }
        if (TYPES[vr[i]] != type) {
            char got = TYPES[vr[i]];
            const char *is = got == 'R' ? names[0] : got == 'I' ? names[1] : got == 'B' ? names[2] : names[3];
            guard_log(g, fmi2Error, "%s refused: value reference %u is a%s %s, not a%s %s", call, vr[i],
                      is[0] == 'I' ? "n" : "", is, want[0] == 'I' ? "n" : "", want);
            return 0;
        }
    }
    return 1;
}

#define GETTER(NAME, CTYPE, LETTER, ZERO)                                                    \
    EXPORT fmi2Status NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,       \
                           CTYPE value[]) {                                                  \
        Guard *g = (Guard *)c;                                                               \
        if (g == NULL) return fmi2Error;                                                     \
        g->worst = fmi2OK;                                                                   \
        if (nvr > 0 && value == NULL) {                                                      \
            guard_log(g, fmi2Error, #NAME " refused: no array for the values");              \
            return fmi2Error;                                                                \
        }                                                                                    \
        if (!check_refs(g, #NAME, LETTER, vr, nvr)) {                                        \
            for (size_t i = 0; i < nvr; i++) value[i] = ZERO;                                \
            return fmi2Error;                                                                \
        }                                                                                    \
        if (nvr == 0) return fmi2OK;                                                         \
        CALL_STOCK(NAME, vr, nvr, value);                                           \
    }

#define SETTER(NAME, CTYPE, LETTER)                                                          \
    EXPORT fmi2Status NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,       \
                           const CTYPE value[]) {                                            \
        Guard *g = (Guard *)c;                                                               \
        if (g == NULL) return fmi2Error;                                                     \
        g->worst = fmi2OK;                                                                   \
        if (nvr > 0 && value == NULL) {                                                      \
            guard_log(g, fmi2Error, #NAME " refused: no array of values");                   \
            return fmi2Error;                                                                \
        }                                                                                    \
        if (!check_refs(g, #NAME, LETTER, vr, nvr)) return fmi2Error;                        \
        if (nvr == 0) return fmi2OK;                                                         \
        CALL_STOCK(NAME, vr, nvr, value);                                           \
    }

GETTER(fmi2GetReal, fmi2Real, 'R', 0.0)
GETTER(fmi2GetInteger, fmi2Integer, 'I', 0)
GETTER(fmi2GetBoolean, fmi2Boolean, 'B', fmi2False)
GETTER(fmi2GetString, fmi2String, 'S', "")
SETTER(fmi2SetReal, fmi2Real, 'R')
SETTER(fmi2SetInteger, fmi2Integer, 'I')
SETTER(fmi2SetBoolean, fmi2Boolean, 'B')

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                const fmi2String value[]) {
    Guard *g = (Guard *)c;
    if (g == NULL) return fmi2Error;
    g->worst = fmi2OK;
    if (nvr > 0 && value == NULL) {
        guard_log(g, fmi2Error, "fmi2SetString refused: no array of values");
        return fmi2Error;
    }
    if (!check_refs(g, "fmi2SetString", 'S', vr, nvr)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (value[i] == NULL) {
            guard_log(g, fmi2Error, "fmi2SetString refused: value %zu is a NULL string", i);
            return fmi2Error;
        }
    if (nvr == 0) return fmi2OK;
    CALL_STOCK(fmi2SetString, vr, nvr, value);
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (c != NULL && state == NULL) {
        guard_log((Guard *)c, fmi2Error, "fmi2GetFMUstate refused: no place for the state");
        return fmi2Error;
    }
    FORWARD(fmi2GetFMUstate, state)
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    if (c != NULL && state == NULL) {
        guard_log((Guard *)c, fmi2Error, "fmi2SetFMUstate refused: no state given (NULL)");
        return fmi2Error;
    }
    FORWARD(fmi2SetFMUstate, state)
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (c != NULL && (state == NULL || *state == NULL)) return fmi2OK;   /* nothing to free */
    FORWARD(fmi2FreeFMUstate, state)
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    if (c != NULL && (state == NULL || size == NULL)) {
        guard_log((Guard *)c, fmi2Error, "fmi2SerializedFMUstateSize refused: no state or no size");
        return fmi2Error;
    }
    FORWARD(fmi2SerializedFMUstateSize, state, size)
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    if (c != NULL && (state == NULL || (size > 0 && bytes == NULL))) {
        guard_log((Guard *)c, fmi2Error, "fmi2SerializeFMUstate refused: no state or no buffer");
        return fmi2Error;
    }
    FORWARD(fmi2SerializeFMUstate, state, bytes, size)
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                          fmi2FMUstate *state) {
    if (c != NULL && (state == NULL || (size > 0 && bytes == NULL))) {
        guard_log((Guard *)c, fmi2Error, "fmi2DeSerializeFMUstate refused: no bytes or no place for the state");
        return fmi2Error;
    }
    FORWARD(fmi2DeSerializeFMUstate, bytes, size, state)
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference z[], size_t nz,
                                               const fmi2Real dv[], fmi2Real dz[]) {
    Guard *g = (Guard *)c;
    if (g == NULL) return fmi2Error;
    guard_log(g, fmi2Error, "fmi2GetDirectionalDerivative is not supported by this FMU "
              "(providesDirectionalDerivative is false)");
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return fmi2Error;
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                              const fmi2Integer order[], const fmi2Real value[]) {
    Guard *g = (Guard *)c;
    if (g == NULL) return fmi2Error;
    guard_log(g, fmi2Error, "fmi2SetRealInputDerivatives is not supported by this FMU "
              "(canInterpolateInputs is false)");
    (void)vr; (void)nvr; (void)order; (void)value;
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                               const fmi2Integer order[], fmi2Real value[]) {
    Guard *g = (Guard *)c;
    if (g == NULL) return fmi2Error;
    guard_log(g, fmi2Error, "fmi2GetRealOutputDerivatives is not supported by this FMU "
              "(maxOutputDerivativeOrder is 0)");
    (void)vr; (void)nvr; (void)order; (void)value;
    return fmi2Error;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    FORWARD(fmi2DoStep, t, h, noSetPrior)
}

#define STATUS(NAME, CTYPE)                                                                  \
    EXPORT fmi2Status NAME(fmi2Component c, const fmi2StatusKind kind, CTYPE *value) {       \
        if (c != NULL && value == NULL) {                                                    \
            guard_log((Guard *)c, fmi2Error, #NAME " refused: no place for the value");      \
            return fmi2Error;                                                                \
        }                                                                                    \
        FORWARD(NAME, kind, value)                                                  \
    }
STATUS(fmi2GetStatus, fmi2Status)
STATUS(fmi2GetRealStatus, fmi2Real)
STATUS(fmi2GetIntegerStatus, fmi2Integer)
STATUS(fmi2GetBooleanStatus, fmi2Boolean)
STATUS(fmi2GetStringStatus, fmi2String)
