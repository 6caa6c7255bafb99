/* The generic FMU layer: values, checks, life cycle, logging, FMU state (see fmu_core.h). */
#include "fmu_core.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FMU_VARIABLE_ROW(name, type, causality, variability, unit, start, min, max, flags, desc) \
    {#name, FMU_##type, FMU_##causality, FMU_##variability, (double)(start), (double)(min),      \
     (double)(max), (flags)},
const FmuVariable fmu_variables[N_VARIABLES] = {MODEL_VARIABLES(FMU_VARIABLE_ROW)};

const char *const fmu_categories[FMU_N_CATEGORIES] = {
    "logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"};

#define MSG_LEN 1024

#ifdef MODEL_CLOCK
static const char CLOCK_NAME[] = MODEL_CLOCK(FMU_CLOCK_NAME_ROW);
#define CLOCK_INTERVAL_VR ((unsigned)(MODEL_CLOCK(FMU_CLOCK_INTERVAL_ROW)))
static double tick_time(const FmuInstance *inst, int64_t n);
static double tick_tolerance(const FmuInstance *inst);
static int out_of_range(const FmuVariable *v, double value, char *msg, size_t len);
#endif

const char *fmu_model_name(const FmuInstance *inst)
{
    return inst && inst->fmi_version == 3 ? MODEL_NAME_FMI3 : MODEL_NAME;
}

/* ---------------------------------------------------------------------------------------- */
/* logging                                                                                   */

static void vlog(FmuInstance *inst, FmuStatus status, const char *category, const char *fmt, va_list ap)
{
    char text[MSG_LEN], safe[2 * MSG_LEN];
    size_t i, j;
    if (!inst || !inst->emit) return;
    if (status == FMU_OK) {
        unsigned bit = 1u;
        for (i = 0; i < FMU_N_CATEGORIES; i++)
            if (strcmp(category, fmu_categories[i]) == 0) bit = 1u << i;
        if (!inst->logging_on || !(inst->categories & bit)) return;
    }
    vsnprintf(text, sizeof text, fmt, ap);
    /* an FMI 2.0 host may treat the message as a printf format: no bare '%' reaches it */
    for (i = j = 0; text[i] && j + 2 < sizeof safe; i++) {
        safe[j++] = text[i];
        if (text[i] == '%' && inst->fmi_version == 2) safe[j++] = '%';
    }
    safe[j] = '\0';
    inst->emit(inst, status, category, safe);
}

void fmu_log(FmuInstance *inst, FmuStatus status, const char *category, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog(inst, status, category, fmt, ap);
    va_end(ap);
}

FmuStatus fmu_refuse(FmuInstance *inst, const char *call, const char *fmt, ...)
{
    char text[MSG_LEN];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    fmu_log(inst, FMU_ERROR, "logStatusError", "%s refused: %s", call, text);
    return FMU_ERROR;
}

/** Python's repr of a float, near enough for messages: the shortest %g that reads back. */
static void repr_double(double x, char *buf, size_t len)
{
    int p;
    if (isnan(x)) { snprintf(buf, len, "nan"); return; }
    if (isinf(x)) { snprintf(buf, len, x > 0 ? "inf" : "-inf"); return; }
    for (p = 1; p <= 17; p++) {
        snprintf(buf, len, "%.*g", p, x);
        if (strtod(buf, NULL) == x) break;
    }
    /* Python's repr writes an exponent only below 1e-4 and from 1e16 (%g from 10^p): 800.0,
     * not 8e+02 */
    if (strchr(buf, 'e') && fabs(x) >= 1e-4 && fabs(x) < 1e16) {
        int exp10 = (int)floor(log10(fabs(x)));
        snprintf(buf, len, "%.*f", p - 1 - exp10 > 0 ? p - 1 - exp10 : 0, x);
    }
    if (!strpbrk(buf, ".e") && strlen(buf) + 3 < len) strcat(buf, ".0");
}

static const char *causality_name(int c)
{
    return c == FMU_PARAMETER ? "parameter" : c == FMU_INPUT ? "input" : "output";
}

/* ---------------------------------------------------------------------------------------- */
/* life cycle                                                                                */

static void set_start_values(FmuCore *core)
{
    int k;
    memset(core, 0, sizeof *core);
    for (k = 0; k < N_VARIABLES; k++) {
        if (fmu_variables[k].type == FMU_REAL)
            core->r[k] = fmu_variables[k].start;
        else
            core->i[k] = (int32_t)fmu_variables[k].start;
    }
    core->state = FMU_INSTANTIATED;
    core->dirty = 1;
}

