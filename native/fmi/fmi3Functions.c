/* FMI 3.0 Co-Simulation on the generic layer (fmu_core.h): the state table and the calls.
 *
 * Which call is allowed in which state (FMI 3.0, section 4.2, for a co-simulation FMU without
 * Configuration Mode or early return; Event Mode and one periodic input clock only for a clocked
 * model, MODEL_CLOCK in config.h: hasEventMode = true). Any other call order is refused with
 * fmi3Error and a logged "CALL refused: not allowed in state S (allowed in: ...)", and changes
 * nothing.
 *
 *   call                                   allowed in
 *   fmi3GetVersion                         any (no instance needed)
 *   fmi3InstantiateCoSimulation            - (creates an instance: Instantiated)
 *   fmi3InstantiateModelExchange,          - (refused: NULL and a logged message)
 *   fmi3InstantiateScheduledExecution
 *   fmi3FreeInstance, fmi3Reset            every state
 *   fmi3SetDebugLogging                    every state
 *   fmi3EnterInitializationMode            Instantiated             -> Initialization Mode
 *   fmi3ExitInitializationMode             Initialization Mode      -> Step Mode (or error)
 *   fmi3DoStep                             Step Mode                -> Step Mode (also after a
 *                                                                      discarded step) or error
 *   fmi3Terminate                          Step Mode                -> Terminated
 *   fmi3Get{Float64,Int32} (and the other  Initialization Mode, Step Mode, Terminated, error
 *   types: answered for nValueReferences
 *   = 0, refused for any variable)
 *   fmi3Set{Float64,Int32} (and others)    Instantiated, Initialization Mode, Step Mode (fixed
 *                                          parameters: Instantiated, Initialization Mode only;
 *                                          outputs and time never)
 *   fmi3Get/Set/FreeFMUState,              every state (a state set brings its own life-cycle
 *   fmi3SerializedFMUStateSize,            state with it)
 *   fmi3SerializeFMUState,
 *   fmi3DeserializeFMUState
 *   A clocked model (MODEL_CLOCK), instantiated with eventModeUsed = true (fmu_core.h):
 *   fmi3ExitInitializationMode             Initialization Mode      -> Event Mode
 *   fmi3EnterEventMode                     Step Mode                -> Event Mode
 *   fmi3SetClock                           Event Mode (at a tick: start time + k * interval)
 *   fmi3UpdateDiscreteStates               Event Mode (runs an activated clock's tick)
 *   fmi3EnterStepMode                      Event Mode, once the tick has run -> Step Mode
 *   fmi3Terminate                          Step Mode, Event Mode    -> Terminated
 *   fmi3Get/SetFloat64, Int32              also in Event Mode (fixed parameters never)
 *   fmi3GetIntervalDecimal                 Initialization Mode, Event Mode, Step Mode
 *   fmi3SetIntervalDecimal                 Instantiated, Initialization Mode (the interval is
 *                                          the interval parameter, e.g. Ts: it must equal it)
 *   fmi3GetShiftDecimal                    Initialization Mode, Event Mode (the shift is 0)
 *   fmi3GetClock                           none: the clock is an input clock
 *   the same calls of a model without a clock, or of an instance made with eventModeUsed =
 *   false: refused (hasEventMode = false, or eventModeUsed = false: doStep samples every step)
 *   Built with FMU_CLOCK_COUNTDOWN, the clock is a countdown clock (build_fmu.native
 *   build_countdown_controller): the same table, but the FMU announces each tick with
 *   fmi3GetIntervalDecimal (the time to it, fmi3IntervalChanged once after the initialisation and
 *   after each tick, then fmi3IntervalUnchanged), the first one interval after the start time;
 *   fmi3SetIntervalDecimal is refused (the interval parameter, e.g. Ts, is set instead).
 *   fmi3EvaluateDiscreteStates             none: providesEvaluateDiscreteStates = false
 *   fmi3Enter/ExitConfigurationMode        none: no structural parameters
 *   fractions, other shifts,               none: no fractions, scheduled execution or model
 *   fmi3ActivateModelPartition,            exchange
 *   Model Exchange calls
 *   fmi3GetOutputDerivatives               none: maxOutputDerivativeOrder = 0
 *   fmi3GetDirectionalDerivative,          none: providesDirectionalDerivatives /
 *   fmi3GetAdjointDerivative,              providesAdjointDerivatives /
 *   fmi3GetNumberOfVariableDependencies,   providesPerElementDependencies = false
 *   fmi3GetVariableDependencies
 *
 * The independent variable time has the value reference N_VARIABLES (after the model's), the
 * clock (if any) N_VARIABLES + 1.
 */
