/* The limit: a trial loop written by hand in C against the FMU's FMI 2.0 functions,
 * with a fixed-gain PD law inlined (no generated code, no recording beyond u and y).
 * Same calls per step as the compiled trial loop: getReal, setReal, doStep. */
#include <stddef.h>

typedef int (*set_real2_t)(void *, const unsigned int *, size_t, const double *);
typedef int (*get_real2_t)(void *, const unsigned int *, size_t, double *);
typedef int (*do_step2_t)(void *, double, double, int);

int pure_c_trial(void *comp, void *set_real, void *get_real, void *do_step,
                 const unsigned int *vr_in, long n, const unsigned int *vr_out, long n_out,
                 long n_samples, double dt, const double *r, const double *rd,
                 const double *u_ff, const double *kp, const double *kd,
                 double *y, double *u)
{
    double t = 0.0;
    for (long k = 0; k < n_samples; ++k) {
        double *yk = y + k * n_out, *uk = u + k * n;
        if (((get_real2_t)get_real)(comp, vr_out, (size_t)n_out, yk) > 1) return 1;
        for (long i = 0; i < n; ++i) {
            double e = r[k * n + i] - yk[i], de = rd[k * n + i] - yk[n + i];
            uk[i] = u_ff[k * n + i] + kp[i] * e + kd[i] * de;
        }
        if (k == n_samples - 1) break;
        if (((set_real2_t)set_real)(comp, vr_in, (size_t)n, uk) > 1) return 2;
        if (((do_step2_t)do_step)(comp, t, dt, 1) > 1) return 3;
        t += dt;
    }
    return 0;
}
