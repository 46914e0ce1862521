/* law_ctl.c -- computed torque with the nominal p1..p3 plus the LuGre
 * compensation of ACD (CT+LuGre, controlflag 8, F8). */
#include "laws.h"

void law_ctl(servo_core *s)
{
    common_part(s);
    lugre_part(s);
    s->tau2 = s->Yp22 * s->p2 + s->Yp23 * s->p3 - s->VF_Fv2 * s->ev2 + s->VF_beta32 * s->dq2
              + s->VF_beta02 * s->VF_z02 - s->varphi2 * s->VF_beta12 * s->VF_z12;
    s->tau1 = s->ddq1r * s->p1 + s->ddq2r * s->p2 + s->Yp13 * s->p3 - s->VF_Fv1 * s->ev1
              + s->VF_beta31 * s->dq1 + s->VF_beta01 * s->VF_z01
              - s->varphi1 * s->VF_beta11 * s->VF_z11;
}
