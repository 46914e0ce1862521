/*
 * N NSK arms, one 2 ms tick each, in one call: the scalar NSKArm's fast
 * path (plant/arm.py, NSKArm._etdrk4_fast) for the models with at most one
 * friction state a joint -- none, Dahl, LuGre -- in torque mode, written
 * operation for operation as the Python does it, so that each instance's
 * bits are those of its own NSKArm (tests/plant/test_batch.py compares
 * them).  Python owns the memory.  Build flags in plant/_build.py: no FMA
 * contraction, no fast math, so every + and * rounds as in Python; exp,
 * expm1, pow, sin, cos are libm's, as Python's math module's.
 */
#include "arm_batch.h"
#include "arm_register.h"

#include <math.h>
#include <string.h>

#if defined(__GNUC__)
#define INLINE static inline __attribute__((always_inline)) /* one copy per model: its tests fold away */
#else
#define INLINE static inline
#endif

typedef struct {
    double c[6];
} etd;

/* phi1, phi2, phi3 of x, as _phi123() */
static void phi123(double x, double *p1, double *p2, double *p3)
{
    if (fabs(x) < 0.05) {
        double a = 0.0, b = 0.0, c = 0.0, term = 1.0;
        for (int j = 0; j < 8; j++) {
            a += term / (double)(j + 1);
            b += term / (double)((j + 1) * (j + 2));
            c += term / (double)((j + 1) * (j + 2) * (j + 3));
            term *= x / (double)(j + 1);
        }
        *p1 = a;
        *p2 = b;
        *p3 = c;
        return;
    }
    *p1 = expm1(x) / x;
    *p2 = (*p1 - 1.0) / x;
    *p3 = (*p2 - 0.5) / x;
}

/* _etd_coefficients(rate, h) */
static etd coefficients(double rate, double h)
{
    etd k;
    if (rate == 0.0) {
        k.c[0] = 1.0; k.c[1] = 0.5 * h; k.c[2] = 1.0; k.c[3] = h / 6.0; k.c[4] = h / 3.0; k.c[5] = h / 6.0;
        return k;
    }
    double x = -rate * h, eh, half1, p1, p2, p3;
    if (fabs(x) < 0.05) {
        double q2_, q3_;
        phi123(0.5 * x, &half1, &q2_, &q3_);
        phi123(x, &p1, &p2, &p3);
        eh = exp(0.5 * x);
    } else {
        double em = expm1(0.5 * x);
        eh = em + 1.0;
        half1 = em / (0.5 * x);
        p1 = em * (eh + 1.0) / x;
        p2 = (p1 - 1.0) / x;
        p3 = (p2 - 0.5) / x;
    }
    k.c[0] = eh;
    k.c[1] = 0.5 * h * half1;
    k.c[2] = eh * eh;
    k.c[3] = h * (p1 - 3.0 * p2 + 4.0 * p3);
    k.c[4] = 2.0 * h * (p2 - 2.0 * p3);
    k.c[5] = h * (4.0 * p3 - p2);
    return k;
}

/* The friction of joint j, for a model known at compile time (each function
 * below is inlined into one integrator per model, so the model is never
 * tested inside a step). */

/* rate1(v): Dahl sigma |v| / Fc; LuGre beta0 |v| / (Fc + (Fs - Fc) exp(-((v / ws) ** 2))) */
INLINE double rate1(const arm_params *p, int model, int j, double v)
{
    if (model == ARM_DAHL)
        return p->beta0[j] * fabs(v) / p->fc[j];
    return p->beta0[j] * fabs(v) / (p->fc[j] + p->stribeck[j] * exp(-pow(v / p->ws[j], 2.0)));
}

/* deriv1(v, z, tau): (z', tau - f).  LuGre's g(v) here as v*v * (1/ws^2), with
 * Fs - Fc and 1/ws^2 computed once (LuGre.__init__'s _stribeck, _inv_ws2). */
INLINE void deriv1(const arm_params *p, int model, int j, double v, double z, double tau, double *dz,
                          double *net)
{
    if (model == ARM_DAHL) {
        *dz = p->beta0[j] * v - rate1(p, model, j, v) * z;
        *net = tau - z;
        return;
    }
    double rate = p->beta0[j] * fabs(v) / (p->fc[j] + p->stribeck[j] * exp(-v * v * p->inv_ws2[j]));
    *dz = v - rate * z;
    *net = tau - p->beta0[j] * z - p->beta2[j] * v;
}

