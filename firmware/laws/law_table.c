/*
 * law_table.c -- the one table of control laws.  servo.c dispatches on it,
 * controlflag 99 restores the variables it lists, and Python reads it
 * (nsklab.firmware.LAWS) for the host's controller names, the shell's keys,
 * `rpl run --controller`, the report and the lockstep tests.
 *
 * A row: flag (VF_controlflag), name, key (the lab PC's F-key: flag = key
 * code - 58), title, whether the seed has it, the torque function, the
 * variables the law adapts or observes with their controlflag-99 defaults
 * (the seed's VVFF_ constants), and the display and save modes that show
 * its state.  A variable several laws share has the same default in each.
 */
#include "laws.h"

#define OWN_(name, reset) {(uint32_t)(offsetof(servo_state, name) / 4u), (double)(reset)}
#define LIST_(type, ...) (const type[]){__VA_ARGS__}, (uint32_t)(sizeof((const type[]){__VA_ARGS__}) / sizeof(type))
#define OWNS_(...) LIST_(servo_law_var, __VA_ARGS__)
#define MODES_(...) LIST_(int32_t, __VA_ARGS__)
#define NO_VARS_ NULL, 0u

/* the reference velocity's gains and the feedback gain of eq. 3.18 */
#define SLIDING_(n) OWN_(VF_lamap##n, VVFF_lamap##n), OWN_(VF_lamai##n, VVFF_lamai##n), OWN_(VF_Fv##n, VVFF_Fv##n)
/* p_hat and its gains, eq. 3.31 */
#define P_HAT_                                                                                         \
    OWN_(VF_p1, VVFF_p1), OWN_(VF_p2, VVFF_p2), OWN_(VF_p3, VVFF_p3), OWN_(VF_gAmmap1, VVFF_gAmmap1), \
        OWN_(VF_gAmmap2, VVFF_gAmmap2), OWN_(VF_gAmmap3, VVFF_gAmmap3)
/* f_hat, g_hat and their gains, eq. 3.32 (adaptive_part() updates them) */
#define FG_HAT_                                                                                     \
    OWN_(VF_f1, VVFF_f1), OWN_(VF_f2, VVFF_f2), OWN_(VF_g1, VVFF_g1), OWN_(VF_g2, VVFF_g2),         \
        OWN_(VF_gAmmaf1, VVFF_gAmmaf1), OWN_(VF_gAmmaf2, VVFF_gAmmaf2), OWN_(VF_gAmmag1, VVFF_gAmmag1), \
        OWN_(VF_gAmmag2, VVFF_gAmmag2)
/* the dual observer and beta_hat of one link, eq. 3.36-3.47 */
#define LUGRE_(n)                                                                                        \
    OWN_(VF_beta0##n, VVFF_beta0##n), OWN_(VF_beta1##n, VVFF_beta1##n), OWN_(VF_beta3##n, VVFF_beta3##n), \
        OWN_(VF_gamma0##n, VVFF_gamma0##n), OWN_(VF_gamma1##n, VVFF_gamma1##n),                          \
        OWN_(VF_gamma3##n, VVFF_gamma3##n), OWN_(VF_z0##n, VVFF_z0##n), OWN_(VF_z1##n, VVFF_z1##n)

/* ACD6's estimates, observer and gains of one link (law_acd6.c) */
#define ACD6_(n)                                                                                           \
    OWN_(VF_b0hat##n, 0), OWN_(VF_b1hat##n, 0), OWN_(VF_b2hat##n, 0), OWN_(VF_Fchat##n, 0),                \
        OWN_(VF_Fshat##n, 0), OWN_(VF_wshat##n, ACD6_WS0), OWN_(VF_what##n, 0), OWN_(VF_fhat##n, 0),       \
        OWN_(VF_gb0##n, ACD6_GB0), OWN_(VF_gb1##n, ACD6_GB1), OWN_(VF_gb2##n, ACD6_GB2),                   \
        OWN_(VF_gFc##n, ACD6_GFC), OWN_(VF_gFs##n, ACD6_GFS), OWN_(VF_gws##n, ACD6_GWS)

static const servo_law LAWS[] = {
    {10, "PD", "F10", "PD control", 1, law_pd, NO_VARS_, MODES_(0, 1), MODES_(5, 1)},
    {3, "CT", "F3", "computed torque", 1, law_ct, OWNS_(SLIDING_(1), SLIDING_(2)), MODES_(0, 1), MODES_(5, 1)},
    {4, "AC", "F4", "adaptive control", 1, law_ac, OWNS_(SLIDING_(1), SLIDING_(2), P_HAT_, FG_HAT_),
     MODES_(10, 11, 12), MODES_(6, 7, 15, 16)},
    {1, "ACS", "F1", "adaptive control + static friction compensation", 1, law_acs,
     OWNS_(SLIDING_(1), SLIDING_(2), P_HAT_, FG_HAT_), MODES_(10, 11, 12, 13, 14, 15, 16),
     MODES_(6, 7, 8, 9, 10, 11, 15, 16)},
    {2, "ACD", "F2", "adaptive control + LuGre dynamic friction compensation", 1, law_acd,
     OWNS_(SLIDING_(1), SLIDING_(2), P_HAT_, FG_HAT_, LUGRE_(1), LUGRE_(2)),
     MODES_(2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12), MODES_(0, 2, 4, 7, 12, 13, 14, 15, 16, 17, 18)},
    {8, "CTL", "F8", "computed torque + LuGre compensation", 1, law_ctl,
     OWNS_(SLIDING_(1), SLIDING_(2), LUGRE_(1), LUGRE_(2)), MODES_(2, 3, 4, 5, 6, 7, 8, 9),
     MODES_(0, 2, 4, 12, 13, 14, 17, 18)},
    {5, "ACD6", "F5", "adaptive control + LuGre compensation, all six parameters on line", 0, law_acd6,
     OWNS_(SLIDING_(1), SLIDING_(2), P_HAT_, FG_HAT_, ACD6_(1), ACD6_(2)), MODES_(20, 21, 22, 23, 10, 11, 12),
     MODES_(19, 7, 5)},
};

#define N_LAWS ((int)(sizeof LAWS / sizeof LAWS[0]))

int servo_law_count(void) { return N_LAWS; }

const servo_law *servo_law_at(int index)
{
    if (index < 0 || index >= N_LAWS)
        return NULL;
    return &LAWS[index];
}

const servo_law *servo_law_of_flag(int32_t flag)
{
    for (int n = 0; n < N_LAWS; n++)
        if (LAWS[n].flag == flag)
            return &LAWS[n];
    return NULL;
}
