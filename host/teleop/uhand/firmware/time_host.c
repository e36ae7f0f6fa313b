#include "hal_host.h"

/* Time at which byte `k` (0-based) of a burst that started at `t0` has been received. */
static uint64_t byte_due(uint64_t t0, uint64_t k)
{
    return t0 + ((k + 1u) * 10000000u + UH_HOST_BAUD - 1u) / UH_HOST_BAUD;
}

void uh_host_clock_to(struct uh_hal *hal, uint64_t t_us)
{
    if (t_us > hal->now_us) {
        hal->now_us = t_us;
    }
    while (hal->wire_len > 0u && byte_due(hal->wire_t0, hal->wire_done) <= hal->now_us) {
        uh_ring_push(&hal->rx, hal->wire[hal->wire_head]);
        hal->wire_head++;
        hal->wire_len--;
        hal->wire_done++;
    }
}

uint32_t uh_time_us(struct uh_hal *hal)
{
    return (uint32_t)hal->now_us;
}

void uh_delay_us(struct uh_hal *hal, uint16_t us)
{
    uh_host_clock_to(hal, hal->now_us + us);
}
