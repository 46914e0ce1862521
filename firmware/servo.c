/*
 * servo.c -- the seed's DSP servo firmware, cleaned up.
 *
 * Source: thesis Appendix A.1 `Servo.c` (init_control, control, savedata,
 * display, Common_part, LuGre_part, adaptive_part).  One call of
 * servo_control() is one 2 ms interrupt of the TMS320C30: the executive has
 * put the resolver counts into pos1/pos2, the routine leaves D/A counts in
 * u1/u2 and the two real-time plot channels in User1/User2.  The control
 * laws themselves (the seed's `switch` on controlflag) are in laws/, one
 * file per law, dispatched through the table of laws/law_table.c.
 *
 * Arithmetic is the seed's, operation for operation: every variable is an
 * IEEE single `float`, and wherever the seed mixes in a double (a double
 * literal such as 2.0, or the double-valued cos/sin/exp/fabs of math.h) the
 * promotion is written out with casts, marked "double:".  Build flags that
 * keep this exact are pinned in firmware/_build.py (no FP contraction, no
 * fast math).
 *
 * Differences from the seed, each deliberate (docs: firmware/README.md):
 *   F1  ddq1/ddq2 are computed on every tracking tick as (dq - olddq)/Ts
 *       [rad/s^2]; the seed computed them only in mode 7, and there as
 *       c2r*(dq - olddq)/Ts, so save mode 3 logged a stale, mis-scaled value.
 *   F2  every (int) conversion of a float is checked: NaN, +-inf or a value
 *       outside int32 gives 0 and increments VI_faults (undefined in C).
 *   F3  trajectory rows are read at min(max(i, 0), PTS-1): a host-written
 *       VI_PTS > PTS or a negative i can no longer read past the tables.
 *   F4  i and the cycle-end arithmetic wrap like 32-bit registers instead
 *       of overflowing (undefined in C) for host-written extremes.
 *   F5  OCR repairs of the scan: `taulmax` is tau1max, `Fc1=1.857, Fs1=11,`
 *       ends with `;`, `)` closing blocks is `}`.
 * None of F1-F5 changes u1, u2, User1, User2 or any VF_/VI_ variable for
 * finite inputs with 0 <= i and VI_PTS <= PTS.
 */
#include "servo.h"
#include "laws/laws.h"

#include <float.h>
#include <math.h>
#include <string.h>

/* ------------------------------------------------------------------ */
/* helpers                                                             */

/* The seed's (int)x, defined for every x (F2). */
static int32_t truncate_to_int(servo_core *s, float x)
{
    if (x >= -2147483648.0f && x < 2147483648.0f)
        return (int32_t)x;
    s->VI_faults++;
    return 0;
}

/* The seed's -(int)x; -(INT32_MIN) would overflow, so it is a fault too. */
static int32_t negated_truncation(servo_core *s, float x)
{
    int32_t v = truncate_to_int(s, x);
    if (v == INT32_MIN) {
        s->VI_faults++;
        return 0;
    }
    return -v;
}

/* 32-bit register arithmetic (F4): wraps, never undefined. */
static int32_t wrap_add(int32_t a, int32_t b)
{
    return (int32_t)((uint32_t)a + (uint32_t)b);
}

/* x = (x>max)?max:x; x = (x<-max)?-max:x;  (the seed's tracking/hold clamp) */
static float clamp_both(float x, float max)
{
    x = (x > max) ? max : x;
    x = (x < -max) ? -max : x;
    return x;
}

/* if(x>max)x=max; else if(x<-max)x=-max;  (the seed's mode-7 clamp) */
static float clamp_either(float x, float max)
{
    if (x > max)
        x = max;
    else if (x < -max)
        x = -max;
    return x;
}

/* ------------------------------------------------------------------ */
/* init                                                                */

