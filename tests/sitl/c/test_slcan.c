/*
 * test_slcan.c - the slcan line parser of SITL's CAN bus (firmware/boards/sitl/sitl_slcan.h):
 * python-can's command sequence, frames split at every byte, malformed lines refused and counted.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#include "sitl_slcan.h"

typedef struct sink {
    char out[1024];
    size_t out_len;
    mec_can_frame_t frames[16];
    int n_frames;
} sink_t;

static void on_frame(void *ctx, const mec_can_frame_t *f)
{
    sink_t *k = ctx;
    assert_true(k->n_frames < 16);
    k->frames[k->n_frames++] = *f;
}

static void on_write(void *ctx, const uint8_t *b, size_t n)
{
    sink_t *k = ctx;
    assert_true(k->out_len + n < sizeof k->out);
    memcpy(&k->out[k->out_len], b, n);
    k->out_len += n;
    k->out[k->out_len] = '\0';
}

static void feed(sitl_slcan_t *s, const char *text)
{
    sitl_slcan_feed(s, (const uint8_t *)text, strlen(text));
}

static void setup(sitl_slcan_t *s, sink_t *k)
{
    memset(k, 0, sizeof *k);
    assert_int_equal(sitl_slcan_init(s, on_frame, on_write, k), SITL_CAN_OK);
}

/* The line python-can's slcanBus.send writes for an extended data frame. */
static void reference_line(const mec_can_frame_t *f, char *line, size_t cap)
{
    size_t n = (size_t)snprintf(line, cap, "T%08X%u", (unsigned)f->id, (unsigned)f->len);
    uint32_t i;
    for (i = 0u; i < f->len; ++i) {
        n += (size_t)snprintf(&line[n], cap - n, "%02X", (unsigned)f->data[i]);
    }
    (void)snprintf(&line[n], cap - n, "\r");
}

static void test_init_refuses_null(void **state)
{
    sitl_slcan_t s;
    sink_t k;
    (void)state;
    assert_int_equal(sitl_slcan_init(NULL, on_frame, on_write, &k), SITL_CAN_ERR_ARG);
    assert_int_equal(sitl_slcan_init(&s, NULL, on_write, &k), SITL_CAN_ERR_ARG);
    assert_int_equal(sitl_slcan_init(&s, on_frame, NULL, &k), SITL_CAN_ERR_ARG);
}

/* slcanBus(bitrate=500000): C, S6, an empty line (no data bitrate), O; then V and N. */
static void test_python_can_open_sequence(void **state)
{
    sitl_slcan_t s;
    sink_t k;
    (void)state;
    setup(&s, &k);
    feed(&s, "C\rS6\r\rO\r");
    assert_string_equal(k.out, "\r\r\r\r");
    assert_int_equal(s.open, 1);
    assert_int_equal(s.bitrate_code, 6);
    k.out_len = 0u;
    feed(&s, "V\rN\rF\rv\r");
    assert_string_equal(k.out, "V0101\rNSITL\rF00\rv0101\r");
    assert_int_equal(s.bad_lines, 0);
    feed(&s, "C\r");
    assert_int_equal(s.open, 0);
}

static void test_frame_split_at_every_byte(void **state)
{
    sitl_slcan_t s;
    sink_t k;
    mec_can_frame_t f;
    char line[64];
    size_t i;
    (void)state;
    setup(&s, &k);
    feed(&s, "O\r");
    k.out_len = 0u;
    memset(&f, 0, sizeof f);
    f.id = 0x1ABCDE81u;
    f.len = 8u;
    for (i = 0u; i < 8u; ++i) {
        f.data[i] = (uint8_t)(0x5Au ^ (uint8_t)(i * 37u));
    }
    reference_line(&f, line, sizeof line);
    for (i = 0u; line[i] != '\0'; ++i) {
        sitl_slcan_feed(&s, (const uint8_t *)&line[i], 1u);
        assert_int_equal(k.n_frames, line[i + 1u] == '\0' ? 1 : 0);
    }
    assert_int_equal(k.frames[0].id, f.id);
    assert_int_equal(k.frames[0].len, f.len);
    assert_memory_equal(k.frames[0].data, f.data, 8u);
    assert_string_equal(k.out, "Z\r");
    assert_int_equal(s.frames_rx, 1);
    /* lower-case hex and LF as the terminator are accepted too */
    feed(&s, "T000000803abcdef\n");
    assert_int_equal(k.n_frames, 2);
    assert_int_equal(k.frames[1].id, 0x80u);
    assert_int_equal(k.frames[1].len, 3u);
    assert_int_equal(k.frames[1].data[2], 0xEFu);
    feed(&s, "T000001000\r"); /* zero bytes */
    assert_int_equal(k.n_frames, 3);
    assert_int_equal(k.frames[2].len, 0u);
}

