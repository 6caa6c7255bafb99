/*
 * The closed loop of the three native FMUs in a C process: no Python, no fmpy, no environment.
 *
 *   native_loop PLANT_DIR CONTROLLER_DIR DISTURBANCE_DIR STOP_TIME STEP [options] [inst.var=value ...]
 *
 * Each *_DIR is an extracted native FMU, FMI 2.0 (MaglevPlantC.fmu, MaglevControllerC.fmu,
 * LinearMotorDisturbanceC.fmu unzipped) or FMI 3.0 (MaglevPlantC3.fmu, ...), each FMU either.
 * The host reads each modelDescription.xml (version, GUID or token, model identifier, value
 * references: fmu_loader.c), dlopens the binary of the platform it was compiled for
 * (binaries/linux64 or binaries/x86_64-linux; compiled for aarch64: binaries/aarch64-linux;
 * FMI 3.0 without Event Mode, as a plain co-simulation host), sets the given parameters and
 * inputs (inst is plant, controller or disturbance; Integer variables are recognised),
 * initialises, and steps the FMUs
 * Gauss-Seidel as the project's master does (disturbance, controller, plant at each
 * communication point, each getting the values its predecessors just computed; the wiring of
 * docs/interface.md).
 *
 * Build: cc -std=c99 -O2 -Inative/fmi/vendor -o native_loop examples/c_host/native_loop.c
 *        examples/c_host/fmu_loader.c -ldl   (build_fmu.c_host.compile_host does this)
 * For Windows: x86_64-w64-mingw32-gcc, no -ldl (LoadLibrary); it loads binaries/win64 or
 * binaries/x86_64-windows and runs under wine.
 *
 * Statically linked with the FMUs' sources: compile with -DNATIVE_LOOP_STATIC=2 (or 3, the FMI
 * version) -DFMU_LOADER_STATIC, and link the objects of the three FMUs' sources/, each compiled
 * with FMI2_FUNCTION_PREFIX (FMI3_FUNCTION_PREFIX) = plant_, controller_, disturbance_. The host
 * then calls plant_fmi2DoStep, ... and still reads each *_DIR's modelDescription.xml
 * (build_fmu.c_host.link_static does this).
 *
 * Options:
 *   --every N     print a CSV row every N steps (default 1; 0: none) to stdout: time, the plant's
 *                 gaps and currents, the controller's voltages
 *   --bad-calls   first make calls a host must not make (NULL pointers, unknown value references,
 *                 wrong call order, a wrong GUID, corrupt FMU state bytes) and check that each is
 *                 refused with an error status (exit 4 if one is not)
 *   --state       halfway, take the FMU states, serialise them, restore them into fresh
 *                 instances and go on with those (the results must not change)
 *
 * At the end it prints to stderr: "libpython mapped: yes/no" (from /proc/self/maps), the
 * resident memory after the first tenth of the run and at the end, the wall time and the
 * real-time factor. Exit 0 on success, 3 if an FMU refused a call of the loop, 5 if a Python
 * library is mapped in the process.
 */
#define _DEFAULT_SOURCE
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#if defined(_WIN32)
#define PSAPI_VERSION 2
#include <windows.h>
#include <psapi.h>
#include <tlhelp32.h>
#endif

#include "fmu_loader.h"

