/* A small FMI 2.0 co-simulation FMU that misbehaves on purpose (reliability tests).
 * Plant: a damped oscillator  y'' = u - 2 y' - y, RK4 with NSUB substeps per doStep.
 * Value references:
 *   Real    0 u (input)  1 y (output)  2 v (output, dy/dt)  3 fail_at (parameter, s)
 *   Integer 0 mode (parameter)  1 fail_trial (parameter)
 * Trials are counted by fmi2Reset calls since instantiation (the master resets before every
 * trial). In trial >= fail_trial, the first doStep that ends past fail_at does, by mode:
 *   0 nothing special   1 return fmi2Error   2 set the outputs to NaN
 *   3 never return (sleeps forever; says so on stderr first)
 *   4 segfault (write through a NULL pointer)   5 exit(0): end the whole process
 *   6 leak 4 MiB (touched) in this and every later doStep; when malloc fails, return
 *     fmi2Error with "out of memory"  */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "fmi2Functions.h"

#define NSUB 4
#define LEAK (4u << 20)
#define GUID "{5b1d7a52-0c1e-4f3e-9a57-6d1f0c0ffee0}"

typedef struct {
    double r[4]; /* u y v fail_at */
    int mode, fail_trial, trial;
    double t;
    const fmi2CallbackFunctions *cb;
    char name[64];
} Inst;

static void set_defaults(Inst *s) {
    s->r[0] = 0.0; s->r[1] = 0.0; s->r[2] = 0.0; s->r[3] = -1.0;
    s->mode = 0; s->fail_trial = 1; s->t = 0.0;
}

static void logmsg(Inst *s, fmi2Status st, const char *msg) {
    if (s && s->cb && s->cb->logger) s->cb->logger(s->cb->componentEnvironment, s->name, st, "log", "%s", msg);
}

static void f(const Inst *s, double x, double v, double out[2]) {
    out[0] = v;
    out[1] = s->r[0] - 2.0 * v - x;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat; return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean vis, fmi2Boolean on) {
    Inst *s;
    (void)res; (void)vis; (void)on;
    if (type != fmi2CoSimulation || strcmp(guid, GUID) != 0) return NULL;
    s = (Inst *)calloc(1, sizeof(Inst));
    s->cb = cb;
    strncpy(s->name, name ? name : "", sizeof s->name - 1);
    set_defaults(s);
    return s;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real t0, fmi2Boolean d,
                               fmi2Real e) {
    (void)a; (void)b; (void)d; (void)e; ((Inst *)c)->t = t0; return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    Inst *s = (Inst *)c;
    set_defaults(s);
    s->trial++;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] > 3) return fmi2Error;
        v[i] = ((Inst *)c)->r[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] > 3 || vr[i] == 1 || vr[i] == 2) return fmi2Error;
        ((Inst *)c)->r[vr[i]] = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    size_t i;
    Inst *s = (Inst *)c;
    for (i = 0; i < n; i++) {
        if (vr[i] == 0) v[i] = s->mode; else if (vr[i] == 1) v[i] = s->fail_trial; else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    size_t i;
    Inst *s = (Inst *)c;
    for (i = 0; i < n; i++) {
        if (vr[i] == 0) s->mode = v[i]; else if (vr[i] == 1) s->fail_trial = v[i]; else return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real dt, fmi2Boolean noset) {
    Inst *s = (Inst *)c;
    double h = dt / NSUB, x = s->r[1], v = s->r[2], k1[2], k2[2], k3[2], k4[2];
    int i;
    char msg[128];
    (void)noset;
    if (s->mode != 0 && s->trial >= s->fail_trial && s->r[3] >= 0.0 && t + dt > s->r[3] + 1e-12) {
        switch (s->mode) {
        case 1:
            snprintf(msg, sizeof msg, "misbehave: error on purpose at t = %g", t);
            logmsg(s, fmi2Error, msg);
            return fmi2Error;
        case 2:
            s->r[1] = NAN; s->r[2] = NAN; s->t = t + dt;
            return fmi2OK;
        case 3:
            fprintf(stderr, "misbehave: hanging at t = %g\n", t);
            fflush(stderr);
            for (;;) sleep(1);
        case 4:
            *(volatile int *)0 = 42;
            return fmi2Fatal;
        case 5:
            exit(0);
        case 6: {
            char *leak = (char *)malloc(LEAK);
            if (leak == NULL) {
                snprintf(msg, sizeof msg, "misbehave: out of memory at t = %g", t);
                logmsg(s, fmi2Error, msg);
                return fmi2Error;
            }
            memset(leak, 1, LEAK); /* touched: resident, not only reserved */
            break;
        }
        default:
            break;
        }
    }
    for (i = 0; i < NSUB; i++) {
        f(s, x, v, k1);
        f(s, x + h / 2 * k1[0], v + h / 2 * k1[1], k2);
        f(s, x + h / 2 * k2[0], v + h / 2 * k2[1], k3);
        f(s, x + h * k3[0], v + h * k3[1], k4);
        x = x + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]);
        v = v + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]);
    }
    s->r[1] = x; s->r[2] = v; s->t = t + dt;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    (void)k; *v = ((Inst *)c)->t; return fmi2OK;
}

#define STUB(name, params) fmi2Status name params { return fmi2Error; }
STUB(fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]))
STUB(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]))
STUB(fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]))
STUB(fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]))
STUB(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s))
STUB(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s))
STUB(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s))
STUB(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *n))
STUB(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n))
STUB(fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s))
STUB(fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu,
     const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[]))
STUB(fmi2EnterEventMode, (fmi2Component c))
STUB(fmi2NewDiscreteStates, (fmi2Component c, fmi2EventInfo *e))
STUB(fmi2EnterContinuousTimeMode, (fmi2Component c))
STUB(fmi2CompletedIntegratorStep, (fmi2Component c, fmi2Boolean a, fmi2Boolean *b, fmi2Boolean *d))
STUB(fmi2SetTime, (fmi2Component c, fmi2Real t))
STUB(fmi2SetContinuousStates, (fmi2Component c, const fmi2Real x[], size_t n))
STUB(fmi2GetDerivatives, (fmi2Component c, fmi2Real x[], size_t n))
STUB(fmi2GetEventIndicators, (fmi2Component c, fmi2Real x[], size_t n))
STUB(fmi2GetContinuousStates, (fmi2Component c, fmi2Real x[], size_t n))
STUB(fmi2GetNominalsOfContinuousStates, (fmi2Component c, fmi2Real x[], size_t n))
STUB(fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
     const fmi2Integer o[], const fmi2Real v[]))
STUB(fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
     const fmi2Integer o[], fmi2Real v[]))
STUB(fmi2CancelStep, (fmi2Component c))
STUB(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status *v))
STUB(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer *v))
STUB(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v))
STUB(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String *v))
