/*
 * hk_core: the Hapkit device port's firmware core in plain C (no hardware access).
 *
 * One 1 kHz control tick (hk_tick), the byte-stream receiver (hk_rx_byte), and the frame
 * transmitter (hk_tx). The same file builds for the ATmega328P (hapkit.ino, baremetal/) and
 * natively into the simulated device (firmware/sim/). docs/device_port.md describes the frames.
 *
 * Frame (40 bytes before COBS, little-endian):
 *   magic u8 (0xA5) | type u8 | seq u16 | echo u16 | payload 32 bytes | crc16 u16
 * crc16 = CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over the 38 bytes before it.
 * On the wire: COBS-encoded (41 bytes) and a 0x00 delimiter: 42 bytes.
 *
 * Units: metres, seconds, newtons, joules (SI), device time in microseconds.
 */
#ifndef HK_CORE_H
#define HK_CORE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define HK_MAGIC 0xA5u
#define HK_PAYLOAD 32u
#define HK_RAW 40u  /* magic, type, seq, echo, payload, crc */
#define HK_WIRE 42u /* COBS overhead byte + raw + 0x00 delimiter */
#define HK_VERSION 1u

/* frame types: host -> device below 0x80, device -> host above */
enum {
    HK_T_FORCE = 0x01, /* hand mode: f32 force [N] */
    HK_T_WALL = 0x02,  /* local mode: f32 x_e, k_e, b_e, m_d, f_max; i8 normal; u8 telemetry_div */
    HK_T_ARM = 0x03,   /* clear a latched fault */
    HK_T_HELLO = 0x04, /* ask for the spec frame */
    HK_T_IDLE = 0x05,  /* keep-alive, no force */
    HK_T_STATE = 0x81,
    HK_T_SPEC = 0x82
};

enum { HK_MODE_IDLE = 0, HK_MODE_HAND = 1, HK_MODE_LOCAL = 2 };

/* state flags */
#define HK_F_CUT 0x0001u     /* the watchdog holds the force at zero */
#define HK_F_FAULT 0x0002u   /* a latched fault: zero force until an ARM frame */
#define HK_F_CONTACT 0x0004u /* local mode: inside the wall */
#define HK_F_CLAMP 0x0008u   /* the force was clamped to the device's limit this tick */
#define HK_F_ARMED 0x0010u   /* an ARM frame was received and no fault since */

/* fault codes */
enum { HK_FAULT_NONE = 0, HK_FAULT_LINK = 1 };

typedef struct {
    float max_force;          /* N */
    float max_stiffness;      /* N/m, for a 1 kHz loop */
    float max_damping;        /* N s/m */
    float max_mass;           /* kg (varying virtual mass m_d) */
    float ws_min, ws_max;     /* workspace [m] (reported in the spec) */
    float resolution;         /* encoder step at the handle [m] */
    float contact_force;      /* N: a cut above this that lasts fault_ms latches a fault */
    uint16_t T_us;            /* control period [us] */
    uint16_t watchdog_us;     /* hand mode: force off after this long without a frame */
    uint16_t local_watchdog_ms; /* local mode: the wall is dropped after this long */
    uint16_t fault_ms;        /* a cut in contact that lasts this long latches a fault */
    uint8_t ramp_ticks;       /* after a cut or an ARM the force ramps up over this many ticks */
    uint8_t dof;
} hk_config_t;

typedef struct {
    hk_config_t cfg;
    /* receiver */
    uint8_t rx_buf[HK_WIRE];
    uint8_t rx_len;
    uint8_t rx_skip;         /* more bytes than a frame since the last delimiter */
    uint8_t rx_fresh;        /* a valid frame arrived since the last tick */
    uint16_t rx_seq;         /* seq of the last valid host frame (echoed) */
    uint16_t rx_age_ticks;   /* ticks since that frame was taken in */
    uint16_t n_bad;          /* frames dropped (CRC, length, magic), wrapping */
    uint16_t n_ok;           /* valid frames, wrapping */
    /* mode and safety */
    uint8_t mode;
    uint8_t armed;
    uint8_t fault;
    uint8_t spec_pending;
    uint16_t flags;
    float f_cmd;             /* hand mode command [N] */
    float x_e, k_e, b_e, m_d, f_max; /* local wall [m, N/m, N s/m, kg, N] */
    int8_t normal;           /* +1: the wall fills x > x_e; -1: x < x_e */
    uint8_t telemetry_div;   /* local mode: a state frame every this many ticks */
    /* control state */
    uint32_t tick;
    float x, x_prev, v, v_prev, a; /* m, m/s, m/s^2 (backward differences) */
    float f_out;             /* force held for the current period [N] */
    float f_at_cut;          /* |force| held or, in hand mode, asked for at the cut [N] */
    uint16_t cut_ticks;      /* ticks the watchdog has held the force at zero */
    uint8_t resume;          /* ticks since the force came back (ramp) */
    float E_c;               /* energy the rendered force absorbed at the handle [J] (eq. 27) */
    uint8_t buttons;
    /* transmitter */
    uint16_t tx_seq;
    uint8_t tx_len;
    uint8_t tx_buf[HK_WIRE];
} hk_t;

void hk_default_config(hk_config_t *cfg);
void hk_init(hk_t *hk, const hk_config_t *cfg);
void hk_rx_byte(hk_t *hk, uint8_t b);
void hk_rx(hk_t *hk, const uint8_t *buf, size_t n);
float hk_tick(hk_t *hk, float x, uint8_t buttons);
size_t hk_tx(hk_t *hk, uint8_t *out, size_t cap);

/* building blocks, exported for the host's cross-checks */
uint16_t hk_crc16(const uint8_t *data, size_t n);
size_t hk_cobs_encode(const uint8_t *in, size_t n, uint8_t *out);
size_t hk_cobs_decode(const uint8_t *in, size_t n, uint8_t *out, size_t cap);
size_t hk_sizeof(void);
size_t hk_config_sizeof(void);

#ifdef __cplusplus
}
#endif

#endif /* HK_CORE_H */
