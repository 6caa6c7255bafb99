/* FMI 2.0 Co-Simulation on the generic layer (fmu_core.h): the state table and the calls.
 *
 * Which call is allowed in which state (FMI 2.0, section 4.2.4, for a co-simulation slave whose
 * doStep is synchronous, so that stepInProgress and stepCanceled never occur). Any other call
 * order is refused with fmi2Error and a logged "CALL refused: not allowed in state S (allowed
 * in: ...)", and changes nothing.
 *
 *   call                                   allowed in
 *   fmi2GetTypesPlatform, fmi2GetVersion   any (no instance needed)
 *   fmi2Instantiate                        - (creates an instance: instantiated)
 *   fmi2FreeInstance, fmi2Reset            every state
 *   fmi2SetDebugLogging                    every state
 *   fmi2SetupExperiment                    instantiated
 *   fmi2EnterInitializationMode            instantiated             -> initializationMode
 *   fmi2ExitInitializationMode             initializationMode       -> stepComplete (or error)
 *   fmi2DoStep                             stepComplete             -> stepComplete, stepFailed
 *                                                                      (discard) or error
 *   fmi2Terminate                          stepComplete, stepFailed -> terminated
 *   fmi2Get{Real,Integer,Boolean,String}   initializationMode, stepComplete, stepFailed,
 *                                          terminated, error
 *   fmi2Set{Real,Integer,Boolean,String}   instantiated, initializationMode, stepComplete
 *                                          (fixed parameters: instantiated and
 *                                          initializationMode only; outputs never)
 *   fmi2Get/Set/FreeFMUstate,              every state (a state set brings its own life-cycle
 *   fmi2SerializedFMUstateSize,            state with it)
 *   fmi2SerializeFMUstate,
 *   fmi2DeSerializeFMUstate
 *   fmi2GetStatus, fmi2Get*Status          stepComplete, stepFailed, terminated
 *   fmi2CancelStep                         none: doStep is synchronous
 *   fmi2SetRealInputDerivatives,           none: canInterpolateInputs = false,
 *   fmi2GetRealOutputDerivatives,          maxOutputDerivativeOrder = 0,
 *   fmi2GetDirectionalDerivative           providesDirectionalDerivative = false
 *   Model Exchange calls                   not exported: a co-simulation FMU only
 */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_core.h"

/* FMI2_FUNCTION_PREFIX (FMI 2.0, 2.1.1): an importer that compiles the sources into one program
 * with other FMUs defines it, and the FMI functions are named <prefix>fmi2DoStep, ... fmpy's copy
 * of fmi2Functions.h (the one in native/fmi/vendor) defines fmi2FullName(name) as the bare name whatever
 * the prefix; the standard's header pastes the prefix on. Here it is pasted on with either. */
#if defined(FMI2_FUNCTION_PREFIX)
#undef fmi2FullName
#define FMU_PASTE_(a, b) a##b
#define FMU_PASTE(a, b) FMU_PASTE_(a, b)
#define fmi2FullName(name) FMU_PASTE(FMI2_FUNCTION_PREFIX, name)
#endif

#define ALL FMU_ANY_STATE
#define M_SetupExperiment FMU_INSTANTIATED
#define M_EnterInitializationMode FMU_INSTANTIATED
#define M_ExitInitializationMode FMU_INIT_MODE
#define M_DoStep FMU_STEP_MODE
#define M_Terminate (FMU_STEP_MODE | FMU_STEP_FAILED)
#define M_Get (FMU_INIT_MODE | FMU_STEP_MODE | FMU_STEP_FAILED | FMU_TERMINATED | FMU_ERROR_STATE)
#define M_Set (FMU_INSTANTIATED | FMU_INIT_MODE | FMU_STEP_MODE)
#define M_State ALL
#define M_Status (FMU_STEP_MODE | FMU_STEP_FAILED | FMU_TERMINATED)
#define M_None 0u

