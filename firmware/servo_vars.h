/*
 * servo_vars.h -- the one list of host-visible firmware variables.
 *
 * Every variable of the seed's servo.c (Appendix A.1) plus the run-time
 * executive's variables, in the order they occupy the DSP word map.  The list
 * is an X-macro: servo.h expands it into the members of `servo_state`, servo.c
 * into the const table that drives lookup by name, the word-address map and
 * the lab's `address.c` file.  Edit here and nothing else needs to change.
 *
 *   SCALAR(kind, name, initial value)      one 32-bit word
 *   ARRAY(kind, name, element count)       consecutive words, all zero at start
 *
 * kind: F = float (IEEE single), I = int32_t, U = uint32_t.  Initial values
 * are the seed's initialisers, written as the seed writes them: C evaluates
 * them in double and rounds once to float, exactly as the static
 * initialisers of servo.c do.
 *
 * Layout decisions (the seed gives no linker map):
 *   - word 0 is at SERVO_BASE_ADDRESS (0x00030000, the page of the lab's
 *     `addr_ft = 0x00030126` in Rpl.c);
 *   - the executive's variables come first, then the seed's scalars in their
 *     declaration order, then the emulator's fault counter, then the arrays;
 *   - the emulator's own laws' variables come after the arrays, appended in
 *     the order the laws were added, so no word of the seed's map moves;
 *   - `k` (the seed's `unsigned long`, 32 bits on the TMS320C30) is uint32_t;
 *     pos1/pos2 (resolver counts) and u1/u2 (D/A counts) are int32_t;
 *     ref1/ref2, Host_Trigger, User1/User2 and User_Data are float.
 */

#define SERVO_VARIABLES(SCALAR, ARRAY) \
    SERVO_CORE_HEAD(SCALAR, ARRAY) SERVO_BIG_ARRAYS(ARRAY) SERVO_CORE_TAIL(SCALAR)

/* The words before the big arrays: the executive's, the seed's scalars, the
 * fault counter and the two small arrays.  With SERVO_CORE_TAIL they are a
 * batch instance's own state (servo_core, servo.h); the big arrays are not. */
