/*
 * A minimal FMI 2.0 co-simulation host in C: no fmpy, no Python of its own.
 *
 *   c_host FMU_DIR STOP_TIME STEP VAR [VAR ...]
 *
 * FMU_DIR is an extracted FMU (e.g. MaglevClosedLoop.fmu unzipped). The host reads the GUID,
 * the model identifier and the value references of the Real variables VAR from its
 * modelDescription.xml (a plain text search: enough for the files this project writes),
 * dlopens binaries/linux64/<modelIdentifier>.so, instantiates it, initialises it with its
 * default parameters, calls fmi2DoStep(t, STEP) until STOP_TIME and prints "time,VAR,..." as CSV
 * after every step (values printed with 17 significant digits).
 *
 * The FMUs of this project are pythonfmu FMUs: their library calls into libpython without
 * linking it, so the Python library must be loaded first and its interpreter must find its
 * standard library and numpy/scipy:
 *
 *   LD_PRELOAD=/path/to/libpython3.11.so.1.0 PYTHONHOME=/path/to/python-prefix \
 *   PYTHONPATH=/path/to/site-packages-with-numpy-and-scipy ./c_host FMU_DIR 1.5 0.001 plant.z
 */
#include <dlfcn.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* the FMI 2.0 types this host needs (fmi2TypesPlatform.h / fmi2FunctionTypes.h) */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef const char *fmi2String;
typedef int fmi2Boolean;
typedef double fmi2Real;
typedef unsigned int fmi2ValueReference;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                     const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*Simple)(fmi2Component);
typedef void (*FreeInstance)(fmi2Component);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);

static const char *STATUS[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    (void)env;
    (void)category;
    fprintf(stderr, "[%s] %s: ", status <= fmi2Pending ? STATUS[status] : "?", instance);
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    long n;
    char *text;
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fseek(f, 0, SEEK_SET);
    text = malloc(n + 1);
    if (fread(text, 1, n, f) != (size_t)n) n = 0;
    text[n] = '\0';
    fclose(f);
    return text;
}

/* the value of attribute `attr` in the text from `from` on, copied to out */
static int attribute(const char *from, const char *attr, char *out, size_t size) {
    char key[128];
    const char *p, *q;
    snprintf(key, sizeof key, " %s=\"", attr);
    p = strstr(from, key);
    if (!p) return 0;
    p += strlen(key);
    q = strchr(p, '"');
    if (!q || (size_t)(q - p) >= size) return 0;
    memcpy(out, p, q - p);
    out[q - p] = '\0';
    return 1;
}

/* value reference of the Real variable `name`; -1 if there is none */
static long value_reference(const char *xml, const char *name) {
    char key[512], vr[32];
    const char *p, *end;
    snprintf(key, sizeof key, "<ScalarVariable name=\"%s\"", name);
    p = strstr(xml, key);
    if (!p) return -1;
    end = strstr(p, "</ScalarVariable>");
    if (!attribute(p, "valueReference", vr, sizeof vr) || !end || !strstr(p, "<Real") || strstr(p, "<Real") > end)
        return -1;
    return strtol(vr, NULL, 10);
}

#define CHECK(call, what)                                              \
    do {                                                               \
        fmi2Status s_ = (call);                                        \
        if (s_ > fmi2Warning) {                                        \
            fprintf(stderr, "%s failed with status %s\n", what, STATUS[s_]); \
            return 3;                                                  \
        }                                                              \
    } while (0)

int main(int argc, char **argv) {
    char dir[PATH_MAX], path[PATH_MAX + 256], uri[PATH_MAX + 32], guid[128], id[128];
    char *xml, *cs;
    void *lib;
    fmi2ValueReference *vrs;
    fmi2Real *values, stop, h, t;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c;
    int nvars, i;
    long k, n;

    if (argc < 5) {
        fprintf(stderr, "usage: %s FMU_DIR STOP_TIME STEP VAR [VAR ...]\n", argv[0]);
        return 1;
    }
    if (!realpath(argv[1], dir)) { perror(argv[1]); return 1; }
    stop = atof(argv[2]);
    h = atof(argv[3]);
    nvars = argc - 4;

    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    xml = read_file(path);
    if (!xml) { perror(path); return 1; }
    cs = strstr(xml, "<CoSimulation");
    if (!attribute(xml, "guid", guid, sizeof guid) || !cs || !attribute(cs, "modelIdentifier", id, sizeof id)) {
        fprintf(stderr, "%s: no guid or co-simulation model identifier\n", path);
        return 1;
    }
    vrs = calloc(nvars, sizeof *vrs);
    values = calloc(nvars, sizeof *values);
    for (i = 0; i < nvars; i++) {
        long vr = value_reference(xml, argv[4 + i]);
        if (vr < 0) { fprintf(stderr, "no Real variable %s\n", argv[4 + i]); return 1; }
        vrs[i] = (fmi2ValueReference)vr;
    }

    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 2; }
    Instantiate instantiate = (Instantiate)dlsym(lib, "fmi2Instantiate");
    SetupExperiment setup = (SetupExperiment)dlsym(lib, "fmi2SetupExperiment");
    Simple enter = (Simple)dlsym(lib, "fmi2EnterInitializationMode");
    Simple exit_ = (Simple)dlsym(lib, "fmi2ExitInitializationMode");
    Simple terminate = (Simple)dlsym(lib, "fmi2Terminate");
    FreeInstance free_instance = (FreeInstance)dlsym(lib, "fmi2FreeInstance");
    GetReal get_real = (GetReal)dlsym(lib, "fmi2GetReal");
    DoStep do_step = (DoStep)dlsym(lib, "fmi2DoStep");
    if (!instantiate || !setup || !enter || !exit_ || !terminate || !free_instance || !get_real || !do_step) {
        fprintf(stderr, "%s lacks an FMI 2.0 co-simulation function\n", path);
        return 2;
    }

    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    /* loggingOn: C_HOST_LOGGING=1 (a container FMU then logs every call of its components) */
    c = instantiate(id, fmi2CoSimulation, guid, uri, &callbacks, 0,
                    getenv("C_HOST_LOGGING") && strcmp(getenv("C_HOST_LOGGING"), "1") == 0);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 3; }
    CHECK(setup(c, 0, 0.0, 0.0, 1, stop), "fmi2SetupExperiment");
    CHECK(enter(c), "fmi2EnterInitializationMode");
    CHECK(exit_(c), "fmi2ExitInitializationMode");

    printf("time");
    for (i = 0; i < nvars; i++) printf(",%s", argv[4 + i]);
    printf("\n");
    n = (long)(stop / h + 0.5);
    for (k = 0; k <= n; k++) {
        t = k * h;
        CHECK(get_real(c, vrs, nvars, values), "fmi2GetReal");
        printf("%.17g", t);
        for (i = 0; i < nvars; i++) printf(",%.17g", values[i]);
        printf("\n");
        if (k < n) CHECK(do_step(c, t, h, 1), "fmi2DoStep");
    }
    terminate(c);
    free_instance(c);
    free(xml);
    free(vrs);
    free(values);
    /* Leave without running the exit handlers. pythonfmu 0.7.0's library cannot be unloaded
       (it has STB_GNU_UNIQUE symbols, so dlclose keeps it), and its ELF destructor
       finalizePythonInterpreter, run at exit, reads memory the C++ runtime has already freed
       (valgrind: "Invalid read of size 4 ... finalizePythonInterpreter"); now and then glibc
       then aborts the process ("corrupted double-linked list") after all the work is done. */
    fflush(stdout);
    fflush(stderr);
    _exit(0);
}
