/*
 * The project's FMI 3.0 co-simulation runtime for pythonfmu3 slaves
 * (binaries/x86_64-linux/<id>.runtime.so, loaded by loader3.c once a libpython is in the
 * process).  What it shares with the FMI 2.0 runtime (instances, logging, Python, module
 * isolation, value batches, stepping) is runtime_core.c; this file is FMI 3.0's signatures and
 * rules.  The Python side is the FMU's own pythonfmu3 slave object: setup_experiment,
 * enter/exit_initialization_mode, do_step (a truth value or an Fmi3StepResult), terminate,
 * get_<type>(vrs) and set_<type>(vrs, values), its log queue.
 *
 * Co-simulation only, without event mode, early return, intermediate updates, clocks, state
 * handling or derivatives (the model description claims none of them): those calls are Error
 * with a message.  Variables are scalars of the types pythonfmu3 makes (Float64, Int32, Int64,
 * UInt64 and enumerations, Boolean, String); a call that passes a different count of values
 * than of value references is Error.  The instantiation token is checked; the resource path is
 * a file path (UTF-8, with or without the trailing '/'), NULL for the FMU's own resources.
 * A discarded step cannot be retried (no state rollback): it answers terminateSimulation.
 */
#include "runtime_core.h"

#include <stdio.h>
#include <string.h>

#include "fmi3Functions.h"

enum kind { FLOAT64, INT32, INT64, UINT64, BOOLEAN, STRING, N_KINDS };
static const char *const KIND_NAMES[] = {"Float64", "Int32", "Int64", "UInt64", "Boolean",
                                         "String"};
static const char *const GETTERS[] = {"get_float64", "get_int32", "get_int64", "get_uint64",
                                      "get_boolean", "get_string"};
static const char *const SETTERS[] = {"set_float64", "set_int32", "set_int64", "set_uint64",
                                      "set_boolean", "set_string"};
const rt_version RT_VERSION = {"_ccpp_fmi3_runtime", "pythonfmu3.fmi3slave:Fmi3SlaveBase",
                               N_KINDS, KIND_NAMES, GETTERS, SETTERS};

static void sink(const rt_instance *inst, int status, const char *category, const char *text) {
    ((fmi3LogMessageCallback)inst->logger)(inst->environment, (fmi3Status)status, category,
                                           text);
}

/* ---- Instances -------------------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

/* The resources folder a host passed (an absolute path, UTF-8) or, for NULL or "", the one
 * next to this library; 0 with a message. */
static int resource_folder(rt_instance *inst, const char *given, char *path, size_t size) {
    if (given == NULL || given[0] == '\0') {
        if (rt_own_resources(path, size)) return 1;
        rt_log(inst, RT_ERROR, "fmi3InstantiateCoSimulation: no resource path given and no "
               "resources folder next to the binary");
        return 0;
    }
    if (strncmp(given, "file:", 5) == 0) {
        rt_log(inst, RT_ERROR, "fmi3InstantiateCoSimulation: resource path %s is a URI: FMI "
               "3.0 passes a file path (/…/resources/)", given);
        return 0;
    }
    size_t n = strlen(given);
    if (given[0] != '/' || n >= size) {
        rt_log(inst, RT_ERROR, "fmi3InstantiateCoSimulation: resource path %s is %s", given,
               given[0] != '/' ? "not an absolute path" : "too long");
        return 0;
    }
    while (n > 1 && given[n - 1] == '/') --n;
    snprintf(path, size, "%.*s", (int)n, given);
    if (!rt_is_folder(path)) {
        rt_log(inst, RT_ERROR, "fmi3InstantiateCoSimulation: resource folder %s does not exist",
               path);
        return 0;
    }
    return 1;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName,
                                         fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)earlyReturnAllowed, (void)requiredIntermediateVariables, (void)intermediateUpdate;
    rt_instance *inst = rt_create(instanceName, visible, loggingOn, instanceEnvironment,
                                  (void (*)(void))logMessage, sink);
    if (inst == NULL) return NULL;
    const char *function = "fmi3InstantiateCoSimulation";
    char resources[4096];
    if (instanceName == NULL || instanceName[0] == '\0') {
        rt_log(inst, RT_ERROR, "%s: the instance name is empty", function);
        goto refused;
    }
    if (instantiationToken == NULL || strcmp(instantiationToken, MODEL_GUID) != 0) {
        rt_log(inst, RT_ERROR, "%s: instantiationToken %s is not this FMU's (%s): the "
               "modelDescription.xml and the binary do not belong together", function,
               instantiationToken != NULL ? instantiationToken : "(NULL)", MODEL_GUID);
        goto refused;
    }
    if (eventModeUsed || nRequiredIntermediateVariables > 0) {
        rt_log(inst, RT_ERROR, "%s: %s is not provided by %s (see its modelDescription.xml)",
               function, eventModeUsed ? "event mode" : "intermediate variable access",
               MODEL_IDENTIFIER);
        goto refused;
    }
    if (!resource_folder(inst, resourcePath, resources, sizeof resources)) goto refused;
    if (!rt_start(inst, resources, function)) goto refused;
    rt_add_live(inst);
    return inst;
