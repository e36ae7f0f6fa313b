#include <stdlib.h>
#include <string.h>

#include "hal_host.h"

static uint8_t apply_rules(struct uh_hal *hal, const uint8_t *data, uint8_t len, uint8_t *at)
{
    size_t i;
    for (i = 0; i < UH_HOST_RULES; i++) {
        struct uh_twi_rule *r = &hal->rules[i];
        if (r->count == 0u || (r->reg != 0xFFFFu && (len == 0u || data[0] != r->reg))) {
            continue;
        }
        if (r->count != UINT32_MAX) {
            r->count--;
        }
        *at = r->at < len ? r->at : (uint8_t)(len > 0u ? len - 1u : 0u);
        return r->kind;
    }
    return UH_TWI_OK;
}

uint8_t uh_twi_write(struct uh_hal *hal, uint8_t addr7, const uint8_t *data, uint8_t len)
{
    struct uh_twi_record *rec;
    uint8_t at = 0;
    uint8_t result;
    uint64_t bits;
    if (hal->twi_len == hal->twi_cap) {
        size_t cap = hal->twi_cap ? 2u * hal->twi_cap : 64u;
        struct uh_twi_record *grown = realloc(hal->twi, cap * sizeof *grown);
        if (grown == NULL) {
            abort();
        }
        hal->twi = grown;
        hal->twi_cap = cap;
    }
    if (hal->device_addr != (int16_t)addr7) {
        result = UH_TWI_NACK_ADDR;
    } else {
        result = apply_rules(hal, data, len, &at);
    }
    rec = &hal->twi[hal->twi_len++];
    memset(rec, 0, sizeof *rec);
    rec->t_us = hal->now_us;
    rec->addr = addr7;
    rec->len = len > UH_HOST_TWI_DATA_MAX ? UH_HOST_TWI_DATA_MAX : len;
    rec->result = result;
    memcpy(rec->data, data, rec->len);
    switch (result) {
    case UH_TWI_OK:
        rec->acked = len;
        bits = 2u + 9u * (1u + (uint64_t)len); /* START, address, data, STOP */
        break;
    case UH_TWI_NACK_DATA:
        rec->acked = at;
        bits = 2u + 9u * (2u + (uint64_t)at);
        break;
    default: /* the address was not acknowledged, or the bus failed at the address */
        rec->acked = 0;
        bits = 2u + 9u;
        break;
    }
    uh_host_clock_to(hal, hal->now_us + bits * UH_HOST_TWI_BIT_US);
    rec->t_end_us = hal->now_us;
    return result;
}
