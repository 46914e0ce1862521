/* law_acs.c -- adaptive control with static friction compensation (ACS,
 * controlflag 1, F1), eq. 3.30 as servo.c labels it (the law is eq. 3.28):
 *   tau = Y p_hat - Kv s + f_hat qdot_r + g_hat sgn(qdot_r) */
#include "laws.h"

void law_acs(servo_core *s)
{
    common_part(s);
    adaptive_part(s);
    s->tau1 = (s->Yp11 * s->VF_p1 + s->Yp12 * s->VF_p2 + s->Yp13 * s->VF_p3)
              - s->VF_Fv1 * s->rate_fv * s->ev1;
    if (s->dq1r > 0)
        s->tau1 += s->VF_f1 * s->dq1r + s->VF_g1;
    else
        s->tau1 += s->VF_f1 * s->dq1r - s->VF_g1;
    s->tau2 = (s->Yp22 * s->VF_p2 + s->Yp23 * s->VF_p3) - s->VF_Fv2 * s->rate_fv * s->ev2;
    if (s->dq2r > 0)
        s->tau2 += s->VF_f2 * s->dq2r + s->VF_g2;
    else
        s->tau2 += s->VF_f2 * s->dq2r - s->VF_g2;
}
