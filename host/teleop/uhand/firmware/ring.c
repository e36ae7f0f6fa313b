#include "ring.h"

void uh_ring_init(struct uh_ring *r)
{
    r->head = 0;
    r->tail = 0;
    r->overflows = 0;
}

uint8_t uh_ring_push(struct uh_ring *r, uint8_t b)
{
    uint8_t head = r->head;
    if ((uint8_t)(head - r->tail) >= UH_RING_SIZE) {
        r->overflows++;
        return 0;
    }
    r->buf[head & (UH_RING_SIZE - 1u)] = b;
    r->head = (uint8_t)(head + 1u);
    return 1;
}

uint8_t uh_ring_pop(struct uh_ring *r, uint8_t *b)
{
    uint8_t tail = r->tail;
    if (tail == r->head) {
        return 0;
    }
    *b = r->buf[tail & (UH_RING_SIZE - 1u)];
    r->tail = (uint8_t)(tail + 1u);
    return 1;
}