static void test_encode_matches_the_python_can_line_and_round_trips(void **state)
{
    sitl_slcan_t s;
    sink_t k;
    mec_can_frame_t f;
    char ref[64];
    char line[SITL_SLCAN_LINE_MAX];
    uint32_t len;
    (void)state;
    setup(&s, &k);
    feed(&s, "O\r");
    for (len = 0u; len <= 8u; ++len) {
        uint32_t i;
        size_t n;
        memset(&f, 0, sizeof f);
        f.id = 0x1FFFFFFFu - len * 0x01234567u;
        f.len = (uint8_t)len;
        for (i = 0u; i < len; ++i) {
            f.data[i] = (uint8_t)(i * 29u + len);
        }
        reference_line(&f, ref, sizeof ref);
        n = sitl_slcan_encode(&f, line);
        assert_int_equal(n, strlen(ref));
        assert_memory_equal(line, ref, n);
        sitl_slcan_feed(&s, (const uint8_t *)line, n);
        assert_int_equal(k.n_frames, (int)len + 1);
        assert_int_equal(k.frames[len].id, f.id);
        assert_int_equal(k.frames[len].len, f.len);
        assert_memory_equal(k.frames[len].data, f.data, len);
    }
    f.len = 9u;
    assert_int_equal(sitl_slcan_encode(&f, line), 0u);
    f.len = 1u;
    f.id = 0x20000000u;
    assert_int_equal(sitl_slcan_encode(&f, line), 0u);
}

static void test_malformed_lines_are_refused_and_counted(void **state)
{
    static const char *const bad[] = {
        "T0000008G1FF",          /* not a hex digit */
        "T000000802AA",          /* fewer bytes than the length */
        "T000000801AABB",        /* more bytes than the length */
        "T000000809AABBCCDDEEFF00112233", /* length 9 */
        "T20000000100",          /* identifier above 29 bits */
        "T0000",                 /* cut short */
        "D0000008011",           /* CAN FD */
        "Q",                     /* unknown command */
        "OX",                    /* trailing characters */
        "S6",                    /* bitrate while open */
        "Z1",                    /* timestamps */
        "t8001",                 /* standard identifier above 11 bits */
    };
    sitl_slcan_t s;
    sink_t k;
    size_t i;
    char overlong[80];
    (void)state;
    setup(&s, &k);
    feed(&s, "O\r");
    for (i = 0u; i < sizeof bad / sizeof bad[0]; ++i) {
        k.out_len = 0u;
        feed(&s, bad[i]);
        feed(&s, "\r");
        assert_string_equal(k.out, "\a");
        assert_int_equal(s.bad_lines, i + 1u);
    }
    memset(overlong, 'A', sizeof overlong);
    overlong[0] = 'T';
    sitl_slcan_feed(&s, (const uint8_t *)overlong, sizeof overlong);
    k.out_len = 0u;
    feed(&s, "\rT00000081111\r");
    assert_string_equal(k.out, "\aZ\r");
    assert_int_equal(s.bad_lines, sizeof bad / sizeof bad[0] + 1u);
    assert_int_equal(k.n_frames, 1);
    assert_int_equal(k.frames[0].data[0], 0x11u);
}

static void test_closed_and_listen_only_channels(void **state)
{
    sitl_slcan_t s;
    sink_t k;
    mec_can_frame_t f;
    (void)state;
    setup(&s, &k);
    memset(&f, 0, sizeof f);
    f.id = 0x281u;
    f.len = 1u;
    feed(&s, "T00000081111\r");
    assert_string_equal(k.out, "\a");
    assert_int_equal(k.n_frames, 0);
    assert_int_equal(sitl_slcan_send(&s, &f), SITL_CAN_ERR_CLOSED);
    assert_int_equal(sitl_slcan_send(NULL, &f), SITL_CAN_ERR_ARG);
    k.out_len = 0u;
    feed(&s, "L\rT00000081111\r");
    assert_string_equal(k.out, "\r\a");
    assert_int_equal(k.n_frames, 0);
    k.out_len = 0u;
    assert_int_equal(sitl_slcan_send(&s, &f), SITL_CAN_OK); /* listen-only still hears the bus */
    assert_string_equal(k.out, "T000002811" "00\r");
    f.len = 9u;
    assert_int_equal(sitl_slcan_send(&s, &f), SITL_CAN_ERR_ARG);
    k.out_len = 0u;
    feed(&s, "C\rs031C\rO\rt1232AABB\rR000000802\r");
    assert_string_equal(k.out, "\r\r\rz\rZ\r");
    assert_int_equal(s.ignored, 2);
    assert_int_equal(k.n_frames, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_init_refuses_null),
        cmocka_unit_test(test_python_can_open_sequence),
        cmocka_unit_test(test_frame_split_at_every_byte),
        cmocka_unit_test(test_encode_matches_the_python_can_line_and_round_trips),
        cmocka_unit_test(test_malformed_lines_are_refused_and_counted),
        cmocka_unit_test(test_closed_and_listen_only_channels),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
