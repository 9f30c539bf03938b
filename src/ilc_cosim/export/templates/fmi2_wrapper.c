/* ilc-cosim FMI 2.0 co-simulation and model-exchange wrapper (generic; model data in
 * model_config.h). Model exchange: the importer integrates der(x) = ode(x, u, p); the
 * model has no events. */
#include "fmi2Functions.h"
#include "ilc_core.h"

static void ilc_emit(IlcComp *c, int status, const char *category, const char *message) {
    fmi2CallbackLogger logger = (fmi2CallbackLogger)c->logger;
    if (logger == NULL) return;
    if (status < ILC_ERROR && !c->logging_on) return;
    logger(c->env, c->name, (fmi2Status)status, category, "%s", message);
}

#define COMP ((IlcComp *)c)
#define CHECK_COMP(fn) if (c == NULL) return fmi2Error

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories; (void)categories;
    CHECK_COMP(fmi2SetDebugLogging);
    COMP->logging_on = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    IlcComp *c;
    (void)fmuResourceLocation; (void)visible;
    if (functions == NULL || functions->logger == NULL) return NULL;
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                          "%s: unknown fmuType %d", ILC_MODEL_NAME, (int)fmuType);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, ILC_GUID) != 0) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                          "%s: GUID mismatch: expected %s, got %s", ILC_MODEL_NAME, ILC_GUID,
                          fmuGUID ? fmuGUID : "(null)");
        return NULL;
    }
    c = ilc_new(instanceName, functions->componentEnvironment, (void *)functions->logger, loggingOn);
    if (c != NULL) c->model_exchange = fmuType == fmi2ModelExchange;
    return (fmi2Component)c;
}

void fmi2FreeInstance(fmi2Component c) { ilc_free(COMP); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    CHECK_COMP(fmi2SetupExperiment);
    COMP->d.t = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK_COMP(fmi2EnterInitializationMode);
    ilc_enter_init(COMP, COMP->d.t);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK_COMP(fmi2ExitInitializationMode);
    ilc_exit_init(COMP);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK_COMP(fmi2Terminate);
    COMP->d.mode = M_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK_COMP(fmi2Reset);
    ilc_defaults(COMP);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    CHECK_COMP(fmi2GetReal);
    return (fmi2Status)ilc_get_real(COMP, vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    CHECK_COMP(fmi2GetInteger);
    return (fmi2Status)ilc_get_int(COMP, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    CHECK_COMP(fmi2GetBoolean);
    if (nvr == 0) return fmi2OK;
    ilc_log(COMP, ILC_ERROR, "fmi2GetBoolean: %s has no Boolean variables", ILC_MODEL_NAME);
    return fmi2Error;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    CHECK_COMP(fmi2GetString);
    if (nvr == 0) return fmi2OK;
    ilc_log(COMP, ILC_ERROR, "fmi2GetString: %s has no String variables", ILC_MODEL_NAME);
    return fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    CHECK_COMP(fmi2SetReal);
    return (fmi2Status)ilc_set_real(COMP, vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    CHECK_COMP(fmi2SetInteger);
    return (fmi2Status)ilc_set_int(COMP, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)vr; (void)value;
    CHECK_COMP(fmi2SetBoolean);
    if (nvr == 0) return fmi2OK;
    ilc_log(COMP, ILC_ERROR, "fmi2SetBoolean: %s has no Boolean variables", ILC_MODEL_NAME);
    return fmi2Error;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr; (void)value;
    CHECK_COMP(fmi2SetString);
    if (nvr == 0) return fmi2OK;
    ilc_log(COMP, ILC_ERROR, "fmi2SetString: %s has no String variables", ILC_MODEL_NAME);
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    void *s;
    CHECK_COMP(fmi2GetFMUstate);
    s = ilc_get_state(COMP, *FMUstate);
    if (s == NULL) return fmi2Error;
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK_COMP(fmi2SetFMUstate);
    if (FMUstate == NULL) {
        ilc_log(COMP, ILC_ERROR, "fmi2SetFMUstate: NULL state");
        return fmi2Error;
    }
    ilc_set_state(COMP, FMUstate);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK_COMP(fmi2FreeFMUstate);
    if (FMUstate != NULL) { free(*FMUstate); *FMUstate = NULL; }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    CHECK_COMP(fmi2SerializedFMUstateSize);
    *size = ILC_SERIALIZED_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    CHECK_COMP(fmi2SerializeFMUstate);
    return (fmi2Status)ilc_serialize(COMP, FMUstate, serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    CHECK_COMP(fmi2DeSerializeFMUstate);
    return (fmi2Status)ilc_deserialize(COMP, serializedState, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    CHECK_COMP(fmi2GetDirectionalDerivative);
    return (fmi2Status)ilc_dirder(COMP, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_COMP(fmi2DoStep);
    if (COMP->model_exchange) return (fmi2Status)ilc_unsupported(COMP, "fmi2DoStep (model exchange instance)");
    return (fmi2Status)ilc_do_step(COMP, currentCommunicationPoint, communicationStepSize);
}

/* -- model exchange ------------------------------------------------------------------- */
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    CHECK_COMP(fmi2SetTime);
    COMP->d.t = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    CHECK_COMP(fmi2SetContinuousStates);
    if (nx != ILC_NX) {
        ilc_log(COMP, ILC_ERROR, "fmi2SetContinuousStates: expected nx = %d, got %u", ILC_NX, (unsigned int)nx);
        return fmi2Error;
    }
    memcpy(COMP->d.x, x, sizeof COMP->d.x);
    COMP->cache_ok = 0;
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK_COMP(fmi2GetContinuousStates);
    if (nx != ILC_NX) {
        ilc_log(COMP, ILC_ERROR, "fmi2GetContinuousStates: expected nx = %d, got %u", ILC_NX, (unsigned int)nx);
        return fmi2Error;
    }
    memcpy(x, COMP->d.x, sizeof COMP->d.x);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    CHECK_COMP(fmi2GetDerivatives);
    if (nx != ILC_NX) {
        ilc_log(COMP, ILC_ERROR, "fmi2GetDerivatives: expected nx = %d, got %u", ILC_NX, (unsigned int)nx);
        return fmi2Error;
    }
    ilc_eval(COMP);
    memcpy(dx, COMP->dx, sizeof COMP->dx);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    size_t i;
    CHECK_COMP(fmi2GetNominalsOfContinuousStates);
    for (i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t ni) {
    (void)z;
    CHECK_COMP(fmi2GetEventIndicators);
    return ni == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    CHECK_COMP(fmi2EnterEventMode);
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    CHECK_COMP(fmi2NewDiscreteStates);
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    CHECK_COMP(fmi2EnterContinuousTimeMode);
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_COMP(fmi2CompletedIntegratorStep);
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK_COMP(fmi2GetRealStatus);
    if (s == fmi2LastSuccessfulTime) { *value = COMP->d.t; return fmi2OK; }
    return (fmi2Status)ilc_unsupported(COMP, "fmi2GetRealStatus for this status kind");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK_COMP(fmi2GetBooleanStatus);
    if (s == fmi2Terminated) { *value = fmi2False; return fmi2OK; }
    return (fmi2Status)ilc_unsupported(COMP, "fmi2GetBooleanStatus for this status kind");
}

/*@STUBS@*/