/* One FMU: its files and, for its FMI version, the calls this host makes. */
typedef struct {
    FmuFiles files;
    const char *inst;
    void *c;
    struct {
        fmi2InstantiateTYPE *instantiate;
        fmi2FreeInstanceTYPE *freeInstance;
        fmi2SetupExperimentTYPE *setupExperiment;
        fmi2EnterInitializationModeTYPE *enterInit;
        fmi2ExitInitializationModeTYPE *exitInit;
        fmi2TerminateTYPE *terminate;
        fmi2GetRealTYPE *getReal;
        fmi2SetRealTYPE *setReal;
        fmi2SetIntegerTYPE *setInteger;
        fmi2GetStringTYPE *getString;
        fmi2DoStepTYPE *doStep;
        fmi2GetFMUstateTYPE *getState;
        fmi2SetFMUstateTYPE *setState;
        fmi2FreeFMUstateTYPE *freeState;
        fmi2SerializedFMUstateSizeTYPE *stateSize;
        fmi2SerializeFMUstateTYPE *serialize;
        fmi2DeSerializeFMUstateTYPE *deserialize;
    } v2;
    struct {
        fmi3InstantiateCoSimulationTYPE *instantiate;
        fmi3InstantiateModelExchangeTYPE *instantiateME;
        fmi3FreeInstanceTYPE *freeInstance;
        fmi3EnterInitializationModeTYPE *enterInit;
        fmi3ExitInitializationModeTYPE *exitInit;
        fmi3TerminateTYPE *terminate;
        fmi3GetFloat64TYPE *getReal;
        fmi3SetFloat64TYPE *setReal;
        fmi3SetInt32TYPE *setInteger;
        fmi3GetStringTYPE *getString;
        fmi3DoStepTYPE *doStep;
        fmi3GetFMUStateTYPE *getState;
        fmi3SetFMUStateTYPE *setState;
        fmi3FreeFMUStateTYPE *freeState;
        fmi3SerializedFMUStateSizeTYPE *stateSize;
        fmi3SerializeFMUStateTYPE *serialize;
        fmi3DeserializeFMUStateTYPE *deserialize;
    } v3;
} Fmu;

#define SYM(v, field, name)                                                  \
    do {                                                                     \
        *(void **)(&f->v.field) = fmu_symbol(&f->files, name);               \
        if (!f->v.field) return 0;                                           \
    } while (0)

#if defined(NATIVE_LOOP_STATIC)
/* The FMI functions of the three FMUs linked in, declared by their function types. */
#if NATIVE_LOOP_STATIC == 2
#define DECLARE(p)                                                                              \
    fmi2InstantiateTYPE p##fmi2Instantiate; fmi2FreeInstanceTYPE p##fmi2FreeInstance;           \
    fmi2SetupExperimentTYPE p##fmi2SetupExperiment;                                             \
    fmi2EnterInitializationModeTYPE p##fmi2EnterInitializationMode;                             \
    fmi2ExitInitializationModeTYPE p##fmi2ExitInitializationMode; fmi2TerminateTYPE p##fmi2Terminate; \
    fmi2GetRealTYPE p##fmi2GetReal; fmi2SetRealTYPE p##fmi2SetReal; fmi2SetIntegerTYPE p##fmi2SetInteger; \
    fmi2GetStringTYPE p##fmi2GetString; fmi2DoStepTYPE p##fmi2DoStep;                           \
    fmi2GetFMUstateTYPE p##fmi2GetFMUstate; fmi2SetFMUstateTYPE p##fmi2SetFMUstate;             \
    fmi2FreeFMUstateTYPE p##fmi2FreeFMUstate; fmi2SerializedFMUstateSizeTYPE p##fmi2SerializedFMUstateSize; \
    fmi2SerializeFMUstateTYPE p##fmi2SerializeFMUstate; fmi2DeSerializeFMUstateTYPE p##fmi2DeSerializeFMUstate;
#define BIND(f, p)                                                                              \
    do {                                                                                        \
        f->v2.instantiate = p##fmi2Instantiate; f->v2.freeInstance = p##fmi2FreeInstance;       \
        f->v2.setupExperiment = p##fmi2SetupExperiment; f->v2.enterInit = p##fmi2EnterInitializationMode; \
        f->v2.exitInit = p##fmi2ExitInitializationMode; f->v2.terminate = p##fmi2Terminate;    \
        f->v2.getReal = p##fmi2GetReal; f->v2.setReal = p##fmi2SetReal;                         \
        f->v2.setInteger = p##fmi2SetInteger; f->v2.getString = p##fmi2GetString;              \
        f->v2.doStep = p##fmi2DoStep; f->v2.getState = p##fmi2GetFMUstate;                      \
        f->v2.setState = p##fmi2SetFMUstate; f->v2.freeState = p##fmi2FreeFMUstate;            \
        f->v2.stateSize = p##fmi2SerializedFMUstateSize; f->v2.serialize = p##fmi2SerializeFMUstate; \
        f->v2.deserialize = p##fmi2DeSerializeFMUstate;                                         \
    } while (0)
