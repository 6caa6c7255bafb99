/* The generic FMU layer, written once for every model and both FMI versions.
 *
 * A model supplies config.h (its identity, its variable table MODEL_VARIABLES and its internal
 * state ModelData, a plain struct without pointers) and model.c (model_initialize, model_do_step:
 * its equations). fmi2Functions.c and fmi3Functions.c turn the FMI calls into the calls below,
 * each after checking that the call is allowed in the instance's present state (their tables of
 * state masks). Everything else is here: the values of the variables, argument and range checks,
 * the life cycle, logging, and the FMU state (copy, restore, serialise).
 *
 * Statuses have the numbers FMI 2.0 and FMI 3.0 both give them (OK 0 .. Fatal 4).
 *
 * What a refusal does (the same in both versions):
 *   - a call in a state that does not allow it, a NULL pointer, an unknown value reference, a
 *     value of the wrong type, a non-finite or out-of-range value, setting an output or a fixed
 *     parameter after initialisation: FMU_ERROR, logged naming the call, the variable and what is
 *     allowed; the call changes nothing and the instance stays in its state;
 *   - exitInitializationMode that the model refuses (a combination of parameters, the design),
 *     and a step the model refuses (a step size the controller cannot serve): FMU_ERROR, logged,
 *     the instance enters the error state (from there: reset, free, get values, set a state);
 *   - a step that would give a non-finite output: FMU_DISCARD, logged, the state before the
 *     step kept.
 * Errors, discards and warnings are logged whatever the host's logging setting; loggingOn and
 * the categories only gate the informational messages (status OK).
 */
#ifndef FMU_CORE_H
#define FMU_CORE_H

#include <stddef.h>
#include <stdint.h>

#include "config.h"

typedef enum { FMU_OK = 0, FMU_WARNING = 1, FMU_DISCARD = 2, FMU_ERROR = 3, FMU_FATAL = 4 } FmuStatus;

/* Variable types, causalities, variabilities of the MODEL_VARIABLES table. */
#define FMU_REAL 1
#define FMU_INTEGER 2
#define FMU_PARAMETER 1
#define FMU_INPUT 2
#define FMU_OUTPUT 3
#define FMU_FIXED 1
#define FMU_TUNABLE 2
#define FMU_DISCRETE 3
#define FMU_CONTINUOUS 4
/* Flags: the lower bound is exclusive (the value must be > min); the upper one (< max). */
#define FMU_MIN_EXCLUSIVE 1
#define FMU_MAX_EXCLUSIVE 2

/* The instance's states, as bits so that a call's allowed states are a mask.
 * FMI 2.0 names: instantiated, initializationMode, stepComplete, stepFailed, terminated, error.
 * FMI 3.0 names: Instantiated, Initialization Mode, Step Mode, (none), Terminated, error. */
typedef enum {
    FMU_INSTANTIATED = 1 << 0,
    FMU_INIT_MODE = 1 << 1,
    FMU_STEP_MODE = 1 << 2,
    FMU_STEP_FAILED = 1 << 3,
    FMU_TERMINATED = 1 << 4,
    FMU_ERROR_STATE = 1 << 5,
    FMU_EVENT_MODE = 1 << 6     /* FMI 3.0 only: Event Mode (an instance with eventModeUsed) */
} FmuState;
#define FMU_ANY_STATE (FMU_INSTANTIATED | FMU_INIT_MODE | FMU_STEP_MODE | FMU_STEP_FAILED | \
                       FMU_TERMINATED | FMU_ERROR_STATE | FMU_EVENT_MODE)
#define FMU_LAST_STATE FMU_EVENT_MODE

/* A clocked model (FMI 3.0): config.h defines MODEL_CLOCK(X) as one row
 *     X(name, interval, description)
 * declaring a periodic input clock `name` (value reference FMU_VR_CLOCK) whose interval is the
 * Real parameter `interval` of MODEL_VARIABLES (the clock's interval and that parameter are one
 * value), and model.c defines model_clock_tick. Every output of a clocked model is clocked by it.
 * An instance made with eventModeUsed = true then changes its state only at the clock's ticks:
 * Event Mode, fmi3SetClock (at a multiple of the interval from the start time), and
 * fmi3UpdateDiscreteStates, which runs model_clock_tick; its fmi3DoStep only advances the time,
 * and may not pass a tick that was not activated. Without eventModeUsed the model steps as an
 * unclocked one (model_do_step at every step). */
#ifdef MODEL_CLOCK
#define FMU_CLOCK_INTERVAL_ROW(name, interval, desc) VR_##interval
#define FMU_CLOCK_NAME_ROW(name, interval, desc) #name
#endif

