/* Kinect v1 depth decoding on synthesised packet streams: 11-bit unpacking, reassembly with
 * lost, short, duplicated, reordered and garbage packets. A delivered frame must be exactly
 * one of the frames sent, never a mix. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdlib.h>
#include <string.h>
#include "drivers/kinect_stream.h"

#define NPIX (KINECT_DEPTH_W * KINECT_DEPTH_H)
#define NFRAMES 6

static uint8_t *packed[NFRAMES]; /* frame k's packed bytes */

static uint32_t rng_state = 12345;
static uint32_t rnd(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 17;
    rng_state ^= rng_state << 5;
    return rng_state;
}

static int setup(void **state)
{
    (void)state;
    uint16_t *raw = malloc(NPIX * sizeof *raw);
    for (int k = 0; k < NFRAMES; k++) {
        for (int i = 0; i < NPIX; i++) raw[i] = (uint16_t)(rnd() & 0x7ff);
        packed[k] = malloc(KINECT_DEPTH_FRAME_BYTES);
        kinect_pack11(raw, packed[k], NPIX);
    }
    free(raw);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    for (int k = 0; k < NFRAMES; k++) free(packed[k]);
    return 0;
}

/* One packet of frame k: index i, with sequence seq. */
typedef struct pkt { uint8_t b[KINECT_DEPTH_PKT_SIZE + 64]; size_t len; int k; } pkt;

static void make_pkt(pkt *p, int k, size_t i, uint8_t seq)
{
    uint8_t kind = i == 0 ? KINECT_KIND_START : (i + 1 == KINECT_DEPTH_PKTS ? KINECT_KIND_END : KINECT_KIND_MIDDLE);
    kinect_write_header(p->b, KINECT_STREAM_DEPTH | kind, seq, 1000u * (uint32_t)k);
    size_t off = i * KINECT_DEPTH_PKT_DATA;
    size_t n = KINECT_DEPTH_FRAME_BYTES - off < KINECT_DEPTH_PKT_DATA ? KINECT_DEPTH_FRAME_BYTES - off
                                                                      : KINECT_DEPTH_PKT_DATA;
    memcpy(p->b + KINECT_PKT_HEADER, packed[k] + off, n);
    p->len = KINECT_PKT_HEADER + n;
    p->k = k;
}

/* Which sent frame r->buf equals, or -1 (a torn or unknown frame). */
static int which_frame(const kinect_reassembler *r)
{
    for (int k = 0; k < NFRAMES; k++)
        if (!memcmp(r->buf, packed[k], KINECT_DEPTH_FRAME_BYTES)) return k;
    return -1;
}

static void unpack_hand_worked(void **state)
{
    (void)state;
    /* 2047, 0, 1, 1024, 0, 0, 0, 0 as an MSB-first 11-bit stream, worked out bit by bit:
     * 11111111 111|00000 000000|00 00000000 1|1000000 0000|0000 ... */
    const uint8_t bytes[11] = {0xFF, 0xE0, 0x00, 0x00, 0xC0, 0x00, 0, 0, 0, 0, 0};
    const uint16_t want[8] = {2047, 0, 1, 1024, 0, 0, 0, 0};
    uint16_t got[8];
    kinect_unpack11(bytes, got, 8);
    assert_memory_equal(got, want, sizeof want);
    uint8_t back[11];
    kinect_pack11(want, back, 8);
    assert_memory_equal(back, bytes, sizeof bytes);
    /* 0x7ff repeated is all ones */
    const uint16_t ones[8] = {2047, 2047, 2047, 2047, 2047, 2047, 2047, 2047};
    kinect_pack11(ones, back, 8);
    for (int i = 0; i < 11; i++) assert_int_equal(back[i], 0xFF);
}

static void pack_unpack_round_trip(void **state)
{
    (void)state;
    uint16_t *raw = malloc(NPIX * sizeof *raw);
    kinect_unpack11(packed[0], raw, NPIX);
    uint8_t *again = malloc(KINECT_DEPTH_FRAME_BYTES);
    kinect_pack11(raw, again, NPIX);
    assert_memory_equal(again, packed[0], KINECT_DEPTH_FRAME_BYTES);
    for (int i = 0; i < NPIX; i++) assert_true(raw[i] <= 2047);
    free(raw);
    free(again);
}