#include <stdio.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_core.h"

#define ALL FMU_ANY_STATE
#define M_EnterInitializationMode FMU_INSTANTIATED
#define M_ExitInitializationMode FMU_INIT_MODE
#define M_DoStep FMU_STEP_MODE
#define M_Terminate (FMU_STEP_MODE | FMU_EVENT_MODE)
#define M_EnterEventMode FMU_STEP_MODE
#define M_EnterStepMode FMU_EVENT_MODE
#define M_SetClock FMU_EVENT_MODE
#define M_UpdateDiscreteStates FMU_EVENT_MODE
#define M_GetInterval (FMU_INIT_MODE | FMU_EVENT_MODE | FMU_STEP_MODE)
#define M_SetInterval (FMU_INSTANTIATED | FMU_INIT_MODE)
#define M_GetShift (FMU_INIT_MODE | FMU_EVENT_MODE)
#define M_Get (FMU_INIT_MODE | FMU_STEP_MODE | FMU_EVENT_MODE | FMU_TERMINATED | FMU_ERROR_STATE)
#define M_Set (FMU_INSTANTIATED | FMU_INIT_MODE | FMU_STEP_MODE | FMU_EVENT_MODE)
#define M_State ALL
#define M_None 0u

#define VR_TIME ((unsigned)N_VARIABLES)
#define VR_CLOCK ((unsigned)N_VARIABLES + 1u)

#define INST ((FmuInstance *)instance)
#define CHECK(name, mask) \
    if (fmu_check_state(INST, name, mask) != FMU_OK) return fmi3Error

static void emit(FmuInstance *inst, FmuStatus status, const char *category, const char *text)
{
    fmi3LogMessageCallback log = (fmi3LogMessageCallback)inst->host_logger;
    char line[2200];
    if (!log) return;
    /* FMI 3.0's logger has no instance name argument: the message starts with it */
    snprintf(line, sizeof line, "%s: %s", inst->name, text);
    log((fmi3InstanceEnvironment)inst->host_env, (fmi3Status)status, category, line);
}

/* a refusal of an instantiation before there is an instance */
static void refuse_instantiation(const char *call, fmi3String name, fmi3InstanceEnvironment env,
                                 fmi3LogMessageCallback log, const char *why)
{
    FmuInstance tmp;
    memset(&tmp, 0, sizeof tmp);
    tmp.fmi_version = 3;
    tmp.name = (char *)(name ? name : "?");
    tmp.emit = emit;
    tmp.host_logger = (FmuHostFunction)log;
    tmp.host_env = env;
    fmu_refuse(&tmp, call, "%s", why);
}

/* --- common functions ---------------------------------------------------------------------- */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    CHECK("fmi3SetDebugLogging", ALL);
    return (fmi3Status)fmu_set_debug_logging(INST, "fmi3SetDebugLogging", loggingOn, nCategories, categories);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    refuse_instantiation("fmi3InstantiateModelExchange", instanceName, instanceEnvironment, logMessage,
                         MODEL_NAME_FMI3 " is a co-simulation FMU only");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables; (void)intermediateUpdate;
    if (!logMessage) return NULL; /* nothing to say why through */
#ifndef MODEL_CLOCK
    if (eventModeUsed) {
        refuse_instantiation("fmi3InstantiateCoSimulation", instanceName, instanceEnvironment, logMessage,
                             "eventModeUsed = true, but " MODEL_NAME_FMI3 " has no Event Mode (hasEventMode = false)");
        return NULL;
    }