/* value reference of each variable: VR_<name> = its index in MODEL_VARIABLES */
#define FMU_VR_ENUM(name, type, causality, variability, unit, start, min, max, flags, desc) VR_##name,
enum { MODEL_VARIABLES(FMU_VR_ENUM) N_VARIABLES };

/** One row of the variable table. */
typedef struct {
    const char *name;
    int type, causality, variability;
    double start, min, max;
    int flags;
} FmuVariable;

extern const FmuVariable fmu_variables[N_VARIABLES];

/** Everything an FMU state holds: the life-cycle state, the time, every variable's value
 *  (parameters included) and the model's internal state. Plain data, no pointers: a copy is a
 *  memcpy and its serialisation its bytes. */
typedef struct {
    FmuState state;
    int dirty;                  /* parameters or inputs set since the outputs were computed */
    double time, start_time, stop_time;
    int stop_time_defined;
    double r[N_VARIABLES];      /* Real values, by value reference */
    int32_t i[N_VARIABLES];     /* Integer values, by value reference */
    /* the clock (MODEL_CLOCK; unused otherwise) */
    int clock_active;           /* activated in this Event Mode, its tick not yet run */
    int64_t ticks;              /* ticks run: the next is at start_time + ticks * interval */
    int interval_set;           /* the host set the clock's interval (fmi3SetIntervalDecimal) */
    int interval_param_set;     /* the host set the interval's parameter (fmi3SetFloat64) */
    int interval_announced;     /* FMU_CLOCK_COUNTDOWN: a next tick announced, not yet read by the host */
    ModelData model;
} FmuCore;

typedef struct FmuInstance FmuInstance;
/** The host's logger, kept as a generic function pointer (each FMI version casts it back). */
typedef void (*FmuHostFunction)(void);
/** How the FMI wrapper passes a message on to the host's logger. */
typedef void (*FmuEmit)(FmuInstance *inst, FmuStatus status, const char *category, const char *text);

struct FmuInstance {
    uint32_t magic;             /* FMU_MAGIC while the instance lives */
    int fmi_version;            /* 2 or 3 */
    char *name;
    char *resource_location;
    FmuEmit emit;
    FmuHostFunction host_logger; /* the host's callback, used by emit */
    void *host_env;
    int logging_on;
    int event_mode_used;        /* FMI 3.0: instantiated with eventModeUsed = true (a clocked model) */
    int clock_read_warned;      /* FMI 3.0: the clock was read as a Float64 (warned once) */
    unsigned categories;        /* enabled informational categories (bits of FMU_CATEGORIES) */
    FmuCore core;
    FmuCore saved;              /* the state before the present step (rollback of a refused step) */
};

#define FMU_MAGIC 0x4d474c46u  /* "MGLF" */

/** Access to the values in model.c: R(name), I(name). */
#define R(name) (inst->core.r[VR_##name])
#define I(name) (inst->core.i[VR_##name])

/** The suffix of the FMI 3.0 version's model identifier (build_fmu.native.FMI3_SUFFIX): the FMI 2.0
 *  FMU is MODEL_NAME, the FMI 3.0 one MODEL_NAME_FMI3 ("MaglevControllerC3"). */
#define FMU_FMI3_SUFFIX "3"
#define MODEL_NAME_FMI3 MODEL_NAME FMU_FMI3_SUFFIX

/** The model identifier of the instance's FMU, the name its messages give: MODEL_NAME (FMI 2.0)
 *  or MODEL_NAME_FMI3 (FMI 3.0). */
const char *fmu_model_name(const FmuInstance *inst);

/** Log categories, in the order of the modelDescription.xml's LogCategories. */
#define FMU_N_CATEGORIES 6
extern const char *const fmu_categories[FMU_N_CATEGORIES];

/* --- the model's two functions (model.c) ------------------------------------------------ */
/** From the parameters (and inputs) in inst->core: set up inst->core.model and compute the
 *  outputs at the start time. 0: done; nonzero: refused, msg says why. */
int model_initialize(FmuInstance *inst, char *msg, size_t len);
/** Advance the model from t by h > 0 with the inputs held and set the outputs. 0: done;
 *  nonzero: refused, msg says why (the caller restores the state before the step). */
int model_do_step(FmuInstance *inst, double t, double h, char *msg, size_t len);

#ifdef MODEL_CLOCK
/** A tick of the clock at t: sample the inputs and update the model's state and outputs, for
 *  the interval `interval` until the next tick. 0: done; nonzero: refused, msg says why (the
 *  caller restores the state before the tick). */
int model_clock_tick(FmuInstance *inst, double t, double interval, char *msg, size_t len);
#endif

/* --- the generic layer (fmu_core.c) ----------------------------------------------------- */
/** Log a message with the instance's name. OK-status (informational) messages only when the
 *  host turned logging on and category is enabled; all others always. */
