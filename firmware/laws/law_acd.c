/* law_acd.c -- adaptive control with LuGre dynamic friction compensation
 * (ACD, controlflag 2, F2), eq. 3.35 as servo.c labels it (eq. 3.34-3.47):
 *   tau = Y p_hat - Kv s + beta3 qdot + beta0 z0_hat - varphi beta1 z1_hat
 * with Fc, Fs, ws fixed (identified off line, Section 5.4). */
#include "laws.h"

void law_acd(servo_core *s)
{
    common_part(s);
    lugre_part(s);
    adaptive_part(s);
    s->tau1 = (s->Yp11 * s->VF_p1 + s->Yp12 * s->VF_p2 + s->Yp13 * s->VF_p3)
              - s->VF_Fv1 * s->rate_fv * s->ev1;
    s->tau1 = s->tau1 + s->VF_beta31 * s->dq1 + s->VF_beta01 * s->VF_z01
              - s->varphi1 * s->VF_beta11 * s->VF_z11;
    s->tau2 = (s->Yp22 * s->VF_p2 + s->Yp23 * s->VF_p3) - s->VF_Fv2 * s->rate_fv * s->ev2;
    s->tau2 = s->tau2 + s->VF_beta32 * s->dq2 + s->VF_beta02 * s->VF_z02
              - s->varphi2 * s->VF_beta12 * s->VF_z12;
}
