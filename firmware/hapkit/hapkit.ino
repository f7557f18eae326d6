/*
 * hapkit.ino: the hule_viz device port on a Hapkit 3 (Arduino IDE, board "Arduino Uno").
 *
 * The control loop, frames, watchdog and local wall are hk_core.c; the sensor and motor
 * arithmetic is hk_hw.c (both plain C, in this folder). This file is the hardware layer:
 * MR sensor on A2, motor PWM on D5, direction on D8, a 1 kHz tick from Timer1, frames over
 * Serial at 1,000,000 baud. docs/device_port.md: flashing, calibration, the frames.
 */
#include <Arduino.h>

#include "hk_core.h"
#include "hk_hw.h"

static const uint8_t PWM_PIN = 5;
static const uint8_t DIR_PIN = 8;
static const uint8_t MR_PIN = A2;
static const uint32_t BAUD = 1000000UL;

static hk_t hk;
static hk_hw_t hw;
static volatile uint8_t tick_due = 0;

ISR(TIMER1_COMPA_vect) { tick_due = 1; }

void setup() {
  hk_config_t cfg;
  hk_default_config(&cfg);
  hk_init(&hk, &cfg);
  hk_hw_default(&hw);
  pinMode(PWM_PIN, OUTPUT);
  pinMode(DIR_PIN, OUTPUT);
  analogWrite(PWM_PIN, 0);
  TCCR0B = (TCCR0B & 0xF8) | 0x01;  // Timer0 without prescaler: 62.5 kHz PWM on D5 (as the template)
  Serial.begin(BAUD);
  noInterrupts();
  TCCR1A = 0;  // Timer1 CTC, prescaler 64, 250 counts: 1 kHz
  TCCR1B = (1 << WGM12) | (1 << CS11) | (1 << CS10);
  OCR1A = 249;
  TIMSK1 = (1 << OCIE1A);
  interrupts();
}

void loop() {
  while (Serial.available() > 0) hk_rx_byte(&hk, (uint8_t)Serial.read());
  if (!tick_due) return;
  tick_due = 0;
  float x = hk_hw_position(&hw, (int16_t)analogRead(MR_PIN));
  float f = hk_tick(&hk, x, 0);
  uint8_t dir;
  uint8_t duty = hk_hw_duty(&hw, f, &dir);
  digitalWrite(DIR_PIN, dir ? HIGH : LOW);
  analogWrite(PWM_PIN, duty);
  uint8_t frame[HK_WIRE];
  if (Serial.availableForWrite() >= (int)HK_WIRE) {  // never block the loop on the link
    size_t n = hk_tx(&hk, frame, sizeof(frame));
    if (n > 0) Serial.write(frame, n);
  } else {
    hk_tx(&hk, frame, sizeof(frame));  // drop this tick's frame
  }
}