/* F(y) of _etdrk4_fast's stage(), at c = cos(q2), s = sin(q2) */
INLINE void stage(const arm_params *p, int model, double tau1, double tau2, double g1, double g2, double ra,
                         double rb, double c, double s, double big1, double big2, double z1, double z2,
                         double out[6])
{
    double m11 = p->p1 + 2.0 * p->p3 * c, m12 = p->p2 + p->p3 * c;
    double r1 = big1 - g1 * z1, r2 = big2 - g2 * z2;
    double det = m11 * p->p2 - m12 * m12;
    double v1 = (p->p2 * r1 - m12 * r2) / det, v2 = (m11 * r2 - m12 * r1) / det;
    double gradient = p->p3 * s * v1 * (v1 + v2);
    out[0] = v1;
    out[1] = v2;
    if (model != ARM_NONE) {
        double dz1, net1, dz2, net2;
        deriv1(p, model, 0, v1, z1, tau1, &dz1, &net1);
        deriv1(p, model, 1, v2, z2, tau2, &dz2, &net2);
        out[2] = net1;
        out[3] = net2 - gradient;
        out[4] = dz1 + ra * z1;
        out[5] = dz2 + rb * z2;
    } else {
        out[2] = tau1;
        out[3] = tau2 - gradient;
        out[4] = 0.0;
        out[5] = 0.0;
    }
}

/* cos(q2), sin(q2) of the state, computed once for each q2: a tick's last
 * sub-step leaves them for the next tick's first (the same q2, the same
 * bits); `trig_ok` 0 (a state Python loaded) computes them anew. */
INLINE void trig_of_state(arm_state *s, double *c, double *sn)
{
    uint64_t now, then;
    memcpy(&now, &s->q2, sizeof now);
    memcpy(&then, &s->trig_q2, sizeof then);
    if (!(s->trig_ok && now == then)) {
        s->cos_q2 = cos(s->q2);
        s->sin_q2 = sin(s->q2);
        s->trig_q2 = s->q2;
        s->trig_ok = 1;
    }
    *c = s->cos_q2;
    *sn = s->sin_q2;
}

/* `count` sub-steps of _etdrk4_fast for one model: cos and sin of each q2
 * once (a sub-step's start and its first stage share q2, and a sub-step's end
 * is the next one's start), the ETD coefficients once a sub-step and joint. */