#else
#define DECLARE(p)                                                                              \
    fmi3InstantiateCoSimulationTYPE p##fmi3InstantiateCoSimulation;                             \
    fmi3InstantiateModelExchangeTYPE p##fmi3InstantiateModelExchange;                           \
    fmi3FreeInstanceTYPE p##fmi3FreeInstance; fmi3EnterInitializationModeTYPE p##fmi3EnterInitializationMode; \
    fmi3ExitInitializationModeTYPE p##fmi3ExitInitializationMode; fmi3TerminateTYPE p##fmi3Terminate; \
    fmi3GetFloat64TYPE p##fmi3GetFloat64; fmi3SetFloat64TYPE p##fmi3SetFloat64;                 \
    fmi3SetInt32TYPE p##fmi3SetInt32; fmi3GetStringTYPE p##fmi3GetString; fmi3DoStepTYPE p##fmi3DoStep; \
    fmi3GetFMUStateTYPE p##fmi3GetFMUState; fmi3SetFMUStateTYPE p##fmi3SetFMUState;             \
    fmi3FreeFMUStateTYPE p##fmi3FreeFMUState; fmi3SerializedFMUStateSizeTYPE p##fmi3SerializedFMUStateSize; \
    fmi3SerializeFMUStateTYPE p##fmi3SerializeFMUState; fmi3DeserializeFMUStateTYPE p##fmi3DeserializeFMUState;
#define BIND(f, p)                                                                              \
    do {                                                                                        \
        f->v3.instantiate = p##fmi3InstantiateCoSimulation;                                     \
        f->v3.instantiateME = p##fmi3InstantiateModelExchange; f->v3.freeInstance = p##fmi3FreeInstance; \
        f->v3.enterInit = p##fmi3EnterInitializationMode; f->v3.exitInit = p##fmi3ExitInitializationMode; \
        f->v3.terminate = p##fmi3Terminate; f->v3.getReal = p##fmi3GetFloat64;                  \
        f->v3.setReal = p##fmi3SetFloat64; f->v3.setInteger = p##fmi3SetInt32;                  \
        f->v3.getString = p##fmi3GetString; f->v3.doStep = p##fmi3DoStep;                       \
        f->v3.getState = p##fmi3GetFMUState; f->v3.setState = p##fmi3SetFMUState;               \
        f->v3.freeState = p##fmi3FreeFMUState; f->v3.stateSize = p##fmi3SerializedFMUStateSize; \
        f->v3.serialize = p##fmi3SerializeFMUState; f->v3.deserialize = p##fmi3DeserializeFMUState; \
    } while (0)
#endif
DECLARE(plant_)
DECLARE(controller_)
DECLARE(disturbance_)

static int load(Fmu *f, const char *inst, const char *dir)
{
    if (!fmu_open(&f->files, dir)) return 0;
    f->inst = inst;
    if (f->files.version != NATIVE_LOOP_STATIC) {
        fprintf(stderr, "%s: an FMI %d.0 FMU; this program links FMI %d.0 ones\n", dir, f->files.version,
                NATIVE_LOOP_STATIC);
        return 0;
    }
    if (strcmp(inst, "plant") == 0) BIND(f, plant_);
    else if (strcmp(inst, "controller") == 0) BIND(f, controller_);
    else BIND(f, disturbance_);
    return 1;
}
#else
static int load(Fmu *f, const char *inst, const char *dir)
{
    if (!fmu_open(&f->files, dir)) return 0;
    f->inst = inst;
    if (f->files.version == 2) {
        SYM(v2, instantiate, "fmi2Instantiate");
        SYM(v2, freeInstance, "fmi2FreeInstance");
        SYM(v2, setupExperiment, "fmi2SetupExperiment");
        SYM(v2, enterInit, "fmi2EnterInitializationMode");
        SYM(v2, exitInit, "fmi2ExitInitializationMode");
        SYM(v2, terminate, "fmi2Terminate");
        SYM(v2, getReal, "fmi2GetReal");
        SYM(v2, setReal, "fmi2SetReal");
        SYM(v2, setInteger, "fmi2SetInteger");
        SYM(v2, getString, "fmi2GetString");
        SYM(v2, doStep, "fmi2DoStep");
        SYM(v2, getState, "fmi2GetFMUstate");
        SYM(v2, setState, "fmi2SetFMUstate");
        SYM(v2, freeState, "fmi2FreeFMUstate");
        SYM(v2, stateSize, "fmi2SerializedFMUstateSize");
        SYM(v2, serialize, "fmi2SerializeFMUstate");
        SYM(v2, deserialize, "fmi2DeSerializeFMUstate");
    } else {
        SYM(v3, instantiate, "fmi3InstantiateCoSimulation");
        SYM(v3, instantiateME, "fmi3InstantiateModelExchange");
        SYM(v3, freeInstance, "fmi3FreeInstance");
        SYM(v3, enterInit, "fmi3EnterInitializationMode");
        SYM(v3, exitInit, "fmi3ExitInitializationMode");
        SYM(v3, terminate, "fmi3Terminate");
        SYM(v3, getReal, "fmi3GetFloat64");
        SYM(v3, setReal, "fmi3SetFloat64");
        SYM(v3, setInteger, "fmi3SetInt32");
        SYM(v3, getString, "fmi3GetString");
        SYM(v3, doStep, "fmi3DoStep");
        SYM(v3, getState, "fmi3GetFMUState");
        SYM(v3, setState, "fmi3SetFMUState");
        SYM(v3, freeState, "fmi3FreeFMUState");
        SYM(v3, stateSize, "fmi3SerializedFMUStateSize");
        SYM(v3, serialize, "fmi3SerializeFMUState");
        SYM(v3, deserialize, "fmi3DeserializeFMUState");
    }
    return 1;
}
#endif