static char *copy_string(const char *s)
{
    size_t n = strlen(s) + 1;
    char *c = (char *)malloc(n);
    if (c) memcpy(c, s, n);
    return c;
}

FmuInstance *fmu_instantiate(int fmi_version, const char *name, const char *token,
                             const char *expected_token, const char *resource_location,
                             FmuEmit emit, FmuHostFunction host_logger, void *host_env, int logging_on)
{
    FmuInstance tmp, *inst;
    /* a stand-in to log through before the instance exists */
    memset(&tmp, 0, sizeof tmp);
    tmp.fmi_version = fmi_version;
    tmp.name = (char *)(name ? name : "?");
    tmp.emit = emit;
    tmp.host_logger = host_logger;
    tmp.host_env = host_env;
    if (!name || !name[0]) {
        fmu_refuse(&tmp, "instantiate", "the instance name is NULL or empty");
        return NULL;
    }
    if (!token || strcmp(token, expected_token) != 0) {
        fmu_refuse(&tmp, "instantiate",
                   "the %s \"%s\" is not this FMU's (%s expects \"%s\": an FMU's binary and its "
                   "modelDescription.xml must come from the same build)",
                   fmi_version == 2 ? "GUID" : "instantiationToken", token ? token : "(NULL)",
                   fmu_model_name(&tmp), expected_token);
        return NULL;
    }
    inst = (FmuInstance *)calloc(1, sizeof *inst);
    if (!inst) {
        fmu_refuse(&tmp, "instantiate", "out of memory");
        return NULL;
    }
    inst->magic = FMU_MAGIC;
    inst->fmi_version = fmi_version;
    inst->name = copy_string(name);
    inst->resource_location = copy_string(resource_location ? resource_location : "");
    inst->emit = emit;
    inst->host_logger = host_logger;
    inst->host_env = host_env;
    inst->logging_on = logging_on != 0;
    inst->categories = ~0u;
    if (!inst->name || !inst->resource_location) {
        fmu_refuse(&tmp, "instantiate", "out of memory");
        fmu_free_instance(inst);
        return NULL;
    }
    set_start_values(&inst->core);
    fmu_log(inst, FMU_OK, "logEvents", "instantiated %s (FMI %d.0 co-simulation)", fmu_model_name(inst),
            fmi_version);
    return inst;
}

void fmu_free_instance(FmuInstance *inst)
{
    if (!inst || inst->magic != FMU_MAGIC) return;
    inst->magic = 0;
    free(inst->name);
    free(inst->resource_location);
    free(inst);
}

void fmu_reset(FmuInstance *inst)
{
    set_start_values(&inst->core);
    fmu_log(inst, FMU_OK, "logEvents", "reset: start values, state %s",
            fmu_state_name(inst, FMU_INSTANTIATED));
}

FmuStatus fmu_set_debug_logging(FmuInstance *inst, const char *call, int logging_on, size_t n,
                                const char *const categories[])
{
    unsigned mask = 0;
    size_t k;
    int c;
    if (n > 0 && !categories) return fmu_refuse(inst, call, "categories is NULL with nCategories = %zu", n);
    for (k = 0; k < n; k++) {
        int found = 0;
        if (!categories[k]) return fmu_refuse(inst, call, "category %zu is NULL", k);
        for (c = 0; c < FMU_N_CATEGORIES; c++)
            if (strcmp(categories[k], fmu_categories[c]) == 0) {
                mask |= 1u << c;
                found = 1;
            }
        if (!found)
            return fmu_refuse(inst, call, "unknown log category \"%s\" (allowed: logEvents, "
                              "logStatusWarning, logStatusDiscard, logStatusError, "
                              "logStatusFatal, logAll)", categories[k]);
    }
    inst->logging_on = logging_on != 0;
    inst->categories = n == 0 || (mask & (1u << (FMU_N_CATEGORIES - 1))) ? ~0u : mask;
    return FMU_OK;
}

const char *fmu_state_name(const FmuInstance *inst, FmuState state)
{
    int v2 = inst->fmi_version == 2;
    switch (state) {
    case FMU_INSTANTIATED: return v2 ? "instantiated" : "Instantiated";
    case FMU_INIT_MODE: return v2 ? "initializationMode" : "Initialization Mode";
    case FMU_STEP_MODE: return v2 ? "stepComplete" : "Step Mode";
    case FMU_STEP_FAILED: return v2 ? "stepFailed" : "Step Mode after a discarded step";
    case FMU_TERMINATED: return v2 ? "terminated" : "Terminated";
    case FMU_ERROR_STATE: return v2 ? "error" : "error (after fmi3Error)";
    case FMU_EVENT_MODE: return "Event Mode";
    }
    return "?";
}

