/* N arms in one call (plant/arm_batch.c); also the cffi declarations. */
#ifndef ARM_BATCH_H
#define ARM_BATCH_H

#include <stddef.h>
#include <stdint.h>

enum { ARM_NONE = 0, ARM_DAHL = 1, ARM_LUGRE = 2 };

typedef struct {
    double p1, p2, p3;                       /* kg m^2, with the payload */
    double t2c_1, t2c_2, tau1_max, tau2_max; /* D/A counts per N m; N m */
    int32_t dac_min, dac_max;                /* D/A counts */
    int32_t model;                           /* ARM_NONE, ARM_DAHL, ARM_LUGRE */
    int32_t substeps;
    double fc[2], fs[2], ws[2], beta0[2], beta1[2], beta2[2]; /* per link (Dahl: fc, sigma = beta0) */
    double stribeck[2], inv_ws2[2]; /* LuGre's Fs - Fc [N m] and 1 / ws^2 [s^2/rad^2], as LuGre computes them */
} arm_params;

typedef struct {
    double q1, q2, v1, v2; /* rad, rad/s */
    double z1, z2;         /* friction states (LuGre z [rad], Dahl f [N m]) */
    double tau1, tau2;     /* N m of the last tick */
    int64_t saturations;   /* D/A values clipped */
    int32_t bad;           /* the state stopped being finite */
    int32_t trig_ok;       /* cos_q2, sin_q2 hold cos, sin of trig_q2 (0: compute them anew) */
    double cos_q2, sin_q2, trig_q2;
} arm_state;

void arm_step_batch(const arm_params *params, arm_state *states, size_t n, const int32_t *u, double ts);
/* counts[2j], counts[2j+1] = round(q / c2r) of arm j within the 32-bit register (NSKArm.counts) */
void arm_counts_batch(const arm_state *states, size_t n, double c2r, int64_t *counts);

#endif
