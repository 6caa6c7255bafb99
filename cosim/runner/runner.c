/*
 * The project's C engine for the native FMU set: the closed loop stepped in C, called from Python
 * through ctypes (cosim/runner/__init__.py). It drives the FMUs' own binaries (an extracted .fmu,
 * its binary dlopened) through their FMI 2.0 or FMI 3.0 co-simulation API, as
 * examples/c_host/native_loop.c does, and makes the same calls in the same order with the same
 * arguments as the project's master (cosim/engine/master.py on fmpy), so that a run gives the
 * master's rows bit for bit:
 *
 *   set-up   for each instance in order: setupExperiment + enterInitializationMode (FMI 2.0) or
 *            enterInitializationMode (FMI 3.0), then the parameter and input sets the caller
 *            prepared (one call per instance and type, as CheckedFMU.set makes them); then
 *            exitInitializationMode of each; read every output block, send every link, set the
 *            scheduled inputs, record the first row;
 *   a step   Gauss-Seidel: inputs, then per instance doStep, read its Real outputs, send its
 *            links; the Integer outputs; the row.  Jacobi: inputs, every doStep, every read,
 *            every link, the Integer outputs, the row.
 *
 * What the master does per step in Python "hooks" is data here: the scheduled inputs are a table
 * of (time, value) steps, the gap sensors' noise a table of draws made in Python from the seed
 * (numpy's generator), added to one link's values on their way as cosim.engine.hooks.GapNoise
 * adds them.
 *
 * Nothing here exits or aborts: every refused call is returned (which instance, which call, the
 * status, the simulated time), the FMUs' log messages are kept per instance for the caller, and a
 * wall-clock deadline (CLOCK_MONOTONIC, as Python's time.perf_counter) stops a run at the next
 * communication point.
 *
 * Build (cosim/runner/build.py does it on first use): cc -std=c99 -O2 -fPIC -shared
 * -ffp-contract=off -I<FMI headers> -o librunner.so runner.c -ldl
 */
#define _DEFAULT_SOURCE
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

/* ---- one loaded binary and one instance of it ------------------------------------------------ */

typedef struct {
    int version;            /* 2 or 3 */
    void *lib;
    struct {
        fmi2InstantiateTYPE *instantiate;
        fmi2FreeInstanceTYPE *freeInstance;
        fmi2SetupExperimentTYPE *setupExperiment;
        fmi2EnterInitializationModeTYPE *enterInit;
        fmi2ExitInitializationModeTYPE *exitInit;
        fmi2TerminateTYPE *terminate;
        fmi2ResetTYPE *reset;
        fmi2GetRealTYPE *getReal;
        fmi2SetRealTYPE *setReal;
        fmi2GetIntegerTYPE *getInteger;
        fmi2SetIntegerTYPE *setInteger;
        fmi2SetBooleanTYPE *setBoolean;
        fmi2DoStepTYPE *doStep;
    } v2;
    struct {
        fmi3InstantiateCoSimulationTYPE *instantiate;
        fmi3FreeInstanceTYPE *freeInstance;
        fmi3EnterInitializationModeTYPE *enterInit;
        fmi3ExitInitializationModeTYPE *exitInit;
        fmi3TerminateTYPE *terminate;
        fmi3ResetTYPE *reset;
        fmi3GetFloat64TYPE *getReal;
        fmi3SetFloat64TYPE *setReal;
        fmi3GetInt32TYPE *getInteger;
        fmi3SetInt32TYPE *setInteger;
        fmi3SetBooleanTYPE *setBoolean;
        fmi3DoStepTYPE *doStep;
    } v3;
} RnLib;

typedef struct {
    RnLib *lib;
    void *c;
    char name[128];
    fmi2CallbackFunctions callbacks;
    /* the log: records of (status byte, message, NUL) */
    char *log;
    size_t log_len, log_cap;
    int errors_logged;      /* messages of status Error or Fatal so far */
} RnInst;

