/* law_ct.c -- computed torque (CT, controlflag 3, F3), eq. 3.8 as the seed
 * codes it: tau = Y(nominal p) - Kv s */
#include "laws.h"

void law_ct(servo_core *s)
{
    common_part(s);
    s->tau2 = s->Yp22 * s->p2 + s->Yp23 * s->p3 - s->VF_Fv2 * s->ev2;
    s->tau1 = s->ddq1r * s->p1 + s->ddq2r * s->p2 + s->Yp13 * s->p3 - s->VF_Fv1 * s->ev1;
}
