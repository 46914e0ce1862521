/*
 * law_acd6.c -- ACD6 (controlflag 5, F5): adaptive control with LuGre
 * dynamic friction compensation estimating all six LuGre parameters of each
 * link on line (beta0, beta1, beta2, Fc, Fs, ws), from zero friction, every
 * estimate projected into a stated box.  The design, its update laws and
 * the argument it rests on: firmware/README.md, "ACD6", eq. A6.1-A6.12.
 *
 * Per link, v = qdot [rad/s], s = e_v [rad/s], estimates at tick n:
 *   E     = exp(-(v/ws)^2)                                    (A6.2)
 *   g     = Fc + (Fs - Fc) E,   gm = max(g, G_MIN)            (A6.2)
 *   w_ss  = g sgn(v),  a = beta0 |v| / gm                     (A6.4)
 *   w    += (w_ss - w)(1 - exp(-a Ts))    exact for v held    (A6.5)
 *   zdot  = v - |v| w / gm                                     (A6.6)
 *   sensitivities of the friction estimate                    (A6.9)
 *     phi_b0 = (w_ss - w_old) exp(-a Ts) Ts |v| / gm,  phi_b1 = zdot,
 *     phi_b2 = v, phi_Fc = (1 - E) sgn v, phi_Fs = E sgn v,
 *     phi_ws = (Fs - Fc) E 2 v^2 / ws^3 sgn v
 *   theta -= gamma phi s Ts, then theta = min(max(theta, lo), hi)   (A6.10-11)
 *   F_hat = w + beta1 zdot + beta2 v                           (A6.7)
 * and the torque, the AC part of ACD with p_hat projected too:
 *   tau = Y p_hat - Kv s + F_hat                               (A6.1)
 * Arithmetic is float; the two exp() are double, marked "double:".
 */
#include <math.h>

#include "laws.h"

#define G_MIN 0.01f /* N m: the floor of g in the divisions (g is 0 at the start) */

/* The projection box of each estimate [lo, hi], per link (README, table A6). */
typedef struct {
    float lo, hi;
} box;

typedef struct {
    box b0, b1, b2, fc, fs, ws;
} acd6_boxes;

static const acd6_boxes BOXES[2] = {
    {{0.0f, 20000.0f}, {0.0f, 400.0f}, {0.0f, 10.0f}, {0.0f, 10.0f}, {0.0f, 40.0f}, {0.04f, 1.0f}},
    {{0.0f, 20000.0f}, {0.0f, 60.0f}, {0.0f, 2.0f}, {0.0f, 4.0f}, {0.0f, 8.0f}, {0.04f, 1.0f}},
};

static const box P_BOXES[3] = {{0.5f, 10.0f}, {0.05f, 3.0f}, {0.1f, 3.0f}}; /* p1, p2, p3 [kg m^2] */

/* One link's variables. */
typedef struct {
    float *b0, *b1, *b2, *fc, *fs, *ws; /* the six estimates */
    float *w, *fhat;                    /* bristle force [N m], friction estimate [N m] */
    const float *gb0, *gb1, *gb2, *gfc, *gfs, *gws; /* adaptation gains */
} acd6_link;

static float project(float x, box b)
{
    x = (x > b.hi) ? b.hi : x;
    x = (x < b.lo) ? b.lo : x;
    return x;
}

static float sgn(float v)
{
    return (v > 0) ? 1.0f : ((v < 0) ? -1.0f : 0.0f);
}

/* Observer, update laws and projection of one link; leaves *L.fhat. */
static void acd6_link_step(servo_core *s, const acd6_link *L, const acd6_boxes *B, float v, float ev)
{
    float sv = sgn(v);
    float av = (v < 0) ? -v : v;
    float r = v / *L->ws;
    /* double: exp is double; its argument is a float product */
    float E = (float)exp((double)(-r * r));
    float g = *L->fc + (*L->fs - *L->fc) * E;
    float gm = (g < G_MIN) ? G_MIN : g;
    float wss = g * sv;
    float a = *L->b0 * av / gm;
    /* double: exp is double; its argument is a float product */
    float decay = (float)exp((double)(-a * s->Ts));
    float wold = *L->w;

    *L->w = wold + (wss - wold) * (1.0f - decay);
    float zdot = v - av * *L->w / gm;

    float phi_b0 = (wss - wold) * decay * s->Ts * av / gm;
    float phi_fc = (1.0f - E) * sv;
    float phi_fs = E * sv;
    float ws3 = *L->ws * *L->ws * *L->ws;
    float phi_ws = (*L->fs - *L->fc) * E * (2.0f * v * v / ws3) * sv;

    *L->b0 = project(*L->b0 - *L->gb0 * phi_b0 * ev * s->Ts, B->b0);
    *L->b1 = project(*L->b1 - *L->gb1 * zdot * ev * s->Ts, B->b1);
    *L->b2 = project(*L->b2 - *L->gb2 * v * ev * s->Ts, B->b2);
    *L->fc = project(*L->fc - *L->gfc * phi_fc * ev * s->Ts, B->fc);
    *L->fs = project(*L->fs - *L->gfs * phi_fs * ev * s->Ts, B->fs);
    *L->ws = project(*L->ws - *L->gws * phi_ws * ev * s->Ts, B->ws);

    *L->fhat = *L->w + *L->b1 * zdot + *L->b2 * v;
}

void law_acd6(servo_core *s)
{
    const acd6_link link1 = {&s->VF_b0hat1, &s->VF_b1hat1, &s->VF_b2hat1, &s->VF_Fchat1, &s->VF_Fshat1,
                             &s->VF_wshat1, &s->VF_what1,  &s->VF_fhat1,  &s->VF_gb01,   &s->VF_gb11,
                             &s->VF_gb21,   &s->VF_gFc1,   &s->VF_gFs1,   &s->VF_gws1};
    const acd6_link link2 = {&s->VF_b0hat2, &s->VF_b1hat2, &s->VF_b2hat2, &s->VF_Fchat2, &s->VF_Fshat2,
                             &s->VF_wshat2, &s->VF_what2,  &s->VF_fhat2,  &s->VF_gb02,   &s->VF_gb12,
                             &s->VF_gb22,   &s->VF_gFc2,   &s->VF_gFs2,   &s->VF_gws2};

    common_part(s);
    adaptive_part(s);
    s->VF_p1 = project(s->VF_p1, P_BOXES[0]);
    s->VF_p2 = project(s->VF_p2, P_BOXES[1]);
    s->VF_p3 = project(s->VF_p3, P_BOXES[2]);
    acd6_link_step(s, &link1, &BOXES[0], s->dq1, s->ev1);
    acd6_link_step(s, &link2, &BOXES[1], s->dq2, s->ev2);

    s->tau1 = (s->Yp11 * s->VF_p1 + s->Yp12 * s->VF_p2 + s->Yp13 * s->VF_p3)
              - s->VF_Fv1 * s->rate_fv * s->ev1;
    s->tau1 = s->tau1 + s->VF_fhat1;
    s->tau2 = (s->Yp22 * s->VF_p2 + s->Yp23 * s->VF_p3) - s->VF_Fv2 * s->rate_fv * s->ev2;
    s->tau2 = s->tau2 + s->VF_fhat2;
}
