/* Fixed-step master over a system of co-simulation FMUs (ilc-cosim, plants/system_native.py).
 *
 * The system looks like one FMI 2.0 co-simulation FMU to its caller (the compiled ILC
 * trial loop): ilc_sys_set_real / ilc_sys_get_real / ilc_sys_do_step have the signatures
 * of fmi2SetReal / fmi2GetReal / fmi2DoStep, the "component" is an IlcSystem and the
 * value references are the indices of the system's inputs and outputs. Each call goes
 * straight to the components' own FMI 2.0 / 3.0 functions; nothing is allocated.
 *
 * Gauss-Seidel (jacobi = 0): for each component in order, its linked inputs take the
 * current outputs of their sources, then it steps; afterwards the links into inputs with
 * direct feedthrough are propagated in topological order so that every output at t + h
 * is consistent. Jacobi (jacobi = 1): the values gathered after the previous step are set,
 * then every component steps, then the links' values are gathered again. */
#include <stdbool.h>
#include <stddef.h>

#define ILC_EXPORT __attribute__((visibility("default")))

typedef int (*set2_t)(void *, const unsigned int *, size_t, const double *);
typedef int (*get2_t)(void *, const unsigned int *, size_t, double *);
typedef int (*step2_t)(void *, double, double, int);
typedef int (*set3_t)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*get3_t)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*step3_t)(void *, double, double, bool, bool *, bool *, bool *, double *);

typedef struct {
    long n_comp;
    const int *fmi_version;   /* per component */
    void **comp;              /* per component: the FMI instance */
    void **set_real;          /* per component: fmi2SetReal / fmi3SetFloat64 */
    void **get_real;
    void **do_step;
    const long *order;        /* components in stepping order */
    long n_link;
    const long *link_src;     /* per link: source component */
    const unsigned int *link_src_vr;
    const long *link_dst;     /* per link: target component */
    const unsigned int *link_dst_vr;
    const long *comp_first;   /* links into component c: comp_first[c] .. comp_first[c+1]-1 */
    const long *comp_links;   /* link indices grouped by target component */
    long n_ft;
    const long *ft;           /* links into feedthrough inputs, topological order */
    long n_in;
    const long *in_first;     /* targets of system input i: in_first[i] .. in_first[i+1]-1 */
    const long *in_comp;
    const unsigned int *in_vr;
    long n_out;
    const long *out_comp;
    const unsigned int *out_vr;
    int jacobi;
    double *buf;              /* n_link values (Jacobi) */
    /* failure report */
    long fail_comp;
    int fail_stage;           /* 1 get, 2 set, 3 doStep, 4 terminateSimulation */
} IlcSystem;

static int get1(IlcSystem *s, long c, unsigned int vr, double *v) {
    int st = s->fmi_version[c] == 2 ? ((get2_t)s->get_real[c])(s->comp[c], &vr, 1, v)
                                    : ((get3_t)s->get_real[c])(s->comp[c], &vr, 1, v, 1);
    if (st > 1) { s->fail_comp = c; s->fail_stage = 1; }
    return st;
}

static int set1(IlcSystem *s, long c, unsigned int vr, double v) {
    int st = s->fmi_version[c] == 2 ? ((set2_t)s->set_real[c])(s->comp[c], &vr, 1, &v)
                                    : ((set3_t)s->set_real[c])(s->comp[c], &vr, 1, &v, 1);
    if (st > 1) { s->fail_comp = c; s->fail_stage = 2; }
    return st;
}

static int step1(IlcSystem *s, long c, double t, double h) {
    int st;
    if (s->fmi_version[c] == 2) {
        st = ((step2_t)s->do_step[c])(s->comp[c], t, h, 1);
    } else {
        bool ev = false, term = false, early = false;
        double last = t;
        st = ((step3_t)s->do_step[c])(s->comp[c], t, h, true, &ev, &term, &early, &last);
        if (st <= 1 && term) { s->fail_comp = c; s->fail_stage = 4; return 3; }
    }
    if (st > 1) { s->fail_comp = c; s->fail_stage = 3; }
    return st;
}

static int transfer(IlcSystem *s, long k) {
    double v;
    int st = get1(s, s->link_src[k], s->link_src_vr[k], &v);
    if (st > 1) return st;
    return set1(s, s->link_dst[k], s->link_dst_vr[k], v);
}

/* Jacobi: gather the links' values (after a step, or after initialisation). */
ILC_EXPORT int ilc_sys_gather(IlcSystem *s) {
    for (long k = 0; k < s->n_link; ++k) {
        int st = get1(s, s->link_src[k], s->link_src_vr[k], &s->buf[k]);
        if (st > 1) return st;
    }
    return 0;
}

ILC_EXPORT int ilc_sys_set_real(IlcSystem *s, const unsigned int *vr, size_t n, const double *value) {
    for (size_t i = 0; i < n; ++i) {
        long in = (long)vr[i];
        for (long j = s->in_first[in]; j < s->in_first[in + 1]; ++j) {
            int st = set1(s, s->in_comp[j], s->in_vr[j], value[i]);
            if (st > 1) return st;
        }
    }
    return 0;
}

ILC_EXPORT int ilc_sys_get_real(IlcSystem *s, const unsigned int *vr, size_t n, double *value) {
    for (size_t i = 0; i < n; ++i) {
        long o = (long)vr[i];
        int st = get1(s, s->out_comp[o], s->out_vr[o], &value[i]);
        if (st > 1) return st;
    }
    return 0;
}

ILC_EXPORT int ilc_sys_do_step(IlcSystem *s, double t, double h, int no_set_prior) {
    int st;
    (void)no_set_prior;
    if (s->jacobi) {
        for (long k = 0; k < s->n_link; ++k) {
            st = set1(s, s->link_dst[k], s->link_dst_vr[k], s->buf[k]);
            if (st > 1) return st;
        }
        for (long i = 0; i < s->n_comp; ++i) {
            st = step1(s, s->order[i], t, h);
            if (st > 1) return st;
        }
        return ilc_sys_gather(s);
    }
    for (long i = 0; i < s->n_comp; ++i) {
        long c = s->order[i];
        for (long j = s->comp_first[c]; j < s->comp_first[c + 1]; ++j) {
            st = transfer(s, s->comp_links[j]);
            if (st > 1) return st;
        }
        st = step1(s, c, t, h);
        if (st > 1) return st;
    }
    for (long j = 0; j < s->n_ft; ++j) {
        st = transfer(s, s->ft[j]);
        if (st > 1) return st;
    }
    return 0;
}
