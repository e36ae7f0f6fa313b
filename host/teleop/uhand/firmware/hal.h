/*
 * The hardware the portable firmware sources use: TWI (I2C master writes), the UART and time.
 * Each platform defines `struct uh_hal` and implements these functions: the ATmega328P in
 * `*_avr.c`, the host build that the Rust tests link in `*_host.c`.
 */
#ifndef UH_HAL_H
#define UH_HAL_H

#include <stdint.h>

struct uh_hal;

/* Outcome of one TWI master write transaction. */
enum uh_twi_result {
    UH_TWI_OK = 0,
    UH_TWI_NACK_ADDR = 1, /* no device acknowledged the address */
    UH_TWI_NACK_DATA = 2, /* the device refused a data byte */
    UH_TWI_BUS_ERROR = 3  /* lost arbitration, unexpected status or a stuck bus (timeout) */
};

/* START, SLA+W, `len` data bytes, STOP. Returns an `enum uh_twi_result`. */
uint8_t uh_twi_write(struct uh_hal *hal, uint8_t addr7, const uint8_t *data, uint8_t len);

/* Takes one received byte from the receive ring; returns 1 when there was one. */
uint8_t uh_uart_read(struct uh_hal *hal, uint8_t *byte);

/* Transmits `len` bytes (blocking). */
void uh_uart_write(struct uh_hal *hal, const uint8_t *data, uint8_t len);

/* Bytes dropped because the receive ring was full, and bytes with framing or overrun errors. */
void uh_uart_stats(struct uh_hal *hal, uint16_t *overflows, uint16_t *line_errors);

/* Free-running microsecond clock (wraps after 2^32 us). */
uint32_t uh_time_us(struct uh_hal *hal);

/* Busy-waits `us` microseconds. */
void uh_delay_us(struct uh_hal *hal, uint16_t us);

#endif