static void constants_match_protocol(void **state)
{
    (void)state;
    assert_int_equal(KINECT_DEPTH_FRAME_BYTES, 422400);
    assert_int_equal(KINECT_DEPTH_PKT_SIZE, 1760);
    assert_int_equal(KINECT_DEPTH_PKTS, 242);
    assert_int_equal(KINECT_DEPTH_FRAME_BYTES - 241 * KINECT_DEPTH_PKT_DATA, 1132);
    kinect_pkt_header h;
    uint8_t b[12];
    kinect_write_header(b, 0x71, 200, 0x11223344u);
    assert_int_equal(b[0], 'R');
    assert_int_equal(b[1], 'B');
    assert_int_equal(kinect_parse_header(b, 12, &h), 0);
    assert_int_equal(h.flag, 0x71);
    assert_int_equal(h.seq, 200);
    assert_int_equal(h.timestamp, 0x11223344u);
    assert_int_equal(b[8], 0x44); /* little-endian */
    assert_int_equal(kinect_parse_header(b, 11, &h), -1);
    b[1] = 'X';
    assert_int_equal(kinect_parse_header(b, 12, &h), -1);
}

static void raw_to_mm_properties(void **state)
{
    (void)state;
    assert_int_equal(kinect_raw_to_mm(2047), 0);
    assert_int_equal(kinect_raw_to_mm(2046), 0); /* past the asymptote: no reading */
    /* 0.1236 * tan(1.1863) = 0.30546 m and 0.1236 * tan(1000 / 2842.5 + 1.1863) = 3.77924 m
     * (computed separately with Python's math.tan) */
    assert_int_equal(kinect_raw_to_mm(0), 305);
    assert_int_equal(kinect_raw_to_mm(1000), 3779);
    uint16_t prev = 0;
    for (uint16_t raw = 0; raw < 1050; raw++) {
        uint16_t mm = kinect_raw_to_mm(raw);
        assert_true(mm >= 300 && mm <= 10000);
        assert_true(mm >= prev);
        prev = mm;
    }
}

typedef struct stream { pkt *p; size_t n, cap; } stream;

static void push_pkt(stream *s, const pkt *p)
{
    if (s->n == s->cap) {
        s->cap = s->cap ? 2 * s->cap : 512;
        s->p = realloc(s->p, s->cap * sizeof *s->p);
    }
    s->p[s->n++] = *p;
}

/* Frames 0..nf-1 back to back, sequence starting at seq0 (wrapping). */
static void clean_stream(stream *s, int nf, uint8_t seq0)
{
    uint8_t seq = seq0;
    pkt p;
    for (int k = 0; k < nf; k++)
        for (size_t i = 0; i < KINECT_DEPTH_PKTS; i++) {
            make_pkt(&p, k, i, seq++);
            push_pkt(s, &p);
        }
}

/* Feed the stream; record which frames came out. Returns how many. */
static int feed(kinect_reassembler *r, const stream *s, int *out, int max)
{
    int n = 0;
    for (size_t i = 0; i < s->n; i++)
        if (kinect_reasm_push(r, s->p[i].b, s->p[i].len)) {
            int k = which_frame(r);
            assert_int_not_equal(k, -1); /* never a torn frame */
            if (n < max) out[n] = k;
            n++;
        }
    return n;
}

static size_t idx(int k, size_t i) { return (size_t)k * KINECT_DEPTH_PKTS + i; }

static void run_case(stream *s, const int *want, int nwant, uint64_t dropped)
{
    kinect_reassembler r;
    assert_int_equal(kinect_reasm_init(&r, KINECT_STREAM_DEPTH, KINECT_DEPTH_PKT_DATA, KINECT_DEPTH_FRAME_BYTES), 0);
    int got[NFRAMES];
    int n = feed(&r, s, got, NFRAMES);
    assert_int_equal(n, nwant);
    for (int i = 0; i < nwant; i++) assert_int_equal(got[i], want[i]);
    assert_int_equal(r.frames, (uint64_t)nwant);
    assert_int_equal(r.dropped_frames, dropped);
    kinect_reasm_free(&r);
    free(s->p);
    memset(s, 0, sizeof *s);
}

