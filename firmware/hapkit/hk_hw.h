/*
 * hk_hw: the Hapkit 3's sensor and motor arithmetic in plain C (no register access).
 *
 * Position: the magnetoresistive (MR) sensor on the motor pulley reads 0..1023 per turn; the
 * pulley turns several times over the paddle's range, so wraps ("flips") are counted.
 * The sector angle [deg] is a line in the unwrapped reading, the handle position
 * x_h = r_h theta_s [m]. Force: the handle force f [N] needs the pulley torque
 * T_p = (r_p / r_s) r_h f [N m], and the template's motor map duty = sqrt(|T_p| / 0.03).
 * The defaults are one set found in the Stanford Hapkit template sketches (the published sets
 * differ between boards and versions, so calibrate: docs/device_port.md says how).
 */
#ifndef HK_HW_H
#define HK_HW_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    float r_h;           /* handle length [m] */
    float r_p, r_s;      /* motor pulley and sector radii [m] */
    float deg_per_count; /* sector angle slope [deg per unwrapped count] */
    float deg_offset;    /* sector angle at count 0 [deg] */
    int16_t flip_thresh; /* a jump larger than this between readings is a wrap */
    int16_t flip_offset; /* counts added per wrap */
    float torque_full;   /* pulley torque at duty 1 [N m] */
    /* tracking state */
    int16_t last_raw, last_last_raw, flips;
    uint8_t flipped, primed;
} hk_hw_t;

void hk_hw_default(hk_hw_t *hw);
/* one MR reading (0..1023) -> handle position [m] */
float hk_hw_position(hk_hw_t *hw, int16_t raw);
/* handle force [N] -> PWM duty 0..255 and direction (1: positive force) */
uint8_t hk_hw_duty(const hk_hw_t *hw, float force, uint8_t *dir);

#ifdef __cplusplus
}
#endif

#endif
