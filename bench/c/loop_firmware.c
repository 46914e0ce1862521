/* ns per control() tick of the cleaned-up firmware, ACD tracking, as a C loop
 * of one instance runs it (plant/closed_loop.c, rpl run's loop): on a core
 * bound to the servo_state once (servo_tick() itself copies the core in and
 * out each call, for the address map's sake). */
#define _POSIX_C_SOURCE 199309L
#include "servo.h"
#include "loop.h"

int main(int argc, char **argv)
{
    long n = argc > 1 ? atol(argv[1]) : 2000000;
    static servo_state s;
    make_inputs();
    servo_init(&s);
    for (int r = 0; r < ROWS; r++) {
        s.TF_q1[r] = s.TF_q2[r] = table_q[r];
        s.TF_dq1[r] = s.TF_dq2[r] = table_dq[r];
        s.TF_ddq1[r] = s.TF_ddq2[r] = table_ddq[r];
    }
    s.VI_PTS = ROWS;
    s.VF_CYCNUM = 1e9f;
    s.VF_controlflag = 2;
    s.Host_Trigger = 1.0f;
    long checksum = 0;
    servo_core c;
    double t0 = now_ns();
    servo_core_of_state(&c, &s);
    for (long t = 0; t < n; t++) {
        servo_tick_core(&c, pos_counts[t % N_POS], pos_counts[t % N_POS]);
        checksum += c.u1;
    }
    servo_core_store(&c, &s);
    double t1 = now_ns();
    printf("%.1f %ld\n", (t1 - t0) / n, checksum);
    return 0;
}