FmuStatus fmu_check_state(FmuInstance *inst, const char *call, unsigned mask)
{
    char allowed[256];
    size_t used = 0;
    unsigned bit;
    if (!inst || inst->magic != FMU_MAGIC) return FMU_ERROR; /* nothing to log through */
    if (inst->core.state & mask) return FMU_OK;
    allowed[0] = '\0';
    for (bit = 1; bit <= FMU_LAST_STATE; bit <<= 1)
        if (mask & bit && used < sizeof allowed)
            used += (size_t)snprintf(allowed + used, sizeof allowed - used, "%s%s", used ? ", " : "",
                                     fmu_state_name(inst, (FmuState)bit));
    return fmu_refuse(inst, call, "not allowed in state %s (allowed in: %s)",
                      fmu_state_name(inst, inst->core.state), mask ? allowed : "no state: not supported");
}

/* the first Real output that is not finite, or -1 */
static int non_finite_output(const FmuInstance *inst)
{
    int k;
    for (k = 0; k < N_VARIABLES; k++)
        if (fmu_variables[k].causality == FMU_OUTPUT && fmu_variables[k].type == FMU_REAL &&
            !isfinite(inst->core.r[k]))
            return k;
    return -1;
}

/* model_initialize, and a check of the outputs it gives; 0 ok, else msg says why */
static int initialize(FmuInstance *inst, char *msg, size_t len)
{
    int bad;
    inst->core.time = inst->core.start_time;
    if (model_initialize(inst, msg, len)) return 1;
    bad = non_finite_output(inst);
    if (bad >= 0) {
        char v[40];
        repr_double(inst->core.r[bad], v, sizeof v);
        snprintf(msg, len, "initial output %s = %s is not a finite number", fmu_variables[bad].name, v);
        return 1;
    }
    inst->core.dirty = 0;
    return 0;
}

FmuStatus fmu_enter_initialization(FmuInstance *inst, const char *call, double start_time,
                                   int stop_time_defined, double stop_time)
{
    if (!isfinite(start_time))
        return fmu_refuse(inst, call, "the start time %g s is not a finite number", start_time);
    if (stop_time_defined && !(isfinite(stop_time) && stop_time >= start_time))
        return fmu_refuse(inst, call, "the stop time %g s is not a finite number >= the start time %g s",
                          stop_time, start_time);
    inst->core.start_time = start_time;
    inst->core.time = start_time;
    inst->core.stop_time = stop_time;
    inst->core.stop_time_defined = stop_time_defined != 0;
    inst->core.state = FMU_INIT_MODE;
    inst->core.dirty = 1;
#ifdef FMU_CLOCK_COUNTDOWN
    /* a countdown clock: the FMU announces each tick one interval ahead, the first one interval
       after the start time (the host reads it with fmi3GetIntervalDecimal) */
    inst->core.ticks = 1;
    inst->core.interval_announced = 1;
#else
    inst->core.ticks = 0;
#endif
    inst->core.clock_active = 0;
    return FMU_OK;
}

FmuStatus fmu_exit_initialization(FmuInstance *inst, const char *call)
{
    char msg[MSG_LEN];
    if (initialize(inst, msg, sizeof msg)) {
        inst->core.state = FMU_ERROR_STATE;
        return fmu_refuse(inst, call, "%s: %s cannot start (reset the instance, then set valid "
                          "parameters)", msg, fmu_model_name(inst));
    }
    inst->core.state = inst->event_mode_used ? FMU_EVENT_MODE : FMU_STEP_MODE;
    fmu_log(inst, FMU_OK, "logEvents", "initialised at t = %g s%s", inst->core.time,
            inst->event_mode_used ? ", in Event Mode (eventModeUsed)" : "");
    return FMU_OK;
}

/* The state before a step, and back after a refused one: all of the core, but for the region of
 * the model's data its config.h names in MODEL_ROLLBACK_SKIP (a cache of derived data, kept as the
 * step left it). */
static void core_copy(FmuCore *to, const FmuCore *from)
{
#ifdef MODEL_ROLLBACK_SKIP
    const char *f = (const char *)from;
    char *t = (char *)to;
    size_t at = (size_t)((const char *)&MODEL_ROLLBACK_SKIP(from->model) - f);
    size_t len = sizeof MODEL_ROLLBACK_SKIP(from->model);
    memcpy(t, f, at);
    memcpy(t + at + len, f + at + len, sizeof *to - at - len);
#else
    *to = *from;
#endif
}

