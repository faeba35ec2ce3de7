/* The `replay` backend: plays a recording back.
 *   replay:FILE[,rate=X][,delay=S]
 *                          rate 1 (default) = the recorded pace, 2 = twice as fast,
 *                          0 = as fast as possible; delay: the first frame comes S seconds
 *                          after the source starts (clients can attach first; default 0)
 * Frames keep their recorded metadata (timestamps, sequence numbers, poses). A bad or
 * truncated record ends the stream with SOURCE_ERR and a message naming it; the frames
 * before it have been delivered. */
#include <stdlib.h>
#include <string.h>
#include "drivers/pacer.h"
#include "base/clock.h"
#include "drivers/record.h"
#include "drivers/source.h"
#include "drivers/source_args.h"

typedef struct replay_state {
    record_reader *rd;
    double rate, delay;
    pacer pace;
    frame pending;       /* read, not yet delivered (its data lives in the reader) */
    int have_pending, armed_pending;
    int started_clock, delivered;
    uint64_t t0_rec, t0_mono, last_due;
    uint64_t t_first;    /* monotonic time the first frame is due at the earliest */
} replay_state;

static int replay_open(source *s, const char *arg)
{
    source_args a;
    if (source_args_parse(&a, arg, s->err, sizeof s->err))
        return -1;
    if (!a.positional[0]) {
        snprintf(s->err, sizeof s->err, "expected replay:FILE[,rate=X][,delay=S]");
        return -1;
    }
    double rate, delay;
    if (source_args_double(&a, "rate", 1.0, 0, 1e6, &rate, s->err, sizeof s->err) ||
        source_args_double(&a, "delay", 0.0, 0, 3600, &delay, s->err, sizeof s->err) ||
        source_args_check_unused(&a, "rate, delay", s->err, sizeof s->err))
        return -1;
    replay_state *st = calloc(1, sizeof *st);
    if (!st) {
        snprintf(s->err, sizeof s->err, "out of memory");
        return -1;
    }
    st->pace.fd = -1;
    s->apidata = st;
    st->rate = rate;
    st->delay = delay;
    s->unpaced = rate == 0;
    st->rd = record_reader_open(a.positional, s->err, sizeof s->err);
    if (!st->rd)
        return -1;
    record_hints h;
    record_reader_hints(st->rd, &h);
    s->has_volume = h.has_volume;
    memcpy(s->volume, h.volume, sizeof s->volume);
    s->no_return_free = h.no_return_free;
    if (h.has_edge_filter) /* as the live run fused them; else the default, on (a sensor's frames) */
        s->edge_filter = h.edge_filter;
    if (pacer_init(&st->pace, rate > 0 || delay > 0)) {
        snprintf(s->err, sizeof s->err, "cannot create the pacing fd");
        return -1;
    }
    return 0;
}

static int replay_start(source *s)
{
    replay_state *st = s->apidata;
    st->t_first = fcc_now_ns() + (uint64_t)(st->delay * 1e9);
    return pacer_arm(&st->pace, st->t_first); /* readable when the first frame is due */
}

static int replay_next(source *s, frame *f, int timeout_ms)
{
    replay_state *st = s->apidata;
    if (!st->have_pending) {
        int r = record_reader_next(st->rd, &st->pending, s->err, sizeof s->err);
        if (r == 0)
            return SOURCE_EOF;
        if (r < 0)
            return SOURCE_ERR;
        st->have_pending = 1;
        st->armed_pending = 0;
    }
    if (st->rate > 0 || !st->delivered) { /* rate 0: only the first frame waits (delay) */
        if (!st->armed_pending) {
            uint64_t ts = st->pending.timestamp_ns, due, now = fcc_now_ns();
            if (!st->started_clock) {
                st->started_clock = 1;
                st->t0_rec = ts;
                st->t0_mono = now > st->t_first ? now : st->t_first;
            }
            due = st->t0_mono + (ts > st->t0_rec ? (uint64_t)((double)(ts - st->t0_rec) / st->rate) : 0);
            if (due < st->last_due) /* timestamps going backwards: no waiting */
                due = st->last_due;
            st->last_due = due;
            pacer_arm(&st->pace, due);
            st->armed_pending = 1;
        }
        int w = pacer_wait(&st->pace, timeout_ms);
        if (w < 0) {
            snprintf(s->err, sizeof s->err, "pacing fd failed");
            return SOURCE_ERR;
        }
        if (!w)
            return 0;
        pacer_arm(&st->pace, fcc_now_ns()); /* readable again: call next() for the next one */
    }
    *f = st->pending;
    st->have_pending = 0;
    st->delivered = 1;
    return 1;
}

static int replay_fd(source *s) { return ((replay_state *)s->apidata)->pace.fd; }
static void replay_stop(source *s) { (void)s; }

static void replay_close(source *s)
{
    replay_state *st = s->apidata;
    if (!st)
        return;
    record_reader_close(st->rd);
    pacer_close(&st->pace);
    free(st);
    s->apidata = NULL;
}

const source_ops SOURCE_REPLAY = {
    .scheme = "replay",
    .summary = "plays a recording made with --record (replay:FILE[,rate=X][,delay=S], rate 0 = as fast as possible, delay: seconds before the first frame)",
    .open = replay_open,
    .start = replay_start,
    .next = replay_next,
    .fd = replay_fd,
    .stop = replay_stop,
    .close = replay_close,
    .list = NULL,
};
