/* law_ac.c -- model-based adaptive control (AC, controlflag 4, F4), eq. 3.3
 * with the update law 3.19:
 *   tau = Y p_hat - Kv s,  p_hat' = -Gamma Y^T s */
#include "laws.h"

void law_ac(servo_core *s)
{
    common_part(s);
    adaptive_part(s);
    s->tau1 = (s->Yp11 * s->VF_p1 + s->Yp12 * s->VF_p2 + s->Yp13 * s->VF_p3)
              - s->VF_Fv1 * s->rate_fv * s->ev1;
    s->tau2 = (s->Yp22 * s->VF_p2 + s->Yp23 * s->VF_p3) - s->VF_Fv2 * s->rate_fv * s->ev2;
}