FmuStatus fmu_do_step(FmuInstance *inst, const char *call, double t, double h)
{
    char msg[MSG_LEN];
    int bad;
    if (!(isfinite(t) && isfinite(h) && h > 0.0))
        return fmu_refuse(inst, call, "the communication step size %g s (at t = %g s) is not a finite "
                          "positive number", h, t);
    if (inst->core.stop_time_defined && t + h > inst->core.stop_time + 1e-9 * (1.0 + fabs(inst->core.stop_time)))
        return fmu_refuse(inst, call, "the step from t = %.17g s by %g s ends after the stop time %.17g s "
                          "given at initialisation", t, h, inst->core.stop_time);
#ifdef MODEL_CLOCK
    if (inst->event_mode_used) {
        /* clocked: the state changes at the ticks only; a step may reach the next tick, not pass it */
        double next = tick_time(inst, inst->core.ticks);
        if (t + h > next + tick_tolerance(inst))
            return fmu_refuse(inst, call, "the step from t = %.17g s by %g s passes the tick of clock %s at "
                              "t = %.17g s, which was not activated (eventModeUsed = true: the host enters "
                              "Event Mode, activates the clock with fmi3SetClock and calls "
                              "fmi3UpdateDiscreteStates at every tick, start time + k * %g s)",
                              t, h, CLOCK_NAME, next, fmu_clock_interval(inst));
        inst->core.time = t + h;
        return FMU_OK;
    }
#endif
    core_copy(&inst->saved, &inst->core);
    if (model_do_step(inst, t, h, msg, sizeof msg)) {
        core_copy(&inst->core, &inst->saved);
        inst->core.state = FMU_ERROR_STATE;
        return fmu_refuse(inst, call, "step at t = %.17g s by %g s: %s", t, h, msg);
    }
    bad = non_finite_output(inst);
    if (bad >= 0) {
        char v[40];
        repr_double(inst->core.r[bad], v, sizeof v);
        core_copy(&inst->core, &inst->saved);
        if (inst->fmi_version == 2) inst->core.state = FMU_STEP_FAILED;
        fmu_log(inst, FMU_DISCARD, "logStatusDiscard",
                "%s: step at t = %.17g s by %g s refused: it would give output %s = %s; the state "
                "before the step is kept", call, t, h, fmu_variables[bad].name, v);
        return FMU_DISCARD;
    }
    inst->core.time = t + h;
    return FMU_OK;
}

#ifdef MODEL_CLOCK
/* ---------------------------------------------------------------------------------------- */
/* the clock                                                                                 */

double fmu_clock_interval(const FmuInstance *inst) { return inst->core.r[CLOCK_INTERVAL_VR]; }

static double tick_time(const FmuInstance *inst, int64_t n)
{
    return inst->core.start_time + (double)n * fmu_clock_interval(inst);
}

double fmu_next_tick(const FmuInstance *inst) { return tick_time(inst, inst->core.ticks); }

/* how far from a tick's time a host's time may be and still be that tick [s] */
static double tick_tolerance(const FmuInstance *inst) { return 1e-6 * fmu_clock_interval(inst); }

FmuStatus fmu_set_clock_interval(FmuInstance *inst, const char *call, double interval)
{
    const FmuVariable *p = &fmu_variables[CLOCK_INTERVAL_VR];
    char msg[MSG_LEN], v[40], now[40];
    repr_double(interval, v, sizeof v);
    repr_double(inst->core.r[CLOCK_INTERVAL_VR], now, sizeof now);
    if (out_of_range(p, interval, msg, sizeof msg))
        return fmu_refuse(inst, call, "the interval %s s of clock %s is the %s; %s; the interval %s s is kept",
                          v, CLOCK_NAME, p->name, msg, now);
    if (inst->core.interval_param_set && interval != inst->core.r[CLOCK_INTERVAL_VR])
        return fmu_refuse(inst, call, "the interval %s s of clock %s differs from %s = %s s: the clock's "
                          "interval is %s (set one of them, or both to the same value); %s = %s s is kept",
                          v, CLOCK_NAME, p->name, now, p->name, p->name, now);
    inst->core.r[CLOCK_INTERVAL_VR] = interval;
    inst->core.interval_set = 1;
    inst->core.dirty = 1;
    return FMU_OK;
}

