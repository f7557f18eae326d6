/* paddle: see paddle.h. */
#include "paddle.h"

#include <math.h>

void paddle_default(paddle_t *p) {
    p->m = 0.1;
    p->b = 1.0;
    p->res = 1e-5;
    p->x = p->v = p->t = 0.0;
    p->push = 0.0;
    p->k_h = p->b_h = 0.0;
    p->x0 = p->amp = p->freq = 0.0;
    p->f_hand = 0.0;
    p->substeps = 10;
}

int paddle_sizeof(void) { return (int)sizeof(paddle_t); }

double paddle_read(const paddle_t *p) {
    if (p->res <= 0.0) return p->x;
    return p->res * floor(p->x / p->res + 0.5);
}

static double hand_force(const paddle_t *p) {
    double f = p->push;
    if (p->k_h > 0.0 || p->b_h > 0.0) {
        double w = 6.283185307179586 * p->freq;
        double xt = p->x0 + p->amp * sin(w * p->t);
        double vt = p->amp * w * cos(w * p->t);
        f += p->k_h * (xt - p->x) + p->b_h * (vt - p->v);
    }
    return f;
}

/* exact step of m x'' + b x' = F over h */
static void exact(paddle_t *p, double F, double h) {
    if (p->b <= 0.0) {
        p->x += p->v * h + 0.5 * F / p->m * h * h;
        p->v += F / p->m * h;
        return;
    }
    double vinf = F / p->b, tau = p->m / p->b, e = exp(-h / tau);
    p->x += vinf * h + (p->v - vinf) * tau * (1.0 - e);
    p->v = vinf + (p->v - vinf) * e;
}

void paddle_step(paddle_t *p, double f_motor, double T) {
    int n = p->substeps > 0 ? p->substeps : 1;
    double h = T / n;
    for (int i = 0; i < n; ++i) {
        p->f_hand = hand_force(p);
        exact(p, f_motor + p->f_hand, h);
        p->t += h;
    }
}
