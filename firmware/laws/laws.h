/*
 * laws.h -- the control laws of servo.c: one function per law, each in its
 * own file, and the one table (law_table.c) that names them.
 *
 * A law computes the tracking torque tau1, tau2 [N m] of one tick from the
 * state servo.c has prepared on a table row (err, derr, serr, dq, ddq, the
 * desired q_d, qdot_d, qddot_d, c2 = cos q2, s2 = sin q2, rate_fv = 1).
 * servo.c then clamps the torque and writes u1, u2.  Reading and writing
 * any servo_core member (every variable but the tables and the save buffer)
 * is allowed; the variables a law adapts or observes are listed in its table
 * row with their reset defaults (controlflag 99).
 */
#ifndef SERVO_LAWS_H
#define SERVO_LAWS_H

#include "../servo.h"

/* The seed's parts of control() (Appendix A.1), shared by several laws. */
void common_part(servo_core *s);   /* eq. 3.18 and the regressor Y, eq. 3.12 */
void lugre_part(servo_core *s);    /* eq. 3.36-3.37: dual observer, beta adaptation */
void adaptive_part(servo_core *s); /* eq. 3.31-3.32: gradient adaptation of p, f, g */

/* One law per flag. */
void law_pd(servo_core *s);   /* flag 10, eq. 3.1  */
void law_acs(servo_core *s);  /* flag 1,  eq. 3.28 (servo.c: 3.30) */
void law_acd(servo_core *s);  /* flag 2,  eq. 3.35 */
void law_ct(servo_core *s);   /* flag 3,  eq. 3.22 (servo.c: 3.8) */
void law_ac(servo_core *s);   /* flag 4,  eq. 3.3, update 3.19 */
void law_ctl(servo_core *s);  /* flag 8,  CT + LuGre */
void law_acd6(servo_core *s); /* flag 5,  ACD6: all six LuGre parameters on line */

/* The law of controlflag `flag`, or NULL (zero torque while tracking). */
const servo_law *servo_law_of_flag(int32_t flag);

#endif