FmuStatus fmu_set_clock(FmuInstance *inst, const char *call, int active)
{
    double t = inst->core.time, next, interval = fmu_clock_interval(inst);
    if (!active) {
        inst->core.clock_active = 0;
        return FMU_OK;
    }
    if (inst->core.clock_active) return FMU_OK;
    next = tick_time(inst, inst->core.ticks);
#ifdef FMU_CLOCK_COUNTDOWN
    if (t < next - tick_tolerance(inst))
        return fmu_refuse(inst, call, "clock %s activated at t = %.17g s: it is a countdown clock, whose next "
                          "tick the FMU announces with fmi3GetIntervalDecimal (%g s from t = %.17g s, at "
                          "t = %.17g s; the first one interval after the start time); the clock stays inactive",
                          CLOCK_NAME, t, next - t, t, next);
#endif
    if (fabs(t - next) > tick_tolerance(inst)) {
        double k = (t - inst->core.start_time) / interval;
        if (fabs(k - floor(k + 0.5)) * interval <= tick_tolerance(inst) && t < next)
            return fmu_refuse(inst, call, "clock %s already ticked at t = %.17g s; its next tick is at "
                              "t = %.17g s (the clock stays inactive)", CLOCK_NAME, t, next);
        return fmu_refuse(inst, call, "clock %s activated at t = %.17g s, which is not a multiple of its "
                          "interval %s = %g s from the start time %g s (its next tick is at t = %.17g s); "
                          "the clock stays inactive", CLOCK_NAME, t, fmu_variables[CLOCK_INTERVAL_VR].name,
                          interval, inst->core.start_time, next);
    }
    inst->core.clock_active = 1;
    return FMU_OK;
}

FmuStatus fmu_update_discrete_states(FmuInstance *inst, const char *call)
{
    char msg[MSG_LEN];
    int bad;
    if (!inst->core.clock_active) return FMU_OK;
    core_copy(&inst->saved, &inst->core);
    if (model_clock_tick(inst, inst->core.time, fmu_clock_interval(inst), msg, sizeof msg)) {
        core_copy(&inst->core, &inst->saved);
        return fmu_refuse(inst, call, "tick of clock %s at t = %.17g s: %s; the state before it is kept",
                          CLOCK_NAME, inst->core.time, msg);
    }
    bad = non_finite_output(inst);
    if (bad >= 0) {
        char v[40];
        repr_double(inst->core.r[bad], v, sizeof v);
        core_copy(&inst->core, &inst->saved);
        return fmu_refuse(inst, call, "tick of clock %s at t = %.17g s would give output %s = %s; the state "
                          "before it is kept", CLOCK_NAME, inst->core.time, fmu_variables[bad].name, v);
    }
    inst->core.clock_active = 0;
    inst->core.ticks++;
    inst->core.interval_announced = 1;  /* FMU_CLOCK_COUNTDOWN: the next tick, one interval on */
    return FMU_OK;
}

FmuStatus fmu_enter_step_mode(FmuInstance *inst, const char *call)
{
    if (inst->core.clock_active)
        return fmu_refuse(inst, call, "clock %s was activated at t = %.17g s but its tick has not run: call "
                          "fmi3UpdateDiscreteStates first (or deactivate the clock); the instance stays in "
                          "Event Mode", CLOCK_NAME, inst->core.time);
    inst->core.state = FMU_STEP_MODE;
    return FMU_OK;
}

FmuStatus fmu_enter_event_mode(FmuInstance *inst, const char *call)
{
    if (!inst->event_mode_used)
        return fmu_refuse(inst, call, "the instance was made with eventModeUsed = false: it has no Event Mode "
                          "and samples at every fmi3DoStep (instantiate it with eventModeUsed = true to drive "
                          "clock %s)", CLOCK_NAME);
    inst->core.state = FMU_EVENT_MODE;
    return FMU_OK;
}
#endif

FmuStatus fmu_terminate(FmuInstance *inst, const char *call)
{
    (void)call;
    inst->core.state = FMU_TERMINATED;
    fmu_log(inst, FMU_OK, "logEvents", "terminated at t = %g s", inst->core.time);
    return FMU_OK;
}

/* ---------------------------------------------------------------------------------------- */
/* values                                                                                    */

static const char *type_name(const FmuInstance *inst, int type)
{
    if (type == FMU_REAL) return inst->fmi_version == 2 ? "Real" : "Float64";
    return inst->fmi_version == 2 ? "Integer" : "Int32";
}

