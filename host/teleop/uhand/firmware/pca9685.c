#include "pca9685.h"

uint8_t uh_pca_prescale(uint32_t osc_hz, uint16_t pwm_hz)
{
    uint32_t div = 4096UL * (uint32_t)pwm_hz;
    uint32_t p1;
    if (pwm_hz == 0u) {
        return 255u;
    }
    p1 = (osc_hz + div / 2u) / div; /* round(osc / (4096 f)) */
    if (p1 < 4u) {
        return 3u;
    }
    if (p1 > 256u) {
        return 255u;
    }
    return (uint8_t)(p1 - 1u);
}

uint16_t uh_pca_ticks(uint32_t osc_hz, uint8_t prescale, uint16_t pulse_us)
{
    /* Oscillator in 100 Hz units keeps pulse * osc inside 32 bits (4000 * 300000 < 2^32). */
    uint32_t osc_100 = (osc_hz + 50u) / 100u;
    uint32_t div = 10000UL * ((uint32_t)prescale + 1u);
    uint32_t ticks;
    if (pulse_us > UH_PCA_PULSE_MAX_US) {
        pulse_us = UH_PCA_PULSE_MAX_US;
    }
    ticks = ((uint32_t)pulse_us * osc_100 + div / 2u) / div;
    return ticks > 4095u ? 4095u : (uint16_t)ticks;
}

void uh_pca_setup(struct uh_pca9685 *d, uint8_t addr, uint32_t osc_hz, uint16_t pwm_hz)
{
    if (osc_hz < UH_PCA_OSC_MIN) {
        osc_hz = UH_PCA_OSC_MIN;
    }
    if (osc_hz > UH_PCA_OSC_MAX) {
        osc_hz = UH_PCA_OSC_MAX;
    }
    d->osc_hz = osc_hz;
    d->addr = addr;
    d->prescale = uh_pca_prescale(osc_hz, pwm_hz);
    d->ready = 0;
    d->faulted = 0;
    d->nacks = 0;
}

/* One write, tried 1 + UH_PCA_RETRIES times. */
static uint8_t write_retry(struct uh_pca9685 *d, struct uh_hal *hal, const uint8_t *data, uint8_t len)
{
    uint8_t attempt;
    uint8_t r = UH_TWI_OK;
    for (attempt = 0; attempt <= UH_PCA_RETRIES; attempt++) {
        r = uh_twi_write(hal, d->addr, data, len);
        if (r == UH_TWI_OK) {
            return r;
        }
        d->nacks++;
    }
    return r;
}

static uint8_t write_reg(struct uh_pca9685 *d, struct uh_hal *hal, uint8_t reg, uint8_t value)
{
    uint8_t buf[2];
    buf[0] = reg;
    buf[1] = value;
    return write_retry(d, hal, buf, 2);
}

uint8_t uh_pca_init(struct uh_pca9685 *d, struct uh_hal *hal)
{
    uint8_t r;
    d->ready = 0;
    r = write_reg(d, hal, UH_PCA_MODE1, UH_PCA_MODE1_SLEEP);
    if (r == UH_TWI_OK) {
        r = write_reg(d, hal, UH_PCA_PRE_SCALE, d->prescale);
    }
    if (r == UH_TWI_OK) {
        r = write_reg(d, hal, UH_PCA_MODE1, 0x00u);
    }
    if (r == UH_TWI_OK) {
        uh_delay_us(hal, UH_PCA_WAKE_US);
        r = write_reg(d, hal, UH_PCA_MODE1, UH_PCA_MODE1_RESTART | UH_PCA_MODE1_AI);
    }
    d->ready = r == UH_TWI_OK;
    return r;
}

static uint8_t write_channel(struct uh_pca9685 *d, struct uh_hal *hal, uint8_t ch, uint8_t off_l, uint8_t off_h)
{
    uint8_t buf[5];
    uint8_t r;
    uint8_t bit = (uint8_t)(1u << ch);
    buf[0] = (uint8_t)(UH_PCA_LED0_ON_L + 4u * ch);
    buf[1] = 0;
    buf[2] = 0;
    buf[3] = off_l;
    buf[4] = off_h;
    r = write_retry(d, hal, buf, 5);
    if (r == UH_TWI_OK) {
        d->faulted &= (uint8_t)~bit;
    } else {
        d->faulted |= bit;
    }
    return r;
}

uint8_t uh_pca_set_pulse(struct uh_pca9685 *d, struct uh_hal *hal, uint8_t ch, uint16_t pulse_us)
{
    uint16_t ticks = uh_pca_ticks(d->osc_hz, d->prescale, pulse_us);
    return write_channel(d, hal, ch, (uint8_t)(ticks & 0xFFu), (uint8_t)(ticks >> 8));
}

uint8_t uh_pca_set_off(struct uh_pca9685 *d, struct uh_hal *hal, uint8_t ch)
{
    return write_channel(d, hal, ch, 0, UH_PCA_FULL_BIT);
}