#define INST ((FmuInstance *)c)
#define CHECK(name, mask) \
    if (fmu_check_state(INST, name, mask) != FMU_OK) return fmi2Error

static void emit(FmuInstance *inst, FmuStatus status, const char *category, const char *text)
{
    fmi2CallbackLogger logger = (fmi2CallbackLogger)inst->host_logger;
    if (logger) logger((fmi2ComponentEnvironment)inst->host_env, inst->name, (fmi2Status)status, category, text);
}

/* --- common functions ---------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    CHECK("fmi2SetDebugLogging", ALL);
    return (fmi2Status)fmu_set_debug_logging(INST, "fmi2SetDebugLogging", loggingOn, nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    FmuInstance tmp;
    (void)visible;
    if (!functions || !functions->logger) return NULL; /* nothing to say why through */
    if (fmuType != fmi2CoSimulation) {
        memset(&tmp, 0, sizeof tmp);
        tmp.fmi_version = 2;
        tmp.name = (char *)(instanceName ? instanceName : "?");
        tmp.emit = emit;
        tmp.host_logger = (FmuHostFunction)functions->logger;
        tmp.host_env = functions->componentEnvironment;
        fmu_refuse(&tmp, "fmi2Instantiate", "fmuType %d is not fmi2CoSimulation: %s is a co-simulation "
                   "FMU only", (int)fmuType, MODEL_NAME);
        return NULL;
    }
    return (fmi2Component)fmu_instantiate(2, instanceName, fmuGUID, MODEL_GUID, fmuResourceLocation, emit,
                                          (FmuHostFunction)functions->logger, functions->componentEnvironment,
                                          loggingOn);
}

