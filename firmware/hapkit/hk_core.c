/*
 * hk_core: framing, watchdog, fault latch and the local wall of the Hapkit device port.
 * See hk_core.h for the frame layout and docs/device_port.md for the safety layers.
 *
 * The local wall is the paper's virtual environment on one axis (Hejrati & Mattila 2023,
 * eq. 27-33): penetration delta = normal (x - x_e) [m], normal force
 * F_n = k_e delta + b_e d(delta)/dt + m_e d2(delta)/dt2 with m_e = m_d while a v >= 0 (eq. 29),
 * F_n >= 0, held for one period (zero-order hold). E_c (eq. 27) is booked from the held force and
 * the measured displacement over the period it was held.
 */
#include "hk_core.h"

#include <string.h>

/* ------------------------------------------------------------------ little-endian packing */
static void put_u16(uint8_t *p, uint16_t v) {
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)(v >> 8);
}
static void put_u32(uint8_t *p, uint32_t v) {
    put_u16(p, (uint16_t)(v & 0xFFFFu));
    put_u16(p + 2, (uint16_t)(v >> 16));
}
static void put_f32(uint8_t *p, float f) {
    uint32_t u;
    memcpy(&u, &f, 4);
    put_u32(p, u);
}
static uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static float get_f32(const uint8_t *p) {
    uint32_t u = (uint32_t)get_u16(p) | ((uint32_t)get_u16(p + 2) << 16);
    float f;
    memcpy(&f, &u, 4);
    return f;
}

/* ------------------------------------------------------------------ CRC and COBS */
uint16_t hk_crc16(const uint8_t *data, size_t n) {
    uint16_t crc = 0xFFFFu;
    for (size_t i = 0; i < n; ++i) {
        crc ^= (uint16_t)data[i] << 8;
        for (uint8_t b = 0; b < 8; ++b)
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
    return crc;
}

size_t hk_cobs_encode(const uint8_t *in, size_t n, uint8_t *out) {
    size_t code_at = 0, o = 1;
    uint8_t code = 1;
    for (size_t i = 0; i < n; ++i) {
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = in[i];
            if (++code == 0xFF) {
                out[code_at] = code;
                code_at = o++;
                code = 1;
            }
        }
    }
    out[code_at] = code;
    return o;
}

size_t hk_cobs_decode(const uint8_t *in, size_t n, uint8_t *out, size_t cap) {
    size_t i = 0, o = 0;
    while (i < n) {
        uint8_t code = in[i++];
        if (code == 0) return 0;
        for (uint8_t k = 1; k < code; ++k) {
            if (i >= n || o >= cap || in[i] == 0) return 0;
            out[o++] = in[i++];
        }
        if (code != 0xFF && i < n) {
            if (o >= cap) return 0;
            out[o++] = 0;
        }
    }
    return o;
}

size_t hk_sizeof(void) { return sizeof(hk_t); }
size_t hk_config_sizeof(void) { return sizeof(hk_config_t); }

/* ------------------------------------------------------------------ configuration */
void hk_default_config(hk_config_t *cfg) {
    cfg->max_force = 2.0f;      /* Hapkit 3: about 2 N at the handle (docs/device_port.md) */
    cfg->max_stiffness = 1000.0f;
    cfg->max_damping = 2.0f;
    cfg->max_mass = 0.5f;
    cfg->ws_min = -0.04f;
    cfg->ws_max = 0.04f;
    cfg->resolution = 1e-5f;
    cfg->contact_force = 0.1f;
    cfg->T_us = 1000u;
    cfg->watchdog_us = 2000u;
    cfg->local_watchdog_ms = 50u;
    cfg->fault_ms = 20u;
    cfg->ramp_ticks = 10u;
    cfg->dof = 1u;
}

void hk_init(hk_t *hk, const hk_config_t *cfg) {
    memset(hk, 0, sizeof(*hk));
    hk->cfg = *cfg;
    hk->mode = HK_MODE_IDLE;
    hk->normal = 1;
    hk->telemetry_div = 1;
    hk->rx_age_ticks = 0xFFFFu;
}

static float clampf(float v, float lo, float hi) {
    if (!(v == v)) return lo; /* NaN */
    return v < lo ? lo : (v > hi ? hi : v);
}

