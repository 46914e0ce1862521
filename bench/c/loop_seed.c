/* ns per control() tick of the seed's servo.c as printed, ACD tracking. */
#define _POSIX_C_SOURCE 199309L
#include <stdint.h>
#include "loop.h"

extern int32_t pos1, pos2, u1;
extern float Host_Trigger, VF_controlflag, VF_CYCNUM;
extern int VI_PTS;
extern float TF_q1[], TF_q2[], TF_dq1[], TF_dq2[], TF_ddq1[], TF_ddq2[];
int init_control();
int control();

int main(int argc, char **argv)
{
    long n = argc > 1 ? atol(argv[1]) : 2000000;
    make_inputs();
    init_control();
    for (int r = 0; r < ROWS; r++) {
        TF_q1[r] = TF_q2[r] = table_q[r];
        TF_dq1[r] = TF_dq2[r] = table_dq[r];
        TF_ddq1[r] = TF_ddq2[r] = table_ddq[r];
    }
    VI_PTS = ROWS;
    VF_CYCNUM = 1e9f;
    VF_controlflag = 2;
    Host_Trigger = 1.0f;
    long checksum = 0;
    double t0 = now_ns();
    for (long t = 0; t < n; t++) {
        pos1 = pos2 = pos_counts[t % N_POS];
        control();
        checksum += u1;
    }
    double t1 = now_ns();
    printf("%.1f %ld\n", (t1 - t0) / n, checksum);
    return 0;
}