void fmi2FreeInstance(fmi2Component c)
{
    if (fmu_check_state(INST, "fmi2FreeInstance", ALL) == FMU_OK) fmu_free_instance(INST);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    CHECK("fmi2SetupExperiment", M_SetupExperiment);
    if (fmu_enter_initialization(INST, "fmi2SetupExperiment", startTime, stopTimeDefined, stopTime) != FMU_OK)
        return fmi2Error;
    INST->core.state = FMU_INSTANTIATED; /* setupExperiment records the times only */
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    FmuCore *core;
    CHECK("fmi2EnterInitializationMode", M_EnterInitializationMode);
    core = &INST->core;
    return (fmi2Status)fmu_enter_initialization(INST, "fmi2EnterInitializationMode", core->start_time,
                                                core->stop_time_defined, core->stop_time);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    CHECK("fmi2ExitInitializationMode", M_ExitInitializationMode);
    return (fmi2Status)fmu_exit_initialization(INST, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    CHECK("fmi2Terminate", M_Terminate);
    return (fmi2Status)fmu_terminate(INST, "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c)
{
    CHECK("fmi2Reset", ALL);
    fmu_reset(INST);
    return fmi2OK;
}

/* --- values ---------------------------------------------------------------------------------- */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    CHECK("fmi2GetReal", M_Get);
    return (fmi2Status)fmu_get_real(INST, "fmi2GetReal", vr, nvr, value, nvr);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    CHECK("fmi2GetInteger", M_Get);
    return (fmi2Status)fmu_get_int(INST, "fmi2GetInteger", vr, nvr, (int32_t *)value, nvr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    CHECK("fmi2GetBoolean", M_Get);
    return (fmi2Status)fmu_no_such_type(INST, "fmi2GetBoolean", vr, nvr, value, "Boolean");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    CHECK("fmi2GetString", M_Get);
    return (fmi2Status)fmu_no_such_type(INST, "fmi2GetString", vr, nvr, value, "String");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    CHECK("fmi2SetReal", M_Set);
    return (fmi2Status)fmu_set_real(INST, "fmi2SetReal", vr, nvr, value, nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    CHECK("fmi2SetInteger", M_Set);
    return (fmi2Status)fmu_set_int(INST, "fmi2SetInteger", vr, nvr, (const int32_t *)value, nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    CHECK("fmi2SetBoolean", M_Set);
    return (fmi2Status)fmu_no_such_type(INST, "fmi2SetBoolean", vr, nvr, value, "Boolean");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    CHECK("fmi2SetString", M_Set);
    return (fmi2Status)fmu_no_such_type(INST, "fmi2SetString", vr, nvr, value, "String");
}

/* --- FMU state ------------------------------------------------------------------------------- */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    CHECK("fmi2GetFMUstate", M_State);
    return (fmi2Status)fmu_get_state(INST, "fmi2GetFMUstate", (void **)FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    CHECK("fmi2SetFMUstate", M_State);
    return (fmi2Status)fmu_set_state(INST, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    CHECK("fmi2FreeFMUstate", M_State);
    return (fmi2Status)fmu_free_state(INST, "fmi2FreeFMUstate", (void **)FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    CHECK("fmi2SerializedFMUstateSize", M_State);
    if (!size) return (fmi2Status)fmu_refuse(INST, "fmi2SerializedFMUstateSize", "size is NULL");
    (void)FMUstate;
    *size = fmu_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    CHECK("fmi2SerializeFMUstate", M_State);
    return (fmi2Status)fmu_serialize(INST, "fmi2SerializeFMUstate", FMUstate, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    CHECK("fmi2DeSerializeFMUstate", M_State);
    return (fmi2Status)fmu_deserialize(INST, "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState,
                                       size, (void **)FMUstate);
}

/* --- not provided (capability flags false) ----------------------------------------------- */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    CHECK("fmi2GetDirectionalDerivative", M_None);
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    CHECK("fmi2SetRealInputDerivatives", M_None);
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    CHECK("fmi2GetRealOutputDerivatives", M_None);
    return fmi2Error;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    CHECK("fmi2CancelStep", M_None);
    return fmi2Error;
}

/* --- co-simulation ------------------------------------------------------------------------- */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK("fmi2DoStep", M_DoStep);
    return (fmi2Status)fmu_do_step(INST, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    CHECK("fmi2GetStatus", M_Status);
    if (!value) return (fmi2Status)fmu_refuse(INST, "fmi2GetStatus", "value is NULL");
    if (s != fmi2DoStepStatus)
        return (fmi2Status)fmu_refuse(INST, "fmi2GetStatus", "status kind %d: only fmi2DoStepStatus is "
                                      "answered (doStep is synchronous)", (int)s);
    *value = INST->core.state == FMU_STEP_FAILED ? fmi2Discard : fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    CHECK("fmi2GetRealStatus", M_Status);
    if (!value) return (fmi2Status)fmu_refuse(INST, "fmi2GetRealStatus", "value is NULL");
    if (s != fmi2LastSuccessfulTime)
        return (fmi2Status)fmu_refuse(INST, "fmi2GetRealStatus", "status kind %d: only "
                                      "fmi2LastSuccessfulTime is a Real status", (int)s);
    *value = INST->core.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    CHECK("fmi2GetIntegerStatus", M_Status);
    return (fmi2Status)fmu_refuse(INST, "fmi2GetIntegerStatus", "there is no Integer status kind");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    CHECK("fmi2GetBooleanStatus", M_Status);
    if (!value) return (fmi2Status)fmu_refuse(INST, "fmi2GetBooleanStatus", "value is NULL");
    if (s != fmi2Terminated)
        return (fmi2Status)fmu_refuse(INST, "fmi2GetBooleanStatus", "status kind %d: only fmi2Terminated "
                                      "is a Boolean status", (int)s);
    *value = fmi2False; /* the slave never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    CHECK("fmi2GetStringStatus", M_Status);
    if (!value) return (fmi2Status)fmu_refuse(INST, "fmi2GetStringStatus", "value is NULL");
    if (s != fmi2PendingStatus)
        return (fmi2Status)fmu_refuse(INST, "fmi2GetStringStatus", "status kind %d: only fmi2PendingStatus "
                                      "is a String status", (int)s);
    *value = "no step is pending: doStep is synchronous";
    return fmi2OK;
}
