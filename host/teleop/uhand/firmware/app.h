/*
 * The uHand firmware's application logic: commands to clamped servo pulses on the PCA9685,
 * replies, and the serial watchdog. Portable: hardware only through hal.h.
 */
#ifndef UH_APP_H
#define UH_APP_H

#include <stdint.h>

#include "hal.h"
#include "pca9685.h"
#include "protocol.h"

#define UH_VERSION_MAJOR 1u
#define UH_VERSION_MINOR 0u
#define UH_VERSION_PATCH 0u

#define UH_PULSE_MIN_US 500u  /* 0 degrees */
#define UH_PULSE_MAX_US 2500u /* 180 degrees */

enum uh_wd_state {
    UH_WD_IDLE = 0,    /* no motion command since reset: outputs off */
    UH_WD_ACTIVE = 1,  /* valid frames keep arriving */
    UH_WD_HOLD = 2,    /* timed out, holding the last pulses */
    UH_WD_DETACHED = 3 /* timed out, outputs off */
};

struct uh_config {
    uint8_t min_deg[UH_CHANNELS]; /* servo-side limits, 0..180, min <= max */
    uint8_t max_deg[UH_CHANNELS];
    uint8_t invert_mask;          /* bit n: channel n mounted mirrored (angle -> 180 - angle) */
    uint8_t watchdog_detach;      /* 0: hold on timeout, 1: detach */
    uint16_t watchdog_ms;
    uint32_t osc_hz;              /* PCA9685 oscillator calibration */
    uint16_t pwm_hz;
    uint8_t pca_addr;
};

struct uh_app {
    struct uh_hal *hal;
    struct uh_config cfg;
    struct uh_parser parser;
    struct uh_pca9685 pca;
    uint16_t pulse_us[UH_CHANNELS]; /* servo-side pulses in effect (after direction, clamp) */
    uint8_t out_valid;              /* bit n: channel n's PCA9685 registers hold pulse_us[n] */
    uint8_t wd_state;
    uint32_t last_frame_us;
    uint32_t last_rx_us; /* when the last byte was taken from the ring */
    uint16_t wd_expiries;
    uint16_t clamped; /* channel values changed by clamping */
};

void uh_app_init(struct uh_app *a, struct uh_hal *hal, const struct uh_config *cfg);
/* Feeds one received byte to the parser and runs the commands it completes. */
void uh_app_rx(struct uh_app *a, uint8_t byte);
/* Gives up partial frames after UH_RX_GAP_US of silence; the watchdog check. */
void uh_app_tick(struct uh_app *a);
/* One main-loop pass: drain the receive ring, then tick. */
void uh_app_poll(struct uh_app *a);

#endif
