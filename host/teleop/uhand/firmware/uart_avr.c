#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "hal_avr.h"
#include "ring.h"

static struct uh_ring rx_ring;
static volatile uint16_t line_errors;

ISR(USART_RX_vect)
{
    uint8_t status = UCSR0A;
    uint8_t b = UDR0;
    if (status & (_BV(FE0) | _BV(DOR0))) {
        line_errors++;
    }
    if (!(status & _BV(FE0))) {
        uh_ring_push(&rx_ring, b);
    }
}

void uh_avr_uart_init(uint32_t baud)
{
    /* U2X: UBRR = round(F_CPU / (8 baud)) - 1 = 16 at 115200, 117647 baud (+2.1 %). */
    uint16_t ubrr = (uint16_t)((F_CPU + 4UL * baud) / (8UL * baud) - 1UL);
    uh_ring_init(&rx_ring);
    UBRR0H = (uint8_t)(ubrr >> 8);
    UBRR0L = (uint8_t)ubrr;
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

uint8_t uh_uart_read(struct uh_hal *hal, uint8_t *byte)
{
    (void)hal;
    return uh_ring_pop(&rx_ring, byte);
}

void uh_uart_write(struct uh_hal *hal, const uint8_t *data, uint8_t len)
{
    uint8_t i;
    (void)hal;
    for (i = 0; i < len; i++) {
        while (!(UCSR0A & _BV(UDRE0))) {
        }
        UDR0 = data[i];
    }
}

void uh_uart_stats(struct uh_hal *hal, uint16_t *overflows, uint16_t *errors)
{
    (void)hal;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        *overflows = rx_ring.overflows;
        *errors = line_errors;
    }
}