/* ------------------------------------------------------------------ receiver */
static void take_frame(hk_t *hk, const uint8_t *f) {
    const uint8_t *p = f + 6;
    hk->rx_seq = get_u16(f + 2);
    hk->rx_fresh = 1;
    ++hk->n_ok;
    switch (f[1]) {
    case HK_T_FORCE:
        hk->mode = HK_MODE_HAND;
        hk->f_cmd = clampf(get_f32(p), -hk->cfg.max_force, hk->cfg.max_force);
        hk->telemetry_div = 1;
        break;
    case HK_T_WALL:
        hk->mode = HK_MODE_LOCAL;
        hk->x_e = clampf(get_f32(p), -1.0f, 1.0f);
        hk->k_e = clampf(get_f32(p + 4), 0.0f, hk->cfg.max_stiffness);
        hk->b_e = clampf(get_f32(p + 8), 0.0f, hk->cfg.max_damping);
        hk->m_d = clampf(get_f32(p + 12), 0.0f, hk->cfg.max_mass);
        hk->f_max = clampf(get_f32(p + 16), 0.0f, hk->cfg.max_force);
        hk->normal = ((int8_t)p[20] < 0) ? (int8_t)-1 : (int8_t)1;
        hk->telemetry_div = p[21] ? p[21] : 1;
        break;
    case HK_T_ARM:
        hk->fault = HK_FAULT_NONE;
        hk->armed = 1;
        hk->resume = 0;
        break;
    case HK_T_HELLO:
        hk->spec_pending = 1;
        break;
    case HK_T_IDLE:
    default:
        hk->mode = HK_MODE_IDLE;
        hk->f_cmd = 0.0f;
        hk->telemetry_div = 1;
        break;
    }
}

static void end_frame(hk_t *hk) {
    uint8_t raw[HK_RAW + 2];
    size_t n = hk_cobs_decode(hk->rx_buf, hk->rx_len, raw, sizeof(raw));
    if (n == HK_RAW && raw[0] == HK_MAGIC && raw[1] < 0x80u &&
        hk_crc16(raw, HK_RAW - 2) == get_u16(raw + HK_RAW - 2)) {
        take_frame(hk, raw);
    } else if (hk->rx_len > 0) {
        ++hk->n_bad;
    }
}

void hk_rx_byte(hk_t *hk, uint8_t b) {
    if (b == 0) {
        if (hk->rx_skip) ++hk->n_bad; /* the garbage before the frame */
        end_frame(hk);
        hk->rx_len = 0;
        hk->rx_skip = 0;
        return;
    }
    if (hk->rx_len >= HK_WIRE - 1) {
        /* longer than a frame's COBS body: garbage ran into it; keep the last 41 bytes */
        memmove(hk->rx_buf, hk->rx_buf + 1, HK_WIRE - 2);
        hk->rx_buf[HK_WIRE - 2] = b;
        hk->rx_skip = 1;
        return;
    }
    hk->rx_buf[hk->rx_len++] = b;
}

void hk_rx(hk_t *hk, const uint8_t *buf, size_t n) {
    for (size_t i = 0; i < n; ++i) hk_rx_byte(hk, buf[i]);
}

/* ------------------------------------------------------------------ transmitter */
static void queue_frame(hk_t *hk, uint8_t type, const uint8_t *payload) {
    uint8_t raw[HK_RAW];
    raw[0] = HK_MAGIC;
    raw[1] = type;
    put_u16(raw + 2, ++hk->tx_seq);
    put_u16(raw + 4, hk->rx_seq);
    memcpy(raw + 6, payload, HK_PAYLOAD);
    put_u16(raw + HK_RAW - 2, hk_crc16(raw, HK_RAW - 2));
    size_t n = hk_cobs_encode(raw, HK_RAW, hk->tx_buf);
    hk->tx_buf[n] = 0;
    hk->tx_len = (uint8_t)(n + 1);
}

static void queue_spec(hk_t *hk) {
    uint8_t p[HK_PAYLOAD];
    memset(p, 0, sizeof(p));
    put_f32(p, hk->cfg.max_force);
    put_f32(p + 4, hk->cfg.max_stiffness);
    put_f32(p + 8, hk->cfg.max_damping);
    put_f32(p + 12, hk->cfg.max_mass);
    put_f32(p + 16, hk->cfg.ws_min);
    put_f32(p + 20, hk->cfg.ws_max);
    put_f32(p + 24, hk->cfg.resolution);
    put_u16(p + 28, hk->cfg.watchdog_us);
    p[30] = hk->cfg.dof;
    p[31] = HK_VERSION;
    queue_frame(hk, HK_T_SPEC, p);
}

static void queue_state(hk_t *hk) {
    uint8_t p[HK_PAYLOAD];
    memset(p, 0, sizeof(p));
    put_u32(p, hk->tick * (uint32_t)hk->cfg.T_us);
    put_f32(p + 4, hk->x);
    put_f32(p + 8, hk->v);
    put_f32(p + 12, hk->f_out);
    put_f32(p + 16, hk->E_c);
    put_u16(p + 20, hk->flags);
    p[22] = hk->mode;
    p[23] = hk->fault;
    put_u16(p + 24, hk->rx_age_ticks);
    p[26] = hk->buttons;
    put_u16(p + 27, hk->n_bad);
    put_u16(p + 29, hk->cfg.T_us);
    p[31] = (uint8_t)(hk->cfg.local_watchdog_ms > 255u ? 255u : hk->cfg.local_watchdog_ms);
    queue_frame(hk, HK_T_STATE, p);
}

