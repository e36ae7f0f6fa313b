#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "hal_avr.h"

static volatile uint16_t overflows;

ISR(TIMER1_OVF_vect)
{
    overflows++;
}

void uh_avr_time_init(void)
{
    TCCR1A = 0;
    TCCR1B = _BV(CS11) | _BV(CS10); /* F_CPU / 64: 4 us per count at 16 MHz */
    TIMSK1 = _BV(TOIE1);
}

uint32_t uh_time_us(struct uh_hal *hal)
{
    uint16_t count;
    uint16_t high;
    (void)hal;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        count = TCNT1;
        high = overflows;
        if ((TIFR1 & _BV(TOV1)) && count < 0x8000u) {
            high++; /* the overflow happened but its interrupt has not run yet */
        }
    }
    return (((uint32_t)high << 16) | count) * (64UL * 1000000UL / F_CPU);
}

void uh_delay_us(struct uh_hal *hal, uint16_t us)
{
    uint32_t t0 = uh_time_us(hal);
    while (uh_time_us(hal) - t0 < us) {
    }
}
