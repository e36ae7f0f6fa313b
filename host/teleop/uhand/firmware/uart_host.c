#include <stdlib.h>
#include <string.h>

#include "hal_host.h"

uint8_t uh_uart_read(struct uh_hal *hal, uint8_t *byte)
{
    return uh_ring_pop(&hal->rx, byte);
}

void uh_uart_write(struct uh_hal *hal, const uint8_t *data, uint8_t len)
{
    if (hal->tx_len + len > hal->tx_cap) {
        size_t cap = 2u * (hal->tx_len + len);
        uint8_t *grown = realloc(hal->tx, cap);
        if (grown == NULL) {
            abort();
        }
        hal->tx = grown;
        hal->tx_cap = cap;
    }
    memcpy(hal->tx + hal->tx_len, data, len);
    hal->tx_len += len;
    /* polled transmission: the main loop waits for every byte */
    uh_host_clock_to(hal, hal->now_us + (uint64_t)len * UH_HOST_TX_BYTE_US);
}

void uh_uart_stats(struct uh_hal *hal, uint16_t *overflows, uint16_t *line_errors)
{
    *overflows = hal->rx.overflows;
    *line_errors = 0; /* the simulated line has no framing errors */
}