#define SYM(v, field, name)                                                              \
    do {                                                                                 \
        *(void **)(&l->v.field) = dlsym(l->lib, name);                                   \
        if (!l->v.field) {                                                               \
            snprintf(err, errlen, "%s lacks %s", binary, name);                          \
            dlclose(l->lib);                                                             \
            free(l);                                                                     \
            return NULL;                                                                 \
        }                                                                                \
    } while (0)

/* dlopen an FMU's binary and find the calls of the loop; NULL (and why in err) on failure. */
void *rn_load(const char *binary, int version, char *err, size_t errlen)
{
    RnLib *l = calloc(1, sizeof *l);
    if (!l) { snprintf(err, errlen, "out of memory"); return NULL; }
    l->version = version;
    l->lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (!l->lib) {
        snprintf(err, errlen, "dlopen: %s", dlerror());
        free(l);
        return NULL;
    }
    if (version == 2) {
        SYM(v2, instantiate, "fmi2Instantiate");
        SYM(v2, freeInstance, "fmi2FreeInstance");
        SYM(v2, setupExperiment, "fmi2SetupExperiment");
        SYM(v2, enterInit, "fmi2EnterInitializationMode");
        SYM(v2, exitInit, "fmi2ExitInitializationMode");
        SYM(v2, terminate, "fmi2Terminate");
        SYM(v2, reset, "fmi2Reset");
        SYM(v2, getReal, "fmi2GetReal");
        SYM(v2, setReal, "fmi2SetReal");
        SYM(v2, getInteger, "fmi2GetInteger");
        SYM(v2, setInteger, "fmi2SetInteger");
        SYM(v2, setBoolean, "fmi2SetBoolean");
        SYM(v2, doStep, "fmi2DoStep");
    } else {
        SYM(v3, instantiate, "fmi3InstantiateCoSimulation");
        SYM(v3, freeInstance, "fmi3FreeInstance");
        SYM(v3, enterInit, "fmi3EnterInitializationMode");
        SYM(v3, exitInit, "fmi3ExitInitializationMode");
        SYM(v3, terminate, "fmi3Terminate");
        SYM(v3, reset, "fmi3Reset");
        SYM(v3, getReal, "fmi3GetFloat64");
        SYM(v3, setReal, "fmi3SetFloat64");
        SYM(v3, getInteger, "fmi3GetInt32");
        SYM(v3, setInteger, "fmi3SetInt32");
        SYM(v3, setBoolean, "fmi3SetBoolean");
        SYM(v3, doStep, "fmi3DoStep");
    }
    return l;
}

void rn_unload(void *lib)
{
    RnLib *l = lib;
    if (!l) return;
    dlclose(l->lib);
    free(l);
}

static void log_add(RnInst *in, int status, const char *message)
{
    size_t n = strlen(message ? message : "") + 2;
    if (in->log_len + n > in->log_cap) {
        size_t cap = in->log_cap ? in->log_cap : 4096;
        char *p;
        while (cap < in->log_len + n) cap *= 2;
        p = realloc(in->log, cap);
        if (!p) return;                 /* the message is lost, the run goes on */
        in->log = p;
        in->log_cap = cap;
    }
    in->log[in->log_len++] = (char)(status >= 0 && status < 6 ? status : 6);
    memcpy(in->log + in->log_len, message ? message : "", n - 2);
    in->log_len += n - 2;
    in->log[in->log_len++] = '\0';
    if (status >= 3) in->errors_logged++;
}

/* FMI 2.0's logger: the message as the FMU gave it (fmpy's logger does not format it either) */
static void log2(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                 fmi2String category, fmi2String message, ...)
{
    (void)instance;
    (void)category;
    log_add((RnInst *)env, (int)status, message);
}

static void log3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)category;
    log_add((RnInst *)env, (int)status, message);
}

/* Instantiate (visible false, logging on: as CheckedFMU does); NULL if the FMU refuses (its log
   then says why: rn_log of the returned... of nothing, so the log goes to *log_out). */