/* checks shared by get and set: pointers, array size, each value reference and its type */
static FmuStatus check_refs(FmuInstance *inst, const char *call, const unsigned vr[], size_t nvr,
                            const void *values, size_t nvalues, int type)
{
    size_t k;
    if (nvr == 0) return FMU_OK;
    if (!vr) return fmu_refuse(inst, call, "the value reference array is NULL (nvr = %zu)", nvr);
    if (!values) return fmu_refuse(inst, call, "the value array is NULL (nvr = %zu)", nvr);
    if (nvalues != nvr)
        return fmu_refuse(inst, call, "%zu values for %zu value references (all variables of this "
                          "FMU are scalars: one value each)", nvalues, nvr);
    for (k = 0; k < nvr; k++) {
        if (vr[k] >= (unsigned)N_VARIABLES)
            return fmu_refuse(inst, call, "value reference %u (at index %zu) is not a variable of %s "
                              "(value references 0 .. %d)", vr[k], k, fmu_model_name(inst), N_VARIABLES - 1);
        if (fmu_variables[vr[k]].type != type)
            return fmu_refuse(inst, call, "%s (value reference %u) is of type %s, not %s",
                              fmu_variables[vr[k]].name, vr[k],
                              type_name(inst, fmu_variables[vr[k]].type), type_name(inst, type));
    }
    return FMU_OK;
}

/* outputs computed on demand in Initialization Mode from the values set so far */
static FmuStatus update_if_dirty(FmuInstance *inst, const char *call)
{
    char msg[MSG_LEN];
    if (inst->core.state != FMU_INIT_MODE || !inst->core.dirty) return FMU_OK;
    if (initialize(inst, msg, sizeof msg)) return fmu_refuse(inst, call, "the outputs cannot be computed: %s", msg);
    return FMU_OK;
}

FmuStatus fmu_get_real(FmuInstance *inst, const char *call, const unsigned vr[], size_t nvr,
                       double values[], size_t nvalues)
{
    size_t k;
    if (check_refs(inst, call, vr, nvr, values, nvalues, FMU_REAL) != FMU_OK) return FMU_ERROR;
    if (nvr && update_if_dirty(inst, call) != FMU_OK) return FMU_ERROR;
    for (k = 0; k < nvr; k++) values[k] = inst->core.r[vr[k]];
    return FMU_OK;
}

FmuStatus fmu_get_int(FmuInstance *inst, const char *call, const unsigned vr[], size_t nvr,
                      int32_t values[], size_t nvalues)
{
    size_t k;
    if (check_refs(inst, call, vr, nvr, values, nvalues, FMU_INTEGER) != FMU_OK) return FMU_ERROR;
    if (nvr && update_if_dirty(inst, call) != FMU_OK) return FMU_ERROR;
    for (k = 0; k < nvr; k++) values[k] = inst->core.i[vr[k]];
    return FMU_OK;
}

/* may variable v be set in the present state? */
static FmuStatus check_settable(FmuInstance *inst, const char *call, unsigned vr)
{
    const FmuVariable *v = &fmu_variables[vr];
    if (v->causality == FMU_OUTPUT)
        return fmu_refuse(inst, call, "%s is an output: it cannot be set", v->name);
    if (v->causality == FMU_PARAMETER && v->variability == FMU_FIXED &&
        !(inst->core.state & (FMU_INSTANTIATED | FMU_INIT_MODE)))
        return fmu_refuse(inst, call, "parameter %s is fixed: it can be set only before the end of "
                          "initialisation (state now %s)", v->name, fmu_state_name(inst, inst->core.state));
    return FMU_OK;
}

/* is value within v's declared range? 0 if so, else msg in the Python model's words */
static int out_of_range(const FmuVariable *v, double value, char *msg, size_t len)
{
    int lo_open = (v->flags & FMU_MIN_EXCLUSIVE) != 0, hi_open = (v->flags & FMU_MAX_EXCLUSIVE) != 0;
    int ok = isfinite(value) && (lo_open ? value > v->min : value >= v->min) &&
             (hi_open ? value < v->max : value <= v->max);
    char s[40];
    if (ok) return 0;
    if (v->type == FMU_INTEGER)
        snprintf(s, sizeof s, "%.0f", value);
    else
        repr_double(value, s, sizeof s);
    if (!isfinite(value))
        snprintf(msg, len, "%s %s = %s is not a finite number", causality_name(v->causality), v->name, s);
    else if (isinf(v->max))
        snprintf(msg, len, "%s %s = %s is out of range: allowed %s %g", causality_name(v->causality),
                 v->name, s, lo_open ? ">" : ">=", v->min);
    else
        snprintf(msg, len, "%s %s = %s is out of range: allowed %c%g, %g%c", causality_name(v->causality),
                 v->name, s, lo_open ? '(' : '[', v->min, v->max, hi_open ? ')' : ']');
    return 1;
}