#define SERVO_CORE_HEAD(SCALAR, ARRAY)                                       \
    /* run-time executive (cntrl.h on the lab's DSP board) */               \
    SCALAR(I, pos1, 0) SCALAR(I, pos2, 0)                                   \
    SCALAR(I, u1, 0) SCALAR(I, u2, 0)                                       \
    SCALAR(F, ref1, 0) SCALAR(F, ref2, 0)                                   \
    SCALAR(F, Host_Trigger, 0)                                              \
    SCALAR(F, User1, 0) SCALAR(F, User2, 0)                                 \
    /* servo.c globals, in declaration order */                             \
    SCALAR(F, VF_tau2max, 19) SCALAR(F, VF_tau1max, 121)                    \
    SCALAR(F, VF_csaveflag, 99)                                             \
    SCALAR(F, VF_abs_err1, 0) SCALAR(F, VF_abs_err2, 0)                     \
    SCALAR(F, abs_err1, 0) SCALAR(F, abs_err2, 0)                           \
    SCALAR(F, tau2max, 19) SCALAR(F, tau1max, 121)                          \
    SCALAR(F, c2r, 0.00004091) SCALAR(F, t2c_1, 8.3551)                     \
    SCALAR(F, t2c_2, 51.75)                                                 \
    SCALAR(F, pi, 3.1415927) SCALAR(F, v2c, 204.8) SCALAR(F, Ts, 0.002)     \
    SCALAR(F, alpha, 0.0)                                                   \
    SCALAR(F, l1, 14.5 * 0.0254) SCALAR(F, l2, 9.5 * 0.0254)                \
    SCALAR(F, c2, 0) SCALAR(F, s2, 0) SCALAR(F, c12, 0) SCALAR(F, s12, 0)   \
    SCALAR(I, iSave, 0) SCALAR(I, iDisplay, 0)                              \
    SCALAR(F, tau1, 0) SCALAR(F, tau2, 0)                                   \
    SCALAR(F, p1, 3.4) SCALAR(F, p2, 0.4) SCALAR(F, p3, 0.3)                \
    SCALAR(F, kp1, 85 * 24) SCALAR(F, kp2, 18 * 4)                          \
    SCALAR(F, kd1, 1.9 * 24) SCALAR(F, kd2, 1.9 * 4)                        \
    SCALAR(F, ki1, 0) SCALAR(F, ki2, 0)                                     \
    SCALAR(F, VF_kp1, 85 * 24) SCALAR(F, VF_kp2, 18 * 4)                    \
    SCALAR(F, VF_kd1, 1.9 * 24) SCALAR(F, VF_kd2, 1.9 * 4)                  \
    SCALAR(F, VF_u1, 0) SCALAR(F, VF_u2, 0)                                 \
    SCALAR(F, VF_q1, 0) SCALAR(F, VF_q2, 0)                                 \
    SCALAR(F, VF_display, 0)                                                \
    SCALAR(F, VF_controlflag, 10.0) SCALAR(F, VF_controlflag1, 0)           \
    SCALAR(F, VF_csaveflag1, 0)                                             \
    SCALAR(I, controlflag, 0)                                               \
    SCALAR(F, VF_lamap2, 15) SCALAR(F, VF_lamai2, 0)                        \
    SCALAR(F, VF_lamap1, 20) SCALAR(F, VF_lamai1, 0)                        \
    SCALAR(F, VF_Fv1, VVFF_Fv1) SCALAR(F, VF_Fv2, VVFF_Fv2)                 \
    SCALAR(F, VF_beta32, 0) SCALAR(F, VF_beta02, 0) SCALAR(F, VF_beta12, 0) \
    SCALAR(F, VF_gamma02, 5) SCALAR(F, VF_gamma12, 5)                       \
    SCALAR(F, VF_gamma32, 5)                                                \
    SCALAR(F, Fc2, 0.7805) SCALAR(F, Fs2, 1.6)                              \
    SCALAR(F, inv_vs2, (1.0 / 0.096) * (1.0 / 0.096))                       \
    SCALAR(F, VF_z02, 0) SCALAR(F, VF_z12, 0) SCALAR(F, varphi2, 0)         \
    SCALAR(F, VF_beta31, 0) SCALAR(F, VF_beta01, 0) SCALAR(F, VF_beta11, 0) \
    SCALAR(F, VF_gamma01, 5) SCALAR(F, VF_gamma11, 5)                       \
    SCALAR(F, VF_gamma31, 5)                                                \
    SCALAR(F, Fc1, 1.857) SCALAR(F, Fs1, 11)                                \
    SCALAR(F, inv_vs1, (1.0 / 0.14) * (1.0 / 0.14))                         \
    SCALAR(F, VF_z01, 0) SCALAR(F, VF_z11, 0) SCALAR(F, varphi1, 0)         \
    SCALAR(F, oldp1, 0) SCALAR(F, oldp2, 0) SCALAR(F, oldp3, 0)             \
    SCALAR(F, oldf1, 0) SCALAR(F, oldf2, 0)                                 \
    SCALAR(F, oldg1, 0) SCALAR(F, oldg2, 0)                                 \
    SCALAR(F, VF_p1, 1.7) SCALAR(F, VF_p2, 0.5) SCALAR(F, VF_p3, 0.5)       \
    SCALAR(F, VF_f1, 0.0) SCALAR(F, VF_f2, 0.0)                             \
    SCALAR(F, VF_g1, 0.0) SCALAR(F, VF_g2, 0.0)                             \
    SCALAR(F, VF_gAmmap1, 1) SCALAR(F, VF_gAmmap2, .2)                      \
    SCALAR(F, VF_gAmmap3, .2)                                               \
    SCALAR(F, VF_gAmmaf1, 0) SCALAR(F, VF_gAmmaf2, 0)                       \
    SCALAR(F, VF_gAmmag1, 0) SCALAR(F, VF_gAmmag2, 0)                       \
    SCALAR(I, VI_PTS, SERVO_PTS)                                            \
    SCALAR(I, pts, 0)                                                       \
    SCALAR(F, VF_CYCNUM, 0.0)                                               \
    SCALAR(F, serr1, 0) SCALAR(F, serr2, 0) SCALAR(F, rate_fv, 1.0)         \
    SCALAR(F, err1, 0) SCALAR(F, err2, 0)                                   \
    SCALAR(F, olderr1, 0) SCALAR(F, olderr2, 0)                             \
    SCALAR(F, derr1, 0) SCALAR(F, derr2, 0)                                 \
    SCALAR(F, ev1, 0) SCALAR(F, ev2, 0)                                     \
    SCALAR(I, i, 0) SCALAR(I, j, 0)                                         \
    SCALAR(U, k, 0)                                                         \
    SCALAR(F, r1, 0) SCALAR(F, r2, 0)                                       \
    SCALAR(F, qq1, 0) SCALAR(F, qq2, 0)                                     \
    SCALAR(F, q1d, 0) SCALAR(F, q2d, 0)                                     \
    SCALAR(F, dq1d, 0) SCALAR(F, dq2d, 0)                                   \
    SCALAR(F, ddq1d, 0) SCALAR(F, ddq2d, 0)                                 \
    SCALAR(F, dq1r, 0) SCALAR(F, dq2r, 0)                                   \
    SCALAR(F, ddq1r, 0) SCALAR(F, ddq2r, 0)                                 \
    SCALAR(F, oldq1, 0) SCALAR(F, oldq2, 0)                                 \
    SCALAR(F, dq1, 0) SCALAR(F, dq2, 0)                                     \
    SCALAR(F, olddq1, 0) SCALAR(F, olddq2, 0)                               \
    SCALAR(F, ddq1, 0) SCALAR(F, ddq2, 0)                                   \
    SCALAR(F, tmp1, 0) SCALAR(F, tmp2, 0) SCALAR(F, tmp3, 0)                \
    SCALAR(F, Yp11, 0) SCALAR(F, Yp12, 0) SCALAR(F, Yp13, 0)                \
    SCALAR(F, Yp21, 0) SCALAR(F, Yp22, 0) SCALAR(F, Yp23, 0)                \
    /* emulator: count of non-finite or out-of-range (int) conversions */   \
    SCALAR(I, VI_faults, 0)                                                 \
    /* arrays */                                                            \
    ARRAY(F, User_Data, SERVO_USER_DATA_WORDS)                              \
    ARRAY(F, ft_data, 3)

