/* Rpl.c's Download_sin() as printed (thesis Appendix A.2), writing traj.tra
 * to stdout: the oracle of traj.sine() and traj.tra's text.  Only the DOS
 * file and interrupt calls are dropped. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#define PI2 6.2831854
#define P5000 2501
#define Ts 0.002

float FREQ1 = 0.5, AMP1 = 0.6;
float FREQ2 = 0.5, AMP2 = 0.6;
float tmp1;
int nPts = 2000;

int main(int argc, char **argv)
{
    int i;
    float tt;
    float a1 = 0, a2 = 0, a1dot = 0, a2dot = 0, a12dot = 0, a22dot = 0;
    AMP1 = atof(argv[1]); FREQ1 = atof(argv[2]); AMP2 = atof(argv[3]); FREQ2 = atof(argv[4]);

    if (FREQ1 < FREQ2) tmp1 = FREQ1;
    else
        tmp1 = FREQ2;
    nPts = 1.0 / (tmp1 * Ts);

    for (i = 0; i < P5000; i++) {
        tt = (float)i * Ts;
        if (i < nPts) {
            a1 = AMP1 * sin(PI2 * FREQ1 * tt);
            a2 = AMP2 * sin(PI2 * FREQ2 * tt);
            a1dot = PI2 * FREQ1 * AMP1 * cos(PI2 * FREQ1 * tt);
            a2dot = PI2 * FREQ2 * AMP2 * cos(PI2 * FREQ2 * tt);
            a12dot = -PI2 * FREQ1 * AMP1 * PI2 * FREQ1 * sin(PI2 * FREQ1 * tt);
            a22dot = -PI2 * FREQ2 * AMP2 * PI2 * FREQ2 * sin(PI2 * FREQ2 * tt);
        }
        printf("%g %g %g %g %g %g \n", a1, a2, a1dot, a2dot, a12dot, a22dot);
    }
    fprintf(stderr, "%d\n", nPts);
    return 0;
}
