/* ilc-cosim FMU core: state, RK4 communication step, variable access, directional
 * derivatives. Shared by the FMI 2.0 (co-simulation and model exchange) and FMI 3.0
 * (co-simulation) wrappers.
 * Model-specific sizes, value references and defaults come from model_config.h,
 * the arithmetic from the CasADi-generated functions it names. */
#ifndef ILC_CORE_H
#define ILC_CORE_H

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model_config.h"

#define ILC_OK 0
#define ILC_WARNING 1
#define ILC_DISCARD 2
#define ILC_ERROR 3
#define ILC_FATAL 4

enum { M_INSTANTIATED = 0, M_INIT = 1, M_STEP = 2, M_TERMINATED = 3, M_FAILED = 4 };

/* Everything an FMU state snapshot holds. Plain data: copied by value. */
typedef struct {
    double t;
    double x[ILC_NX];
    double u[ILC_NU > 0 ? ILC_NU : 1];
    double p[ILC_NP > 0 ? ILC_NP : 1];
    double x0[ILC_NX];
    int nsub;
    int mode;
} IlcData;

typedef struct IlcComp {
    IlcData d;
    double y[ILC_NY];
    double dx[ILC_NX];
    int cache_ok;
    int logging_on;
    int model_exchange; /* instantiated for model exchange (FMI 2): no doStep */
    char *name;
    void *env;
    void *logger;
    const double *arg[ILC_SZ_ARG];
    double *res[ILC_SZ_RES];
    casadi_int iw[ILC_SZ_IW];
    double w[ILC_SZ_W];
} IlcComp;

/* Implemented by the FMI wrapper (forwards to the importer's logger). */
static void ilc_emit(IlcComp *c, int status, const char *category, const char *message);

static void ilc_log(IlcComp *c, int status, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    if (c == NULL) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    ilc_emit(c, status, status >= ILC_ERROR ? "logStatusError" : "logAll", buf);
}

static int ilc_unsupported(IlcComp *c, const char *function) {
    ilc_log(c, ILC_ERROR, "%s is not supported by this FMU (%s)", function, ILC_MODEL_NAME);
    return ILC_ERROR;
}

static void ilc_defaults(IlcComp *c) {
    int i;
    memset(&c->d, 0, sizeof c->d);
    for (i = 0; i < ILC_NP; i++) c->d.p[i] = ILC_P_DEFAULT[i];
    for (i = 0; i < ILC_NX; i++) c->d.x0[i] = c->d.x[i] = ILC_X0_DEFAULT[i];
    c->d.nsub = ILC_NSUB_DEFAULT;
    c->d.t = 0.0;
    c->d.mode = M_INSTANTIATED;
    c->cache_ok = 0;
}

static IlcComp *ilc_new(const char *name, void *env, void *logger, int logging_on) {
    IlcComp *c = (IlcComp *)calloc(1, sizeof(IlcComp));
    if (c == NULL) return NULL;
    c->name = (char *)calloc(strlen(name ? name : "") + 1, 1);
    if (c->name == NULL) { free(c); return NULL; }
    strcpy(c->name, name ? name : "");
    c->env = env;
    c->logger = logger;
    c->logging_on = logging_on;
    ilc_defaults(c);
    return c;
}

static void ilc_free(IlcComp *c) {
    if (c == NULL) return;
    free(c->name);
    free(c);
}

/* Outputs y = out(x, u, p) and derivatives dx = ode(x, u, p), evaluated lazily. */
static void ilc_eval(IlcComp *c) {
    if (c->cache_ok) return;
    c->arg[0] = c->d.x; c->arg[1] = c->d.u; c->arg[2] = c->d.p;
    c->res[0] = c->y;
    ILC_FN_OUT(c->arg, c->res, c->iw, c->w, 0);
    c->arg[0] = c->d.x; c->arg[1] = c->d.u; c->arg[2] = c->d.p;
    c->res[0] = c->dx;
    ILC_FN_ODE(c->arg, c->res, c->iw, c->w, 0);
    c->cache_ok = 1;
}