static long value_reference(const Fmu *f, const char *name, int *integer)
{
    FmuType type;
    long vr = fmu_value_reference(&f->files, name, &type);
    *integer = type == FMU_INTEGER;
    return vr;
}

/* The calls of the loop, for either FMI version (FMI 2.0 and 3.0 statuses share their values). */

static const fmi2CallbackFunctions CALLBACKS = {fmu_log2, calloc, free, NULL, NULL};

static void *instantiate_with(Fmu *f, const char *token)
{
    char where[3 * PATH_MAX + 32];
    if (f->files.version == 2) {
        fmu_resource_uri(&f->files, where, sizeof where);
        return f->v2.instantiate(f->inst, fmi2CoSimulation, token, where, &CALLBACKS, fmi2False, fmi2False);
    }
    fmu_resource_path(&f->files, where, sizeof where);     /* FMI 3.0: a path */
    return f->v3.instantiate(f->inst, token, where, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0,
                             (fmi3InstanceEnvironment)f->inst, fmu_log3, NULL);
}

static void *instantiate(Fmu *f) { return instantiate_with(f, f->files.token); }

static void *instantiate_model_exchange(Fmu *f)
{
    if (f->files.version == 2)
        return f->v2.instantiate(f->inst, fmi2ModelExchange, f->files.token, "file:///", &CALLBACKS, 0, 0);
    return f->v3.instantiateME(f->inst, f->files.token, "/", fmi3False, fmi3False,
                               (fmi3InstanceEnvironment)f->inst, fmu_log3);
}

static void free_instance(Fmu *f, void *c)
{
    if (f->files.version == 2) f->v2.freeInstance(c);
    else f->v3.freeInstance(c);
}

static int enter_init(Fmu *f, double stop)
{
    if (f->files.version == 3) return (int)f->v3.enterInit(f->c, fmi3False, 0.0, 0.0, fmi3True, stop);
    {
        int s = f->v2.setupExperiment(f->c, fmi2False, 0.0, 0.0, fmi2True, stop);
        return s > (int)fmi2Warning ? s : (int)f->v2.enterInit(f->c);
    }
}

static int exit_init(Fmu *f, void *c)
{
    return f->files.version == 2 ? (int)f->v2.exitInit(c) : (int)f->v3.exitInit(c);
}

static int terminate(Fmu *f)
{
    return f->files.version == 2 ? (int)f->v2.terminate(f->c) : (int)f->v3.terminate(f->c);
}

static int do_step(Fmu *f, void *c, double t, double h)
{
    fmi3Boolean event = fmi3False, stop = fmi3False, early = fmi3False;
    fmi3Float64 last = t;
    if (f->files.version == 2) return (int)f->v2.doStep(c, t, h, fmi2True);
    return (int)f->v3.doStep(c, t, h, fmi3True, &event, &stop, &early, &last);
}

