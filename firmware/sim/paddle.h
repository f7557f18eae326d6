/*
 * paddle: a 1-DoF haptic paddle for the simulated device (mass, viscous damping, encoder
 * quantization, a scripted hand). Units: m, s, kg, N.
 *
 * Between two motor updates the force is held; each substep integrates m x'' + b x' = F exactly
 * (F the held motor force plus the hand's force at the substep's start), so with no hand
 * spring the sampled loop is exactly the one of the closed forms (docs/device_port.md).
 */
#ifndef HK_PADDLE_H
#define HK_PADDLE_H

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    double m, b;          /* moving mass [kg], viscous damping [N s/m] */
    double res;           /* encoder step at the handle [m]; 0: exact */
    double x, v, t;       /* position [m], velocity [m/s], time [s] */
    double push;          /* hand: constant force [N] */
    double k_h, b_h;      /* hand: spring [N/m] and damper [N s/m] toward the target */
    double x0, amp, freq; /* hand target x0 + amp sin(2 pi freq t) [m, m, Hz] */
    double f_hand;        /* the hand's force at the last substep [N] */
    int substeps;
} paddle_t;

void paddle_default(paddle_t *p);
double paddle_read(const paddle_t *p);
void paddle_step(paddle_t *p, double f_motor, double T);
int paddle_sizeof(void);

#ifdef __cplusplus
}
#endif

#endif
