/* ilc-cosim FMI 3.0 co-simulation wrapper (generic; model data in model_config.h). */
#include "fmi3Functions.h"
#include "ilc_core.h"

static void ilc_emit(IlcComp *c, int status, const char *category, const char *message) {
    fmi3LogMessageCallback logger = (fmi3LogMessageCallback)c->logger;
    if (logger == NULL) return;
    if (status < ILC_ERROR && !c->logging_on) return;
    logger(c->env, (fmi3Status)status, category, message);
}

#define COMP ((IlcComp *)instance)
#define CHECK_COMP(fn) if (instance == NULL) return fmi3Error

static fmi3Status ilc_count_check(IlcComp *c, const char *fn, size_t nvr, size_t nValues) {
    if (nvr != nValues) {
        ilc_log(c, ILC_ERROR, "%s: expected nValues == nValueReferences (all variables are scalars), "
                "got %u and %u", fn, (unsigned int)nValues, (unsigned int)nvr);
        return fmi3Error;
    }
    return fmi3OK;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)nCategories; (void)categories;
    CHECK_COMP(fmi3SetDebugLogging);
    COMP->logging_on = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               ILC_MODEL_NAME " supports co-simulation only, not model exchange");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (instantiationToken == NULL || strcmp(instantiationToken, ILC_GUID) != 0) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                                   ILC_MODEL_NAME ": instantiation token mismatch (expected " ILC_GUID ")");
        return NULL;
    }
    return (fmi3Instance)ilc_new(instanceName, instanceEnvironment, (void *)logMessage, loggingOn);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               ILC_MODEL_NAME " supports co-simulation only, not scheduled execution");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { ilc_free(COMP); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    CHECK_COMP(fmi3EnterInitializationMode);
    ilc_enter_init(COMP, startTime);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    CHECK_COMP(fmi3ExitInitializationMode);
    ilc_exit_init(COMP);
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    CHECK_COMP(fmi3EnterStepMode);
    if (COMP->d.mode == M_STEP) return fmi3OK;
    return (fmi3Status)ilc_unsupported(COMP, "fmi3EnterStepMode outside step mode (event mode)");
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    CHECK_COMP(fmi3Terminate);
    COMP->d.mode = M_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    CHECK_COMP(fmi3Reset);
    ilc_defaults(COMP);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    CHECK_COMP(fmi3GetFloat64);
    if (ilc_count_check(COMP, "fmi3GetFloat64", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)ilc_get_real(COMP, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    CHECK_COMP(fmi3SetFloat64);
    if (ilc_count_check(COMP, "fmi3SetFloat64", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)ilc_set_real(COMP, valueReferences, nValueReferences, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues) {
    CHECK_COMP(fmi3GetInt32);
    if (ilc_count_check(COMP, "fmi3GetInt32", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)ilc_get_int(COMP, valueReferences, nValueReferences, (int *)values);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues) {
    CHECK_COMP(fmi3SetInt32);
    if (ilc_count_check(COMP, "fmi3SetInt32", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)ilc_set_int(COMP, valueReferences, nValueReferences, (const int *)values);
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    void *s;
    CHECK_COMP(fmi3GetFMUState);
    s = ilc_get_state(COMP, *FMUState);
    if (s == NULL) return fmi3Error;
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    CHECK_COMP(fmi3SetFMUState);
    if (FMUState == NULL) {
        ilc_log(COMP, ILC_ERROR, "fmi3SetFMUState: NULL state");
        return fmi3Error;
    }
    ilc_set_state(COMP, FMUState);
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK_COMP(fmi3FreeFMUState);
    if (FMUState != NULL) { free(*FMUState); *FMUState = NULL; }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    (void)FMUState;
    CHECK_COMP(fmi3SerializedFMUStateSize);
    *size = ILC_SERIALIZED_SIZE;
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    CHECK_COMP(fmi3SerializeFMUState);
    return (fmi3Status)ilc_serialize(COMP, FMUState, (char *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    CHECK_COMP(fmi3DeserializeFMUState);
    return (fmi3Status)ilc_deserialize(COMP, (const char *)serializedState, size, FMUState);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity) {
    CHECK_COMP(fmi3GetDirectionalDerivative);
    if (nSeed != nKnowns || nSensitivity != nUnknowns) {
        ilc_log(COMP, ILC_ERROR, "fmi3GetDirectionalDerivative: expected nSeed == nKnowns and "
                "nSensitivity == nUnknowns (scalar variables only)");
        return fmi3Error;
    }
    return (fmi3Status)ilc_dirder(COMP, unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity);
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    int status;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_COMP(fmi3DoStep);
    status = ilc_do_step(COMP, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = COMP->d.t;
    return (fmi3Status)status;
}

/*@STUBS@*/