static void clean_frames_with_wrapping_sequence(void **state)
{
    (void)state;
    stream s = {0};
    clean_stream(&s, 3, 250);
    const int want[] = {0, 1, 2};
    run_case(&s, want, 3, 0);
}

static void lost_packet_drops_that_frame_only(void **state)
{
    (void)state;
    stream s = {0};
    clean_stream(&s, 3, 0);
    memmove(&s.p[idx(1, 100)], &s.p[idx(1, 101)], (s.n - idx(1, 101)) * sizeof *s.p);
    s.n--;
    const int want[] = {0, 2};
    run_case(&s, want, 2, 1);
}

static void short_packet_drops_frame(void **state)
{
    (void)state;
    stream s = {0};
    clean_stream(&s, 3, 7);
    s.p[idx(0, 17)].len = KINECT_PKT_HEADER + 1000; /* short middle packet */
    s.p[idx(2, 241)].len = KINECT_PKT_HEADER + 1131; /* end packet one byte short */
    const int want[] = {1};
    run_case(&s, want, 1, 2);
}

static void oversized_packet_drops_frame(void **state)
{
    (void)state;
    stream s = {0};
    clean_stream(&s, 2, 7);
    s.p[idx(1, 3)].len = KINECT_DEPTH_PKT_SIZE + 20;
    kinect_reassembler r;
    kinect_reasm_init(&r, KINECT_STREAM_DEPTH, KINECT_DEPTH_PKT_DATA, KINECT_DEPTH_FRAME_BYTES);
    int got[2];
    assert_int_equal(feed(&r, &s, got, 2), 1);
    assert_int_equal(got[0], 0);
    assert_int_equal(r.bad_packets, 1);
    assert_int_equal(r.dropped_frames, 1);
    kinect_reasm_free(&r);
    free(s.p);
}

static void padded_end_packet_accepted(void **state)
{
    (void)state;
    stream s = {0};
    clean_stream(&s, 1, 0);
    s.p[idx(0, 241)].len = KINECT_DEPTH_PKT_SIZE; /* end packet padded to the full size */
    const int want[] = {0};
    run_case(&s, want, 1, 0);
}

static void duplicate_packet_ignored(void **state)
{
    (void)state;
    stream s = {0};
    clean_stream(&s, 2, 100);
    pkt dup = s.p[idx(0, 50)];
    push_pkt(&s, &dup); /* grow, then insert the copy after the original */
    memmove(&s.p[idx(0, 51) + 1], &s.p[idx(0, 51)], (s.n - 1 - idx(0, 51)) * sizeof *s.p);
    s.p[idx(0, 51)] = dup;
    kinect_reassembler r;
    kinect_reasm_init(&r, KINECT_STREAM_DEPTH, KINECT_DEPTH_PKT_DATA, KINECT_DEPTH_FRAME_BYTES);
    int got[2];
    assert_int_equal(feed(&r, &s, got, 2), 2);
    assert_int_equal(got[0], 0);
    assert_int_equal(got[1], 1);
    assert_int_equal(r.duplicates, 1);
    assert_int_equal(r.dropped_frames, 0);
    kinect_reasm_free(&r);
    free(s.p);
}

static void reordered_packets_drop_frame(void **state)
{
    (void)state;
    stream s = {0};
    clean_stream(&s, 3, 0);
    pkt t = s.p[idx(1, 10)];
    s.p[idx(1, 10)] = s.p[idx(1, 11)];
    s.p[idx(1, 11)] = t;
    const int want[] = {0, 2};
    run_case(&s, want, 2, 1);
}

static void lost_end_and_lost_start(void **state)
{
    (void)state;
    stream s = {0};
    clean_stream(&s, 4, 0);
    /* frame 1 loses its end packet; frame 2 loses its start packet */
    memmove(&s.p[idx(2, 0)], &s.p[idx(2, 1)], (s.n - idx(2, 1)) * sizeof *s.p);
    s.n--;
    memmove(&s.p[idx(1, 241)], &s.p[idx(1, 242)], (s.n - idx(1, 242)) * sizeof *s.p);
    s.n--;
    const int want[] = {0, 3};
    /* frame 1 was started and abandoned; frame 2 never started, so it is not counted */
    run_case(&s, want, 2, 1);
}

