/*
 * hk_avr: the Hapkit 3's hardware layer on a bare ATmega328P (no Arduino core), around
 * hk_core.c and hk_hw.c. Build and flash: docs/device_port.md ("Flash a Hapkit").
 *
 * Pins (the Hapkit 3 board, Arduino Uno numbering): MR sensor on A2 (ADC2), motor PWM on
 * D5 (PD5 = OC0B, Timer0 fast PWM at 62.5 kHz), motor direction on D8 (PB0).
 * Timer1 in CTC mode raises the 1 kHz tick; the USART runs at 1 Mbaud (U2X, exact at 16 MHz),
 * received bytes go through a ring buffer filled by the RX interrupt, and the state frame is
 * sent byte by byte from the data-register-empty interrupt.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <stdint.h>

#include "../hk_core.h"
#include "../hk_hw.h"

#define RX_RING 128u

static volatile uint8_t rx_ring[RX_RING];
static volatile uint8_t rx_head, rx_tail;
static volatile uint8_t tx_buf[HK_WIRE];
static volatile uint8_t tx_len, tx_pos;
static volatile uint8_t tick_due;

static hk_t hk;
static hk_hw_t hw;

ISR(USART_RX_vect) {
    uint8_t b = UDR0;
    uint8_t next = (uint8_t)((rx_head + 1u) % RX_RING);
    if (next != rx_tail) {
        rx_ring[rx_head] = b;
        rx_head = next;
    }
}

ISR(USART_UDRE_vect) {
    if (tx_pos < tx_len) {
        UDR0 = tx_buf[tx_pos++];
    } else {
        UCSR0B &= (uint8_t)~(1u << UDRIE0);
    }
}

ISR(TIMER1_COMPA_vect) { tick_due = 1; }

static void hw_init(void) {
    /* USART0: 1 Mbaud, 8N1, RX interrupt */
    UCSR0A = (1u << U2X0);
    UBRR0 = (uint16_t)(F_CPU / (8UL * 1000000UL) - 1UL);
    UCSR0B = (1u << RXEN0) | (1u << TXEN0) | (1u << RXCIE0);
    UCSR0C = (1u << UCSZ01) | (1u << UCSZ00);
    /* Timer1 CTC, prescaler 64: 16 MHz / 64 / 250 = 1 kHz */
    TCCR1A = 0;
    TCCR1B = (1u << WGM12) | (1u << CS11) | (1u << CS10);
    OCR1A = 249;
    TIMSK1 = (1u << OCIE1A);
    /* Timer0 fast PWM on OC0B (PD5), no prescaler: 62.5 kHz */
    DDRD |= (1u << PD5);
    DDRB |= (1u << PB0);
    TCCR0A = (1u << COM0B1) | (1u << WGM01) | (1u << WGM00);
    TCCR0B = (1u << CS00);
    OCR0B = 0;
    /* ADC: AVcc reference, channel 2, prescaler 128 (125 kHz, about 104 us a conversion) */
    ADMUX = (1u << REFS0) | 2u;
    ADCSRA = (1u << ADEN) | (1u << ADPS2) | (1u << ADPS1) | (1u << ADPS0);
}

static int16_t read_mr(void) {
    ADCSRA |= (1u << ADSC);
    while (ADCSRA & (1u << ADSC)) {
    }
    return (int16_t)ADC;
}

static void motor(float force) {
    uint8_t dir;
    uint8_t duty = hk_hw_duty(&hw, force, &dir);
    if (dir) PORTB |= (1u << PB0);
    else PORTB &= (uint8_t)~(1u << PB0);
    OCR0B = duty;
}

static void send_pending(void) {
    if (tx_pos < tx_len) return; /* the previous frame is still going out: skip this one */
    uint8_t buf[HK_WIRE];
    uint8_t n = (uint8_t)hk_tx(&hk, buf, sizeof(buf));
    if (n == 0) return;
    for (uint8_t i = 0; i < n; ++i) tx_buf[i] = buf[i];
    cli();
    tx_len = n;
    tx_pos = 0;
    UCSR0B |= (1u << UDRIE0);
    sei();
}

int main(void) {
    hk_config_t cfg;
    hk_default_config(&cfg);
    hk_init(&hk, &cfg);
    hk_hw_default(&hw);
    hw_init();
    sei();
    for (;;) {
        while (rx_tail != rx_head) {
            hk_rx_byte(&hk, rx_ring[rx_tail]);
            rx_tail = (uint8_t)((rx_tail + 1u) % RX_RING);
        }
        if (!tick_due) continue;
        tick_due = 0;
        float x = hk_hw_position(&hw, read_mr());
        motor(hk_tick(&hk, x, 0));
        send_pending();
    }
}
