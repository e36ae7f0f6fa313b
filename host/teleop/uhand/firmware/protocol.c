#include "protocol.h"

#include <string.h>

void uh_parser_init(struct uh_parser *p)
{
    memset(p, 0, sizeof *p);
}

int8_t uh_expected_len(uint8_t func)
{
    switch (func) {
    case UH_FUNC_SET_ANGLES:
        return (int8_t)UH_CHANNELS;
    case UH_FUNC_SET_PULSES:
        return (int8_t)(2u * UH_CHANNELS);
    case UH_FUNC_READ_ANGLE:
    case UH_FUNC_PING:
    case UH_FUNC_STATUS:
        return 0;
    default:
        return -1;
    }
}

uint8_t uh_checksum(uint8_t func, const uint8_t *data, uint8_t len)
{
    uint8_t sum = (uint8_t)(func + len);
    uint8_t i;
    for (i = 0; i < len; i++) {
        sum = (uint8_t)(sum + data[i]);
    }
    return (uint8_t)~sum;
}

uint8_t uh_frame_encode(uint8_t *out, uint8_t func, const uint8_t *data, uint8_t len)
{
    out[0] = UH_HEADER0;
    out[1] = UH_HEADER1;
    out[2] = func;
    out[3] = len;
    if (len > 0u) {
        memcpy(out + 4, data, len);
    }
    out[4u + len] = uh_checksum(func, data, len);
    return (uint8_t)(5u + len);
}

static void drop_front(struct uh_parser *p, uint8_t n)
{
    p->qn = (uint8_t)(p->qn - n);
    memmove(p->q, p->q + n, p->qn);
}

/* Consumes whole frames and non-header bytes from the front of the candidate buffer. */
static void scan(struct uh_parser *p, uh_frame_fn on_frame, void *ctx)
{
    while (p->qn > 0u) {
        uint8_t func;
        uint8_t len;
        int8_t expected;
        if (p->q[0] != UH_HEADER0) {
            p->cnt.noise++;
            drop_front(p, 1);
            continue;
        }
        if (p->qn < 2u) {
            return;
        }
        if (p->q[1] != UH_HEADER1) {
            p->cnt.noise++;
            drop_front(p, 1);
            continue;
        }
        if (p->qn < 4u) {
            return;
        }
        func = p->q[2];
        len = p->q[3];
        expected = uh_expected_len(func);
        if (len > UH_MAX_DATA || (expected >= 0 && len != (uint8_t)expected)) {
            p->cnt.bad_length++;
            drop_front(p, 1);
            continue;
        }
        if (p->qn < (uint8_t)(5u + len)) {
            return;
        }
        if (p->q[4u + len] != uh_checksum(func, p->q + 4, len)) {
            p->cnt.bad_checksum++;
            drop_front(p, 1);
            continue;
        }
        if (expected < 0) {
            p->cnt.unknown_func++;
        } else {
            p->cnt.frames++;
            on_frame(ctx, func, p->q + 4, len);
        }
        drop_front(p, (uint8_t)(5u + len));
    }
}

static int8_t hex_value(char c)
{
    if (c >= '0' && c <= '9') {
        return (int8_t)(c - '0');
    }
    if (c >= 'A' && c <= 'F') {
        return (int8_t)(c - 'A' + 10);
    }
    if (c >= 'a' && c <= 'f') {
        return (int8_t)(c - 'a' + 10);
    }
    return -1;
}

/* Parses "P,p1,...,p6*HH" with an optional trailing '\r'; returns 1 and the LE data on success. */
static uint8_t ascii_parse(const char *s, uint8_t n, uint8_t *data)
{
    uint8_t i = 0;
    uint8_t x = 0;
    uint8_t ch;
    int8_t hi;
    int8_t lo;
    if (n > 0u && s[n - 1u] == '\r') {
        n--;
    }
    if (n < 5u || s[0] != 'P' || s[1] != ',') {
        return 0;
    }
    for (i = 0; i < n && s[i] != '*'; i++) {
        x ^= (uint8_t)s[i];
    }
    if (i + 3u != n) {
        return 0;
    }
    hi = hex_value(s[i + 1u]);
    lo = hex_value(s[i + 2u]);
    if (hi < 0 || lo < 0 || (uint8_t)((uint8_t)hi << 4 | (uint8_t)lo) != x) {
        return 0;
    }
    n = i; /* the body ends at '*' */
    i = 2;
    for (ch = 0; ch < UH_CHANNELS; ch++) {
        uint32_t v = 0;
        uint8_t digits = 0;
        while (i < n && s[i] >= '0' && s[i] <= '9') {
            v = v * 10u + (uint32_t)(s[i] - '0');
            digits++;
            i++;
            if (digits > 5u || v > 0xFFFFu) {
                return 0;
            }
        }
        if (digits == 0u) {
            return 0;
        }
        data[2u * ch] = (uint8_t)(v & 0xFFu);
        data[2u * ch + 1u] = (uint8_t)(v >> 8);
        if (ch + 1u < UH_CHANNELS) {
            if (i >= n || s[i] != ',') {
                return 0;
            }
            i++;
        }
    }
    return i == n;
}

static void ascii_byte(struct uh_parser *p, uint8_t b, uh_frame_fn on_frame, void *ctx)
{
    uint8_t data[2u * UH_CHANNELS];
    if (b == '\n') {
        p->ascii_on = 0;
        if (ascii_parse(p->line, p->an, data)) {
            p->cnt.frames++;
            on_frame(ctx, UH_FUNC_SET_PULSES, data, (uint8_t)sizeof data);
        } else {
            p->cnt.ascii_errors++;
        }
        return;
    }
    if (p->an >= UH_ASCII_MAX) {
        p->ascii_on = 0;
        p->cnt.ascii_errors++;
        return;
    }
    p->line[p->an++] = (char)b;
}

void uh_parser_push(struct uh_parser *p, uint8_t byte, uh_frame_fn on_frame, void *ctx)
{
    if (p->ascii_on) {
        if (byte != UH_HEADER0) {
            ascii_byte(p, byte, on_frame, ctx);
            return;
        }
        /* A binary header inside a line ends the line: the binary frame wins. */
        p->ascii_on = 0;
        p->cnt.ascii_errors++;
    } else if (p->qn == 0u && byte == '$') {
        p->ascii_on = 1;
        p->an = 0;
        return;
    }
    p->q[p->qn++] = byte;
    scan(p, on_frame, ctx);
}

void uh_parser_flush(struct uh_parser *p, uh_frame_fn on_frame, void *ctx)
{
    if (p->ascii_on) {
        p->ascii_on = 0;
        p->cnt.ascii_errors++;
    }
    while (p->qn > 0u) {
        p->cnt.truncated++;
        drop_front(p, 1);
        scan(p, on_frame, ctx);
    }
}

uint8_t uh_parser_pending(const struct uh_parser *p)
{
    return p->qn > 0u || p->ascii_on;
}