static const servo_var VARIABLES[] = {
#define SERVO_ROW_SCALAR(kind, name, init) \
    {#name, SERVO_KIND_##kind, 1u, (uint32_t)(offsetof(servo_state, name) / 4u), (double)(init)},
#define SERVO_ROW_ARRAY(kind, name, count) \
    {#name, SERVO_KIND_##kind, (uint32_t)(count), (uint32_t)(offsetof(servo_state, name) / 4u), 0.0},
    SERVO_VARIABLES(SERVO_ROW_SCALAR, SERVO_ROW_ARRAY)
#undef SERVO_ROW_SCALAR
#undef SERVO_ROW_ARRAY
};

#define N_VARIABLES ((int)(sizeof VARIABLES / sizeof VARIABLES[0]))

_Static_assert(sizeof(servo_state) % 4 == 0, "servo_state must be whole words");
_Static_assert(sizeof(float) == 4, "float must be IEEE single");

/* ------------------------------------------------------------------ */
/* servo_core: servo_state without its big arrays                       */

/* Map words [0, HEAD_WORDS) are core words [0, HEAD_WORDS); map words
 * [TAIL_START, TAIL_START + TAIL_WORDS) follow them in the core. */
#define HEAD_WORDS (offsetof(servo_state, TF_q1) / 4u)
#define TAIL_START (offsetof(servo_state, TF_output) / 4u + SERVO_OUTPUT_WORDS)
#define TAIL_WORDS (sizeof(servo_state) / 4u - TAIL_START)
#define CORE_WORDS (HEAD_WORDS + TAIL_WORDS)
#define CORE_WORD_OF_(offset) ((offset) < HEAD_WORDS ? (offset) : (offset) - TAIL_START + HEAD_WORDS)

/* Every variable of the core sits where the map's word says (checked per name). */
#define SERVO_CHECK_SCALAR_(kind, name, init)                                                \
    _Static_assert(offsetof(servo_core, name) / 4u == CORE_WORD_OF_(offsetof(servo_state, name) / 4u), \
                   "servo_core's " #name " is not at its map word");
#define SERVO_CHECK_ARRAY_(kind, name, count) SERVO_CHECK_SCALAR_(kind, name, 0)
SERVO_CORE_HEAD(SERVO_CHECK_SCALAR_, SERVO_CHECK_ARRAY_)
SERVO_CORE_TAIL(SERVO_CHECK_SCALAR_)
#undef SERVO_CHECK_SCALAR_
#undef SERVO_CHECK_ARRAY_
_Static_assert(offsetof(servo_state, TF_q2) == offsetof(servo_state, TF_q1) + 4u * SERVO_PTS &&
                   offsetof(servo_state, TF_ddq2) == offsetof(servo_state, TF_q1) + 20u * SERVO_PTS &&
                   offsetof(servo_state, TF_output) == offsetof(servo_state, TF_q1) + 4u * SERVO_TABLE_WORDS,
               "the six tables are consecutive, then TF_output");
_Static_assert(offsetof(servo_core, TF_q1) >= 4u * CORE_WORDS, "the pointers come after the variables");

static const float ZERO_TABLES[SERVO_TABLE_WORDS] = {0.0f}; /* the tables of a core nothing was loaded into */

size_t servo_core_words(void) { return CORE_WORDS; }

int servo_core_word(uint32_t offset)
{
    if (offset < HEAD_WORDS || (offset >= TAIL_START && offset < TAIL_START + TAIL_WORDS))
        return (int)CORE_WORD_OF_(offset);
    return -1;
}

void servo_core_bind(servo_core *c, const float *tables, float *output)
{
    if (tables == NULL)
        tables = ZERO_TABLES;
    c->TF_q1 = tables;
    c->TF_q2 = tables + SERVO_PTS;
    c->TF_dq1 = tables + 2 * SERVO_PTS;
    c->TF_dq2 = tables + 3 * SERVO_PTS;
    c->TF_ddq1 = tables + 4 * SERVO_PTS;
    c->TF_ddq2 = tables + 5 * SERVO_PTS;
    c->TF_output = output;
    c->law_known = 0;
}

void servo_core_load(servo_core *c, const servo_state *s)
{
    memcpy(c, s, 4u * HEAD_WORDS);
    memcpy((unsigned char *)c + 4u * HEAD_WORDS, (const unsigned char *)s + 4u * TAIL_START, 4u * TAIL_WORDS);
}

void servo_core_store(const servo_core *c, servo_state *s)
{
    memcpy(s, c, 4u * HEAD_WORDS);
    memcpy((unsigned char *)s + 4u * TAIL_START, (const unsigned char *)c + 4u * HEAD_WORDS, 4u * TAIL_WORDS);
}

/* A core of servo_state `s`, bound to its own arrays. */
static void core_of_state(servo_core *c, servo_state *s)
{
    servo_core_load(c, s);
    servo_core_bind(c, s->TF_q1, s->TF_output);
}

/* init_control() of the seed. */
static void init_control(servo_core *s)
{
    s->i = 0;
    s->k = 0;
    s->VI_PTS = 1300;
    s->Ts = (float)0.002;
    s->r1 = 0;
    s->r2 = 0;
    s->User_Data[0] = 0;
    s->VF_CYCNUM = 1;
    s->serr1 = 0;
    s->serr2 = 0;
}

void servo_init_control(servo_state *s)
{
    servo_core c;
    core_of_state(&c, s);
    init_control(&c);
    servo_core_store(&c, s);
}

/* The seed's initialisers (each a double constant rounded once to the
 * variable's kind) into the words of a servo_state (core == 0) or of a
 * servo_core (core == 1, the big arrays left out: they start at zero). */
static void initial_values(unsigned char *words, int core)
{
    for (int v = 0; v < N_VARIABLES; v++) {
        const servo_var *var = &VARIABLES[v];
        for (uint32_t e = 0; e < var->count; e++) {
            int at = core ? servo_core_word(var->offset + e) : (int)(var->offset + e);
            if (at < 0)
                break; /* a big array */
            unsigned char *word = words + 4u * (uint32_t)at;
            if (var->kind == SERVO_KIND_F) {
                float f = (float)var->initial;
                memcpy(word, &f, 4);
            } else if (var->kind == SERVO_KIND_I) {
                int32_t n = (int32_t)var->initial;
                memcpy(word, &n, 4);
            } else {
                uint32_t n = (uint32_t)var->initial;
                memcpy(word, &n, 4);
            }
        }
    }
}

/* Static initial values of every variable, then init_control(). */
void servo_init(servo_state *s)
{
    memset(s, 0, sizeof *s);
    initial_values((unsigned char *)s, 0);
    servo_init_control(s);
}

void servo_core_init(servo_core *c)
{
    memset(c, 0, sizeof *c);
    initial_values((unsigned char *)c, 1);
    servo_core_bind(c, NULL, NULL);
    init_control(c);
}

/* ------------------------------------------------------------------ */
/* the branches of control()                                           */

/* controlflag 100 / 98 / 97: zero output, run ended, hold reference set. */
static void stop_and_set_hold(servo_core *s, float hold1, float hold2)
{
    s->i = 0;
    s->k = 0;
    s->u1 = 0;
    s->u2 = 0;
    s->ref1 = hold1;
    s->ref2 = hold2;
    s->Host_Trigger = 0.0f;
}

/* controlflag 99: every variable a law owns back to its default (the seed's
 * VVFF_ constants for the seed's laws; the table lists them), then
 * controlflag 0.  The outputs u1, u2 are left as they were (the seed's
 * `goto m1` skips them). */
static void restore_adaptive_defaults(servo_core *s)
{
    unsigned char *words = (unsigned char *)s;
    for (int n = 0; n < servo_law_count(); n++) {
        const servo_law *law = servo_law_at(n);
        for (uint32_t v = 0; v < law->n_owns; v++) {
            float value = (float)law->owns[v].reset;
            memcpy(words + 4u * CORE_WORD_OF_(law->owns[v].offset), &value, 4); /* a scalar: in the core */
        }
    }
    s->VF_controlflag = 0;
}

/* controlflag 7: go to (VF_q1, VF_q2) with PID.
 *   e = c2r*q - q_target;  tau = kp e + kd edot + ki int(e);  u = -(int)(tau t2c) */
static void go_to_point(servo_core *s)
{
    s->olderr1 = s->err1;
    s->olderr2 = s->err2;

    s->err1 = s->c2r * s->qq1 - s->VF_q1;
    s->err2 = s->c2r * s->qq2 - s->VF_q2;

    s->derr1 = (s->err1 - s->olderr1) / s->Ts;
    s->derr2 = (s->err2 - s->olderr2) / s->Ts;

    s->serr1 += s->err1 * s->Ts;
    s->serr2 += s->err2 * s->Ts;

    s->dq1 = s->c2r * (s->qq1 - s->oldq1) / s->Ts;
    s->dq2 = s->c2r * (s->qq2 - s->oldq2) / s->Ts;

    s->ddq1 = (s->dq1 - s->olddq1) / s->Ts; /* F1: the seed has c2r*(...) */
    s->ddq2 = (s->dq2 - s->olddq2) / s->Ts;

    s->oldq1 = s->qq1;
    s->oldq2 = s->qq2;
    s->olddq1 = s->dq1;
    s->olddq2 = s->dq2;

    s->tmp1 = (s->kp1 * s->err1 + s->kd1 * s->derr1 + s->ki1 * s->serr1);
    s->tmp2 = (s->kp2 * s->err2 + s->kd2 * s->derr2 + s->ki2 * s->serr2);

    s->tmp2 = clamp_either(s->tmp2, s->tau2max);
    s->tmp1 = clamp_either(s->tmp1, s->tau1max);

    s->u1 = negated_truncation(s, s->tmp1 * s->t2c_1);
    s->u2 = negated_truncation(s, s->tmp2 * s->t2c_2);
}

/* Hold at (hold1, hold2) counts with PID: the trigger-off branch (at
 * ref1, ref2) and the after-the-cycles branch (at r1, r2).
 *   e = c2r*(q - hold);  tau = kp e + kd edot + ki int(e);  u = -(int)(tau t2c) */
static void hold_with_pid(servo_core *s, float hold1, float hold2)
{
    s->olderr1 = s->err1;
    s->olderr2 = s->err2;
    s->err1 = s->c2r * (float)(s->qq1 - hold1);
    s->err2 = s->c2r * (float)(s->qq2 - hold2);
    s->derr1 = (s->err1 - s->olderr1) / s->Ts;
    s->derr2 = (s->err2 - s->olderr2) / s->Ts;
    s->serr1 += s->err1 * s->Ts;
    s->serr2 += s->err2 * s->Ts;
    s->oldq1 = s->qq1;
    s->oldq2 = s->qq2;

    s->tmp1 = (s->kp1 * s->err1 + s->kd1 * s->derr1 + s->ki1 * s->serr1);
    s->tmp2 = (s->kp2 * s->err2 + s->kd2 * s->derr2 + s->ki2 * s->serr2);

    s->tmp1 = clamp_both(s->tmp1, s->tau1max);
    s->tmp2 = clamp_both(s->tmp2, s->tau2max);

    s->u1 = negated_truncation(s, s->tmp1 * s->t2c_1);
    s->u2 = negated_truncation(s, s->tmp2 * s->t2c_2);
}

/* The torque of the tracking controller selected by controlflag: the law of
 * that flag in the table, zero torque for a flag no law has. */
static void tracking_torque(servo_core *s)
{
    if (!s->law_known || s->law_flag != s->controlflag) { /* the table is const: look it up once a flag */
        s->law = servo_law_of_flag(s->controlflag);
        s->law_flag = s->controlflag;
        s->law_known = 1;
    }
    const servo_law *law = s->law;
    if (law != NULL) {
        law->torque(s);
    } else {
        s->tau1 = 0.0f;
        s->tau2 = 0.0f;
    }
}

/* savedata(): append the values of save mode iSave to TF_output at k. */
static void save(servo_core *s, float value)
{
    s->TF_output[s->k] = value;
    s->k++;
}

/* The one table of savedata()'s layouts: the words each save mode appends,
 * in order.  Python reads it through servo_save_width() / servo_save_word(),
 * so the upload, its readers and the sidecar name the columns from here. */
typedef struct {
    uint16_t offset; /* word offset in servo_state */
    uint16_t core;   /* word offset in servo_core */
    uint8_t is_int;  /* u1, u2: (float) of an int32 word, as the seed's save((float)u1) */
} save_slot;

#define SAVE_F_(name) {(uint16_t)(offsetof(servo_state, name) / 4u), (uint16_t)(offsetof(servo_core, name) / 4u), 0u}
#define SAVE_I_(name) {(uint16_t)(offsetof(servo_state, name) / 4u), (uint16_t)(offsetof(servo_core, name) / 4u), 1u}
#define SAVE_MODE_(...) {(save_slot[]){__VA_ARGS__}, sizeof((save_slot[]){__VA_ARGS__}) / sizeof(save_slot)}

_Static_assert(sizeof(servo_state) / 4u <= 0xFFFFu, "save slots hold word offsets in 16 bits");

typedef struct {
    const save_slot *slots;
    size_t width;
} save_layout;

static const save_layout SAVE_LAYOUTS[SERVO_SAVE_MODES] = {
    /* 0 */ SAVE_MODE_(SAVE_F_(err1), SAVE_F_(err2), SAVE_F_(dq1), SAVE_F_(dq2), SAVE_I_(u1), SAVE_I_(u2),
                       SAVE_F_(VF_z01), SAVE_F_(VF_z02), SAVE_F_(VF_beta02), SAVE_F_(VF_beta12), SAVE_F_(VF_beta32),
                       SAVE_F_(VF_beta01), SAVE_F_(VF_beta11), SAVE_F_(VF_beta31)),
    /* 1 */ SAVE_MODE_(SAVE_F_(dq1), SAVE_F_(dq2)),
    /* 2 */ SAVE_MODE_(SAVE_F_(VF_beta02), SAVE_F_(VF_beta12), SAVE_F_(VF_beta32)),
    /* 3 */ SAVE_MODE_(SAVE_F_(ddq1), SAVE_F_(ddq2)),
    /* 4 */ SAVE_MODE_(SAVE_F_(VF_beta01), SAVE_F_(VF_beta11), SAVE_F_(VF_beta31)),
    /* 5 */ SAVE_MODE_(SAVE_F_(err1), SAVE_F_(err2)),
    /* 6 */ SAVE_MODE_(SAVE_F_(err1), SAVE_F_(err2), SAVE_F_(dq1), SAVE_F_(dq2), SAVE_I_(u1), SAVE_I_(u2),
                       SAVE_F_(VF_p1), SAVE_F_(VF_p2), SAVE_F_(VF_p3), SAVE_F_(VF_f1), SAVE_F_(VF_f2),
                       SAVE_F_(VF_g1), SAVE_F_(VF_g2)),
    /* 7 */ SAVE_MODE_(SAVE_F_(VF_p1), SAVE_F_(VF_p2), SAVE_F_(VF_p3)),
    /* 8 */ SAVE_MODE_(SAVE_F_(VF_f1), SAVE_F_(VF_f2)),
    /* 9 */ SAVE_MODE_(SAVE_F_(VF_g1), SAVE_F_(VF_g2)),
    /* 10 */ SAVE_MODE_(SAVE_F_(VF_f1), SAVE_F_(VF_g1)),
    /* 11 */ SAVE_MODE_(SAVE_F_(VF_f2), SAVE_F_(VF_g2)),
    /* 12 */ SAVE_MODE_(SAVE_F_(VF_beta02), SAVE_F_(VF_beta12)),
    /* 13 */ SAVE_MODE_(SAVE_F_(VF_beta32), SAVE_F_(VF_beta01)),
    /* 14 */ SAVE_MODE_(SAVE_F_(VF_beta11), SAVE_F_(VF_beta31)),
    /* 15 */ SAVE_MODE_(SAVE_F_(VF_p1), SAVE_F_(VF_p2)),
    /* 16 */ SAVE_MODE_(SAVE_F_(VF_p2), SAVE_F_(VF_p3)),
    /* 17 */ SAVE_MODE_(SAVE_F_(VF_z01), SAVE_F_(VF_z11)),
    /* 18 */ SAVE_MODE_(SAVE_F_(VF_z02), SAVE_F_(VF_z12)),
    /* 19: ACD6's twelve estimates */
    SAVE_MODE_(SAVE_F_(VF_b0hat1), SAVE_F_(VF_b1hat1), SAVE_F_(VF_b2hat1), SAVE_F_(VF_Fchat1), SAVE_F_(VF_Fshat1),
               SAVE_F_(VF_wshat1), SAVE_F_(VF_b0hat2), SAVE_F_(VF_b1hat2), SAVE_F_(VF_b2hat2), SAVE_F_(VF_Fchat2),
               SAVE_F_(VF_Fshat2), SAVE_F_(VF_wshat2)),
};

#undef SAVE_F_
#undef SAVE_I_
#undef SAVE_MODE_

static void savedata(servo_core *s)
{
    if (s->iSave < 0 || s->iSave >= SERVO_SAVE_MODES)
        return; /* the seed's switch has no case for it: nothing saved */
    const save_layout *layout = &SAVE_LAYOUTS[s->iSave];
    if (s->TF_output == NULL) { /* a batch instance that keeps nothing: k counts as save() counts it */
        s->k += (servo_U)layout->width;
        return;
    }
    const unsigned char *words = (const unsigned char *)s;
    for (size_t n = 0; n < layout->width; n++) {
        const save_slot *slot = &layout->slots[n];
        float value;
        if (slot->is_int) {
            int32_t word;
            memcpy(&word, words + 4u * slot->core, 4);
            value = (float)word;
        } else {
            memcpy(&value, words + 4u * slot->core, 4);
        }
        save(s, value);
    }
}

int servo_save_width(int mode)
{
    return (mode < 0 || mode >= SERVO_SAVE_MODES) ? -1 : (int)SAVE_LAYOUTS[mode].width;
}

int servo_save_word(int mode, int index)
{
    if (mode < 0 || mode >= SERVO_SAVE_MODES || index < 0 || (size_t)index >= SAVE_LAYOUTS[mode].width)
        return -1;
    return (int)SAVE_LAYOUTS[mode].slots[index].offset;
}

/* display(): the two real-time plot channels of display mode VF_display. */
static void display(servo_core *s)
{
    s->iDisplay = truncate_to_int(s, s->VF_display);
    switch (s->iDisplay) {
    case 0: s->User1 = s->err1 * 50; s->User2 = s->err2 * 50; break;
    case 1: s->User1 = (float)s->u1 / s->t2c_1; s->User2 = (float)s->u2 / s->t2c_2; break;
    case 2: s->User1 = s->VF_z02; s->User2 = s->VF_z12; break;
    case 3: s->User1 = s->VF_z01; s->User2 = s->VF_z11; break;
    case 4: s->User1 = s->VF_beta02; s->User2 = s->VF_beta12; break;
    case 5: s->User1 = s->VF_beta02; s->User2 = s->VF_beta32; break;
    case 6: s->User1 = s->VF_beta12; s->User2 = s->VF_beta32; break;
    case 7: s->User1 = s->VF_beta01; s->User2 = s->VF_beta11; break;
    case 8: s->User1 = s->VF_beta01; s->User2 = s->VF_beta31; break;
    case 9: s->User1 = s->VF_beta11; s->User2 = s->VF_beta31; break;
    case 10: s->User1 = s->VF_p1; s->User2 = s->VF_p2; break;
    case 11: s->User1 = s->VF_p2; s->User2 = s->VF_p3; break;
    case 12: s->User1 = s->VF_p1; s->User2 = s->VF_p3; break;
    case 13: s->User1 = s->VF_f1; s->User2 = s->VF_f2; break;
    case 14: s->User1 = s->VF_g1; s->User2 = s->VF_g2; break;
    case 15: s->User1 = s->VF_f1; s->User2 = s->VF_g1; break;
    case 16: s->User1 = s->VF_f2; s->User2 = s->VF_g2; break;
    case 17: s->User1 = s->q1d; s->User2 = s->q2d; break;
    case 18: s->User1 = s->dq1d; s->User2 = s->dq2d; break;
    case 19: s->User1 = s->ddq1d; s->User2 = s->ddq2d; break;
    case 20: s->User1 = s->VF_Fchat1; s->User2 = s->VF_Fshat1; break; /* ACD6 */
    case 21: s->User1 = s->VF_Fchat2; s->User2 = s->VF_Fshat2; break;
    case 22: s->User1 = s->VF_fhat1; s->User2 = s->VF_fhat2; break;
    case 23: s->User1 = s->VF_b0hat1; s->User2 = s->VF_b0hat2; break;
    default: break;
    }
}

/* The end of one pass over the table (i == VI_PTS-1): latch the hold point,
 * count the cycle, publish the cycle's |e| sums, and on the save trigger
 * (VF_csaveflag == 100) switch to the saved controller and save mode. */
static void end_of_cycle(servo_core *s)
{
    s->r1 = s->qq1;
    s->r2 = s->qq2;
    s->VF_CYCNUM = s->VF_CYCNUM - 1.0f;

    s->VF_abs_err1 = s->abs_err1;
    s->VF_abs_err2 = s->abs_err2;
    s->abs_err1 = 0;
    s->abs_err2 = 0;

    s->iSave = truncate_to_int(s, s->VF_csaveflag);
    if (s->iSave == 100) {
        s->iSave = truncate_to_int(s, s->VF_controlflag1);
        s->VF_controlflag = (float)s->iSave;
        s->k = 0;
        s->VF_CYCNUM = 7;
        s->iSave = truncate_to_int(s, s->VF_csaveflag1);
        s->VF_csaveflag = (float)s->iSave;
    }

    if (s->VF_CYCNUM > 0)
        s->i = -1;
    else
        s->i = wrap_add(s->VI_PTS, 10);
}

/* One tick along the trajectory table (Host_Trigger == 1, i < pts). */
static void track_row(servo_core *s)
{
    int32_t row = s->i < 0 ? 0 : (s->i >= SERVO_PTS ? SERVO_PTS - 1 : s->i); /* F3 */

    s->q1d = s->TF_q1[row];
    s->q2d = s->TF_q2[row];
    s->dq1d = s->TF_dq1[row];
    s->dq2d = s->TF_dq2[row];
    s->ddq1d = s->TF_ddq1[row];
    s->ddq2d = s->TF_ddq2[row];

    s->olderr1 = s->err1;
    s->olderr2 = s->err2;
    s->err1 = s->c2r * s->qq1 - s->q1d;
    s->err2 = s->c2r * s->qq2 - s->q2d;

    s->derr1 = (s->err1 - s->olderr1) / s->Ts;
    s->derr2 = (s->err2 - s->olderr2) / s->Ts;

    s->serr1 += s->err1 * s->Ts;
    s->serr2 += s->err2 * s->Ts;

    s->abs_err1 = (s->err1 > 0) ? s->abs_err1 + s->err1 : s->abs_err1 - s->err1;
    s->abs_err2 = (s->err2 > 0) ? s->abs_err2 + s->err2 : s->abs_err2 - s->err2;

    s->dq1 = s->c2r * (s->qq1 - s->oldq1) / s->Ts;
    s->dq2 = s->c2r * (s->qq2 - s->oldq2) / s->Ts;

    s->ddq1 = (s->dq1 - s->olddq1) / s->Ts; /* F1 */
    s->ddq2 = (s->dq2 - s->olddq2) / s->Ts;
    s->olddq1 = s->dq1;
    s->olddq2 = s->dq2;

    s->oldq1 = s->qq1;
    s->oldq2 = s->qq2;

    s->rate_fv = 1.0f;
    /* double: cos and sin are double; the argument is a float product. */
    s->c2 = (float)cos((double)(s->qq2 * s->c2r));
    s->s2 = (float)sin((double)(s->qq2 * s->c2r));
    s->tmp2 = 100.0f;

    tracking_torque(s);

    s->tau1 = clamp_both(s->tau1, s->tau1max);
    s->tau2 = clamp_both(s->tau2, s->tau2max);

    s->u1 = truncate_to_int(s, s->tau1 * s->t2c_1);
    s->u2 = truncate_to_int(s, s->tau2 * s->t2c_2);

    if (s->i == wrap_add(s->VI_PTS, -1))
        end_of_cycle(s);

    s->i = wrap_add(s->i, 1);

    if (s->k < SERVO_SAVE_GUARD)
        savedata(s);
}

/* control(): one 2 ms interrupt. */
static void control(servo_core *s)
{
    s->qq1 = (float)s->pos1;
    s->qq2 = (float)s->pos2;

    s->kp1 = s->VF_kp1;
    s->kp2 = s->VF_kp2;
    s->kd1 = s->VF_kd1;
    s->kd2 = s->VF_kd2;
    s->controlflag = truncate_to_int(s, s->VF_controlflag);
    s->pts = s->VI_PTS;

    s->tau2max = s->VF_tau2max;
    s->tau1max = s->VF_tau1max;

    switch (s->controlflag) {
    case 100: /* inactive */
    case 98:  /* stay where it is */
        stop_and_set_hold(s, (float)s->pos1, (float)s->pos2);
        break;
    case 97: /* go to zero */
        stop_and_set_hold(s, 0.0f, 0.0f);
        break;
    case 99:
        restore_adaptive_defaults(s);
        break;
    case 7:
        go_to_point(s);
        break;
    default:
        if (s->Host_Trigger == 1.0f) {
            if (s->i < s->pts)
                track_row(s);
            else
                hold_with_pid(s, s->r1, s->r2);
        } else { /* Host_Trigger == 0 (or anything but 1) */
            s->i = 0;
            s->k = 0;
            hold_with_pid(s, s->ref1, s->ref2);
        }
        break;
    }
    display(s);
}

void servo_control(servo_state *s)
{
    servo_core c;
    core_of_state(&c, s);
    control(&c);
    servo_core_store(&c, s);
}

void servo_tick(servo_state *s, int32_t pos1, int32_t pos2)
{
    s->pos1 = pos1;
    s->pos2 = pos2;
    servo_control(s);
}

/* A core for s: its variables copied in, its tables and save buffer bound
 * (s's own arrays); servo_core_store(c, s) copies the variables back.  A C
 * loop of one instance ticks the core (servo_tick_core) between the two, not
 * s, so no tick pays servo_tick()'s copy in and out (plant/closed_loop.c). */
void servo_core_of_state(servo_core *c, servo_state *s) { core_of_state(c, s); }

/* servo_tick() on a core. */
void servo_tick_core(servo_core *c, int32_t pos1, int32_t pos2)
{
    c->pos1 = pos1;
    c->pos2 = pos2;
    control(c);
}

/* n ticks: pos[2t], pos[2t+1] in, u[2t], u[2t+1] out. */
void servo_run(servo_state *s, const int32_t *pos, int32_t *u, size_t n)
{
    servo_core c;
    core_of_state(&c, s);
    for (size_t t = 0; t < n; t++) {
        c.pos1 = pos[2 * t];
        c.pos2 = pos[2 * t + 1];
        control(&c);
        u[2 * t] = c.u1;
        u[2 * t + 1] = c.u2;
    }
    servo_core_store(&c, s);
}

/* A batch: n cores in one array, one tick each, in one call (the sweeps'
 * path): pos[2j], pos[2j+1] in, u[2j], u[2j+1] out for instance j.  Each
 * instance's bits are those of servo_tick() on a servo_state of its own:
 * the same control() on the same variables, its tables and buffer reached
 * through its pointers.  The cores are ~1 kB and read in order, so the
 * hardware prefetches them (an explicit prefetch of the next core measured
 * slower: issue 22). */
void servo_tick_cores(servo_core *cores, size_t n, const int32_t *pos, int32_t *u)
{
    for (size_t j = 0; j < n; j++) {
        servo_core *c = &cores[j];
        c->pos1 = pos[2 * j];
        c->pos2 = pos[2 * j + 1];
        control(c);
        u[2 * j] = c->u1;
        u[2 * j + 1] = c->u2;
    }
}

/* ------------------------------------------------------------------ */
/* the table of host-visible variables                                 */

size_t servo_words(void) { return sizeof(servo_state) / 4u; }
int servo_var_count(void) { return N_VARIABLES; }
uint32_t servo_base_address(void) { return SERVO_BASE_ADDRESS; }

const servo_var *servo_var_at(int index)
{
    if (index < 0 || index >= N_VARIABLES)
        return NULL;
    return &VARIABLES[index];
}

int servo_find(const char *name)
{
    for (int v = 0; v < N_VARIABLES; v++)
        if (strcmp(VARIABLES[v].name, name) == 0)
            return v;
    return SERVO_E_NO_VARIABLE;
}

/* The variable that holds word `address`, or NULL. */
static const servo_var *variable_at_address(uint32_t address)
{
    if (address < SERVO_BASE_ADDRESS)
        return NULL;
    uint32_t offset = address - SERVO_BASE_ADDRESS;
    int lo = 0, hi = N_VARIABLES - 1;
    while (lo <= hi) { /* rows are sorted by offset */
        int mid = lo + (hi - lo) / 2;
        const servo_var *var = &VARIABLES[mid];
        if (offset < var->offset)
            hi = mid - 1;
        else if (offset >= var->offset + var->count)
            lo = mid + 1;
        else
            return var;
    }
    return NULL;
}

/* GetFloat: the word at `address`, as a double. */
int servo_peek(const servo_state *s, uint32_t address, double *value)
{
    const servo_var *var = variable_at_address(address);
    if (var == NULL)
        return SERVO_E_NO_VARIABLE;
    const unsigned char *word = (const unsigned char *)s + 4u * (address - SERVO_BASE_ADDRESS);
    if (var->kind == SERVO_KIND_F) {
        float f;
        memcpy(&f, word, 4);
        *value = f;
    } else if (var->kind == SERVO_KIND_I) {
        int32_t n;
        memcpy(&n, word, 4);
        *value = n;
    } else {
        uint32_t n;
        memcpy(&n, word, 4);
        *value = n;
    }
    return SERVO_OK;
}

/* PutFloat / PutInt: write `value` in the kind of the variable at `address`.
 * Nothing is written on an error. */
int servo_poke(servo_state *s, uint32_t address, double value)
{
    const servo_var *var = variable_at_address(address);
    if (var == NULL)
        return SERVO_E_NO_VARIABLE;
    unsigned char *word = (unsigned char *)s + 4u * (address - SERVO_BASE_ADDRESS);
    if (var->kind == SERVO_KIND_F) {
        if (isfinite(value) && fabs(value) > FLT_MAX)
            return SERVO_E_BAD_VALUE;
        float f = (float)value;
        memcpy(word, &f, 4);
    } else if (var->kind == SERVO_KIND_I) {
        if (!(value >= -2147483648.0 && value <= 2147483647.0) || value != floor(value))
            return SERVO_E_BAD_VALUE;
        int32_t n = (int32_t)value;
        memcpy(word, &n, 4);
    } else {
        if (!(value >= 0.0 && value <= 4294967295.0) || value != floor(value))
            return SERVO_E_BAD_VALUE;
        uint32_t n = (uint32_t)value;
        memcpy(word, &n, 4);
    }
    return SERVO_OK;
}
