/*
 * Single-producer single-consumer byte ring: the UART receive interrupt pushes, the main loop
 * pops. Indices are free-running 8-bit counters (one byte: atomic on the AVR).
 */
#ifndef UH_RING_H
#define UH_RING_H

#include <stdint.h>

#define UH_RING_SIZE 64u /* a power of two, at most 128 */

struct uh_ring {
    volatile uint8_t head;       /* written by the producer only */
    volatile uint8_t tail;       /* written by the consumer only */
    volatile uint16_t overflows; /* bytes dropped while full (producer only) */
    volatile uint8_t buf[UH_RING_SIZE];
};

void uh_ring_init(struct uh_ring *r);
/* Stores `b`; returns 0 and counts an overflow when the ring is full. */
uint8_t uh_ring_push(struct uh_ring *r, uint8_t b);
/* Takes the oldest byte; returns 0 when the ring is empty. */
uint8_t uh_ring_pop(struct uh_ring *r, uint8_t *b);

#endif
