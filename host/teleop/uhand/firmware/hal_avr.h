/* The ATmega328P platform: `struct uh_hal` and the peripheral set-up. */
#ifndef UH_HAL_AVR_H
#define UH_HAL_AVR_H

#include <stdint.h>

#include "hal.h"

struct uh_hal {
    uint16_t twi_timeout_us;
};

/* Timer1, prescaler 64: 4 us resolution, overflow interrupt extends it to 32 bits. */
void uh_avr_time_init(void);
/* USART0 8N1 with U2X, receive interrupt into the ring. */
void uh_avr_uart_init(uint32_t baud);
/* TWI master at `scl_hz`. */
void uh_avr_twi_init(uint32_t scl_hz);

#endif