static int get_real(Fmu *f, void *c, const unsigned *vr, size_t n, double *v)
{
    return f->files.version == 2 ? (int)f->v2.getReal(c, vr, n, v) : (int)f->v3.getReal(c, vr, n, v, n);
}

static int set_real(Fmu *f, void *c, const unsigned *vr, size_t n, const double *v)
{
    return f->files.version == 2 ? (int)f->v2.setReal(c, vr, n, v) : (int)f->v3.setReal(c, vr, n, v, n);
}

static int set_integer(Fmu *f, const unsigned *vr, size_t n, const int *v)
{
    return f->files.version == 2 ? (int)f->v2.setInteger(f->c, vr, n, v)
                                 : (int)f->v3.setInteger(f->c, vr, n, v, n);
}

static int get_string(Fmu *f, void *c, const unsigned *vr, size_t n, const char **v)
{
    return f->files.version == 2 ? (int)f->v2.getString(c, vr, n, v) : (int)f->v3.getString(c, vr, n, v, n);
}

static int get_state(Fmu *f, void *c, void **st)
{
    return f->files.version == 2 ? (int)f->v2.getState(c, st) : (int)f->v3.getState(c, st);
}

static int set_state(Fmu *f, void *c, void *st)
{
    return f->files.version == 2 ? (int)f->v2.setState(c, st) : (int)f->v3.setState(c, st);
}

static int free_state(Fmu *f, void **st)
{
    return f->files.version == 2 ? (int)f->v2.freeState(f->c, st) : (int)f->v3.freeState(f->c, st);
}

static int state_size(Fmu *f, void *st, size_t *n)
{
    return f->files.version == 2 ? (int)f->v2.stateSize(f->c, st, n) : (int)f->v3.stateSize(f->c, st, n);
}

static int serialize(Fmu *f, void *st, void *bytes, size_t n)
{
    return f->files.version == 2 ? (int)f->v2.serialize(f->c, st, bytes, n)
                                 : (int)f->v3.serialize(f->c, st, bytes, n);
}

static int deserialize(Fmu *f, void *c, const void *bytes, size_t n, void **st)
{
    return f->files.version == 2 ? (int)f->v2.deserialize(c, bytes, n, st)
                                 : (int)f->v3.deserialize(c, bytes, n, st);
}

/* Is a Python library mapped into this process? */
#if defined(_WIN32)
static int python_mapped(void)
{
    MODULEENTRY32 m;
    int found = 0;
    HANDLE snap = CreateToolhelp32Snapshot(TH32CS_SNAPMODULE, 0);
    if (snap == INVALID_HANDLE_VALUE) return -1;
    m.dwSize = sizeof m;
    if (Module32First(snap, &m)) do {
        if (_strnicmp(m.szModule, "python", 6) == 0) found = 1;
    } while (Module32Next(snap, &m));
    CloseHandle(snap);
    return found;
}

static long rss_kb(void)
{
    PROCESS_MEMORY_COUNTERS c;
    if (!GetProcessMemoryInfo(GetCurrentProcess(), &c, sizeof c)) return -1;
    return (long)(c.WorkingSetSize / 1024);
}

static double now(void)
{
    LARGE_INTEGER t, f;
    QueryPerformanceCounter(&t);
    QueryPerformanceFrequency(&f);
    return (double)t.QuadPart / (double)f.QuadPart;
}
#else
static int python_mapped(void)
{
    char line[4096];
    int found = 0;
    FILE *f = fopen("/proc/self/maps", "r");
    if (!f) return -1;
    while (fgets(line, sizeof line, f))
        if (strstr(line, "libpython")) found = 1;
    fclose(f);
    return found;
}

