#include "app.h"

#include <string.h>

static uint16_t deg_to_us(uint8_t deg)
{
    if (deg > 180u) {
        deg = 180u;
    }
    return (uint16_t)(UH_PULSE_MIN_US + ((uint32_t)deg * 2000u + 90u) / 180u);
}

static uint8_t us_to_deg(uint16_t us)
{
    return (uint8_t)(((uint32_t)(us - UH_PULSE_MIN_US) * 180u + 1000u) / 2000u);
}

static void put_u16(uint8_t *out, uint16_t v)
{
    out[0] = (uint8_t)(v & 0xFFu);
    out[1] = (uint8_t)(v >> 8);
}

static void reply(struct uh_app *a, uint8_t func, const uint8_t *data, uint8_t len)
{
    uint8_t frame[UH_REPLY_MAX];
    uint8_t n = uh_frame_encode(frame, func, data, len);
    uh_uart_write(a->hal, frame, n);
}

static void write_outputs(struct uh_app *a, const uint16_t *target)
{
    uint8_t ch;
    if (!a->pca.ready && uh_pca_init(&a->pca, a->hal) != UH_TWI_OK) {
        return;
    }
    for (ch = 0; ch < UH_CHANNELS; ch++) {
        uint8_t bit = (uint8_t)(1u << ch);
        if ((a->out_valid & bit) && a->pulse_us[ch] == target[ch]) {
            continue;
        }
        a->pulse_us[ch] = target[ch];
        if (uh_pca_set_pulse(&a->pca, a->hal, ch, target[ch]) == UH_TWI_OK) {
            a->out_valid |= bit;
        } else {
            a->out_valid &= (uint8_t)~bit;
        }
    }
}

/* Logical pulses (the PC's convention) to clamped servo-side pulses, then out. */
static void command(struct uh_app *a, const uint16_t *logical)
{
    uint16_t target[UH_CHANNELS];
    uint8_t ch;
    for (ch = 0; ch < UH_CHANNELS; ch++) {
        uint16_t p = logical[ch];
        uint16_t lo = deg_to_us(a->cfg.min_deg[ch]);
        uint16_t hi = deg_to_us(a->cfg.max_deg[ch]);
        uint16_t q;
        if (p < UH_PULSE_MIN_US) {
            p = UH_PULSE_MIN_US;
        }
        if (p > UH_PULSE_MAX_US) {
            p = UH_PULSE_MAX_US;
        }
        if (a->cfg.invert_mask & (1u << ch)) {
            p = (uint16_t)(UH_PULSE_MIN_US + UH_PULSE_MAX_US - p);
        }
        q = p < lo ? lo : (p > hi ? hi : p);
        if (q != p || logical[ch] < UH_PULSE_MIN_US || logical[ch] > UH_PULSE_MAX_US) {
            a->clamped++;
        }
        target[ch] = q;
    }
    a->wd_state = UH_WD_ACTIVE;
    write_outputs(a, target);
}

static void status_reply(struct uh_app *a)
{
    uint8_t d[UH_STATUS_LEN];
    uint16_t overflows;
    uint16_t line_errors;
    const struct uh_rx_counters *c = &a->parser.cnt;
    uh_uart_stats(a->hal, &overflows, &line_errors);
    d[0] = UH_VERSION_MAJOR;
    d[1] = UH_VERSION_MINOR;
    d[2] = UH_VERSION_PATCH;
    d[3] = a->wd_state;
    d[4] = (uint8_t)((a->cfg.watchdog_detach ? 1u : 0u) | (a->pca.ready ? 2u : 0u));
    d[5] = a->pca.faulted;
    put_u16(d + 6, c->frames);
    put_u16(d + 8, c->bad_checksum);
    put_u16(d + 10, c->bad_length);
    put_u16(d + 12, c->unknown_func);
    put_u16(d + 14, c->noise);
    put_u16(d + 16, c->ascii_errors);
    put_u16(d + 18, c->truncated);
    put_u16(d + 20, overflows);
    put_u16(d + 22, line_errors);
    put_u16(d + 24, a->pca.nacks);
    put_u16(d + 26, a->wd_expiries);
    put_u16(d + 28, a->clamped);
    reply(a, UH_FUNC_STATUS, d, UH_STATUS_LEN);
}

