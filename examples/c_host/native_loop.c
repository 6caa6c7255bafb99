/*
 * The closed loop of the three native FMUs in a C process: no Python, no fmpy, no environment.
 *
 *   native_loop PLANT_DIR CONTROLLER_DIR DISTURBANCE_DIR STOP_TIME STEP [options] [inst.var=value ...]
 *
 * Each *_DIR is an extracted FMI 2.0 native FMU (MaglevPlantC.fmu, MaglevControllerC.fmu,
 * LinearMotorDisturbanceC.fmu unzipped). The host reads each modelDescription.xml (GUID, model
 * identifier, value references: a plain text search, enough for these files), dlopens
 * binaries/linux64/<modelIdentifier>.so, sets the given parameters and inputs (inst is plant,
 * controller or disturbance; Integer variables are recognised), initialises, and steps the FMUs
 * Gauss-Seidel as the project's master does (disturbance, controller, plant at each
 * communication point, each getting the values its predecessors just computed; the wiring of
 * docs/interface.md).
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
#include <dlfcn.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

typedef struct {
    const char *inst;
    char dir[PATH_MAX];
    char *xml;
    void *lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInit;
    fmi2ExitInitializationModeTYPE *exitInit;
    fmi2TerminateTYPE *terminate;
    fmi2GetRealTYPE *getReal;
    fmi2SetRealTYPE *setReal;
    fmi2GetIntegerTYPE *getInteger;
    fmi2SetIntegerTYPE *setInteger;
    fmi2GetStringTYPE *getString;
    fmi2DoStepTYPE *doStep;
    fmi2GetFMUstateTYPE *getState;
    fmi2SetFMUstateTYPE *setState;
    fmi2FreeFMUstateTYPE *freeState;
    fmi2SerializedFMUstateSizeTYPE *stateSize;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
    char guid[128], id[128];
} Fmu;

static const char *STATUS[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};
static int quiet_errors = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list args;
    (void)env;
    (void)category;
    if (quiet_errors && status >= fmi2Error) return;
    fprintf(stderr, "[%s] %s: ", status <= fmi2Pending ? STATUS[status] : "?", instance);
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

static char *read_text(const char *path)
{
    FILE *f = fopen(path, "rb");
    long n;
    char *text;
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fseek(f, 0, SEEK_SET);
    text = malloc((size_t)n + 1);
    if (!text || fread(text, 1, (size_t)n, f) != (size_t)n) n = 0;
    if (text) text[n] = '\0';
    fclose(f);
    return text;
}

static int attribute(const char *from, const char *attr, char *out, size_t size)
{
    char key[128];
    const char *p, *q;
    snprintf(key, sizeof key, " %s=\"", attr);
    p = strstr(from, key);
    if (!p) return 0;
    p += strlen(key);
    q = strchr(p, '"');
    if (!q || (size_t)(q - p) >= size) return 0;
    memcpy(out, p, (size_t)(q - p));
    out[q - p] = '\0';
    return 1;
}

/* value reference of variable name and whether it is an Integer; -1 if there is none */
static long value_reference(const Fmu *f, const char *name, int *integer)
{
    char key[512], vr[32];
    const char *p, *end;
    snprintf(key, sizeof key, "<ScalarVariable name=\"%s\"", name);
    p = strstr(f->xml, key);
    if (!p) return -1;
    end = strstr(p, "</ScalarVariable>");
    if (!end || !attribute(p, "valueReference", vr, sizeof vr)) return -1;
    *integer = strstr(p, "<Integer") && strstr(p, "<Integer") < end;
    return strtol(vr, NULL, 10);
}

#define SYM(field, name)                                                          \
    do {                                                                          \
        *(void **)(&f->field) = dlsym(f->lib, name);                              \
        if (!f->field) { fprintf(stderr, "%s: no %s\n", f->dir, name); return 0; } \
    } while (0)

static int load(Fmu *f, const char *inst, const char *dir)
{
    char path[PATH_MAX + 256];
    const char *cs;
    f->inst = inst;
    if (!realpath(dir, f->dir)) { perror(dir); return 0; }
    snprintf(path, sizeof path, "%s/modelDescription.xml", f->dir);
    f->xml = read_text(path);
    if (!f->xml) { perror(path); return 0; }
    cs = strstr(f->xml, "<CoSimulation");
    if (!attribute(f->xml, "guid", f->guid, sizeof f->guid) || !cs ||
        !attribute(cs, "modelIdentifier", f->id, sizeof f->id)) {
        fprintf(stderr, "%s: no guid or model identifier\n", path);
        return 0;
    }
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", f->dir, f->id);
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) { fprintf(stderr, "%s\n", dlerror()); return 0; }
    SYM(instantiate, "fmi2Instantiate");
    SYM(freeInstance, "fmi2FreeInstance");
    SYM(setupExperiment, "fmi2SetupExperiment");
    SYM(enterInit, "fmi2EnterInitializationMode");
    SYM(exitInit, "fmi2ExitInitializationMode");
    SYM(terminate, "fmi2Terminate");
    SYM(getReal, "fmi2GetReal");
    SYM(setReal, "fmi2SetReal");
    SYM(getInteger, "fmi2GetInteger");
    SYM(setInteger, "fmi2SetInteger");
    SYM(getString, "fmi2GetString");
    SYM(doStep, "fmi2DoStep");
    SYM(getState, "fmi2GetFMUstate");
    SYM(setState, "fmi2SetFMUstate");
    SYM(freeState, "fmi2FreeFMUstate");
    SYM(stateSize, "fmi2SerializedFMUstateSize");
    SYM(serialize, "fmi2SerializeFMUstate");
    SYM(deserialize, "fmi2DeSerializeFMUstate");
    return 1;
}

