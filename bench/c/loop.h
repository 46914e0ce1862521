/* Shared part of the two C timing loops: a sine table and an arm that
 * follows it with a lag, so ACD runs in its working range. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#define ROWS 2500
#define N_POS 5000

static float table_q[ROWS], table_dq[ROWS], table_ddq[ROWS];
static int pos_counts[N_POS];

static void make_inputs(void)
{
    const double w = 2 * 3.14159265358979 * 0.2;
    for (int r = 0; r < ROWS; r++) {
        double t = r * 0.002;
        table_q[r] = (float)(0.8 * sin(w * t));
        table_dq[r] = (float)(0.8 * w * cos(w * t));
        table_ddq[r] = (float)(-0.8 * w * w * sin(w * t));
    }
    for (int n = 0; n < N_POS; n++) {
        double t = (n % ROWS) * 0.002;
        pos_counts[n] = (int)lround(0.8 * sin(w * t) / 0.00004091 - 150 * cos(w * t));
    }
}

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}
