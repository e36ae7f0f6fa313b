/*
 * The host build's entry points (called from Rust through FFI): one heap-allocated firmware
 * instance per call of uh_host_create, so tests can run many at once.
 */
#include <stdlib.h>
#include <string.h>

#include "app.h"
#include "hal_host.h"

#define UH_HOST_POLL_US 100u /* idle main-loop passes are simulated this far apart */

struct uh_host {
    struct uh_hal hal;
    struct uh_app app;
};

struct uh_host *uh_host_create(int16_t device_addr)
{
    struct uh_host *h = calloc(1, sizeof *h);
    if (h == NULL) {
        return NULL;
    }
    uh_ring_init(&h->hal.rx);
    h->hal.device_addr = device_addr;
    return h;
}

void uh_host_destroy(struct uh_host *h)
{
    if (h == NULL) {
        return;
    }
    free(h->hal.wire);
    free(h->hal.tx);
    free(h->hal.twi);
    free(h);
}

uint8_t uh_host_inject(struct uh_host *h, uint16_t reg, uint8_t kind, uint8_t at, uint32_t count)
{
    size_t i;
    for (i = 0; i < UH_HOST_RULES; i++) {
        struct uh_twi_rule *r = &h->hal.rules[i];
        if (r->count == 0u) {
            r->reg = reg;
            r->kind = kind;
            r->at = at;
            r->count = count;
            return 1;
        }
    }
    return 0;
}

void uh_host_boot(struct uh_host *h, const uint8_t *min_deg, const uint8_t *max_deg, uint8_t invert_mask,
                  uint8_t watchdog_detach, uint16_t watchdog_ms, uint32_t osc_hz, uint16_t pwm_hz,
                  uint8_t pca_addr)
{
    struct uh_config cfg;
    memcpy(cfg.min_deg, min_deg, UH_CHANNELS);
    memcpy(cfg.max_deg, max_deg, UH_CHANNELS);
    cfg.invert_mask = invert_mask;
    cfg.watchdog_detach = watchdog_detach;
    cfg.watchdog_ms = watchdog_ms;
    cfg.osc_hz = osc_hz;
    cfg.pwm_hz = pwm_hz;
    cfg.pca_addr = pca_addr;
    uh_app_init(&h->app, &h->hal, &cfg);
}

void uh_host_send(struct uh_host *h, const uint8_t *data, size_t len)
{
    struct uh_hal *hal = &h->hal;
    if (hal->wire_len == 0u) {
        hal->wire_head = 0;
        hal->wire_t0 = hal->now_us;
        hal->wire_done = 0;
    } else if (hal->wire_head > 0u) {
        memmove(hal->wire, hal->wire + hal->wire_head, hal->wire_len);
        hal->wire_head = 0;
    }
    if (hal->wire_len + len > hal->wire_cap) {
        size_t cap = 2u * (hal->wire_len + len);
        uint8_t *grown = realloc(hal->wire, cap);
        if (grown == NULL) {
            abort();
        }
        hal->wire = grown;
        hal->wire_cap = cap;
    }
    memcpy(hal->wire + hal->wire_len, data, len);
    hal->wire_len += len;
}

void uh_host_run_until(struct uh_host *h, uint64_t t_us)
{
    for (;;) {
        uint64_t next;
        uh_app_poll(&h->app);
        if (h->hal.now_us >= t_us) {
            return;
        }
        next = h->hal.now_us + UH_HOST_POLL_US;
        uh_host_clock_to(&h->hal, next < t_us ? next : t_us);
    }
}

uint64_t uh_host_now(const struct uh_host *h)
{
    return h->hal.now_us;
}

size_t uh_host_tx_take(struct uh_host *h, uint8_t *out, size_t cap)
{
    size_t n = h->hal.tx_len < cap ? h->hal.tx_len : cap;
    memcpy(out, h->hal.tx, n);
    memmove(h->hal.tx, h->hal.tx + n, h->hal.tx_len - n);
    h->hal.tx_len -= n;
    return n;
}

size_t uh_host_twi_count(const struct uh_host *h)
{
    return h->hal.twi_len;
}

const struct uh_twi_record *uh_host_twi_records(const struct uh_host *h)
{
    return h->hal.twi;
}

void uh_host_twi_clear(struct uh_host *h)
{
    h->hal.twi_len = 0;
}

/* The parser alone, for checking the Rust decoder against it. */
struct uh_parser *uh_host_parser_create(void)
{
    struct uh_parser *p = malloc(sizeof *p);
    if (p != NULL) {
        uh_parser_init(p);
    }
    return p;
}

void uh_host_parser_destroy(struct uh_parser *p)
{
    free(p);
}

struct frame_sink {
    uint8_t *out;
    size_t cap;
    size_t len;
};

static void collect(void *ctx, uint8_t func, const uint8_t *data, uint8_t len)
{
    struct frame_sink *s = ctx;
    if (s->len + 2u + len <= s->cap) {
        s->out[s->len] = func;
        s->out[s->len + 1u] = len;
        memcpy(s->out + s->len + 2u, data, len);
        s->len += 2u + len;
    }
}

/* Feeds one byte; writes each frame it completes as func, len, data to `out` and returns the
   number of bytes written; frames that do not fit in `cap` are lost, and one byte completes
   at most UH_FRAME_MAX bytes of frames (func, len and data are shorter than the frames). */
size_t uh_host_parser_push(struct uh_parser *p, uint8_t byte, uint8_t *out, size_t cap)
{
    struct frame_sink s;
    s.out = out;
    s.cap = cap;
    s.len = 0;
    uh_parser_push(p, byte, collect, &s);
    return s.len;
}

size_t uh_host_parser_flush(struct uh_parser *p, uint8_t *out, size_t cap)
{
    struct frame_sink s;
    s.out = out;
    s.cap = cap;
    s.len = 0;
    uh_parser_flush(p, collect, &s);
    return s.len;
}

void uh_host_parser_counters(const struct uh_parser *p, uint16_t *out)
{
    out[0] = p->cnt.frames;
    out[1] = p->cnt.bad_checksum;
    out[2] = p->cnt.bad_length;
    out[3] = p->cnt.unknown_func;
    out[4] = p->cnt.noise;
    out[5] = p->cnt.ascii_errors;
    out[6] = p->cnt.truncated;
}