#endif
    if (nRequiredIntermediateVariables > 0) {
        refuse_instantiation("fmi3InstantiateCoSimulation", instanceName, instanceEnvironment, logMessage,
                             "intermediate variables are required, but " MODEL_NAME_FMI3
                             " provides no intermediate update (providesIntermediateUpdate = false)");
        return NULL;
    }
    {
        FmuInstance *inst = fmu_instantiate(3, instanceName, instantiationToken, MODEL_TOKEN, resourcePath, emit,
                                            (FmuHostFunction)logMessage, instanceEnvironment, loggingOn);
        if (inst) inst->event_mode_used = eventModeUsed != 0;
        return (fmi3Instance)inst;
    }
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn; (void)clockUpdate;
    (void)lockPreemption; (void)unlockPreemption;
    refuse_instantiation("fmi3InstantiateScheduledExecution", instanceName, instanceEnvironment, logMessage,
                         MODEL_NAME_FMI3 " is a co-simulation FMU only (no scheduled execution)");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    if (fmu_check_state(INST, "fmi3FreeInstance", ALL) == FMU_OK) fmu_free_instance(INST);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined; (void)tolerance;
    CHECK("fmi3EnterInitializationMode", M_EnterInitializationMode);
    return (fmi3Status)fmu_enter_initialization(INST, "fmi3EnterInitializationMode", startTime, stopTimeDefined,
                                                stopTime);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    CHECK("fmi3ExitInitializationMode", M_ExitInitializationMode);
    return (fmi3Status)fmu_exit_initialization(INST, "fmi3ExitInitializationMode");
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    CHECK("fmi3Terminate", M_Terminate);
    return (fmi3Status)fmu_terminate(INST, "fmi3Terminate");
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    CHECK("fmi3Reset", ALL);
    fmu_reset(INST);
    return fmi3OK;
}

/* --- Float64 and Int32: the FMU's types ------------------------------------------------------ */
static int has_time(const fmi3ValueReference vr[], size_t nvr)
{
    size_t k;
    if (!vr) return 0;
    for (k = 0; k < nvr; k++)
        if (vr[k] == VR_TIME) return 1;
    return 0;
}

#ifdef MODEL_CLOCK
/* Some hosts (OMSimulator acb56d9: "Unknown FMI3 base type for var : sample") read every
 * variable they do not know the type of with fmi3GetFloat64 for their result file, the input
 * clock included. Such a read is answered with the clock's state (1 while an activated tick
 * is pending, else 0), status OK, and a logged warning once per instance, instead of an error
 * that stops them. */
