/*
 * PCA9685 16-channel 12-bit PWM driver (NXP PCA9685 datasheet, rev. 4): prescale from the
 * oscillator frequency with its calibration, LEDn_ON/OFF writes, retries and per-channel faults.
 */
#ifndef UH_PCA9685_H
#define UH_PCA9685_H

#include <stdint.h>

#include "hal.h"

#define UH_PCA_MODE1 0x00u
#define UH_PCA_LED0_ON_L 0x06u
#define UH_PCA_PRE_SCALE 0xFEu

#define UH_PCA_MODE1_RESTART 0x80u
#define UH_PCA_MODE1_AI 0x20u
#define UH_PCA_MODE1_SLEEP 0x10u
#define UH_PCA_FULL_BIT 0x10u /* bit 4 of LEDn_ON_H (full on) and LEDn_OFF_H (full off) */

#define UH_PCA_RETRIES 3u           /* retries after a failed write */
#define UH_PCA_OSC_MIN 20000000UL   /* accepted oscillator calibration range, Hz */
#define UH_PCA_OSC_MAX 30000000UL
#define UH_PCA_PULSE_MAX_US 4000u   /* longest pulse the tick arithmetic takes */
#define UH_PCA_WAKE_US 500u         /* oscillator start-up after clearing SLEEP */

struct uh_pca9685 {
    uint32_t osc_hz; /* calibrated oscillator frequency */
    uint8_t addr;
    uint8_t prescale;
    uint8_t ready;   /* the init sequence went through */
    uint8_t faulted; /* bit n: the last write to channel n failed after all retries */
    uint16_t nacks;  /* failed transactions (every try counts) */
};

/* round(osc / (4096 f)) - 1, limited to the datasheet's 3..255. */
uint8_t uh_pca_prescale(uint32_t osc_hz, uint16_t pwm_hz);

/* round(pulse * osc / (1e6 (prescale + 1))) ticks, pulse limited to UH_PCA_PULSE_MAX_US. */
uint16_t uh_pca_ticks(uint32_t osc_hz, uint8_t prescale, uint16_t pulse_us);

/* Settings only (no bus traffic); `osc_hz` is limited to UH_PCA_OSC_MIN..UH_PCA_OSC_MAX. */
void uh_pca_setup(struct uh_pca9685 *d, uint8_t addr, uint32_t osc_hz, uint16_t pwm_hz);

/* MODE1 <- SLEEP; PRE_SCALE <- prescale; MODE1 <- wake; wait 500 us; MODE1 <- RESTART | AI. */
uint8_t uh_pca_init(struct uh_pca9685 *d, struct uh_hal *hal);

/* LEDn_ON = 0, LEDn_OFF = ticks(pulse); returns an `enum uh_twi_result`. */
uint8_t uh_pca_set_pulse(struct uh_pca9685 *d, struct uh_hal *hal, uint8_t ch, uint16_t pulse_us);

/* LEDn_OFF_H full-off bit: no pulses (the servo is detached). */
uint8_t uh_pca_set_off(struct uh_pca9685 *d, struct uh_hal *hal, uint8_t ch);

#endif