INLINE void integrate(const arm_params *p, const int model, arm_state *s, double tau1, double tau2, double h,
                             int count)
{
    const int dyn = model != ARM_NONE;
    const double g1 = model == ARM_LUGRE ? p->beta1[0] : 0.0;
    const double g2 = model == ARM_LUGRE ? p->beta1[1] : 0.0;
    double z1 = dyn ? s->z1 : 0.0, z2 = dyn ? s->z2 : 0.0;
    double ra = 0.0, rb = 0.0;
    etd ka = coefficients(0.0, h), kb = ka;
    double q1 = s->q1, q2 = s->q2, v1 = s->v1, v2 = s->v2;
    const double hh = 0.5 * h, w0 = h / 6.0, w1 = h / 3.0;
    double c, sn;
    trig_of_state(s, &c, &sn);
    double n[6], fa[6], fb[6], fc[6];
    for (int step = 0; step < count; step++) {
        double m11 = p->p1 + 2.0 * p->p3 * c, m12 = p->p2 + p->p3 * c;
        double big1 = m11 * v1 + m12 * v2 + g1 * z1;
        double big2 = m12 * v1 + p->p2 * v2 + g2 * z2;
        if (dyn) {
            ra = rate1(p, model, 0, v1);
            rb = rate1(p, model, 1, v2);
            ka = coefficients(ra, h);
            kb = coefficients(rb, h);
        }
        stage(p, model, tau1, tau2, g1, g2, ra, rb, c, sn, big1, big2, z1, z2, n);
        double qa2 = q2 + hh * n[1];
        double pa1 = big1 + hh * n[2], pa2 = big2 + hh * n[3];
        double za1 = ka.c[0] * z1 + ka.c[1] * n[4], za2 = kb.c[0] * z2 + kb.c[1] * n[5];
        stage(p, model, tau1, tau2, g1, g2, ra, rb, cos(qa2), sin(qa2), pa1, pa2, za1, za2, fa);
        double qb2 = q2 + hh * fa[1];
        stage(p, model, tau1, tau2, g1, g2, ra, rb, cos(qb2), sin(qb2), big1 + hh * fa[2], big2 + hh * fa[3],
              ka.c[0] * z1 + ka.c[1] * fa[4], kb.c[0] * z2 + kb.c[1] * fa[5], fb);
        double qc2 = qa2 + hh * (2.0 * fb[1] - n[1]);
        stage(p, model, tau1, tau2, g1, g2, ra, rb, cos(qc2), sin(qc2), pa1 + hh * (2.0 * fb[2] - n[2]),
              pa2 + hh * (2.0 * fb[3] - n[3]), ka.c[0] * za1 + ka.c[1] * (2.0 * fb[4] - n[4]),
              kb.c[0] * za2 + kb.c[1] * (2.0 * fb[5] - n[5]), fc);
        q1 = q1 + w0 * (n[0] + fc[0]) + w1 * (fa[0] + fb[0]);
        q2 = q2 + w0 * (n[1] + fc[1]) + w1 * (fa[1] + fb[1]);
        big1 = big1 + w0 * (n[2] + fc[2]) + w1 * (fa[2] + fb[2]);
        big2 = big2 + w0 * (n[3] + fc[3]) + w1 * (fa[3] + fb[3]);
        if (dyn) {
            z1 = ka.c[2] * z1 + ka.c[3] * n[4] + ka.c[4] * (fa[4] + fb[4]) + ka.c[5] * fc[4];
            z2 = kb.c[2] * z2 + kb.c[3] * n[5] + kb.c[4] * (fa[5] + fb[5]) + kb.c[5] * fc[5];
        }
        c = cos(q2);
        sn = sin(q2);
        m11 = p->p1 + 2.0 * p->p3 * c;
        m12 = p->p2 + p->p3 * c;
        double r1 = big1 - g1 * z1, r2 = big2 - g2 * z2;
        double det = m11 * p->p2 - m12 * m12;
        v1 = (p->p2 * r1 - m12 * r2) / det;
        v2 = (m11 * r2 - m12 * r1) / det;
    }
    s->q1 = q1;
    s->q2 = q2;
    s->v1 = v1;
    s->v2 = v2;
    s->cos_q2 = c;
    s->sin_q2 = sn;
    s->trig_q2 = q2;
    s->trig_ok = 1;
    if (dyn) {
        s->z1 = z1;
        s->z2 = z2;
    }
}

static double clamp(double x, double lim)
{
    x = (x >= -lim) ? x : -lim; /* Python's max(x, -lim) */
    return (x <= lim) ? x : lim; /* min(..., lim) */
}

void arm_step_batch(const arm_params *params, arm_state *states, size_t n, const int32_t *u, double ts)
{
    for (size_t j = 0; j < n; j++) {
        const arm_params *p = &params[j];
        arm_state *s = &states[j];
        int32_t u1 = u[2 * j], u2 = u[2 * j + 1];
        if (u1 < p->dac_min || u1 > p->dac_max) {
            s->saturations++;
            u1 = u1 < p->dac_min ? p->dac_min : p->dac_max;
        }
        if (u2 < p->dac_min || u2 > p->dac_max) {
            s->saturations++;
            u2 = u2 < p->dac_min ? p->dac_min : p->dac_max;
        }
        double tau1 = clamp((double)u1 / p->t2c_1, p->tau1_max);
        double tau2 = clamp((double)u2 / p->t2c_2, p->tau2_max);
        double h = ts / (double)p->substeps;
        switch (p->model) { /* one integrator per model: no model test inside a step */
        case ARM_LUGRE:
            integrate(p, ARM_LUGRE, s, tau1, tau2, h, p->substeps);
            break;
        case ARM_DAHL:
            integrate(p, ARM_DAHL, s, tau1, tau2, h, p->substeps);
            break;
        default:
            integrate(p, ARM_NONE, s, tau1, tau2, h, p->substeps);
            break;
        }
        s->tau1 = tau1;
        s->tau2 = tau2;
        if (!(isfinite(s->q1) && isfinite(s->q2) && isfinite(s->v1) && isfinite(s->v2)))
            s->bad = 1;
    }
}

/* The resolver counts of each arm: round(q / c2r) within the 32-bit register (arm_register.h). */
void arm_counts_batch(const arm_state *states, size_t n, double c2r, int64_t *counts)
{
    for (size_t j = 0; j < n; j++) {
        counts[2 * j] = arm_register_of(states[j].q1 / c2r);
        counts[2 * j + 1] = arm_register_of(states[j].q2 / c2r);
    }
}