static int ilc_get_real(IlcComp *c, const unsigned int vr[], size_t n, double value[]) {
    size_t k;
    for (k = 0; k < n; k++) {
        unsigned int r = vr[k];
        if (r == ILC_VR_TIME) value[k] = c->d.t;
        else if (r >= ILC_VR_P && r < ILC_VR_P + ILC_NP) value[k] = c->d.p[r - ILC_VR_P];
        else if (r >= ILC_VR_X0 && r < ILC_VR_X0 + ILC_NX) value[k] = c->d.x0[r - ILC_VR_X0];
        else if (r >= ILC_VR_U && r < ILC_VR_U + ILC_NU) value[k] = c->d.u[r - ILC_VR_U];
        else if (r >= ILC_VR_Y && r < ILC_VR_Y + ILC_NY) { ilc_eval(c); value[k] = c->y[r - ILC_VR_Y]; }
        else if (r >= ILC_VR_DX && r < ILC_VR_DX + ILC_NX) { ilc_eval(c); value[k] = c->dx[r - ILC_VR_DX]; }
        else if (r >= ILC_VR_XLOC && r < ILC_VR_XLOC + ILC_NXLOC) value[k] = c->d.x[ILC_XLOC_STATE[r - ILC_VR_XLOC]];
        else {
            ilc_log(c, ILC_ERROR, "get real: unknown value reference %u (not a Real variable of %s)", r, ILC_MODEL_NAME);
            return ILC_ERROR;
        }
    }
    return ILC_OK;
}

static int ilc_set_real(IlcComp *c, const unsigned int vr[], size_t n, const double value[]) {
    size_t k;
    for (k = 0; k < n; k++) {
        unsigned int r = vr[k];
        if (r >= ILC_VR_P && r < ILC_VR_P + ILC_NP) c->d.p[r - ILC_VR_P] = value[k];
        else if (r >= ILC_VR_U && r < ILC_VR_U + ILC_NU) c->d.u[r - ILC_VR_U] = value[k];
        else if (r >= ILC_VR_X0 && r < ILC_VR_X0 + ILC_NX) {
            if (c->d.mode != M_INSTANTIATED && c->d.mode != M_INIT) {
                ilc_log(c, ILC_ERROR, "set real: start value (value reference %u) is a fixed parameter "
                        "and can only be set before initialization ends", r);
                return ILC_ERROR;
            }
            c->d.x0[r - ILC_VR_X0] = value[k];
            c->d.x[r - ILC_VR_X0] = value[k];
        } else {
            ilc_log(c, ILC_ERROR, "set real: value reference %u is not a settable Real variable of %s "
                    "(only parameters, start values and inputs can be set)", r, ILC_MODEL_NAME);
            return ILC_ERROR;
        }
    }
    c->cache_ok = 0;
    return ILC_OK;
}

static int ilc_get_int(IlcComp *c, const unsigned int vr[], size_t n, int value[]) {
    size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] != ILC_VR_NSUB) {
            ilc_log(c, ILC_ERROR, "get integer: unknown value reference %u (only n_substeps = %u is an integer)",
                    vr[k], (unsigned int)ILC_VR_NSUB);
            return ILC_ERROR;
        }
        value[k] = c->d.nsub;
    }
    return ILC_OK;
}

static int ilc_set_int(IlcComp *c, const unsigned int vr[], size_t n, const int value[]) {
    size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] != ILC_VR_NSUB) {
            ilc_log(c, ILC_ERROR, "set integer: unknown value reference %u (only n_substeps = %u is an integer)",
                    vr[k], (unsigned int)ILC_VR_NSUB);
            return ILC_ERROR;
        }
        if (value[k] < 1) {
            ilc_log(c, ILC_ERROR, "set integer: n_substeps must be >= 1, got %d", value[k]);
            return ILC_ERROR;
        }
        c->d.nsub = value[k];
    }
    return ILC_OK;
}

static void ilc_enter_init(IlcComp *c, double start_time) {
    c->d.t = start_time;
    c->d.mode = M_INIT;
}

static void ilc_exit_init(IlcComp *c) {
    memcpy(c->d.x, c->d.x0, sizeof c->d.x);
    c->d.mode = M_STEP;
    c->cache_ok = 0;
}

/* One communication step: nsub RK4 substeps of h = dt / nsub with the inputs held. */
static int ilc_do_step(IlcComp *c, double t, double dt) {
    double xt[ILC_NX], xn[ILC_NX];
    double h;
    int i, j;
    if (c->d.mode != M_STEP) {
        ilc_log(c, ILC_ERROR, "doStep called at t = %.17g outside step mode (mode %d)", t, c->d.mode);
        return ILC_ERROR;
    }
    if (!(dt > 0.0) || !isfinite(dt)) {
        ilc_log(c, ILC_ERROR, "doStep at t = %.17g: communication step size must be > 0, got %g", t, dt);
        return ILC_ERROR;
    }
    h = dt / c->d.nsub;
    memcpy(xt, c->d.x, sizeof xt);
    for (i = 0; i < c->d.nsub; i++) {
        c->arg[0] = xt; c->arg[1] = c->d.u; c->arg[2] = c->d.p; c->arg[3] = &h;
        c->res[0] = xn;
        ILC_FN_RK4(c->arg, c->res, c->iw, c->w, 0);
        memcpy(xt, xn, sizeof xt);
    }
    for (j = 0; j < ILC_NX; j++) {
        if (!isfinite(xt[j])) {
            ilc_log(c, ILC_ERROR, "%s: state %s became non-finite (%g) in the step from t = %.17g to t = %.17g",
                    ILC_MODEL_NAME, ILC_STATE_NAMES[j], xt[j], t, t + dt);
            c->d.mode = M_FAILED;
            return ILC_ERROR;
        }
    }
    memcpy(c->d.x, xt, sizeof xt);
    c->d.t = t + dt;
    c->cache_ok = 0;
    return ILC_OK;
}