static void on_frame(void *ctx, uint8_t func, const uint8_t *data, uint8_t len)
{
    struct uh_app *a = (struct uh_app *)ctx;
    uint16_t pulses[UH_CHANNELS];
    uint8_t out[UH_CHANNELS];
    uint8_t ch;
    (void)len; /* the parser checked it against the function */
    a->last_frame_us = uh_time_us(a->hal);
    switch (func) {
    case UH_FUNC_SET_PULSES:
        for (ch = 0; ch < UH_CHANNELS; ch++) {
            pulses[ch] = (uint16_t)(data[2u * ch] | (uint16_t)data[2u * ch + 1u] << 8);
        }
        command(a, pulses);
        break;
    case UH_FUNC_SET_ANGLES:
        for (ch = 0; ch < UH_CHANNELS; ch++) {
            pulses[ch] = deg_to_us(data[ch]);
        }
        command(a, pulses);
        break;
    case UH_FUNC_READ_ANGLE:
        for (ch = 0; ch < UH_CHANNELS; ch++) {
            uint16_t p = a->pulse_us[ch];
            if (a->cfg.invert_mask & (1u << ch)) {
                p = (uint16_t)(UH_PULSE_MIN_US + UH_PULSE_MAX_US - p);
            }
            out[ch] = us_to_deg(p);
        }
        reply(a, UH_FUNC_READ_ANGLE, out, UH_CHANNELS);
        break;
    case UH_FUNC_PING:
        out[0] = UH_VERSION_MAJOR;
        out[1] = UH_VERSION_MINOR;
        out[2] = UH_VERSION_PATCH;
        reply(a, UH_FUNC_PING, out, UH_PING_LEN);
        break;
    default: /* UH_FUNC_STATUS: the parser passes known functions only */
        status_reply(a);
        break;
    }
}

void uh_app_init(struct uh_app *a, struct uh_hal *hal, const struct uh_config *cfg)
{
    uint8_t ch;
    memset(a, 0, sizeof *a);
    a->hal = hal;
    a->cfg = *cfg;
    for (ch = 0; ch < UH_CHANNELS; ch++) {
        if (a->cfg.max_deg[ch] > 180u) {
            a->cfg.max_deg[ch] = 180u;
        }
        if (a->cfg.min_deg[ch] > a->cfg.max_deg[ch]) {
            a->cfg.min_deg[ch] = a->cfg.max_deg[ch];
        }
        a->pulse_us[ch] = (UH_PULSE_MIN_US + UH_PULSE_MAX_US) / 2u;
    }
    uh_parser_init(&a->parser);
    uh_pca_setup(&a->pca, cfg->pca_addr, cfg->osc_hz, cfg->pwm_hz);
    uh_pca_init(&a->pca, hal);
    a->wd_state = UH_WD_IDLE;
    a->last_frame_us = uh_time_us(hal);
    a->last_rx_us = a->last_frame_us;
}

void uh_app_rx(struct uh_app *a, uint8_t byte)
{
    a->last_rx_us = uh_time_us(a->hal);
    uh_parser_push(&a->parser, byte, on_frame, a);
}

void uh_app_tick(struct uh_app *a)
{
    uint8_t ch;
    uint32_t now = uh_time_us(a->hal);
    uint32_t idle = now - a->last_frame_us;
    if (uh_parser_pending(&a->parser) && now - a->last_rx_us >= UH_RX_GAP_US) {
        uh_parser_flush(&a->parser, on_frame, a);
    }
    if (a->wd_state != UH_WD_ACTIVE || idle < (uint32_t)a->cfg.watchdog_ms * 1000u) {
        return;
    }
    a->wd_expiries++;
    if (!a->cfg.watchdog_detach) {
        a->wd_state = UH_WD_HOLD;
        return;
    }
    a->wd_state = UH_WD_DETACHED;
    for (ch = 0; ch < UH_CHANNELS; ch++) {
        uh_pca_set_off(&a->pca, a->hal, ch);
    }
    a->out_valid = 0;
}

void uh_app_poll(struct uh_app *a)
{
    uint8_t b;
    while (uh_uart_read(a->hal, &b)) {
        uh_app_rx(a, b);
    }
    uh_app_tick(a);
}
