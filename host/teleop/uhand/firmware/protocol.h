/*
 * The PC <-> uHand serial protocol (115200 8N1) and its byte-wise frame parser.
 *
 * Binary frame: AA 77 | func | len | data[len] | chk, chk = (~(func + len + sum(data))) & 0xFF.
 * ASCII debug line: "$P,p1,p2,p3,p4,p5,p6*HH\r\n" (pulse widths in microseconds, HH the
 * hexadecimal XOR of the characters between '$' and '*'), taken as a SET_PULSES command.
 * docs/teleop/uhand.md, section "Serial protocol", has the table.
 */
#ifndef UH_PROTOCOL_H
#define UH_PROTOCOL_H

#include <stdint.h>

#define UH_HEADER0 0xAAu
#define UH_HEADER1 0x77u

#define UH_FUNC_SET_ANGLES 0x01u /* 6 x u8 degrees */
#define UH_FUNC_SET_PULSES 0x02u /* 6 x u16 LE microseconds */
#define UH_FUNC_READ_ANGLE 0x11u /* reply: 6 x u8 degrees */
#define UH_FUNC_PING 0x20u       /* reply: version (3 bytes) */
#define UH_FUNC_STATUS 0x21u     /* reply: UH_STATUS_LEN bytes */

#define UH_CHANNELS 6u
#define UH_MAX_DATA 16u                 /* longest data field the parser accepts */
#define UH_FRAME_MAX (5u + UH_MAX_DATA) /* header, func, len, data, chk */
#define UH_ASCII_MAX 48u                /* characters after '$' up to and excluding '\n' */
#define UH_RX_GAP_US 5000u              /* a silence this long ends a partial frame or line */

#define UH_PING_LEN 3u
#define UH_STATUS_LEN 30u
#define UH_REPLY_MAX (5u + UH_STATUS_LEN)

/* Receive counters (wrapping 16-bit). */
struct uh_rx_counters {
    uint16_t frames;       /* valid frames of a known function (binary and ASCII) */
    uint16_t bad_checksum; /* candidate frames whose checksum did not match */
    uint16_t bad_length;   /* candidate frames whose length does not fit the function */
    uint16_t unknown_func; /* well-formed frames of an unknown function (ignored) */
    uint16_t noise;        /* bytes skipped while hunting for the header */
    uint16_t ascii_errors; /* ASCII lines that were malformed, too long or mis-checksummed */
    uint16_t truncated;    /* partial candidates given up after a silence (uh_parser_flush) */
};

typedef void (*uh_frame_fn)(void *ctx, uint8_t func, const uint8_t *data, uint8_t len);

struct uh_parser {
    uint8_t q[UH_FRAME_MAX]; /* bytes of the frame candidate, q[0] is its first header byte */
    uint8_t qn;
    uint8_t ascii_on;
    uint8_t an;
    char line[UH_ASCII_MAX];
    struct uh_rx_counters cnt;
};

void uh_parser_init(struct uh_parser *p);

/*
 * Feeds one received byte. Every complete valid frame is handed to `on_frame` (possibly more
 * than one per byte after a resync). A candidate with a bad length or checksum costs only its
 * first header byte: the parser re-scans the bytes after it, so a frame that started inside a
 * truncated or corrupted one is still found.
 */
void uh_parser_push(struct uh_parser *p, uint8_t byte, uh_frame_fn on_frame, void *ctx);

/*
 * Gives up what is pending after a silence on the line: a partial ASCII line (an ASCII error),
 * and partial frame candidates (each costs its first header byte and counts as truncated;
 * the bytes after it are scanned again, so a whole frame inside is still found).
 */
void uh_parser_flush(struct uh_parser *p, uh_frame_fn on_frame, void *ctx);

/* True when bytes of a partial frame or line are pending. */
uint8_t uh_parser_pending(const struct uh_parser *p);

/* The data length a known function requires, or -1 for an unknown function. */
int8_t uh_expected_len(uint8_t func);

uint8_t uh_checksum(uint8_t func, const uint8_t *data, uint8_t len);

/* Writes a whole frame to `out` (room for 5 + len bytes); returns its length. */
uint8_t uh_frame_encode(uint8_t *out, uint8_t func, const uint8_t *data, uint8_t len);

#endif