static void garbage_between_packets(void **state)
{
    (void)state;
    stream base = {0}, s = {0};
    clean_stream(&base, 2, 0);
    pkt g;
    for (size_t i = 0; i < base.n; i++) {
        push_pkt(&s, &base.p[i]);
        if (i % 40 == 5) { /* bad magic */
            g = base.p[i];
            g.b[0] = 'X';
            push_pkt(&s, &g);
        } else if (i % 40 == 20) { /* a video packet */
            g = base.p[i];
            g.b[3] = KINECT_STREAM_VIDEO | KINECT_KIND_MIDDLE;
            push_pkt(&s, &g);
        } else if (i % 40 == 30) { /* empty and header-less packets */
            g.len = 0;
            push_pkt(&s, &g);
            g.len = 5;
            push_pkt(&s, &g);
        }
    }
    free(base.p);
    kinect_reassembler r;
    kinect_reasm_init(&r, KINECT_STREAM_DEPTH, KINECT_DEPTH_PKT_DATA, KINECT_DEPTH_FRAME_BYTES);
    int got[2];
    assert_int_equal(feed(&r, &s, got, 2), 2);
    assert_int_equal(got[0], 0);
    assert_int_equal(got[1], 1);
    assert_true(r.bad_packets > 20);
    kinect_reasm_free(&r);
    free(s.p);
}

/* Random damage over many frames: whatever comes out is whole and in order. */
static void random_damage_never_tears(void **state)
{
    (void)state;
    int rounds = getenv("FCCMESH_SANITIZED") ? 4 : 20;
    for (int round = 0; round < rounds; round++) {
        stream s = {0};
        uint8_t seq = (uint8_t)rnd();
        pkt p;
        int damaged[NFRAMES] = {0};
        for (int k = 0; k < NFRAMES; k++)
            for (size_t i = 0; i < KINECT_DEPTH_PKTS; i++) {
                make_pkt(&p, k, i, seq++);
                uint32_t d = rnd() % 1000;
                if (d < 2) { /* lost */
                    damaged[k] = 1;
                    continue;
                } else if (d < 4) { /* short */
                    damaged[k] = 1;
                    p.len -= 1 + rnd() % 100;
                } else if (d < 6) { /* duplicated: harmless */
                    push_pkt(&s, &p);
                } else if (d < 8 && s.n) { /* swapped with the packet before it */
                    pkt t = s.p[s.n - 1];
                    damaged[k] = damaged[t.k] = 1;
                    s.p[s.n - 1] = p;
                    p = t;
                }
                push_pkt(&s, &p);
            }
        kinect_reassembler r;
        kinect_reasm_init(&r, KINECT_STREAM_DEPTH, KINECT_DEPTH_PKT_DATA, KINECT_DEPTH_FRAME_BYTES);
        int got[NFRAMES];
        int n = feed(&r, &s, got, NFRAMES);
        /* exactly the undamaged frames come out, in order */
        int want[NFRAMES], nw = 0;
        for (int k = 0; k < NFRAMES; k++)
            if (!damaged[k]) want[nw++] = k;
        assert_int_equal(n, nw);
        for (int i = 0; i < n; i++) assert_int_equal(got[i], want[i]);
        assert_int_equal(r.frames, (uint64_t)nw);
        kinect_reasm_free(&r);
        free(s.p);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(unpack_hand_worked),
        cmocka_unit_test(pack_unpack_round_trip),
        cmocka_unit_test(constants_match_protocol),
        cmocka_unit_test(raw_to_mm_properties),
        cmocka_unit_test(clean_frames_with_wrapping_sequence),
        cmocka_unit_test(lost_packet_drops_that_frame_only),
        cmocka_unit_test(short_packet_drops_frame),
        cmocka_unit_test(oversized_packet_drops_frame),
        cmocka_unit_test(padded_end_packet_accepted),
        cmocka_unit_test(duplicate_packet_ignored),
        cmocka_unit_test(reordered_packets_drop_frame),
        cmocka_unit_test(lost_end_and_lost_start),
        cmocka_unit_test(garbage_between_packets),
        cmocka_unit_test(random_damage_never_tears),
    };
    return cmocka_run_group_tests_name("kinect_stream", tests, setup, teardown);
}
