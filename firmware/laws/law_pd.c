/* law_pd.c -- PD control (controlflag 10, F10), eq. 3.1 with the seed's sign:
 *   tau = -(Kp e + Kd edot),  e = q - q_d */
#include "laws.h"

void law_pd(servo_core *s)
{
    s->tau1 = -(s->kp1 * s->err1 + s->kd1 * s->derr1);
    s->tau2 = -(s->kp2 * s->err2 + s->kd2 * s->derr2);
}