size_t hk_tx(hk_t *hk, uint8_t *out, size_t cap) {
    size_t n = hk->tx_len;
    if (n == 0 || n > cap) return 0;
    memcpy(out, hk->tx_buf, n);
    hk->tx_len = 0;
    return n;
}

/* ------------------------------------------------------------------ control tick */
static float local_wall(hk_t *hk) {
    float n = (float)hk->normal;
    float delta = n * (hk->x - hk->x_e);
    if (delta <= 0.0f) return 0.0f;
    hk->flags |= HK_F_CONTACT;
    float dv = n * hk->v, da = n * hk->a;
    float m_e = (hk->a * hk->v >= 0.0f) ? hk->m_d : 0.0f; /* eq. 29 */
    float F_n = hk->k_e * delta + hk->b_e * dv + m_e * da;
    if (F_n < 0.0f) F_n = 0.0f;
    if (F_n > hk->f_max) {
        F_n = hk->f_max;
        hk->flags |= HK_F_CLAMP;
    }
    return -n * F_n;
}

float hk_tick(hk_t *hk, float x, uint8_t buttons) {
    const float T = (float)hk->cfg.T_us * 1e-6f;
    float f = 0.0f;
    uint16_t wd;

    ++hk->tick;
    if (hk->rx_fresh) {
        hk->rx_age_ticks = 0;
        hk->rx_fresh = 0;
    } else if (hk->rx_age_ticks < 0xFFFFu) {
        ++hk->rx_age_ticks;
    }
    hk->buttons = buttons;
    hk->x_prev = (hk->tick == 1) ? x : hk->x;
    hk->x = x;
    hk->v_prev = hk->v;
    hk->v = (hk->x - hk->x_prev) / T;
    hk->a = (hk->tick > 2) ? (hk->v - hk->v_prev) / T : 0.0f;
    hk->E_c -= hk->f_out * (hk->x - hk->x_prev); /* eq. 27: work of the held force, absorbed */
    hk->flags &= (uint16_t)~(HK_F_CONTACT | HK_F_CLAMP | HK_F_CUT);

    wd = (hk->mode == HK_MODE_LOCAL)
             ? (uint16_t)((uint32_t)hk->cfg.local_watchdog_ms * 1000u / hk->cfg.T_us)
             : (uint16_t)(hk->cfg.watchdog_us / hk->cfg.T_us);
    if (hk->mode != HK_MODE_IDLE && hk->rx_age_ticks >= wd) {
        /* the link is silent: force off now; still silent fault_ms later, with a force above
           contact_force when it was cut: a latched fault (a pulled cable, not a hiccup) */
        hk->flags |= HK_F_CUT;
        if (hk->cut_ticks == 0) { /* the force in contact: held, or asked for (hand mode) */
            float held = hk->f_out < 0.0f ? -hk->f_out : hk->f_out;
            float asked = hk->f_cmd < 0.0f ? -hk->f_cmd : hk->f_cmd;
            hk->f_at_cut = (hk->mode == HK_MODE_HAND && asked > held) ? asked : held;
        }
        if (hk->cut_ticks < 0xFFFFu) ++hk->cut_ticks;
        if (hk->armed && hk->f_at_cut > hk->cfg.contact_force &&
            (uint32_t)hk->cut_ticks * hk->cfg.T_us >= (uint32_t)hk->cfg.fault_ms * 1000u) {
            hk->fault = HK_FAULT_LINK;
            hk->armed = 0;
        }
        hk->resume = 0;
    } else {
        hk->cut_ticks = 0;
        if (hk->mode == HK_MODE_HAND) f = hk->f_cmd;
        else if (hk->mode == HK_MODE_LOCAL) f = local_wall(hk);
        if (hk->resume < hk->cfg.ramp_ticks) { /* back from a cut or an ARM: ramp up */
            ++hk->resume;
            f *= (float)hk->resume / (float)hk->cfg.ramp_ticks;
        }
    }
    if (hk->fault != HK_FAULT_NONE || !hk->armed) f = 0.0f;
    if (f > hk->cfg.max_force || -f > hk->cfg.max_force) {
        f = f > 0.0f ? hk->cfg.max_force : -hk->cfg.max_force;
        hk->flags |= HK_F_CLAMP;
    }
    hk->f_out = f;
    hk->flags = (uint16_t)((hk->flags & ~(HK_F_FAULT | HK_F_ARMED)) |
                           (hk->fault ? HK_F_FAULT : 0u) | (hk->armed ? HK_F_ARMED : 0u));

    if (hk->spec_pending) {
        hk->spec_pending = 0;
        queue_spec(hk);
    } else if (hk->tick % hk->telemetry_div == 0) {
        queue_state(hk);
    }
    return f;
}