refused:
    rt_destroy(inst);
    return NULL;
}

/* An interface type the FMU does not have: refused with a message, no instance made. */
static fmi3Instance not_provided(fmi3String name, fmi3InstanceEnvironment environment,
                                 fmi3LogMessageCallback logMessage, const char *function,
                                 const char *interface) {
    rt_instance *inst = rt_create(name, 0, 0, environment, (void (*)(void))logMessage, sink);
    if (inst == NULL) return NULL;
    rt_log(inst, RT_ERROR, "%s: %s is a co-simulation FMU only (no %s interface)", function,
           MODEL_IDENTIFIER, interface);
    rt_destroy(inst);
    return NULL;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    return not_provided(instanceName, instanceEnvironment, logMessage,
                        "fmi3InstantiateModelExchange", "model-exchange");
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    return not_provided(instanceName, instanceEnvironment, logMessage,
                        "fmi3InstantiateScheduledExecution", "scheduled-execution");
}

RT_COMMON_FUNCTIONS(fmi3, fmi3Instance, fmi3Boolean, fmi3String, fmi3Status)

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    const char *function = "fmi3EnterInitializationMode";
    rt_instance *inst = rt_known(instance, function);
    if (inst == NULL) return fmi3Error;
    RT_REQUIRE_STATE(inst, function, STATES(RT_INSTANTIATED));
    int status = rt_setup(inst, function, startTime, stopTimeDefined, stopTime,
                          toleranceDefined, tolerance);
    if (status != RT_OK) return status;
    return rt_lifecycle(instance, function, STATES(RT_INSTANTIATED),
                        "enter_initialization_mode", RT_INITIALIZATION);
}

/* ---- Values ----------------------------------------------------------------------------- */

/* Scalars only: one value per value reference. */
static int counts_match(fmi3Instance instance, const char *function, size_t n_refs,
                        size_t n_values) {
    if (n_refs == n_values) return 1;
    rt_instance *inst = rt_known(instance, function);
    if (inst != NULL) {
        rt_log(inst, RT_ERROR, "%s: %zu values for %zu value references: the variables of "
               "this FMU are scalars", function, n_values, n_refs);
    }
    return 0;
}