FmuStatus fmu_set_real(FmuInstance *inst, const char *call, const unsigned vr[], size_t nvr,
                       const double values[], size_t nvalues)
{
    size_t k;
    char msg[MSG_LEN], kept[40];
    if (check_refs(inst, call, vr, nvr, values, nvalues, FMU_REAL) != FMU_OK) return FMU_ERROR;
    /* all checked before any is set: a refused call changes nothing */
    for (k = 0; k < nvr; k++) {
        if (check_settable(inst, call, vr[k]) != FMU_OK) return FMU_ERROR;
        if (out_of_range(&fmu_variables[vr[k]], values[k], msg, sizeof msg)) {
            repr_double(inst->core.r[vr[k]], kept, sizeof kept);
            return fmu_refuse(inst, call, "%s; the last valid value %s is kept", msg, kept);
        }
#ifdef MODEL_CLOCK
        if (vr[k] == CLOCK_INTERVAL_VR && inst->core.interval_set && values[k] != inst->core.r[vr[k]]) {
            char v[40];
            repr_double(values[k], v, sizeof v);
            repr_double(inst->core.r[vr[k]], kept, sizeof kept);
            return fmu_refuse(inst, call, "%s = %s s differs from the interval %s s set for clock %s "
                              "(fmi3SetIntervalDecimal): %s is the clock's interval; %s s is kept",
                              fmu_variables[vr[k]].name, v, kept, CLOCK_NAME, fmu_variables[vr[k]].name, kept);
        }
#endif
    }
    for (k = 0; k < nvr; k++) {
        inst->core.r[vr[k]] = values[k];
#ifdef MODEL_CLOCK
        if (vr[k] == CLOCK_INTERVAL_VR) inst->core.interval_param_set = 1;
#endif
    }
    if (nvr) inst->core.dirty = 1;
    return FMU_OK;
}

FmuStatus fmu_set_int(FmuInstance *inst, const char *call, const unsigned vr[], size_t nvr,
                      const int32_t values[], size_t nvalues)
{
    size_t k;
    char msg[MSG_LEN];
    if (check_refs(inst, call, vr, nvr, values, nvalues, FMU_INTEGER) != FMU_OK) return FMU_ERROR;
    for (k = 0; k < nvr; k++) {
        if (check_settable(inst, call, vr[k]) != FMU_OK) return FMU_ERROR;
        if (out_of_range(&fmu_variables[vr[k]], (double)values[k], msg, sizeof msg))
            return fmu_refuse(inst, call, "%s; the last valid value %d is kept", msg, (int)inst->core.i[vr[k]]);
    }
    for (k = 0; k < nvr; k++) inst->core.i[vr[k]] = values[k];
    if (nvr) inst->core.dirty = 1;
    return FMU_OK;
}

FmuStatus fmu_no_such_type(FmuInstance *inst, const char *call, const unsigned vr[], size_t nvr,
                           const void *values, const char *type)
{
    if (nvr == 0) return FMU_OK;
    if (!vr) return fmu_refuse(inst, call, "the value reference array is NULL (nvr = %zu)", nvr);
    if (!values) return fmu_refuse(inst, call, "the value array is NULL (nvr = %zu)", nvr);
    if (vr[0] < (unsigned)N_VARIABLES)
        return fmu_refuse(inst, call, "%s (value reference %u) is of type %s, not %s; %s has no %s "
                          "variables", fmu_variables[vr[0]].name, vr[0],
                          type_name(inst, fmu_variables[vr[0]].type), type, fmu_model_name(inst), type);
    return fmu_refuse(inst, call, "value reference %u is not a variable of %s; it has no %s variables",
                      vr[0], fmu_model_name(inst), type);
}

/* ---------------------------------------------------------------------------------------- */
/* FMU state                                                                                 */

#define STATE_MAGIC 0x5354474du /* "MGTS" */

/** An FMU state: a header that names the FMU and checks the bytes, and the core. */
typedef struct {
    uint32_t magic;
    uint32_t size;              /* sizeof(FmuState blob) */
    char token[64];             /* MODEL_NAME and the FMI version it was taken from */
    uint64_t checksum;          /* FNV-1a of core */
    FmuCore core;
} StateBlob;

static uint64_t fnv1a(const void *data, size_t n)
{
    const unsigned char *p = (const unsigned char *)data;
    uint64_t h = 1469598103934665603ull;
    size_t k;
    for (k = 0; k < n; k++) {
        h ^= p[k];
        h *= 1099511628211ull;
    }
    return h;
}

static void blob_token(const FmuInstance *inst, char token[64])
{
    memset(token, 0, 64);
    snprintf(token, 64, "%s FMI %d.0", fmu_model_name(inst), inst->fmi_version);
}