void *rn_instantiate(void *lib, const char *name, const char *token, const char *resources)
{
    RnLib *l = lib;
    RnInst *in = calloc(1, sizeof *in);
    if (!in) return NULL;
    in->lib = l;
    snprintf(in->name, sizeof in->name, "%s", name);
    if (l->version == 2) {
        in->callbacks.logger = log2;
        in->callbacks.allocateMemory = calloc;
        in->callbacks.freeMemory = free;
        in->callbacks.stepFinished = NULL;
        in->callbacks.componentEnvironment = in;
        in->c = l->v2.instantiate(in->name, fmi2CoSimulation, token, resources, &in->callbacks, fmi2False,
                                  fmi2True);
    } else {
        in->c = l->v3.instantiate(in->name, token, resources, fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0,
                                  (fmi3InstanceEnvironment)in, log3, NULL);
    }
    return in;      /* in->c NULL: refused; the caller reads the log and frees */
}

int rn_instantiated(void *inst) { return ((RnInst *)inst)->c != NULL; }

/* the log: *n bytes of records (status byte, message, NUL) */
const char *rn_log(void *inst, size_t *n)
{
    RnInst *in = inst;
    *n = in->log_len;
    return in->log;
}

void rn_log_clear(void *inst)
{
    RnInst *in = inst;
    in->log_len = 0;
    in->errors_logged = 0;
}

int rn_reset(void *inst)
{
    RnInst *in = inst;
    return in->lib->version == 2 ? (int)in->lib->v2.reset(in->c) : (int)in->lib->v3.reset(in->c);
}

/* terminate and free the instance (as CheckedFMU.free: statuses ignored), then the record */
void rn_free(void *inst)
{
    RnInst *in = inst;
    if (!in) return;
    if (in->c) {
        if (in->lib->version == 2) {
            in->lib->v2.terminate(in->c);
            in->lib->v2.freeInstance(in->c);
        } else {
            in->lib->v3.terminate(in->c);
            in->lib->v3.freeInstance(in->c);
        }
    }
    free(in->log);
    free(in);
}

/* ---- the calls, either version ------------------------------------------------------------- */

enum { K_REAL = 0, K_INTEGER = 1, K_BOOLEAN = 2 };

/* the most Integer or Boolean values set in one call, and Real values on one link */
#define RN_MAX_BLOCK 256

static int set_values(RnInst *in, int kind, const unsigned *vr, size_t n, const double *v)
{
    RnLib *l = in->lib;
    if (kind == K_REAL)
        return l->version == 2 ? (int)l->v2.setReal(in->c, vr, n, v) : (int)l->v3.setReal(in->c, vr, n, v, n);
    if (n > RN_MAX_BLOCK) return 3;
    if (kind == K_INTEGER) {
        int x[RN_MAX_BLOCK];
        size_t k;
        for (k = 0; k < n; k++) x[k] = (int)v[k];
        return l->version == 2 ? (int)l->v2.setInteger(in->c, vr, n, x) : (int)l->v3.setInteger(in->c, vr, n, x, n);
    }
    {
        size_t k;
        if (l->version == 2) {
            fmi2Boolean b[RN_MAX_BLOCK];
            for (k = 0; k < n; k++) b[k] = v[k] != 0.0;
            return (int)l->v2.setBoolean(in->c, vr, n, b);
        } else {
            fmi3Boolean b[RN_MAX_BLOCK];
            for (k = 0; k < n; k++) b[k] = v[k] != 0.0;
            return (int)l->v3.setBoolean(in->c, vr, n, b, n);
        }
    }
}

/* ---- a run ----------------------------------------------------------------------------------- */