#define GETTER(type, kind, store)                                                          \
    fmi3Status fmi3Get##type(fmi3Instance instance, const fmi3ValueReference vr[],         \
                             size_t nValueReferences, fmi3##type values[], size_t nValues) { \
        if (!counts_match(instance, "fmi3Get" #type, nValueReferences, nValues))           \
            return fmi3Error;                                                              \
        return rt_get(instance, "fmi3Get" #type, kind, vr, nValueReferences, values, store); \
    }
#define SETTER(type, kind, item)                                                           \
    fmi3Status fmi3Set##type(fmi3Instance instance, const fmi3ValueReference vr[],         \
                             size_t nValueReferences, const fmi3##type values[],           \
                             size_t nValues) {                                             \
        if (!counts_match(instance, "fmi3Set" #type, nValueReferences, nValues))           \
            return fmi3Error;                                                              \
        return rt_set(instance, "fmi3Set" #type, kind, vr, nValueReferences, values, item); \
    }

GETTER(Float64, FLOAT64, rt_store_double)
GETTER(Int32, INT32, rt_store_int32)
GETTER(Int64, INT64, rt_store_int64)
GETTER(UInt64, UINT64, rt_store_uint64)
GETTER(Boolean, BOOLEAN, rt_store_bool)
SETTER(Float64, FLOAT64, rt_item_double)
SETTER(Int32, INT32, rt_item_int32)
SETTER(Int64, INT64, rt_item_int64)
SETTER(UInt64, UINT64, rt_item_uint64)
SETTER(Boolean, BOOLEAN, rt_item_bool)
SETTER(String, STRING, rt_item_string)

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[],
                         size_t nValueReferences, fmi3String values[], size_t nValues) {
    if (!counts_match(instance, "fmi3GetString", nValueReferences, nValues)) return fmi3Error;
    return rt_get_strings(instance, "fmi3GetString", STRING, vr, nValueReferences, values);
}

/* Types pythonfmu3 never declares: no variable of this FMU has them. */
static fmi3Status no_variable_of(fmi3Instance instance, const char *function, const char *type) {
    rt_instance *inst = rt_known(instance, function);
    if (inst == NULL) return fmi3Error;
    rt_log(inst, RT_ERROR, "%s: %s has no %s variables (see its modelDescription.xml)",
           function, MODEL_IDENTIFIER, type);
    return fmi3Error;
}

#define NO_VARIABLES(type)                                                                 \
    fmi3Status fmi3Get##type(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, \
                             fmi3##type values[], size_t nValues) {                        \
        return no_variable_of(instance, "fmi3Get" #type, #type);                           \
    }                                                                                      \
    fmi3Status fmi3Set##type(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, \
                             const fmi3##type values[], size_t nValues) {                  \
        return no_variable_of(instance, "fmi3Set" #type, #type);                           \
    }

NO_VARIABLES(Float32)
NO_VARIABLES(Int8)
NO_VARIABLES(UInt8)
NO_VARIABLES(Int16)
NO_VARIABLES(UInt16)
NO_VARIABLES(UInt32)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    return no_variable_of(instance, "fmi3GetBinary", "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    return no_variable_of(instance, "fmi3SetBinary", "Binary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                        fmi3Clock values[]) {
    return no_variable_of(instance, "fmi3GetClock", "Clock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                        const fmi3Clock values[]) {
    return no_variable_of(instance, "fmi3SetClock", "Clock");
}

/* ---- Stepping --------------------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    int terminate = 0;
    double reached = currentCommunicationPoint;
    int status = rt_do_step(instance, "fmi3DoStep", currentCommunicationPoint,
                            communicationStepSize, &terminate, &reached);
    if (eventHandlingNeeded != NULL) *eventHandlingNeeded = fmi3False;
    if (earlyReturn != NULL) *earlyReturn = fmi3False;
    /* without state rollback a discarded step cannot be retried: the slave asks to end the
     * run; its logged message says why */
    if (terminateSimulation != NULL) *terminateSimulation = terminate || status == RT_DISCARD;
    if (lastSuccessfulTime != NULL) *lastSuccessfulTime = reached;
    return status;
}

/* ---- Capabilities the model description does not claim --------------------------------- */

#define UNSUPPORTED(name, what, ...)                                                       \
    fmi3Status fmi3##name(fmi3Instance instance, ##__VA_ARGS__) {                          \
        return rt_unsupported(instance, "fmi3" #name, what);                               \
    }

UNSUPPORTED(EnterEventMode, "event mode")
UNSUPPORTED(EnterStepMode, "event mode (the instance steps from initialisation on)")
UNSUPPORTED(EvaluateDiscreteStates, "event mode")
UNSUPPORTED(UpdateDiscreteStates, "event mode", fmi3Boolean *a, fmi3Boolean *b,
            fmi3Boolean *c, fmi3Boolean *d, fmi3Boolean *e, fmi3Float64 *f)
UNSUPPORTED(EnterConfigurationMode, "configuration mode (no structural parameters)")
UNSUPPORTED(ExitConfigurationMode, "configuration mode (no structural parameters)")
UNSUPPORTED(GetNumberOfVariableDependencies, "a list of variable dependencies",
            fmi3ValueReference vr, size_t *n)
UNSUPPORTED(GetVariableDependencies, "a list of variable dependencies",
            fmi3ValueReference dependent, size_t element[], fmi3ValueReference independent[],
            size_t independent_element[], fmi3DependencyKind kind[], size_t n)
UNSUPPORTED(GetFMUState, "FMU state handling", fmi3FMUState *state)
UNSUPPORTED(SetFMUState, "FMU state handling", fmi3FMUState state)
UNSUPPORTED(FreeFMUState, "FMU state handling", fmi3FMUState *state)
UNSUPPORTED(SerializedFMUStateSize, "FMU state serialisation", fmi3FMUState state,
            size_t *size)
UNSUPPORTED(SerializeFMUState, "FMU state serialisation", fmi3FMUState state,
            fmi3Byte bytes[], size_t size)
UNSUPPORTED(DeserializeFMUState, "FMU state serialisation", const fmi3Byte bytes[],
            size_t size, fmi3FMUState *state)
UNSUPPORTED(GetDirectionalDerivative, "a directional derivative",
            const fmi3ValueReference unknowns[], size_t n_unknowns,
            const fmi3ValueReference knowns[], size_t n_knowns, const fmi3Float64 seed[],
            size_t n_seed, fmi3Float64 sensitivity[], size_t n_sensitivity)
UNSUPPORTED(GetAdjointDerivative, "an adjoint derivative",
            const fmi3ValueReference unknowns[], size_t n_unknowns,
            const fmi3ValueReference knowns[], size_t n_knowns, const fmi3Float64 seed[],
            size_t n_seed, fmi3Float64 sensitivity[], size_t n_sensitivity)
UNSUPPORTED(GetOutputDerivatives, "output derivatives", const fmi3ValueReference vr[],
            size_t n, const fmi3Int32 orders[], fmi3Float64 values[], size_t n_values)
UNSUPPORTED(GetIntervalDecimal, "clocks", const fmi3ValueReference vr[], size_t n,
            fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
UNSUPPORTED(GetIntervalFraction, "clocks", const fmi3ValueReference vr[], size_t n,
            fmi3UInt64 counters[], fmi3UInt64 resolutions[],
            fmi3IntervalQualifier qualifiers[])
UNSUPPORTED(GetShiftDecimal, "clocks", const fmi3ValueReference vr[], size_t n,
            fmi3Float64 shifts[])
UNSUPPORTED(GetShiftFraction, "clocks", const fmi3ValueReference vr[], size_t n,
            fmi3UInt64 counters[], fmi3UInt64 resolutions[])
UNSUPPORTED(SetIntervalDecimal, "clocks", const fmi3ValueReference vr[], size_t n,
            const fmi3Float64 intervals[])
UNSUPPORTED(SetIntervalFraction, "clocks", const fmi3ValueReference vr[], size_t n,
            const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
UNSUPPORTED(SetShiftDecimal, "clocks", const fmi3ValueReference vr[], size_t n,
            const fmi3Float64 shifts[])
UNSUPPORTED(SetShiftFraction, "clocks", const fmi3ValueReference vr[], size_t n,
            const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
UNSUPPORTED(ActivateModelPartition, "scheduled execution", fmi3ValueReference clock,
            fmi3Float64 time)
UNSUPPORTED(EnterContinuousTimeMode, "model exchange")
UNSUPPORTED(CompletedIntegratorStep, "model exchange", fmi3Boolean no_set_state,
            fmi3Boolean *enter_event_mode, fmi3Boolean *terminate)
UNSUPPORTED(SetTime, "model exchange", fmi3Float64 time)
UNSUPPORTED(SetContinuousStates, "model exchange", const fmi3Float64 states[], size_t n)
UNSUPPORTED(GetContinuousStateDerivatives, "model exchange", fmi3Float64 derivatives[],
            size_t n)
UNSUPPORTED(GetEventIndicators, "model exchange", fmi3Float64 indicators[], size_t n)
UNSUPPORTED(GetContinuousStates, "model exchange", fmi3Float64 states[], size_t n)
UNSUPPORTED(GetNominalsOfContinuousStates, "model exchange", fmi3Float64 nominals[],
            size_t n)
UNSUPPORTED(GetNumberOfEventIndicators, "model exchange", size_t *n)
UNSUPPORTED(GetNumberOfContinuousStates, "model exchange", size_t *n)
