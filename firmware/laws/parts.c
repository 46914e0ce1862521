/*
 * parts.c -- the seed's parts of control() that several laws share:
 * Common_part(), LuGre_part() and adaptive_part() of Appendix A.1, in the
 * seed's arithmetic (float, with each double promotion written out).
 */
#include <math.h>

#include "laws.h"

/* Common_part(): reference velocity/acceleration and regressor.
 *   qdot_r  = qdot_d  - Lp e     - Li int(e)        (eq. 3.18, PI sliding)
 *   qddot_r = qddot_d - Lp edot  - Li e
 *   s       = qdot - qdot_r                          (ev)
 *   Y(q, qdot, qdot_r, qddot_r), eq. 3.12, row 1: [qddr1, qddr2, Yp13]
 *                                     row 2: [0, qddr1+qddr2, Yp23] */
void common_part(servo_core *s)
{
    s->dq1r = s->dq1d - s->rate_fv * (s->VF_lamap1 * s->err1 + s->VF_lamai1 * s->serr1);
    s->dq2r = s->dq2d - s->rate_fv * (s->VF_lamap2 * s->err2 + s->VF_lamai2 * s->serr2);

    s->ddq1r = s->ddq1d - s->rate_fv * (s->VF_lamap1 * s->derr1 + s->VF_lamai1 * s->err1);
    s->ddq2r = s->ddq2d - s->rate_fv * (s->VF_lamap2 * s->derr2 + s->VF_lamai2 * s->err2);

    s->ev1 = s->dq1 - s->dq1r;
    s->ev2 = s->dq2 - s->dq2r;

    /* Yp13 = c2*(2*qddr1 + qddr2) - (qd2*qdr1 + (qd1+qd2)*qdr2)*s2
     * double: 2.0 is a double literal, so the first product is double;
     * the second term is all float, promoted for the subtraction. */
    s->Yp13 = (float)((double)s->c2 * (2.0 * (double)s->ddq1r + (double)s->ddq2r)
                      - (double)((s->dq2 * s->dq1r + (s->dq1 + s->dq2) * s->dq2r) * s->s2));
    s->Yp11 = s->ddq1r;
    s->Yp12 = s->ddq2r;

    s->Yp21 = 0;
    s->Yp22 = s->ddq1r + s->ddq2r;
    s->Yp23 = s->c2 * s->ddq1r + s->s2 * s->dq1 * s->dq1r;
}

/* LuGre_part(): dual observer of the bristle state and friction-parameter
 * adaptation, eq. 3.36-3.37 discretised by forward Euler at Ts:
 *   g(v)    = Fc + (Fs - Fc) exp(-(v/vs)^2)            (eq. 2.18)
 *   varphi  = |v| / g(v)
 *   z0     += (v - varphi z0 - s) Ts
 *   z1     += (v - varphi (z1 - s)) Ts
 *   beta0  -= gamma0 s z0 Ts;  beta1 += gamma1 s varphi z1 Ts;
 *   beta3  -= gamma3 s qdot_r Ts */
void lugre_part(servo_core *s)
{
    /* double: fabs and exp are double; -dq*dq*inv_vs is float. */
    s->varphi1 = (float)(fabs((double)s->dq1)
                         / ((double)s->Fc1 + (double)(s->Fs1 - s->Fc1)
                                                 * exp((double)(-s->dq1 * s->dq1 * s->inv_vs1))));
    s->VF_z01 = s->VF_z01 + (s->dq1 - s->varphi1 * s->VF_z01 - s->ev1) * s->Ts;
    s->VF_z11 = s->VF_z11 + (s->dq1 - s->varphi1 * (s->VF_z11 - s->ev1)) * s->Ts;
    s->VF_beta01 = s->VF_beta01 - (s->VF_gamma01 * s->ev1 * s->VF_z01) * s->Ts;
    s->VF_beta11 = s->VF_beta11 + (s->VF_gamma11 * s->ev1 * s->varphi1 * s->VF_z11) * s->Ts;
    s->VF_beta31 = s->VF_beta31 - (s->VF_gamma31 * s->ev1 * s->dq1r) * s->Ts;

    s->varphi2 = (float)(fabs((double)s->dq2)
                         / ((double)s->Fc2 + (double)(s->Fs2 - s->Fc2)
                                                 * exp((double)(-s->dq2 * s->dq2 * s->inv_vs2))));
    s->VF_z02 = s->VF_z02 + (s->dq2 - s->varphi2 * s->VF_z02 - s->ev2) * s->Ts;
    s->VF_z12 = s->VF_z12 + (s->dq2 - s->varphi2 * (s->VF_z12 - s->ev2)) * s->Ts;
    s->VF_beta02 = s->VF_beta02 - (s->VF_gamma02 * s->ev2 * s->VF_z02) * s->Ts;
    s->VF_beta12 = s->VF_beta12 + (s->VF_gamma12 * s->ev2 * s->varphi2 * s->VF_z12) * s->Ts;
    s->VF_beta32 = s->VF_beta32 - (s->VF_gamma32 * s->ev2 * s->dq2r) * s->Ts;
}

/* adaptive_part(): gradient adaptation, eq. 3.31-3.32 by forward Euler:
 *   p_hat  -= Gamma_p Y^T s Ts
 *   f_hat  -= gamma_f qdot_r s Ts                 (viscous, ACS)
 *   g_hat  -= gamma_g sgn(qdot_r) s Ts            (Coulomb, ACS) */
void adaptive_part(servo_core *s)
{
    s->tmp3 = s->VF_gAmmap1 * s->Yp11 * s->ev1 * s->Ts;
    s->VF_p1 = s->VF_p1 - s->tmp3;

    s->tmp3 = s->VF_gAmmap2 * (s->Yp12 * s->ev1 + s->Yp22 * s->ev2) * s->Ts;
    s->VF_p2 = s->VF_p2 - s->tmp3;

    s->tmp3 = s->VF_gAmmap3 * (s->Yp13 * s->ev1 + s->Yp23 * s->ev2) * s->Ts;
    s->VF_p3 = s->VF_p3 - s->tmp3;

    s->tmp3 = s->VF_gAmmaf1 * s->dq1r * s->ev1 * s->Ts;
    s->VF_f1 = s->VF_f1 - s->tmp3;

    s->tmp3 = s->VF_gAmmaf2 * s->dq2r * s->ev2 * s->Ts;
    s->VF_f2 = s->VF_f2 - s->tmp3;

    if (s->dq1r > 0)
        s->tmp3 = s->VF_gAmmag1 * s->ev1 * s->Ts;
    else
        s->tmp3 = -s->VF_gAmmag1 * s->ev1 * s->Ts;
    s->VF_g1 = s->VF_g1 - s->tmp3;

    if (s->dq2r > 0)
        s->tmp3 = s->VF_gAmmag2 * s->ev2 * s->Ts;
    else
        s->tmp3 = -s->VF_gAmmag2 * s->ev2 * s->Ts;
    s->VF_g2 = s->VF_g2 - s->tmp3;
}
