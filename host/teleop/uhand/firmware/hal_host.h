/*
 * The host platform that the Rust tests link in: a simulated clock, a UART wire that delivers
 * bytes into the receive ring at 115200 baud while the firmware runs, a transmit buffer, and
 * a TWI bus that records every write transaction and answers with injected faults.
 */
#ifndef UH_HAL_HOST_H
#define UH_HAL_HOST_H

#include <stddef.h>
#include <stdint.h>

#include "hal.h"
#include "ring.h"

#define UH_HOST_BAUD 115200u      /* the PC's line rate */
#define UH_HOST_TX_BYTE_US 85u    /* one transmitted byte at the Uno's 117647 baud (U2X, UBRR 16) */
#define UH_HOST_TWI_BIT_US 10u    /* 100 kHz SCL */
#define UH_HOST_TWI_DATA_MAX 32u  /* longest recorded transaction */
#define UH_HOST_RULES 8u

struct uh_twi_record {
    uint64_t t_us;     /* START of the transaction */
    uint64_t t_end_us; /* STOP: when the device applies what it acknowledged */
    uint8_t addr;
    uint8_t len;
    uint8_t acked; /* data bytes the device acknowledged */
    uint8_t result;
    uint8_t data[UH_HOST_TWI_DATA_MAX];
};

/* The next `count` transactions whose first data byte is `reg` (0xFFFF: any) fail with `kind`
   at data byte `at` (for UH_TWI_NACK_DATA; earlier bytes are acknowledged). */
struct uh_twi_rule {
    uint16_t reg;
    uint8_t kind;
    uint8_t at;
    uint32_t count;
};

struct uh_hal {
    uint64_t now_us;
    struct uh_ring rx;
    /* the wire: bytes sent by the PC and not yet received */
    uint8_t *wire;
    size_t wire_head, wire_len, wire_cap;
    uint64_t wire_t0;    /* when the first byte of the current burst started */
    uint64_t wire_done;  /* bytes of the current burst already received */
    uint8_t *tx;
    size_t tx_len, tx_cap;
    struct uh_twi_record *twi;
    size_t twi_len, twi_cap;
    struct uh_twi_rule rules[UH_HOST_RULES];
    int16_t device_addr; /* the address that acknowledges, -1 for an empty bus */
};

/* Moves the clock to `t_us` (never backwards) and delivers the bytes due by then. */
void uh_host_clock_to(struct uh_hal *hal, uint64_t t_us);

#endif