void fmu_log(FmuInstance *inst, FmuStatus status, const char *category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
/** Log a refusal of `call` (status FMU_ERROR, category logStatusError) and return FMU_ERROR. */
FmuStatus fmu_refuse(FmuInstance *inst, const char *call, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/** A new instance, or NULL (after logging why through emit when it can) if the token is not
 *  this FMU's or the memory runs out. */
FmuInstance *fmu_instantiate(int fmi_version, const char *name, const char *token,
                             const char *expected_token, const char *resource_location,
                             FmuEmit emit, FmuHostFunction host_logger, void *host_env, int logging_on);
void fmu_free_instance(FmuInstance *inst);
/** Start values, Instantiated state (fmi2Reset / fmi3Reset). */
void fmu_reset(FmuInstance *inst);
FmuStatus fmu_set_debug_logging(FmuInstance *inst, const char *call, int logging_on, size_t n,
                                const char *const categories[]);

/** Name of a state, in the words of the instance's FMI version (for messages). */
const char *fmu_state_name(const FmuInstance *inst, FmuState state);
/** FMU_OK if inst is a live instance and its state is one of mask; else logs (when it can)
 *  "CALL refused: not allowed in state X (allowed in: ...)" and returns FMU_ERROR. */
FmuStatus fmu_check_state(FmuInstance *inst, const char *call, unsigned mask);

FmuStatus fmu_enter_initialization(FmuInstance *inst, const char *call, double start_time,
                                   int stop_time_defined, double stop_time);
FmuStatus fmu_exit_initialization(FmuInstance *inst, const char *call);
FmuStatus fmu_do_step(FmuInstance *inst, const char *call, double t, double h);
FmuStatus fmu_terminate(FmuInstance *inst, const char *call);

#ifdef MODEL_CLOCK
/** The clock's interval [s]: the value of its interval parameter. */
double fmu_clock_interval(const FmuInstance *inst);
/** The time of the clock's next tick (not yet run) [s]. */
double fmu_next_tick(const FmuInstance *inst);
/** Set the clock's interval (Instantiated, Initialization Mode): it is the interval parameter's
 *  value, so it is refused if the host set that parameter to another value. */
FmuStatus fmu_set_clock_interval(FmuInstance *inst, const char *call, double interval);
/** Activate (active != 0) or deactivate the clock in Event Mode at the instance's time; refused
 *  if that time is not the next tick, start_time + ticks * interval. */
FmuStatus fmu_set_clock(FmuInstance *inst, const char *call, int active);
/** Run the tick of an activated clock (model_clock_tick); nothing if none is active. */
FmuStatus fmu_update_discrete_states(FmuInstance *inst, const char *call);
/** Event Mode -> Initialization done, Step Mode: refused while an activated tick has not run. */
FmuStatus fmu_enter_step_mode(FmuInstance *inst, const char *call);
/** Step Mode -> Event Mode (eventModeUsed only). */
FmuStatus fmu_enter_event_mode(FmuInstance *inst, const char *call);
#endif

/** Get/set of Real (FMI 3: Float64) and Integer (FMI 3: Int32) values, with every check.
 *  nvalues: the length of values (FMI 3 passes it; FMI 2 passes nvr). */
FmuStatus fmu_get_real(FmuInstance *inst, const char *call, const unsigned vr[], size_t nvr,
                       double values[], size_t nvalues);
FmuStatus fmu_set_real(FmuInstance *inst, const char *call, const unsigned vr[], size_t nvr,
                       const double values[], size_t nvalues);
FmuStatus fmu_get_int(FmuInstance *inst, const char *call, const unsigned vr[], size_t nvr,
                      int32_t values[], size_t nvalues);
FmuStatus fmu_set_int(FmuInstance *inst, const char *call, const unsigned vr[], size_t nvr,
                      const int32_t values[], size_t nvalues);
/** A get/set of a type this FMU has no variable of (Boolean, String, Float32, ...): nvr = 0 is
 *  a valid empty call, any value reference is refused naming the variable and its type. */
FmuStatus fmu_no_such_type(FmuInstance *inst, const char *call, const unsigned vr[], size_t nvr,
                           const void *values, const char *type_name);

/* FMU state: an opaque copy of FmuCore (with a header naming the FMU). */
FmuStatus fmu_get_state(FmuInstance *inst, const char *call, void **state);
FmuStatus fmu_set_state(FmuInstance *inst, const char *call, const void *state);
FmuStatus fmu_free_state(FmuInstance *inst, const char *call, void **state);
size_t fmu_serialized_size(void);
FmuStatus fmu_serialize(FmuInstance *inst, const char *call, const void *state, unsigned char *bytes,
                        size_t size);
FmuStatus fmu_deserialize(FmuInstance *inst, const char *call, const unsigned char *bytes, size_t size,
                          void **state);

#endif
