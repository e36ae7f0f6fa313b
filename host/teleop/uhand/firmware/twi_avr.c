#include <avr/io.h>
#include <util/twi.h>

#include "hal_avr.h"

void uh_avr_twi_init(uint32_t scl_hz)
{
    TWSR = 0; /* prescaler 1 */
    TWBR = (uint8_t)((F_CPU / scl_hz - 16UL) / 2UL); /* 72 for 100 kHz at 16 MHz */
    TWCR = _BV(TWEN);
}

/* Waits for TWINT; 0 on timeout. */
static uint8_t twi_wait(struct uh_hal *hal)
{
    uint32_t t0 = uh_time_us(hal);
    while (!(TWCR & _BV(TWINT))) {
        if (uh_time_us(hal) - t0 > hal->twi_timeout_us) {
            return 0;
        }
    }
    return 1;
}

static uint8_t twi_finish(struct uh_hal *hal, uint8_t result)
{
    uint32_t t0;
    if (result == UH_TWI_BUS_ERROR) {
        TWCR = 0; /* release the bus and reset the unit */
        TWCR = _BV(TWEN);
        return result;
    }
    TWCR = _BV(TWINT) | _BV(TWSTO) | _BV(TWEN);
    t0 = uh_time_us(hal);
    while (TWCR & _BV(TWSTO)) {
        if (uh_time_us(hal) - t0 > hal->twi_timeout_us) {
            TWCR = 0;
            TWCR = _BV(TWEN);
            return UH_TWI_BUS_ERROR;
        }
    }
    return result;
}

uint8_t uh_twi_write(struct uh_hal *hal, uint8_t addr7, const uint8_t *data, uint8_t len)
{
    uint8_t i;
    uint8_t status;
    TWCR = _BV(TWINT) | _BV(TWSTA) | _BV(TWEN);
    if (!twi_wait(hal)) {
        return twi_finish(hal, UH_TWI_BUS_ERROR);
    }
    status = TW_STATUS;
    if (status != TW_START && status != TW_REP_START) {
        return twi_finish(hal, UH_TWI_BUS_ERROR);
    }
    TWDR = (uint8_t)(addr7 << 1); /* SLA+W */
    TWCR = _BV(TWINT) | _BV(TWEN);
    if (!twi_wait(hal)) {
        return twi_finish(hal, UH_TWI_BUS_ERROR);
    }
    status = TW_STATUS;
    if (status == TW_MT_SLA_NACK) {
        return twi_finish(hal, UH_TWI_NACK_ADDR);
    }
    if (status != TW_MT_SLA_ACK) {
        return twi_finish(hal, UH_TWI_BUS_ERROR);
    }
    for (i = 0; i < len; i++) {
        TWDR = data[i];
        TWCR = _BV(TWINT) | _BV(TWEN);
        if (!twi_wait(hal)) {
            return twi_finish(hal, UH_TWI_BUS_ERROR);
        }
        status = TW_STATUS;
        if (status == TW_MT_DATA_NACK) {
            return twi_finish(hal, UH_TWI_NACK_DATA);
        }
        if (status != TW_MT_DATA_ACK) {
            return twi_finish(hal, UH_TWI_BUS_ERROR);
        }
    }
    return twi_finish(hal, UH_TWI_OK);
}