static const fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};

static fmi2Component instantiate(Fmu *f)
{
    char uri[PATH_MAX + 32];
    snprintf(uri, sizeof uri, "file://%s/resources", f->dir);
    return f->instantiate(f->inst, fmi2CoSimulation, f->guid, uri, &CALLBACKS, fmi2False, fmi2False);
}

#define CHECK(call, what)                                                             \
    do {                                                                              \
        fmi2Status s_ = (call);                                                       \
        if (s_ > fmi2Warning) {                                                       \
            fprintf(stderr, "%s failed with status %s\n", what, STATUS[s_]);          \
            return 3;                                                                 \
        }                                                                             \
    } while (0)

/* Is a Python library mapped into this process? */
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

/* calls a host must not make: each must come back with an error status, none may crash */
static int bad_calls(Fmu *f)
{
    fmi2ValueReference bad_vr = 100000, vr0 = 0;
    fmi2Real r = 0.0;
    fmi2String s = NULL;
    fmi2FMUstate st = NULL;
    fmi2Byte junk[64];
    fmi2Component c;
    int failures = 0;
    quiet_errors = 1;
#define EXPECT_ERROR(call)                                                             \
    if ((call) < fmi2Error) { fprintf(stderr, "%s: not refused: %s\n", f->inst, #call); failures++; }
    if (f->instantiate(f->inst, fmi2CoSimulation, "{wrong-guid}", "file:///", &CALLBACKS, 0, 0) != NULL) {
        fprintf(stderr, "%s: a wrong GUID was accepted\n", f->inst);
        failures++;
    }
    if (f->instantiate(f->inst, fmi2ModelExchange, f->guid, "file:///", &CALLBACKS, 0, 0) != NULL) {
        fprintf(stderr, "%s: model exchange was accepted\n", f->inst);
        failures++;
    }
    c = instantiate(f);
    if (!c) return 1;
    EXPECT_ERROR(f->doStep(c, 0.0, 1e-3, fmi2True))              /* before initialisation */
    EXPECT_ERROR(f->exitInit(c))                                   /* not in initialisation mode */
    EXPECT_ERROR(f->getReal(c, &vr0, 1, &r))                       /* instantiated: no get */
    EXPECT_ERROR(f->setReal(c, &bad_vr, 1, &r))                    /* unknown value reference */
    EXPECT_ERROR(f->setReal(c, NULL, 1, &r))                       /* NULL pointers */
    EXPECT_ERROR(f->setReal(c, &vr0, 1, NULL))
    EXPECT_ERROR(f->getString(c, &vr0, 1, &s))                     /* no String variables */
    EXPECT_ERROR(f->getState(c, NULL))
    EXPECT_ERROR(f->setState(c, NULL))
    memset(junk, 0x5a, sizeof junk);
    EXPECT_ERROR(f->deserialize(c, junk, sizeof junk, &st))        /* not a state */
    EXPECT_ERROR(f->deserialize(c, NULL, 10, &st))
    {
        fmi2Real nan = strtod("nan", NULL);
        int integer;
        long in = -1;
        const char *inputs[] = {"e1", "gap1", NULL};
        int k;
        for (k = 0; inputs[k] && in < 0; k++) in = value_reference(f, inputs[k], &integer);
        if (in >= 0) {
            fmi2ValueReference v = (fmi2ValueReference)in;
            EXPECT_ERROR(f->setReal(c, &v, 1, &nan))               /* a NaN input */
        }
    }
    f->freeInstance(c);
    quiet_errors = 0;
    return failures;
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* move an instance's state into a fresh instance through bytes */
static int move_state(Fmu *f)
{
    fmi2FMUstate st = NULL, st2 = NULL;
    size_t n = 0;
    fmi2Byte *bytes;
    fmi2Component fresh;
    CHECK(f->getState(f->c, &st), "fmi2GetFMUstate");
    CHECK(f->stateSize(f->c, st, &n), "fmi2SerializedFMUstateSize");
    bytes = malloc(n);
    if (!bytes) return 3;
    CHECK(f->serialize(f->c, st, bytes, n), "fmi2SerializeFMUstate");
    CHECK(f->freeState(f->c, &st), "fmi2FreeFMUstate");
    f->freeInstance(f->c);
    fresh = instantiate(f);
    if (!fresh) { free(bytes); return 3; }
    f->c = fresh;
    CHECK(f->deserialize(f->c, bytes, n, &st2), "fmi2DeSerializeFMUstate");
    CHECK(f->setState(f->c, st2), "fmi2SetFMUstate");
    CHECK(f->freeState(f->c, &st2), "fmi2FreeFMUstate");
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
    fmi2ValueReference vr_pl_out[8], vr_ct_in[8], vr_ct_out[4], vr_pl_e[4], vr_d_out[6], vr_pl_d[6];
    fmi2Real y_pl[8], y_ct[4], y_d[6], stop, h, t, t0, wall;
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
        vr_pl_out[i] = (fmi2ValueReference)value_reference(plant, pl_out[i], &integer);
        vr_ct_in[i] = (fmi2ValueReference)value_reference(ctrl, ct_in[i], &integer);
    }
    for (i = 0; i < 4; i++) {
        vr_ct_out[i] = (fmi2ValueReference)value_reference(ctrl, ct_out[i], &integer);
        vr_pl_e[i] = (fmi2ValueReference)value_reference(plant, ct_out[i], &integer);
    }
    for (i = 0; i < 6; i++) {
        vr_d_out[i] = (fmi2ValueReference)value_reference(dist, dist_out[i], &integer);
        vr_pl_d[i] = (fmi2ValueReference)value_reference(plant, dist_out[i], &integer);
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
        if (!fmus[i].c) { fprintf(stderr, "%s: fmi2Instantiate failed\n", names[i]); return 3; }
        CHECK(fmus[i].setupExperiment(fmus[i].c, fmi2False, 0.0, 0.0, fmi2True, stop), "fmi2SetupExperiment");
        CHECK(fmus[i].enterInit(fmus[i].c), "fmi2EnterInitializationMode");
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
                fmi2ValueReference vr = (fmi2ValueReference)v;
                found = 1;
                if (v < 0) { fprintf(stderr, "%s has no variable %s\n", inst, var); return 1; }
                if (integer) {
                    fmi2Integer x = (fmi2Integer)strtol(eq + 1, NULL, 10);
                    CHECK(fmus[j].setInteger(fmus[j].c, &vr, 1, &x), argv[i]);
                } else {
                    fmi2Real x = strtod(eq + 1, NULL);
                    CHECK(fmus[j].setReal(fmus[j].c, &vr, 1, &x), argv[i]);
                }
            }
        if (!found) { fprintf(stderr, "no instance %s (plant, controller, disturbance)\n", inst); return 1; }
    }
    for (i = 0; i < 3; i++) CHECK(fmus[i].exitInit(fmus[i].c), "fmi2ExitInitializationMode");

    /* initial exchange, then Gauss-Seidel: disturbance, controller, plant */
    CHECK(dist->getReal(dist->c, vr_d_out, 6, y_d), "disturbance fmi2GetReal");
    CHECK(plant->setReal(plant->c, vr_pl_d, 6, y_d), "plant fmi2SetReal");
    CHECK(plant->getReal(plant->c, vr_pl_out, 8, y_pl), "plant fmi2GetReal");
    CHECK(ctrl->setReal(ctrl->c, vr_ct_in, 8, y_pl), "controller fmi2SetReal");
    CHECK(ctrl->getReal(ctrl->c, vr_ct_out, 4, y_ct), "controller fmi2GetReal");
    CHECK(plant->setReal(plant->c, vr_pl_e, 4, y_ct), "plant fmi2SetReal");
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
        CHECK(dist->doStep(dist->c, t, h, fmi2True), "disturbance fmi2DoStep");
        CHECK(dist->getReal(dist->c, vr_d_out, 6, y_d), "disturbance fmi2GetReal");
        CHECK(plant->setReal(plant->c, vr_pl_d, 6, y_d), "plant fmi2SetReal");
        CHECK(ctrl->doStep(ctrl->c, t, h, fmi2True), "controller fmi2DoStep");
        CHECK(ctrl->getReal(ctrl->c, vr_ct_out, 4, y_ct), "controller fmi2GetReal");
        CHECK(plant->setReal(plant->c, vr_pl_e, 4, y_ct), "plant fmi2SetReal");
        CHECK(plant->doStep(plant->c, t, h, fmi2True), "plant fmi2DoStep");
        CHECK(plant->getReal(plant->c, vr_pl_out, 8, y_pl), "plant fmi2GetReal");
        CHECK(ctrl->setReal(ctrl->c, vr_ct_in, 8, y_pl), "controller fmi2SetReal");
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
        CHECK(fmus[i].terminate(fmus[i].c), "fmi2Terminate");
        fmus[i].freeInstance(fmus[i].c);
    }
    mapped = python_mapped();
    fprintf(stderr, "libpython mapped: %s\n", mapped ? "yes" : "no");
    fprintf(stderr, "rss_kb after 10%%: %ld, at end: %ld\n", rss_early, rss_end);
    fprintf(stderr, "steps: %ld, wall: %.6f s, real-time factor: %.1f\n", n_steps, wall,
            wall > 0.0 ? (double)n_steps * h / wall : 0.0);
    for (i = 0; i < 3; i++) {
        dlclose(fmus[i].lib);
        free(fmus[i].xml);
    }
    return mapped ? 5 : 0;
}