static long rss_kb(void)
{
    long pages = 0, rss = 0;
    FILE *f = fopen("/proc/self/statm", "r");
    if (!f) return -1;
    if (fscanf(f, "%ld %ld", &pages, &rss) != 2) rss = -1;
    fclose(f);
    return rss * 4;
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
#endif

/* calls a host must not make: each must come back with an error status, none may crash */
static int bad_calls(Fmu *f)
{
    unsigned bad_vr = 100000, vr0 = 0;
    double r = 0.0;
    const char *s = NULL;
    void *st = NULL, *c;
    unsigned char junk[64];
    int failures = 0;
    fmu_quiet_errors = 1;
#define EXPECT_ERROR(call)                                                             \
    if ((call) < fmi2Error) { fprintf(stderr, "%s: not refused: %s\n", f->inst, #call); failures++; }
    if ((c = instantiate_with(f, "{wrong-token}")) != NULL) {
        fprintf(stderr, "%s: a wrong %s was accepted\n", f->inst, f->files.version == 2 ? "GUID" : "token");
        free_instance(f, c);
        failures++;
    }
    if ((c = instantiate_model_exchange(f)) != NULL) {
        fprintf(stderr, "%s: model exchange was accepted\n", f->inst);
        free_instance(f, c);
        failures++;
    }
    c = instantiate(f);
    if (!c) return 1;
    EXPECT_ERROR(do_step(f, c, 0.0, 1e-3))                        /* before initialisation */
    EXPECT_ERROR(exit_init(f, c))                                  /* not in initialisation mode */
    EXPECT_ERROR(get_real(f, c, &vr0, 1, &r))                      /* instantiated: no get */
    EXPECT_ERROR(set_real(f, c, &bad_vr, 1, &r))                   /* unknown value reference */
    EXPECT_ERROR(set_real(f, c, NULL, 1, &r))                      /* NULL pointers */
    EXPECT_ERROR(set_real(f, c, &vr0, 1, NULL))
    EXPECT_ERROR(get_string(f, c, &vr0, 1, &s))                    /* no String variables */
    EXPECT_ERROR(get_state(f, c, NULL))
    EXPECT_ERROR(set_state(f, c, NULL))
    memset(junk, 0x5a, sizeof junk);
    EXPECT_ERROR(deserialize(f, c, junk, sizeof junk, &st))        /* not a state */
    EXPECT_ERROR(deserialize(f, c, NULL, 10, &st))
    {
        double nan = strtod("nan", NULL);
        int integer;
        long in = -1;
        const char *inputs[] = {"e1", "gap1", NULL};
        int k;
        for (k = 0; inputs[k] && in < 0; k++) in = value_reference(f, inputs[k], &integer);
        if (in >= 0) {
            unsigned v = (unsigned)in;
            EXPECT_ERROR(set_real(f, c, &v, 1, &nan))              /* a NaN input */
        }
    }
    free_instance(f, c);
    fmu_quiet_errors = 0;
    return failures;
}

/* move an instance's state into a fresh instance through bytes */
static int move_state(Fmu *f)
{
    void *st = NULL, *st2 = NULL, *fresh;
    size_t n = 0;
    unsigned char *bytes;
    FMU_CHECK(get_state(f, f->c, &st), "GetFMUState");
    FMU_CHECK(state_size(f, st, &n), "SerializedFMUStateSize");
    bytes = malloc(n);
    if (!bytes) return 3;
    FMU_CHECK(serialize(f, st, bytes, n), "SerializeFMUState");
    FMU_CHECK(free_state(f, &st), "FreeFMUState");
    free_instance(f, f->c);
    fresh = instantiate(f);
    if (!fresh) { free(bytes); return 3; }
    f->c = fresh;
    FMU_CHECK(deserialize(f, f->c, bytes, n, &st2), "DeserializeFMUState");
    FMU_CHECK(set_state(f, f->c, st2), "SetFMUState");
    FMU_CHECK(free_state(f, &st2), "FreeFMUState");
    free(bytes);
    return 0;
}

int main(int argc, char **argv)
{
    Fmu fmus[3];
    Fmu *plant = &fmus[0], *ctrl = &fmus[1], *dist = &fmus[2];
    const char *names[3] = {"plant", "controller", "disturbance"};
    /* the wiring: plant.gap_k, plant.i_k -> controller; controller.e_k -> plant; disturbance -> plant */
    const char *pl_out[8] = {"gap1", "gap2", "gap3", "gap4", "i1", "i2", "i3", "i4"};
    const char *ct_in[8] = {"gap1", "gap2", "gap3", "gap4", "i1", "i2", "i3", "i4"};
    const char *ct_out[4] = {"e1", "e2", "e3", "e4"};
    const char *dist_out[6] = {"F_z", "T_alpha", "T_beta", "m_load", "x_load", "y_load"};
    unsigned vr_pl_out[8], vr_ct_in[8], vr_ct_out[4], vr_pl_e[4], vr_d_out[6], vr_pl_d[6];
    double y_pl[8], y_ct[4], y_d[6], stop, h, t, t0, wall;
    long every = 1, n_steps, k, rss_early = -1, rss_end;
    int i, integer, bad = 0, state_move = 0, mapped;

    if (argc < 6) {
        fprintf(stderr, "usage: %s PLANT_DIR CONTROLLER_DIR DISTURBANCE_DIR STOP_TIME STEP [--every N] "
                        "[--bad-calls] [--state] [inst.var=value ...]\n", argv[0]);
        return 1;
    }
    memset(fmus, 0, sizeof fmus);
    for (i = 0; i < 3; i++)
        if (!load(&fmus[i], names[i], argv[1 + i])) return 1;
    stop = strtod(argv[4], NULL);
    h = strtod(argv[5], NULL);
    if (!(h > 0.0) || !(stop >= 0.0)) { fprintf(stderr, "STOP_TIME >= 0 and STEP > 0, please\n"); return 1; }

    for (i = 0; i < 8; i++) {
        vr_pl_out[i] = (unsigned)value_reference(plant, pl_out[i], &integer);
        vr_ct_in[i] = (unsigned)value_reference(ctrl, ct_in[i], &integer);
    }
    for (i = 0; i < 4; i++) {
        vr_ct_out[i] = (unsigned)value_reference(ctrl, ct_out[i], &integer);
        vr_pl_e[i] = (unsigned)value_reference(plant, ct_out[i], &integer);
    }
    for (i = 0; i < 6; i++) {
        vr_d_out[i] = (unsigned)value_reference(dist, dist_out[i], &integer);
        vr_pl_d[i] = (unsigned)value_reference(plant, dist_out[i], &integer);
    }

    for (i = 6; i < argc; i++) {
        if (strcmp(argv[i], "--every") == 0 && i + 1 < argc) every = strtol(argv[++i], NULL, 10);
        else if (strcmp(argv[i], "--bad-calls") == 0) bad = 1;
        else if (strcmp(argv[i], "--state") == 0) state_move = 1;
    }
    if (bad) {
        int failures = 0;
        for (i = 0; i < 3; i++) failures += bad_calls(&fmus[i]);
        if (failures) { fprintf(stderr, "%d bad calls were not refused\n", failures); return 4; }
        fprintf(stderr, "bad calls: all refused\n");
    }

    for (i = 0; i < 3; i++) {
        fmus[i].c = instantiate(&fmus[i]);
        if (!fmus[i].c) { fprintf(stderr, "%s: instantiation failed\n", names[i]); return 3; }
        FMU_CHECK(enter_init(&fmus[i], stop), "EnterInitializationMode");
    }
    /* parameters and inputs: inst.var=value */
    for (i = 6; i < argc; i++) {
        char inst[64], var[128];
        const char *eq = strchr(argv[i], '='), *dot = strchr(argv[i], '.');
        int j, found = 0;
        if (argv[i][0] == '-') { if (strcmp(argv[i], "--every") == 0) i++; continue; }
        if (!eq || !dot || dot > eq || (size_t)(dot - argv[i]) >= sizeof inst || (size_t)(eq - dot - 1) >= sizeof var) {
            fprintf(stderr, "not inst.var=value: %s\n", argv[i]);
            return 1;
        }
        memcpy(inst, argv[i], (size_t)(dot - argv[i]));
        inst[dot - argv[i]] = '\0';
        memcpy(var, dot + 1, (size_t)(eq - dot - 1));
        var[eq - dot - 1] = '\0';
        for (j = 0; j < 3; j++)
            if (strcmp(inst, names[j]) == 0) {
                long v = value_reference(&fmus[j], var, &integer);
                unsigned vr = (unsigned)v;
                found = 1;
                if (v < 0) { fprintf(stderr, "%s has no variable %s\n", inst, var); return 1; }
                if (integer) {
                    int x = (int)strtol(eq + 1, NULL, 10);
                    FMU_CHECK(set_integer(&fmus[j], &vr, 1, &x), argv[i]);
                } else {
                    double x = strtod(eq + 1, NULL);
                    FMU_CHECK(set_real(&fmus[j], fmus[j].c, &vr, 1, &x), argv[i]);
                }
            }
        if (!found) { fprintf(stderr, "no instance %s (plant, controller, disturbance)\n", inst); return 1; }
    }
    for (i = 0; i < 3; i++) FMU_CHECK(exit_init(&fmus[i], fmus[i].c), "ExitInitializationMode");

    /* initial exchange, then Gauss-Seidel: disturbance, controller, plant */
    FMU_CHECK(get_real(dist, dist->c, vr_d_out, 6, y_d), "disturbance get");
    FMU_CHECK(set_real(plant, plant->c, vr_pl_d, 6, y_d), "plant set");
    FMU_CHECK(get_real(plant, plant->c, vr_pl_out, 8, y_pl), "plant get");
    FMU_CHECK(set_real(ctrl, ctrl->c, vr_ct_in, 8, y_pl), "controller set");
    FMU_CHECK(get_real(ctrl, ctrl->c, vr_ct_out, 4, y_ct), "controller get");
    FMU_CHECK(set_real(plant, plant->c, vr_pl_e, 4, y_ct), "plant set");
    if (every > 0) {
        printf("time,plant.gap1,plant.gap2,plant.gap3,plant.gap4,plant.i1,plant.i2,plant.i3,plant.i4,"
               "controller.e1,controller.e2,controller.e3,controller.e4\n");
        printf("%.17g", 0.0);
        for (i = 0; i < 8; i++) printf(",%.17g", y_pl[i]);
        for (i = 0; i < 4; i++) printf(",%.17g", y_ct[i]);
        printf("\n");
    }
    n_steps = (long)(stop / h + 0.5);
    t0 = now();
    for (k = 0; k < n_steps; k++) {
        t = (double)k * h;
        if (state_move && k == n_steps / 2)
            for (i = 0; i < 3; i++)
                if (move_state(&fmus[i])) return 3;
        FMU_CHECK(do_step(dist, dist->c, t, h), "disturbance DoStep");
        FMU_CHECK(get_real(dist, dist->c, vr_d_out, 6, y_d), "disturbance get");
        FMU_CHECK(set_real(plant, plant->c, vr_pl_d, 6, y_d), "plant set");
        FMU_CHECK(do_step(ctrl, ctrl->c, t, h), "controller DoStep");
        FMU_CHECK(get_real(ctrl, ctrl->c, vr_ct_out, 4, y_ct), "controller get");
        FMU_CHECK(set_real(plant, plant->c, vr_pl_e, 4, y_ct), "plant set");
        FMU_CHECK(do_step(plant, plant->c, t, h), "plant DoStep");
        FMU_CHECK(get_real(plant, plant->c, vr_pl_out, 8, y_pl), "plant get");
        FMU_CHECK(set_real(ctrl, ctrl->c, vr_ct_in, 8, y_pl), "controller set");
        if (every > 0 && (k + 1) % every == 0) {
            printf("%.17g", (double)(k + 1) * h);
            for (i = 0; i < 8; i++) printf(",%.17g", y_pl[i]);
            for (i = 0; i < 4; i++) printf(",%.17g", y_ct[i]);
            printf("\n");
        }
        if (k == n_steps / 10) rss_early = rss_kb();
    }
    wall = now() - t0;
    rss_end = rss_kb();
    for (i = 0; i < 3; i++) {
        FMU_CHECK(terminate(&fmus[i]), "Terminate");
        free_instance(&fmus[i], fmus[i].c);
    }
    mapped = python_mapped();
    fprintf(stderr, "libpython mapped: %s\n", mapped ? "yes" : "no");
    fprintf(stderr, "rss_kb after 10%%: %ld, at end: %ld\n", rss_early, rss_end);
    fprintf(stderr, "steps: %ld, wall: %.6f s, real-time factor: %.1f\n", n_steps, wall,
            wall > 0.0 ? (double)n_steps * h / wall : 0.0);
    fprintf(stderr, "FMI %d.0, binaries/%s\n", plant->files.version, fmu_platform(plant->files.version));
    for (i = 0; i < 3; i++) fmu_close(&fmus[i].files);
    return mapped ? 5 : 0;
}
