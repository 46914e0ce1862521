/*
 * servo.h -- the seed's DSP servo firmware (servo.c, thesis Appendix A.1),
 * cleaned up: all state in one struct per instance, no globals, no malloc,
 * no I/O.  The caller owns the memory of every `servo_state`.
 *
 * Use:
 *     servo_state s;            (Python: ffi.new("servo_state *"))
 *     servo_init(&s);           static initial values, then init_control()
 *     servo_tick(&s, p1, p2);   pos1/pos2 <- resolver counts, one control()
 *     s.u1, s.u2                D/A counts for the next 2 ms
 */
#ifndef SERVO_H
#define SERVO_H

#include <stddef.h>
#include <stdint.h>

#define SERVO_PTS 2503                 /* rows of TF_q1 ... TF_ddq2 (PTS)   */
#define SERVO_OUTPUT_WORDS 0x8000      /* TF_output[0x8000]                 */
#define SERVO_SAVE_GUARD 0x7ff0u       /* savedata() only while k < 0x7ff0  */
#define SERVO_USER_DATA_WORDS 8        /* executive's User_Data[]: our size */
#define SERVO_BASE_ADDRESS 0x00030000u /* word address of the first variable */
#define SERVO_SAVE_MODES 20            /* savedata()'s modes 0..19          */
#define SERVO_DISPLAY_MODES 24         /* display()'s modes 0..23           */

/* The seed's VVFF_ defaults, restored by controlflag 99. */
#define VVFF_lamap2 15.0
#define VVFF_lamai2 0.01
#define VVFF_Fv2 25.0
#define VVFF_beta32 0
#define VVFF_beta02 0
#define VVFF_beta12 0
#define VVFF_gamma02 5.0
#define VVFF_gamma12 5.0
#define VVFF_gamma32 5.0
#define VVFF_z02 0.0
#define VVFF_z12 0.0
#define VVFF_lamap1 15.0
#define VVFF_lamai1 0.01
#define VVFF_Fv1 100.0
#define VVFF_beta31 0
#define VVFF_beta01 0
#define VVFF_beta11 0
#define VVFF_gamma01 5.0
#define VVFF_gamma11 5.0
#define VVFF_gamma31 5.0
#define VVFF_z01 0.0
#define VVFF_z11 0.0
#define VVFF_p1 1.7
#define VVFF_p2 0.5
#define VVFF_p3 0.5
#define VVFF_f1 0.0
#define VVFF_f2 0.0
#define VVFF_g1 0.0
#define VVFF_g2 0.0
#define VVFF_gAmmap1 1.0
#define VVFF_gAmmap2 .2
#define VVFF_gAmmap3 .2
#define VVFF_gAmmaf1 1
#define VVFF_gAmmaf2 1
#define VVFF_gAmmag1 1
#define VVFF_gAmmag2 1

/* ACD6's initial values and controlflag-99 defaults (laws/law_acd6.c):
 * every friction force estimate starts at 0; ws_hat, a divisor, at 0.5 rad/s. */
#define ACD6_WS0 0.5
#define ACD6_GB0 1e8
#define ACD6_GB1 100.0
#define ACD6_GB2 50.0
#define ACD6_GFC 100.0
#define ACD6_GFS 100.0
#define ACD6_GWS 2.0

#include "servo_vars.h"

typedef float servo_F;
typedef int32_t servo_I;
typedef uint32_t servo_U;

/* One firmware instance: every variable is one 32-bit word, so the struct
 * has no padding and word offset == offsetof / 4. */
typedef struct servo_state {
#define SERVO_MEMBER_SCALAR(kind, name, init) servo_##kind name;
#define SERVO_MEMBER_ARRAY(kind, name, count) servo_##kind name[count];
    SERVO_VARIABLES(SERVO_MEMBER_SCALAR, SERVO_MEMBER_ARRAY)
#undef SERVO_MEMBER_SCALAR
#undef SERVO_MEMBER_ARRAY
} servo_state;

/* The control code's view of one instance: every variable of servo_state
 * except the big arrays, in servo_state's order (the head words at the same
 * offsets, the tail words right after them), then pointers to the trajectory
 * tables and the save buffer, which live elsewhere.  servo_control() runs on
 * a servo_core bound to a servo_state's own arrays; a batch (servo_tick_cores)
 * keeps an array of cores, ~1 kB each, bound to shared tables and, where the
 * experiment saves, to a buffer of its own.  TF_output NULL: savedata() counts
 * k as ever and stores nothing.  The tables are never NULL (servo_core_init
 * binds zero tables).  servo_tick() pays a load and a store of the core per
 * call (~0.85 kB each way); a C loop of one instance need not: load a core
 * once (servo_core_load, then servo_core_bind to s->TF_q1, s->TF_output),
 * tick it (servo_tick_cores(&c, 1, ...)), store it back once (as servo_run). */
