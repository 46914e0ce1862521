/* NSKArm._register(x) in C, for plant/arm_batch.c and plant/closed_loop.c
   (one rule, inlined in both; not part of the cffi declarations). */
#ifndef ARM_REGISTER_H
#define ARM_REGISTER_H

#include <math.h>
#include <stdint.h>

/* NaN 0, the 32-bit register's ends, else rounded half to even */
static inline int32_t arm_register_of(double x)
{
    if (x != x)
        return 0;
    if (x >= 2147483647.0)
        return INT32_MAX;
    if (x <= -2147483648.0)
        return INT32_MIN;
    return (int32_t)rint(x); /* the default rounding mode: to nearest, ties to even, as Python's round() */
}

#endif