/* What the caller (Python) prepares: the layout and the case's data. Arrays are the caller's. */
typedef struct {
    int n_fmus;
    void **fmus;                     /* RnInst*, in the master's order */
    double t0, h, stop;
    long n_steps;
    int jacobi;
    double deadline;                 /* CLOCK_MONOTONIC [s]; <= 0: none */
    /* set-up sets in Initialization Mode, in order: instance, kind, count, offset */
    int n_sets;
    const int *set_fmu, *set_kind, *set_n, *set_off;
    const unsigned *set_vrs;
    const double *set_vals;
    /* outputs per instance: Real count and offset into out_vrs, Integer count and offset,
       the row's column of the first of each */
    const int *out_nreal, *out_roff, *out_nint, *out_ioff, *col_real, *col_int;
    const unsigned *out_vrs;
    /* links, in the wiring's order: source, its first Real output, count, destination, offset of
       the destination's value references in link_vrs */
    int n_links;
    const int *link_src, *link_first, *link_n, *link_dst, *link_voff;
    const unsigned *link_vrs;
    /* noise on one link (-1: none): indices into its values, rms, draws (noise_n per exchange) */
    int noise_link, noise_n;
    const int *noise_idx;
    double noise_rms;
    const double *noise;
    long noise_len;
    /* scheduled inputs: instance, kind, value reference, steps (count, offset into times/values) */
    int n_inputs;
    const int *in_fmu, *in_kind, *in_n, *in_off;
    const unsigned *in_vr;
    const double *in_times, *in_values;
    int col_inputs;
    int ncols;
} RnCase;

/* What went wrong, if anything. */
typedef struct {
    int failed;          /* 0 ok; 1 a refused call; 2 the time limit; 3 the runner's own fault */
    int fmu;             /* instance index */
    int status;          /* the FMI status returned (0 if an error was only logged) */
    int logged_error;    /* the call returned OK but the FMU logged an error in it */
    long log_mark;       /* where that call's messages start in the instance's log */
    int has_time;
    double time;         /* the simulated time of the call, or reached (time limit) */
    char call[64];       /* the master's name of the call */
    char function[64];   /* the C function that failed */
    char detail[256];    /* the runner's own fault */
} RnError;

typedef struct {
    const RnCase *cs;
    double *y[8];        /* per instance: its Real outputs */
    int *yi[8];          /* its Integer outputs */
    double *flight;      /* the noisy link's values in flight */
    double *fmu_time;    /* per instance: its CheckedFMU.time */
    double *input_value; /* the value each scheduled input has */
    int *input_set;      /* has it one yet */
    long noise_next;
    long k;              /* steps done */
    RnError err;
    int started;
} RnRun;

