/* One arm and its controller, many ticks in one call (plant/closed_loop.c);
 * also the cffi declarations. */
#ifndef CLOSED_LOOP_H
#define CLOSED_LOOP_H

#include <stddef.h>
#include <stdint.h>

/* The controller: one tick of it on the resolver counts (the firmware's
 * servo_tick_core(servo_core *, pos1, pos2), passed in as a function pointer so
 * that the plant library never links against the firmware). */
struct servo_core;
typedef void (*arm_controller_tick)(struct servo_core *controller, int32_t pos1, int32_t pos2);

/* Word offsets (32-bit words) of what the loop reads in the controller's
 * core (servo_core_word of each variable's map word). */
typedef struct {
    uint32_t u1, u2;             /* int32 D/A counts */
    uint32_t err1, err2;         /* float tracking errors [rad] */
    uint32_t host_trigger;       /* float, 1: tracking */
    uint32_t faults;             /* int32 VI_faults */
    uint32_t k, save_mode;       /* uint32 k, int32 iSave */
    uint32_t user1, user2;       /* float User1, User2 (the shell's strip chart) */
} arm_loop_words;

enum { ARM_LOOP_RAN = 0, ARM_LOOP_RULE = 1, ARM_LOOP_PLANT = 2, ARM_LOOP_UNTIL = 3 };
enum { ARM_WORD_F = 0, ARM_WORD_I = 1, ARM_WORD_U = 2 };           /* float, int32, uint32 */
enum { ARM_LE = 0, ARM_LT = 1, ARM_GE = 2, ARM_GT = 3, ARM_EQ = 4 }; /* <=, <, >=, >, == */

/* word <op> value, the word's value as a double (a program's wait, as Python compares it) */
typedef struct {
    uint32_t offset;
    int32_t kind, op;
    double value;
} arm_loop_condition;

typedef struct {
    double c2r;            /* rad per resolver count */
    double error_limit;    /* rad: |err| beyond it while tracking stops the loop */
    int32_t faults_seen;   /* in/out: VI_faults the caller has seen */
    int32_t keep_sums;     /* 1: add each tick's err^2 to sum1, sum2 and its |err| to peak1, peak2 */
    double sum1, sum2, peak1, peak2; /* in/out [rad^2], [rad] */
    int32_t *positions;    /* (n, 2) the counts the controller read, or NULL */
    double *errors;        /* (n, 2) err1, err2 after each tick, or NULL */
    uint32_t *k;           /* (n,) k after each tick, or NULL */
    int32_t *save_mode;    /* (n,) iSave after each tick, or NULL */
    float *user;           /* (n, 2) User1, User2 after each tick, or NULL */
    int32_t n_until;       /* 0, 1 or 2 conditions: after a tick where all hold, stop = ARM_LOOP_UNTIL */
    arm_loop_condition until[2];
    double last1, last2;   /* out: err1, err2 of the last tick that ran [rad] */
    int32_t stop;          /* out: ARM_LOOP_RAN, or why the last tick's plant step was not taken */
} arm_loop;

size_t arm_closed_loop(arm_controller_tick tick, struct servo_core *controller, const arm_loop_words *words,
                       const arm_params *params, arm_state *state, size_t n, double ts, arm_loop *io);

#endif