static int ilc_state_of_vr(unsigned int r) {
    int j;
    for (j = 0; j < ILC_NX; j++) if (ILC_STATE_VR[j] == r) return j;
    return -1;
}

/* Directional derivative of unknowns (outputs, derivatives, states) w.r.t. knowns
 * (inputs, states) from the exact CasADi forward derivative of [ode; y]. */
static int ilc_dirder(IlcComp *c, const unsigned int unknowns[], size_t nu, const unsigned int knowns[],
                      size_t nk, const double seed[], double sens[]) {
    double sx[ILC_NX], su[ILC_NU > 0 ? ILC_NU : 1], dode[ILC_NX], dy[ILC_NY];
    size_t k;
    memset(sx, 0, sizeof sx);
    memset(su, 0, sizeof su);
    for (k = 0; k < nk; k++) {
        unsigned int r = knowns[k];
        int j = ilc_state_of_vr(r);
        if (r >= ILC_VR_U && r < ILC_VR_U + ILC_NU) su[r - ILC_VR_U] += seed[k];
        else if (j >= 0) sx[j] += seed[k];
        else {
            ilc_log(c, ILC_ERROR, "directional derivative: known value reference %u is neither an input "
                    "nor a state", r);
            return ILC_ERROR;
        }
    }
    c->arg[0] = c->d.x; c->arg[1] = c->d.u; c->arg[2] = c->d.p; c->arg[3] = sx; c->arg[4] = su;
    c->res[0] = dode; c->res[1] = dy;
    ILC_FN_JVP(c->arg, c->res, c->iw, c->w, 0);
    for (k = 0; k < nu; k++) {
        unsigned int r = unknowns[k];
        if (r >= ILC_VR_Y && r < ILC_VR_Y + ILC_NY) sens[k] = dy[r - ILC_VR_Y];
        else if (r >= ILC_VR_DX && r < ILC_VR_DX + ILC_NX) sens[k] = dode[r - ILC_VR_DX];
        else if (r >= ILC_VR_XLOC && r < ILC_VR_XLOC + ILC_NXLOC) sens[k] = sx[ILC_XLOC_STATE[r - ILC_VR_XLOC]];
        else {
            ilc_log(c, ILC_ERROR, "directional derivative: unknown value reference %u is not an output, "
                    "a derivative or a state", r);
            return ILC_ERROR;
        }
    }
    return ILC_OK;
}

/* FMU state snapshots: a heap copy of IlcData. */
static void *ilc_get_state(IlcComp *c, void *existing) {
    IlcData *s = existing ? (IlcData *)existing : (IlcData *)malloc(sizeof(IlcData));
    if (s == NULL) { ilc_log(c, ILC_ERROR, "get FMU state: out of memory"); return NULL; }
    *s = c->d;
    return s;
}

static void ilc_set_state(IlcComp *c, const void *s) {
    c->d = *(const IlcData *)s;
    c->cache_ok = 0;
}

static int ilc_deserialize(IlcComp *c, const char *bytes, size_t size, void **state) {
    IlcData *s;
    if (size != sizeof(IlcData) + sizeof(unsigned int)
        || *(const unsigned int *)(const void *)bytes != (unsigned int)sizeof(IlcData)) {
        ilc_log(c, ILC_ERROR, "deserialize FMU state: expected %u bytes, got %u", (unsigned int)
                (sizeof(IlcData) + sizeof(unsigned int)), (unsigned int)size);
        return ILC_ERROR;
    }
    s = *state ? (IlcData *)*state : (IlcData *)malloc(sizeof(IlcData));
    if (s == NULL) return ILC_ERROR;
    memcpy(s, bytes + sizeof(unsigned int), sizeof(IlcData));
    *state = s;
    return ILC_OK;
}

static int ilc_serialize(IlcComp *c, const void *state, char *bytes, size_t size) {
    unsigned int tag = (unsigned int)sizeof(IlcData);
    if (size < sizeof(IlcData) + sizeof tag) {
        ilc_log(c, ILC_ERROR, "serialize FMU state: buffer too small");
        return ILC_ERROR;
    }
    memcpy(bytes, &tag, sizeof tag);
    memcpy(bytes + sizeof tag, state, sizeof(IlcData));
    return ILC_OK;
}

#define ILC_SERIALIZED_SIZE (sizeof(IlcData) + sizeof(unsigned int))

#endif
