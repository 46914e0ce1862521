/*
 * One arm and its controller for up to n ticks in one call: the host
 * engine's tick at N = 1 (nsklab/host/core/engine.py, Engine._tick_one) for
 * an instance that no Python stage needs -- no sensor or actuator stage, no
 * tick fault, the arm in C (arm_step_batch's models) -- operation for
 * operation:
 *   1. counts = round(q / c2r) within the 32-bit register (NSKArm.counts);
 *   2. the controller's tick on them (servo_tick_core), u1, u2 as it leaves them;
 *   3. the safety rule: a tracking error beyond error_limit while tracking
 *      (Host_Trigger == 1), or VI_faults changed -> return before the plant's
 *      step, stop = ARM_LOOP_RULE: the caller finishes that tick as its
 *      per-tick path does;
 *   4. the plant's step (arm_step_batch on this one arm); a state that stops
 *      being finite is put back as it was before the step and the loop
 *      returns with stop = ARM_LOOP_PLANT (the caller's scalar arm takes that
 *      step, and says why).
 * Each tick that ran keeps the counts, err1, err2 (float64 of the float32),
 * k, iSave, User1 and User2 in the caller's arrays (those it gives), and,
 * with keep_sums, adds err^2 to the sums and |err| to the peaks in tick
 * order, in float64, as the engine's caller does (Python's max(m, x): x only
 * if x > m).  With `until`
 * conditions, the loop ends after the first tick where they all hold
 * (stop = ARM_LOOP_UNTIL): a program's wait (runner.Until) is over there.
 * Returns the ticks whose plant step was taken; with stop ARM_LOOP_RULE or
 * ARM_LOOP_PLANT, the tick after them ran its control() but not its plant
 * step.
 */
#include "arm_batch.h"
#include "arm_register.h"
#include "closed_loop.h"

#include <math.h>
#include <string.h>

static float word_f(const struct servo_core *c, uint32_t offset)
{
    float x;
    memcpy(&x, (const char *)c + 4 * (size_t)offset, sizeof x);
    return x;
}

static int32_t word_i(const struct servo_core *c, uint32_t offset)
{
    int32_t x;
    memcpy(&x, (const char *)c + 4 * (size_t)offset, sizeof x);
    return x;
}

static int holds(const struct servo_core *c, const arm_loop_condition *w)
{
    double x;
    if (w->kind == ARM_WORD_F)
        x = (double)word_f(c, w->offset);
    else if (w->kind == ARM_WORD_I)
        x = (double)word_i(c, w->offset);
    else {
        uint32_t u;
        memcpy(&u, (const char *)c + 4 * (size_t)w->offset, sizeof u);
        x = (double)u;
    }
    switch (w->op) {
    case ARM_LE:
        return x <= w->value;
    case ARM_LT:
        return x < w->value;
    case ARM_GE:
        return x >= w->value;
    case ARM_GT:
        return x > w->value;
    default:
        return x == w->value;
    }
}

size_t arm_closed_loop(arm_controller_tick tick, struct servo_core *controller, const arm_loop_words *words,
                       const arm_params *params, arm_state *state, size_t n, double ts, arm_loop *io)
{
    io->stop = ARM_LOOP_RAN;
    for (size_t t = 0; t < n; t++) {
        int32_t pos1 = arm_register_of(state->q1 / io->c2r), pos2 = arm_register_of(state->q2 / io->c2r);
        if (io->positions) {
            io->positions[2 * t] = pos1;
            io->positions[2 * t + 1] = pos2;
        }
        tick(controller, pos1, pos2);
        int32_t u[2] = {word_i(controller, words->u1), word_i(controller, words->u2)};
        double e1 = (double)word_f(controller, words->err1), e2 = (double)word_f(controller, words->err2);
        int tracking = word_f(controller, words->host_trigger) == 1.0f;
        if ((tracking && !(fabs(e1) <= io->error_limit && fabs(e2) <= io->error_limit)) ||
            word_i(controller, words->faults) != io->faults_seen) {
            io->stop = ARM_LOOP_RULE;
            return t;
        }
        arm_state before = *state;
        arm_step_batch(params, state, 1, u, ts);
        if (state->bad) {
            *state = before;
            io->stop = ARM_LOOP_PLANT;
            return t;
        }
        io->last1 = e1;
        io->last2 = e2;
        if (io->errors) {
            io->errors[2 * t] = e1;
            io->errors[2 * t + 1] = e2;
        }
        if (io->k) {
            uint32_t k;
            memcpy(&k, (const char *)controller + 4 * (size_t)words->k, sizeof k);
            io->k[t] = k;
        }
        if (io->save_mode)
            io->save_mode[t] = word_i(controller, words->save_mode);
        if (io->user) {
            io->user[2 * t] = word_f(controller, words->user1);
            io->user[2 * t + 1] = word_f(controller, words->user2);
        }
        if (io->keep_sums) {
            double a1 = fabs(e1), a2 = fabs(e2);
            io->sum1 += e1 * e1;
            io->sum2 += e2 * e2;
            io->peak1 = a1 > io->peak1 ? a1 : io->peak1;
            io->peak2 = a2 > io->peak2 ? a2 : io->peak2;
        }
        if (io->n_until > 0) {
            int all = 1;
            for (int32_t j = 0; j < io->n_until && j < 2; j++)
                all = all && holds(controller, &io->until[j]);
            if (all) {
                io->stop = ARM_LOOP_UNTIL;
                return t + 1;
            }
        }
    }
    return n;
}