typedef struct servo_core {
#define SERVO_MEMBER_SCALAR(kind, name, init) servo_##kind name;
#define SERVO_MEMBER_ARRAY(kind, name, count) servo_##kind name[count];
    SERVO_CORE_HEAD(SERVO_MEMBER_SCALAR, SERVO_MEMBER_ARRAY)
    SERVO_CORE_TAIL(SERVO_MEMBER_SCALAR)
#undef SERVO_MEMBER_SCALAR
#undef SERVO_MEMBER_ARRAY
    const servo_F *TF_q1, *TF_q2, *TF_dq1, *TF_dq2, *TF_ddq1, *TF_ddq2; /* SERVO_PTS each */
    servo_F *TF_output; /* SERVO_OUTPUT_WORDS, or NULL */
    /* not a variable: the law of controlflag law_flag, looked up once (valid if law_known) */
    const struct servo_law *law;
    int32_t law_flag, law_known;
} servo_core;

/* Words of one table set (TF_q1 ... TF_ddq2 in the map's order, consecutive). */
#define SERVO_TABLE_WORDS (6 * SERVO_PTS)

/* Kinds of a variable in the table. */
enum { SERVO_KIND_F = 0, SERVO_KIND_I = 1, SERVO_KIND_U = 2 };

/* Status codes of the table calls. */
enum {
    SERVO_OK = 0,
    SERVO_E_NO_VARIABLE = -1, /* address outside the map                */
    SERVO_E_BAD_VALUE = -2    /* not representable in the variable's kind */
};

/* One row of the table of host-visible variables. */
typedef struct servo_var {
    const char *name;
    int kind;          /* SERVO_KIND_F / _I / _U                 */
    uint32_t count;    /* 1 for scalars                           */
    uint32_t offset;   /* word offset from SERVO_BASE_ADDRESS     */
    double initial;    /* initial value of every element          */
} servo_var;

/* A variable a control law adapts or observes, and its controlflag-99 default. */
typedef struct servo_law_var {
    uint32_t offset; /* word offset from SERVO_BASE_ADDRESS */
    double reset;    /* the value controlflag 99 writes (rounded to float) */
} servo_law_var;

/* One row of the table of control laws (laws/law_table.c). */
typedef struct servo_law {
    int32_t flag;       /* VF_controlflag                                   */
    const char *name;   /* PD, CT, ... : the host's controller name          */
    const char *key;    /* the lab PC's key: F<flag> (key code = flag + 58)  */
    const char *title;
    int32_t from_seed;  /* 1: the seed's servo.c has it (the seed oracle runs it) */
    void (*torque)(servo_core *s);  /* tau1, tau2 of one tracking tick    */
    const servo_law_var *owns;
    uint32_t n_owns;
    const int32_t *display_modes; /* VF_display values that show its state */
    uint32_t n_display_modes;
    const int32_t *save_modes;    /* VF_csaveflag1 values that save its state */
    uint32_t n_save_modes;
} servo_law;

void servo_init(servo_state *s);
void servo_init_control(servo_state *s);
void servo_control(servo_state *s);
void servo_tick(servo_state *s, int32_t pos1, int32_t pos2);
void servo_run(servo_state *s, const int32_t *pos, int32_t *u, size_t n);

/* Batch instances (servo_core): */
size_t servo_core_words(void);                    /* words of the variables in a core  */
int servo_core_word(uint32_t offset);             /* core word of map word `offset`, -1: a big array's */
void servo_core_init(servo_core *c);              /* servo_init()'s values; zero tables, no buffer */
void servo_core_bind(servo_core *c, const float *tables, float *output); /* tables: SERVO_TABLE_WORDS or NULL */
void servo_core_load(servo_core *c, const servo_state *s);  /* the variables (not the arrays) of s */
void servo_core_store(const servo_core *c, servo_state *s); /* ... and back */
void servo_tick_cores(servo_core *cores, size_t n, const int32_t *pos, int32_t *u);
void servo_core_of_state(servo_core *c, servo_state *s); /* load and bind to s's arrays */
void servo_tick_core(servo_core *c, int32_t pos1, int32_t pos2);

size_t servo_words(void);
int servo_var_count(void);
const servo_var *servo_var_at(int index);
int servo_find(const char *name);
uint32_t servo_base_address(void);
int servo_peek(const servo_state *s, uint32_t address, double *value);
int servo_poke(servo_state *s, uint32_t address, double value);
int servo_save_width(int mode);            /* words per record, -1: saves nothing */
int servo_save_word(int mode, int index);  /* word offset of value `index`, or -1 */
int servo_law_count(void);
const servo_law *servo_law_at(int index);  /* NULL outside 0..count-1 */

#endif