static double now_monotonic(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

#define V(in) (((RnInst *)(in))->lib->version)

static int fail(RnRun *r, int fmu, int status, const char *call, const char *function, double t, int has_time)
{
    r->err.failed = 1;
    r->err.fmu = fmu;
    r->err.status = status;
    r->err.has_time = has_time;
    r->err.time = t;
    snprintf(r->err.call, sizeof r->err.call, "%s", call);
    snprintf(r->err.function, sizeof r->err.function, "%s", function);
    return 0;
}

/* a call routed through CheckedFMU.call in the master: refused if its status is worse than
   Warning, or if the FMU logged an error during it */
static int checked(RnRun *r, int i, int status, size_t mark, const char *call, const char *function)
{
    RnInst *in = r->cs->fmus[i];
    size_t p;
    r->err.log_mark = (long)mark;
    if (status > (int)fmi2Warning) return fail(r, i, status, call, function, r->fmu_time[i], 1);
    for (p = mark; p < in->log_len; p += strlen(in->log + p + 1) + 2)
        if (in->log[p] >= 3 && in->log[p] <= 4) {
            fail(r, i, 0, call, function, r->fmu_time[i], 1);
            r->err.logged_error = 1;
            return 0;
        }
    return 1;
}

static const char *set_call(int version, int kind)
{
    static const char *n2[] = {"setReal", "setInteger", "setBoolean"};
    static const char *n3[] = {"setFloat64", "setInt32", "setBoolean"};
    return version == 2 ? n2[kind] : n3[kind];
}

static const char *set_function(int version, int kind)
{
    static const char *n2[] = {"fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean"};
    static const char *n3[] = {"fmi3SetFloat64", "fmi3SetInt32", "fmi3SetBoolean"};
    return version == 2 ? n2[kind] : n3[kind];
}

static int read_outputs(RnRun *r, int i)
{
    const RnCase *cs = r->cs;
    RnInst *in = cs->fmus[i];
    RnLib *l = in->lib;
    int s;
    size_t n = (size_t)cs->out_nreal[i];
    const unsigned *vr = cs->out_vrs + cs->out_roff[i];
    s = l->version == 2 ? (int)l->v2.getReal(in->c, vr, n, r->y[i]) : (int)l->v3.getReal(in->c, vr, n, r->y[i], n);
    if (s > (int)fmi2Warning)
        return fail(r, i, s, l->version == 2 ? "fmi2GetReal" : "fmi3GetFloat64",
                    l->version == 2 ? "fmi2GetReal" : "fmi3GetFloat64", r->fmu_time[i], 1);
    return 1;
}

static int read_integers(RnRun *r, int i)
{
    const RnCase *cs = r->cs;
    RnInst *in = cs->fmus[i];
    RnLib *l = in->lib;
    int s;
    size_t n = (size_t)cs->out_nint[i];
    const unsigned *vr = cs->out_vrs + cs->out_ioff[i];
    if (!n) return 1;
    s = l->version == 2 ? (int)l->v2.getInteger(in->c, vr, n, r->yi[i])
                        : (int)l->v3.getInteger(in->c, vr, n, r->yi[i], n);
    if (s > (int)fmi2Warning)
        return fail(r, i, s, l->version == 2 ? "fmi2GetInteger" : "fmi3GetInt32",
                    l->version == 2 ? "fmi2GetInteger" : "fmi3GetInt32", r->fmu_time[i], 1);
    return 1;
}

static int send(RnRun *r, int j)
{
    const RnCase *cs = r->cs;
    int src = cs->link_src[j], dst = cs->link_dst[j];
    RnInst *in = cs->fmus[dst];
    RnLib *l = in->lib;
    size_t n = (size_t)cs->link_n[j];
    const double *v = r->y[src] + cs->link_first[j];
    const unsigned *vr = cs->link_vrs + cs->link_voff[j];
    int s;
    if (j == cs->noise_link) {      /* GapNoise: values[idx] += rms * draws, the source as it is */
        int q;
        memcpy(r->flight, v, n * sizeof *v);
        if (r->noise_next + cs->noise_n > cs->noise_len) {
            r->err.failed = 3;
            snprintf(r->err.detail, sizeof r->err.detail, "the noise table ran out after %ld draws", cs->noise_len);
            return 0;
        }
        for (q = 0; q < cs->noise_n; q++) {
            double d = cs->noise_rms * cs->noise[r->noise_next + q];
            r->flight[cs->noise_idx[q]] = r->flight[cs->noise_idx[q]] + d;
        }
        r->noise_next += cs->noise_n;
        v = r->flight;
    }
    s = l->version == 2 ? (int)l->v2.setReal(in->c, vr, n, v) : (int)l->v3.setReal(in->c, vr, n, v, n);
    if (s > (int)fmi2Warning)
        return fail(r, dst, s, l->version == 2 ? "fmi2SetReal" : "fmi3SetFloat64",
                    l->version == 2 ? "fmi2SetReal" : "fmi3SetFloat64", r->fmu_time[dst], 1);
    return 1;
}

/* the master's value_at: the last step at or before t (1e-12 s slack) */
static double value_at(const RnCase *cs, int j, double t)
{
    const double *times = cs->in_times + cs->in_off[j], *values = cs->in_values + cs->in_off[j];
    double v = values[0];
    int q;
    for (q = 0; q < cs->in_n[j]; q++) {
        if (times[q] <= t + 1e-12) v = values[q];
        else break;
    }
    return v;
}

static int apply_inputs(RnRun *r, double t, double *row_inputs)
{
    const RnCase *cs = r->cs;
    int j;
    for (j = 0; j < cs->n_inputs; j++) {
        double v = value_at(cs, j, t);
        if (!r->input_set[j] || v != r->input_value[j]) {
            int i = cs->in_fmu[j];
            RnInst *in = cs->fmus[i];
            size_t before = in->log_len;
            int s = set_values(in, cs->in_kind[j], cs->in_vr + j, 1, &v);
            if (!checked(r, i, s, before, set_call(V(in), cs->in_kind[j]), set_function(V(in), cs->in_kind[j])))
                return 0;
            r->input_set[j] = 1;
            r->input_value[j] = v;
        }
        (void)row_inputs;
    }
    return 1;
}

static void record(RnRun *r, double t, double *row)
{
    const RnCase *cs = r->cs;
    int i, q;
    row[0] = t;
    for (i = 0; i < cs->n_fmus; i++) {
        memcpy(row + cs->col_real[i], r->y[i], (size_t)cs->out_nreal[i] * sizeof(double));
        for (q = 0; q < cs->out_nint[i]; q++) row[cs->col_int[i] + q] = (double)r->yi[i][q];
    }
    for (q = 0; q < cs->n_inputs; q++) row[cs->col_inputs + q] = r->input_set[q] ? r->input_value[q] : 0.0;
}

static int do_step(RnRun *r, int i, double t, double h)
{
    RnInst *in = r->cs->fmus[i];
    RnLib *l = in->lib;
    int s;
    r->fmu_time[i] = t;
    if (l->version == 2) {
        s = (int)l->v2.doStep(in->c, t, h, fmi2True);
        if (s > (int)fmi2Warning) return fail(r, i, s, "fmi2DoStep", "fmi2DoStep", t, 1);
        return 1;
    } else {
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 last = t;
        s = (int)l->v3.doStep(in->c, t, h, fmi3True, &event, &terminate, &early, &last);
        if (s > (int)fmi2Warning) return fail(r, i, s, "fmi3DoStep", "fmi3DoStep", t, 1);
        if (terminate || early) {
            fail(r, i, 0, "fmi3DoStep", "fmi3DoStep", t, 1);
            r->err.failed = 4;      /* the FMU asked to end, or returned early */
            snprintf(r->err.detail, sizeof r->err.detail,
                     terminate ? "the FMU asked to terminate the simulation" : "the FMU returned early at t = %.17g s",
                     last);
            return 0;
        }
        return 1;
    }
}

void rn_run_free(void *run)
{
    RnRun *r = run;
    int i;
    if (!r) return;
    for (i = 0; i < 8; i++) {
        free(r->y[i]);
        free(r->yi[i]);
    }
    free(r->flight);
    free(r->fmu_time);
    free(r->input_value);
    free(r->input_set);
    free(r);
}

const RnError *rn_error(void *run) { return &((RnRun *)run)->err; }
long rn_steps(void *run) { return ((RnRun *)run)->k; }

/* Set up the instances (reset already by the caller if they ran before), record the first row
   into row; NULL only if out of memory. The run's error says whether it failed; started says
   whether the first row was recorded (the master's Recorder exists from there). */
void *rn_start(const RnCase *cs, double *row, int *started)
{
    RnRun *r = calloc(1, sizeof *r);
    int i, j;
    double t = cs->t0;
    *started = 0;
    if (!r) return NULL;
    r->cs = cs;
    if (cs->n_fmus > 8) { rn_run_free(r); return NULL; }
    for (i = 0; i < cs->n_fmus; i++) {
        r->y[i] = calloc((size_t)cs->out_nreal[i] + 1, sizeof(double));
        r->yi[i] = calloc((size_t)cs->out_nint[i] + 1, sizeof(int));
        if (!r->y[i] || !r->yi[i]) { rn_run_free(r); return NULL; }
    }
    for (j = 0; j < cs->n_links; j++)
        if (cs->link_n[j] > RN_MAX_BLOCK) { rn_run_free(r); return NULL; }
    for (j = 0; j < cs->n_sets; j++)
        if (cs->set_kind[j] != K_REAL && cs->set_n[j] > RN_MAX_BLOCK) { rn_run_free(r); return NULL; }
    r->flight = calloc(RN_MAX_BLOCK, sizeof(double));
    r->fmu_time = calloc((size_t)cs->n_fmus, sizeof(double));
    r->input_value = calloc((size_t)cs->n_inputs + 1, sizeof(double));
    r->input_set = calloc((size_t)cs->n_inputs + 1, sizeof(int));
    if (!r->flight || !r->fmu_time || !r->input_value || !r->input_set) { rn_run_free(r); return NULL; }
    for (i = 0; i < cs->n_fmus; i++) r->fmu_time[i] = t;
    /* per instance: into Initialization Mode, then its sets */
    for (i = 0; i < cs->n_fmus; i++) {
        RnInst *in = cs->fmus[i];
        RnLib *l = in->lib;
        size_t before = in->log_len;
        int s;
        if (l->version == 2) {
            s = (int)l->v2.setupExperiment(in->c, fmi2False, 0.0, t, fmi2True, cs->stop);
            if (!checked(r, i, s, before, "setupExperiment", "fmi2SetupExperiment")) return r;
            before = in->log_len;
            s = (int)l->v2.enterInit(in->c);
            if (!checked(r, i, s, before, "enterInitializationMode", "fmi2EnterInitializationMode")) return r;
        } else {
            s = (int)l->v3.enterInit(in->c, fmi3False, 0.0, t, fmi3True, cs->stop);
            if (!checked(r, i, s, before, "enterInitializationMode", "fmi3EnterInitializationMode")) return r;
        }
        for (j = 0; j < cs->n_sets; j++) {
            if (cs->set_fmu[j] != i) continue;
            before = in->log_len;
            s = set_values(in, cs->set_kind[j], cs->set_vrs + cs->set_off[j], (size_t)cs->set_n[j],
                           cs->set_vals + cs->set_off[j]);
            if (!checked(r, i, s, before, set_call(l->version, cs->set_kind[j]), set_function(l->version, cs->set_kind[j])))
                return r;
        }
    }
    for (i = 0; i < cs->n_fmus; i++) {
        RnInst *in = cs->fmus[i];
        size_t before = in->log_len;
        int s = V(in) == 2 ? (int)in->lib->v2.exitInit(in->c) : (int)in->lib->v3.exitInit(in->c);
        if (!checked(r, i, s, before, "exitInitializationMode",
                     V(in) == 2 ? "fmi2ExitInitializationMode" : "fmi3ExitInitializationMode"))
            return r;
    }
    *started = 1;
    for (i = 0; i < cs->n_fmus; i++)
        if (!read_outputs(r, i)) return r;
    for (i = 0; i < cs->n_fmus; i++)
        if (!read_integers(r, i)) return r;
    for (j = 0; j < cs->n_links; j++)
        if (!send(r, j)) return r;
    if (!apply_inputs(r, t, NULL)) return r;
    record(r, t, row);
    r->started = 1;
    return r;
}

/* Step up to n communication steps, a row each into rows (ncols doubles a row); returns the
   steps done (fewer: an error, the time limit or the end; see rn_error). */
long rn_advance(void *run, long n, double *rows)
{
    RnRun *r = run;
    const RnCase *cs = r->cs;
    const double h = cs->h, t0 = cs->t0;
    const int nf = cs->n_fmus;
    long done = 0;
    if (r->err.failed || !r->started) return 0;
    while (done < n && r->k < cs->n_steps) {
        const double t = t0 + (double)r->k * h;
        int i, j;
        double *row = rows + (size_t)done * (size_t)cs->ncols;
        if (!apply_inputs(r, t, NULL)) return done;
        if (!cs->jacobi) {
            for (i = 0; i < nf; i++) {
                if (!do_step(r, i, t, h) || !read_outputs(r, i)) return done;
                for (j = 0; j < cs->n_links; j++)
                    if (cs->link_src[j] == i && !send(r, j)) return done;
            }
        } else {
            for (i = 0; i < nf; i++)
                if (!do_step(r, i, t, h)) return done;
            for (i = 0; i < nf; i++)
                if (!read_outputs(r, i)) return done;
            for (i = 0; i < nf; i++)
                for (j = 0; j < cs->n_links; j++)
                    if (cs->link_src[j] == i && !send(r, j)) return done;
        }
        for (i = 0; i < nf; i++)
            if (!read_integers(r, i)) return done;
        record(r, t + h, row);
        r->k++;
        done++;
        if (cs->deadline > 0.0 && now_monotonic() > cs->deadline) {
            r->err.failed = 2;
            r->err.has_time = 1;
            r->err.time = t0 + (double)r->k * h;
            return done;
        }
    }
    return done;
}

/* CLOCK_MONOTONIC now [s], to check that it is Python's time.perf_counter */
double rn_now(void) { return now_monotonic(); }