static int clock_read_as_float64(FmuInstance *inst, const fmi3ValueReference vr[], size_t nvr,
                                 fmi3Float64 values[], size_t nValues)
{
    size_t k;
    int found = 0;
    if (!vr || !values || nValues != nvr) return 0;
    for (k = 0; k < nvr; k++) found |= vr[k] == VR_CLOCK;
    if (!found) return 0;
    if (!inst->clock_read_warned) {
        inst->clock_read_warned = 1;
        fmu_log(inst, FMU_WARNING, "logStatusWarning", "fmi3GetFloat64 of clock %s (value reference %u): a "
                "Clock is not a Float64; answered with its state (1 activated, 0 not), here and from now on "
                "without a warning", MODEL_CLOCK(FMU_CLOCK_NAME_ROW), VR_CLOCK);
    }
    return 1;
}
#endif

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues)
{
    size_t k;
    CHECK("fmi3GetFloat64", M_Get);
#ifdef MODEL_CLOCK
    if (clock_read_as_float64(INST, vr, nvr, values, nValues)) {
        for (k = 0; k < nvr; k++) {
            if (vr[k] == VR_CLOCK)
                values[k] = INST->core.clock_active ? 1.0 : 0.0;
            else if (vr[k] == VR_TIME)
                values[k] = INST->core.time;
            else if (fmu_get_real(INST, "fmi3GetFloat64", &vr[k], 1, &values[k], 1) != FMU_OK)
                return fmi3Error;
        }
        return fmi3OK;   /* a warning status makes such a host drop the read all the same */
    }
#endif
    if (!has_time(vr, nvr)) return (fmi3Status)fmu_get_real(INST, "fmi3GetFloat64", vr, nvr, values, nValues);
    if (!values) return (fmi3Status)fmu_refuse(INST, "fmi3GetFloat64", "the value array is NULL (nvr = %zu)", nvr);
    if (nValues != nvr)
        return (fmi3Status)fmu_refuse(INST, "fmi3GetFloat64", "%zu values for %zu value references (all "
                                      "variables of this FMU are scalars: one value each)", nValues, nvr);
    for (k = 0; k < nvr; k++) {
        if (vr[k] == VR_TIME)
            values[k] = INST->core.time;
        else if (fmu_get_real(INST, "fmi3GetFloat64", &vr[k], 1, &values[k], 1) != FMU_OK)
            return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    CHECK("fmi3SetFloat64", M_Set);
    if (has_time(vr, nvr))
        return (fmi3Status)fmu_refuse(INST, "fmi3SetFloat64", "time (value reference %u) is the independent "
                                      "variable: it cannot be set", VR_TIME);
    return (fmi3Status)fmu_set_real(INST, "fmi3SetFloat64", vr, nvr, values, nValues);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues)
{
    CHECK("fmi3GetInt32", M_Get);
    return (fmi3Status)fmu_get_int(INST, "fmi3GetInt32", vr, nvr, values, nValues);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues)
{
    CHECK("fmi3SetInt32", M_Set);
    return (fmi3Status)fmu_set_int(INST, "fmi3SetInt32", vr, nvr, values, nValues);
}

/* --- the types this FMU has no variable of --------------------------------------------------- */
#define NO_SUCH_TYPE(Call, Mask, Type, Const)                                                              \
    fmi3Status fmi3##Call##Type(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,          \
                                Const fmi3##Type values[], size_t nValues)                                 \
    {                                                                                                      \
        (void)nValues;                                                                                     \
        CHECK("fmi3" #Call #Type, Mask);                                                                   \
        if (has_time(vr, nvr))                                                                             \
            return (fmi3Status)fmu_refuse(INST, "fmi3" #Call #Type, "time (value reference %u) is of "     \
                                          "type Float64, not " #Type, VR_TIME);                      \
        return (fmi3Status)fmu_no_such_type(INST, "fmi3" #Call #Type, vr, nvr, values, #Type);             \
    }
#define GET_SET_NO_SUCH_TYPE(Type) NO_SUCH_TYPE(Get, M_Get, Type, ) NO_SUCH_TYPE(Set, M_Set, Type, const)
GET_SET_NO_SUCH_TYPE(Float32)
GET_SET_NO_SUCH_TYPE(Int8)
GET_SET_NO_SUCH_TYPE(UInt8)
GET_SET_NO_SUCH_TYPE(Int16)
GET_SET_NO_SUCH_TYPE(UInt16)
GET_SET_NO_SUCH_TYPE(UInt32)
GET_SET_NO_SUCH_TYPE(Int64)
GET_SET_NO_SUCH_TYPE(UInt64)
GET_SET_NO_SUCH_TYPE(Boolean)
GET_SET_NO_SUCH_TYPE(String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)nValues;
    CHECK("fmi3GetBinary", M_Get);
    return (fmi3Status)fmu_no_such_type(INST, "fmi3GetBinary", vr, nvr, values, "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)nValues;
    CHECK("fmi3SetBinary", M_Set);
    return (fmi3Status)fmu_no_such_type(INST, "fmi3SetBinary", vr, nvr, values, "Binary");
}

/* --- FMU state ------------------------------------------------------------------------------- */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    CHECK("fmi3GetFMUState", M_State);
    return (fmi3Status)fmu_get_state(INST, "fmi3GetFMUState", (void **)FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    CHECK("fmi3SetFMUState", M_State);
    return (fmi3Status)fmu_set_state(INST, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    CHECK("fmi3FreeFMUState", M_State);
    return (fmi3Status)fmu_free_state(INST, "fmi3FreeFMUState", (void **)FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState;
    CHECK("fmi3SerializedFMUStateSize", M_State);
    if (!size) return (fmi3Status)fmu_refuse(INST, "fmi3SerializedFMUStateSize", "size is NULL");
    *size = fmu_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    CHECK("fmi3SerializeFMUState", M_State);
    return (fmi3Status)fmu_serialize(INST, "fmi3SerializeFMUState", FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    CHECK("fmi3DeserializeFMUState", M_State);
    return (fmi3Status)fmu_deserialize(INST, "fmi3DeserializeFMUState", serializedState, size, (void **)FMUState);
}

/* --- co-simulation ------------------------------------------------------------------------- */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    fmi3Status status;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK("fmi3DoStep", M_DoStep);
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return (fmi3Status)fmu_refuse(INST, "fmi3DoStep", "an output argument (eventHandlingNeeded, "
                                      "terminateSimulation, earlyReturn or lastSuccessfulTime) is NULL");
    status = (fmi3Status)fmu_do_step(INST, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = INST->core.time;
    return status;
}

/* --- not provided: refused with the reason --------------------------------------------------- */
#define REFUSED(name, params, uses)             \
    fmi3Status name params                      \
    {                                           \
        uses;                                   \
        CHECK(#name, M_None);                   \
        return fmi3Error;                       \
    }

REFUSED(fmi3EnterConfigurationMode, (fmi3Instance instance), (void)0)
REFUSED(fmi3ExitConfigurationMode, (fmi3Instance instance), (void)0)
REFUSED(fmi3EvaluateDiscreteStates, (fmi3Instance instance), (void)0)
REFUSED(fmi3EnterContinuousTimeMode, (fmi3Instance instance), (void)0)
REFUSED(fmi3GetNumberOfVariableDependencies, (fmi3Instance instance, fmi3ValueReference vr, size_t *n),
        (void)vr; (void)n)
REFUSED(fmi3GetVariableDependencies,
        (fmi3Instance instance, fmi3ValueReference dependent, size_t a[], fmi3ValueReference b[], size_t c[],
         fmi3DependencyKind d[], size_t n),
        (void)dependent; (void)a; (void)b; (void)c; (void)d; (void)n)
REFUSED(fmi3GetDirectionalDerivative,
        (fmi3Instance instance, const fmi3ValueReference u[], size_t nu, const fmi3ValueReference k[], size_t nk,
         const fmi3Float64 s[], size_t ns, fmi3Float64 r[], size_t nr),
        (void)u; (void)nu; (void)k; (void)nk; (void)s; (void)ns; (void)r; (void)nr)
REFUSED(fmi3GetAdjointDerivative,
        (fmi3Instance instance, const fmi3ValueReference u[], size_t nu, const fmi3ValueReference k[], size_t nk,
         const fmi3Float64 s[], size_t ns, fmi3Float64 r[], size_t nr),
        (void)u; (void)nu; (void)k; (void)nk; (void)s; (void)ns; (void)r; (void)nr)
REFUSED(fmi3GetIntervalFraction,
        (fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3UInt64 a[], fmi3UInt64 b[],
         fmi3IntervalQualifier q[]),
        (void)vr; (void)n; (void)a; (void)b; (void)q)
REFUSED(fmi3GetShiftFraction,
        (fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3UInt64 a[], fmi3UInt64 b[]),
        (void)vr; (void)n; (void)a; (void)b)
REFUSED(fmi3SetIntervalFraction,
        (fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 a[], const fmi3UInt64 b[]),
        (void)vr; (void)n; (void)a; (void)b)
REFUSED(fmi3SetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 a[]),
        (void)vr; (void)n; (void)a)
REFUSED(fmi3SetShiftFraction,
        (fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 a[], const fmi3UInt64 b[]),
        (void)vr; (void)n; (void)a; (void)b)
REFUSED(fmi3CompletedIntegratorStep, (fmi3Instance instance, fmi3Boolean a, fmi3Boolean *b, fmi3Boolean *c),
        (void)a; (void)b; (void)c)
REFUSED(fmi3SetTime, (fmi3Instance instance, fmi3Float64 t), (void)t)
REFUSED(fmi3SetContinuousStates, (fmi3Instance instance, const fmi3Float64 x[], size_t n), (void)x; (void)n)
REFUSED(fmi3GetContinuousStateDerivatives, (fmi3Instance instance, fmi3Float64 x[], size_t n), (void)x; (void)n)
REFUSED(fmi3GetEventIndicators, (fmi3Instance instance, fmi3Float64 x[], size_t n), (void)x; (void)n)
REFUSED(fmi3GetContinuousStates, (fmi3Instance instance, fmi3Float64 x[], size_t n), (void)x; (void)n)
REFUSED(fmi3GetNominalsOfContinuousStates, (fmi3Instance instance, fmi3Float64 x[], size_t n), (void)x; (void)n)
REFUSED(fmi3GetNumberOfEventIndicators, (fmi3Instance instance, size_t *n), (void)n)
REFUSED(fmi3GetNumberOfContinuousStates, (fmi3Instance instance, size_t *n), (void)n)
REFUSED(fmi3GetOutputDerivatives,
        (fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Int32 o[], fmi3Float64 v[],
         size_t nv),
        (void)vr; (void)n; (void)o; (void)v; (void)nv)
REFUSED(fmi3ActivateModelPartition, (fmi3Instance instance, fmi3ValueReference clock, fmi3Float64 t),
        (void)clock; (void)t)

/* --- Event Mode and the clock ------------------------------------------------------------ */
#ifdef MODEL_CLOCK
#define CLOCK_DESC "clock " MODEL_CLOCK(FMU_CLOCK_NAME_ROW)

/* every value reference is the clock's; 0 if so, else refused */
static int not_the_clock(FmuInstance *inst, const char *call, const fmi3ValueReference vr[], size_t n,
                         const void *values)
{
    size_t k;
    if (n == 0) return 0;
    if (!vr || !values) return fmu_refuse(inst, call, "a NULL array for %zu value references", n) != FMU_OK;
    for (k = 0; k < n; k++)
        if (vr[k] != VR_CLOCK)
            return fmu_refuse(inst, call, "value reference %u is not a clock of %s (its one clock, %s, has "
                              "value reference %u)", vr[k], MODEL_NAME_FMI3, CLOCK_DESC, VR_CLOCK) != FMU_OK;
    return 0;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    CHECK("fmi3EnterEventMode", M_EnterEventMode);
    return (fmi3Status)fmu_enter_event_mode(INST, "fmi3EnterEventMode");
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    CHECK("fmi3EnterStepMode", M_EnterStepMode);
    return (fmi3Status)fmu_enter_step_mode(INST, "fmi3EnterStepMode");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Clock values[])
{
    size_t k;
    int active = 0;
    CHECK("fmi3SetClock", M_SetClock);
    if (not_the_clock(INST, "fmi3SetClock", vr, n, values)) return fmi3Error;
    for (k = 0; k < n; k++) active |= values[k] != fmi3ClockInactive;
    return n ? (fmi3Status)fmu_set_clock(INST, "fmi3SetClock", active) : fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Clock values[])
{
    CHECK("fmi3GetClock", M_Get);
    if (not_the_clock(INST, "fmi3GetClock", vr, n, values)) return fmi3Error;
    if (n == 0) return fmi3OK;
    return (fmi3Status)fmu_refuse(INST, "fmi3GetClock", "%s is an input clock: the host activates it with "
                                  "fmi3SetClock; only output clocks are got", CLOCK_DESC);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    fmi3Status status;
    CHECK("fmi3UpdateDiscreteStates", M_UpdateDiscreteStates);
    if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged ||
        !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime)
        return (fmi3Status)fmu_refuse(INST, "fmi3UpdateDiscreteStates", "an output argument is NULL");
    status = (fmi3Status)fmu_update_discrete_states(INST, "fmi3UpdateDiscreteStates");
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    /* an input clock: the host knows its ticks; the FMU has no time events of its own */
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return status;
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    size_t k;
    CHECK("fmi3GetIntervalDecimal", M_GetInterval);
    if (not_the_clock(INST, "fmi3GetIntervalDecimal", vr, n, intervals)) return fmi3Error;
    if (n && !qualifiers) return (fmi3Status)fmu_refuse(INST, "fmi3GetIntervalDecimal", "qualifiers is NULL");
    for (k = 0; k < n; k++) {
#ifdef FMU_CLOCK_COUNTDOWN
        /* countdown: the time to the next tick, announced once (fmi3IntervalChanged) after the
           initialisation and after each tick, then fmi3IntervalUnchanged until it has run */
        intervals[k] = fmu_next_tick(INST) - INST->core.time;
        qualifiers[k] = INST->core.interval_announced ? fmi3IntervalChanged : fmi3IntervalUnchanged;
#else
        intervals[k] = fmu_clock_interval(INST);
        /* fixed: known from the initialisation on, the same at every event */
        qualifiers[k] = INST->core.state == FMU_INIT_MODE ? fmi3IntervalChanged : fmi3IntervalUnchanged;
#endif
    }
#ifdef FMU_CLOCK_COUNTDOWN
    if (n && INST->core.state != FMU_INIT_MODE) INST->core.interval_announced = 0;
#endif
    return fmi3OK;
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                  const fmi3Float64 intervals[])
{
    size_t k;
    CHECK("fmi3SetIntervalDecimal", M_SetInterval);
    if (not_the_clock(INST, "fmi3SetIntervalDecimal", vr, n, intervals)) return fmi3Error;
#ifdef FMU_CLOCK_COUNTDOWN
    if (n)
        return (fmi3Status)fmu_refuse(INST, "fmi3SetIntervalDecimal", "%s is a countdown clock: the FMU "
                                      "announces its ticks (fmi3GetIntervalDecimal), a host does not set its "
                                      "interval; set %s instead", CLOCK_DESC,
                                      fmu_variables[(unsigned)(MODEL_CLOCK(FMU_CLOCK_INTERVAL_ROW))].name);
#endif
    for (k = 0; k < n; k++)
        if (fmu_set_clock_interval(INST, "fmi3SetIntervalDecimal", intervals[k]) != FMU_OK) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 shifts[])
{
    size_t k;
    CHECK("fmi3GetShiftDecimal", M_GetShift);
    if (not_the_clock(INST, "fmi3GetShiftDecimal", vr, n, shifts)) return fmi3Error;
    for (k = 0; k < n; k++) shifts[k] = 0.0;   /* the first tick is at the start time */
    return fmi3OK;
}
#else
REFUSED(fmi3EnterEventMode, (fmi3Instance instance), (void)0)
REFUSED(fmi3EnterStepMode, (fmi3Instance instance), (void)0)
REFUSED(fmi3UpdateDiscreteStates,
        (fmi3Instance instance, fmi3Boolean *a, fmi3Boolean *b, fmi3Boolean *c, fmi3Boolean *d, fmi3Boolean *e,
         fmi3Float64 *f),
        (void)a; (void)b; (void)c; (void)d; (void)e; (void)f)
REFUSED(fmi3GetClock, (fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Clock v[]),
        (void)vr; (void)n; (void)v)
REFUSED(fmi3SetClock, (fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Clock v[]),
        (void)vr; (void)n; (void)v)
REFUSED(fmi3GetIntervalDecimal,
        (fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 a[], fmi3IntervalQualifier q[]),
        (void)vr; (void)n; (void)a; (void)q)
REFUSED(fmi3GetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 a[]),
        (void)vr; (void)n; (void)a)
REFUSED(fmi3SetIntervalDecimal,
        (fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 a[]),
        (void)vr; (void)n; (void)a)
#endif