/* The trajectory tables (read-only while tracking; a batch shares them
 * between the instances that load the same rows) and the save buffer (a
 * batch keeps one only where the experiment saves). */
#define SERVO_BIG_ARRAYS(ARRAY)                                              \
    ARRAY(F, TF_q1, SERVO_PTS) ARRAY(F, TF_q2, SERVO_PTS)                   \
    ARRAY(F, TF_dq1, SERVO_PTS) ARRAY(F, TF_dq2, SERVO_PTS)                 \
    ARRAY(F, TF_ddq1, SERVO_PTS) ARRAY(F, TF_ddq2, SERVO_PTS)               \
    ARRAY(F, TF_output, SERVO_OUTPUT_WORDS)

/* The emulator's own laws' variables, after the arrays (no seed address moves). */
#define SERVO_CORE_TAIL(SCALAR)                                              \
    /* ACD6 (laws/law_acd6.c): six LuGre estimates, observer, gains */      \
    ACD6_LINK_VARIABLES(SCALAR, 1) ACD6_LINK_VARIABLES(SCALAR, 2)

/* ACD6's variables of link n: estimates of beta0 [N m/rad], beta1 [N m s/rad],
 * beta2 [N m s/rad], Fc, Fs [N m], ws [rad/s]; the bristle force w [N m] and
 * the friction estimate [N m]; the six adaptation gains. */
#define ACD6_LINK_VARIABLES(SCALAR, n)                                       \
    SCALAR(F, VF_b0hat##n, 0) SCALAR(F, VF_b1hat##n, 0)                     \
    SCALAR(F, VF_b2hat##n, 0) SCALAR(F, VF_Fchat##n, 0)                     \
    SCALAR(F, VF_Fshat##n, 0) SCALAR(F, VF_wshat##n, ACD6_WS0)              \
    SCALAR(F, VF_what##n, 0) SCALAR(F, VF_fhat##n, 0)                       \
    SCALAR(F, VF_gb0##n, ACD6_GB0) SCALAR(F, VF_gb1##n, ACD6_GB1)           \
    SCALAR(F, VF_gb2##n, ACD6_GB2) SCALAR(F, VF_gFc##n, ACD6_GFC)           \
    SCALAR(F, VF_gFs##n, ACD6_GFS) SCALAR(F, VF_gws##n, ACD6_GWS)
