/* hk_hw: see hk_hw.h. */
#include "hk_hw.h"

#include <math.h>

void hk_hw_default(hk_hw_t *hw) {
    hw->r_h = 0.090f;
    hw->r_p = 0.004191f;
    hw->r_s = 0.073152f;
    hw->deg_per_count = -0.0107f;
    hw->deg_offset = 4.9513f;
    hw->flip_thresh = 700;
    hw->flip_offset = 980;
    hw->torque_full = 0.03f;
    hw->last_raw = hw->last_last_raw = 0;
    hw->flips = 0;
    hw->flipped = 0;
    hw->primed = 0;
}

float hk_hw_position(hk_hw_t *hw, int16_t raw) {
    if (!hw->primed) {
        hw->last_raw = hw->last_last_raw = raw;
        hw->primed = 1;
    }
    int16_t diff2 = (int16_t)(raw - hw->last_last_raw);
    hw->last_last_raw = hw->last_raw;
    hw->last_raw = raw;
    if ((diff2 > hw->flip_thresh || -diff2 > hw->flip_thresh) && !hw->flipped) {
        hw->flips += diff2 > 0 ? -1 : 1;
        hw->flipped = 1;
    } else {
        hw->flipped = 0;
    }
    float counts = (float)raw + (float)hw->flips * (float)hw->flip_offset;
    float theta_deg = hw->deg_per_count * counts + hw->deg_offset;
    return hw->r_h * theta_deg * 0.017453293f;
}

uint8_t hk_hw_duty(const hk_hw_t *hw, float force, uint8_t *dir) {
    float Tp = hw->r_p / hw->r_s * hw->r_h * force;
    *dir = force > 0.0f ? 1u : 0u;
    float duty = sqrtf(fabsf(Tp) / hw->torque_full);
    if (!(duty == duty) || duty < 0.0f) duty = 0.0f;
    if (duty > 1.0f) duty = 1.0f;
    return (uint8_t)(duty * 255.0f + 0.5f);
}