/* 0 if blob is a valid state of this FMU, else logs and returns FMU_ERROR */
static FmuStatus check_blob(FmuInstance *inst, const char *call, const StateBlob *blob)
{
    char token[64];
    blob_token(inst, token);
    if (blob->magic != STATE_MAGIC || blob->size != sizeof *blob)
        return fmu_refuse(inst, call, "the bytes are not an FMU state of this FMU (wrong header or size)");
    if (memcmp(blob->token, token, sizeof token) != 0)
        return fmu_refuse(inst, call, "the FMU state was taken from \"%.63s\", not from %s", blob->token, token);
    if (fnv1a(&blob->core, sizeof blob->core) != blob->checksum)
        return fmu_refuse(inst, call, "the FMU state is corrupt (its checksum does not match)");
    return FMU_OK;
}

static void fill_blob(FmuInstance *inst, StateBlob *blob)
{
    memset(blob, 0, sizeof *blob);
    blob->magic = STATE_MAGIC;
    blob->size = sizeof *blob;
    blob_token(inst, blob->token);
    blob->core = inst->core;
    blob->checksum = fnv1a(&blob->core, sizeof blob->core);
}

FmuStatus fmu_get_state(FmuInstance *inst, const char *call, void **state)
{
    StateBlob *blob;
    if (!state) return fmu_refuse(inst, call, "the FMUstate pointer is NULL");
    if (*state) {
        /* the host passes a state it got before: overwrite it in place */
        if (check_blob(inst, call, (StateBlob *)*state) != FMU_OK) return FMU_ERROR;
        blob = (StateBlob *)*state;
    } else {
        blob = (StateBlob *)calloc(1, sizeof *blob);
        if (!blob) return fmu_refuse(inst, call, "out of memory");
    }
    fill_blob(inst, blob);
    *state = blob;
    return FMU_OK;
}

FmuStatus fmu_set_state(FmuInstance *inst, const char *call, const void *state)
{
    const StateBlob *blob = (const StateBlob *)state;
    if (!state) return fmu_refuse(inst, call, "the FMU state is NULL");
    if (check_blob(inst, call, blob) != FMU_OK) return FMU_ERROR;
    inst->core = blob->core;
    return FMU_OK;
}

FmuStatus fmu_free_state(FmuInstance *inst, const char *call, void **state)
{
    if (!state) return fmu_refuse(inst, call, "the FMUstate pointer is NULL");
    if (!*state) return FMU_OK;
    if (check_blob(inst, call, (StateBlob *)*state) != FMU_OK) return FMU_ERROR;
    memset(*state, 0, sizeof(StateBlob));
    free(*state);
    *state = NULL;
    return FMU_OK;
}

size_t fmu_serialized_size(void) { return sizeof(StateBlob); }

FmuStatus fmu_serialize(FmuInstance *inst, const char *call, const void *state, unsigned char *bytes,
                        size_t size)
{
    if (!state) return fmu_refuse(inst, call, "the FMU state is NULL");
    if (!bytes) return fmu_refuse(inst, call, "the byte array is NULL");
    if (size < sizeof(StateBlob))
        return fmu_refuse(inst, call, "the byte array holds %zu bytes; a state needs %zu", size, sizeof(StateBlob));
    if (check_blob(inst, call, (const StateBlob *)state) != FMU_OK) return FMU_ERROR;
    memcpy(bytes, state, sizeof(StateBlob));
    return FMU_OK;
}

FmuStatus fmu_deserialize(FmuInstance *inst, const char *call, const unsigned char *bytes, size_t size,
                          void **state)
{
    StateBlob *blob;
    if (!bytes) return fmu_refuse(inst, call, "the byte array is NULL");
    if (!state) return fmu_refuse(inst, call, "the FMUstate pointer is NULL");
    if (size != sizeof(StateBlob))
        return fmu_refuse(inst, call, "%zu bytes are not an FMU state of %s (a state has %zu bytes)", size,
                          fmu_model_name(inst), sizeof(StateBlob));
    /* copied first: the host's bytes need not be aligned for a StateBlob */
    blob = (StateBlob *)calloc(1, sizeof *blob);
    if (!blob) return fmu_refuse(inst, call, "out of memory");
    memcpy(blob, bytes, sizeof *blob);
    if (check_blob(inst, call, blob) != FMU_OK) {
        free(blob);
        return FMU_ERROR;
    }
    /* a state the host passes back is overwritten in place, else the new one is returned */
    if (*state && ((StateBlob *)*state)->magic == STATE_MAGIC) {
        memcpy(*state, blob, sizeof *blob);
        free(blob);
        return FMU_OK;
    }
    *state = blob;
    return FMU_OK;
}
