/* A session's synchronisation: region, snapshot, pending blocks, live deltas (see session.h). */
#include "daemon/session_int.h"
#include <stdlib.h>
#include <string.h>

/* ---- regions ---- */

static int block_wanted(const session *s, block_id id)
{
    if (!s->region_on)
        return 1;
    int b[3];
    block_id_unpack(id, b);
    for (int i = 0; i < 3; i++) {
        /* cells anchored in the block reach at most one unit past it */
        double lo = (double)b[i] * GRID_B - 1, hi = (double)(b[i] + 1) * GRID_B + 1;
        if (hi < s->lo[i] || lo > s->hi[i])
            return 0;
    }
    return 1;
}

void sess_set_region(session *s, const proto_subscribe *sub)
{
    if (sub->frame == PROTO_REGION_ALL) {
        s->region_on = 0;
        return;
    }
    s->region_on = 1;
    if (sub->frame == PROTO_REGION_LATTICE) {
        memcpy(s->lo, sub->lo, sizeof s->lo);
        memcpy(s->hi, sub->hi, sizeof s->hi);
        return;
    }
    /* world box: the lattice bounding box of its 8 corners, each coordinate first clamped to
     * +-1e15 m (beyond any scene; a box of +-DBL_MAX would overflow to inf, and 0 * inf in the
     * rotation is NaN, which bounds nothing) */
    for (int i = 0; i < 3; i++) {
        s->lo[i] = 1e300;
        s->hi[i] = -1e300;
    }
    for (int c = 0; c < 8; c++) {
        double w[3] = {c & 1 ? sub->hi[0] : sub->lo[0], c & 2 ? sub->hi[1] : sub->lo[1], c & 4 ? sub->hi[2] : sub->lo[2]};
        for (int i = 0; i < 3; i++)
            w[i] = w[i] < -1e15 ? -1e15 : w[i] > 1e15 ? 1e15 : w[i];
        double p[3];
        xf_to_lattice(&s->env->xf, w, p);
        for (int i = 0; i < 3; i++) {
            if (p[i] < s->lo[i])
                s->lo[i] = p[i];
            if (p[i] > s->hi[i])
                s->hi[i] = p[i];
        }
    }
}

/* ---- synchronisation ---- */

void sess_start_snapshot(session *s)
{
    s->snap_active = 1;
    s->snap_begun = 0;
    s->snap_part = 0;
    s->synced = 0;
    block_set_clear(&s->pending);
}

static int add_pending(session *s, block_id id)
{
    if (!block_wanted(s, id))
        return 0;
    if (block_set_add(&s->pending, id) < 0) {
        /* no memory for the set: fall back to a resync, which needs none */
        sess_start_snapshot(s);
        return -1;
    }
    return 0;
}

/* First store index whose id >= cursor. */
static size_t store_lower_bound(const mesh_store *st, block_id cursor)
{
    size_t lo = 0, hi = mesh_store_count(st);
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        block_id id;
        mesh_store_at(st, mid, &id, NULL);
        if (id < cursor)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo;
}

/* Build the next snapshot part into the output buffer. 0 ok, < 0 proto error. */
static int snapshot_part(session *s)
{
    feed *fd = s->env->feed;
    const mesh_store *st = feed_store(fd);
    if (!s->snap_begun) {
        s->snap_seq = feed_seq(fd);
        s->snap_cursor = 0;
    }
    size_t n = mesh_store_count(st);
    size_t i = s->snap_begun ? store_lower_bound(st, s->snap_cursor) : 0;
    uint32_t budget = msg_limit(s) - 64;
    uint32_t soft = out_limit(s) / 2 < budget ? out_limit(s) / 2 : budget;
    /* pass 1: choose the blocks of this part (encoding them into the cache) */
    size_t first = i, bytes = 0, count = 0, end = i;
    for (; end < n; end++) {
        block_id id;
        mesh_store_at(st, end, &id, NULL);
        if (!block_wanted(s, id))
            continue;
        size_t rl;
        int err;
        if (!feed_record(fd, id, s->coding, &rl, &err))
            return err;
        if (count && (bytes + rl > budget || count >= PROTO_MAX_BLOCKS || bytes + rl > soft))
            break;
        bytes += rl;
        count++;
    }
    int last = end == n;
    uint16_t flags = (s->snap_part == 0 ? PROTO_FLAG_BEGIN : 0) | (last ? PROTO_FLAG_END : 0);
    proto_mark mk;
    size_t start = s->out.n;
    int rc = proto_begin_snapshot(&s->out, &mk, s->hseq, flags, feed_epoch(fd), s->snap_seq, s->snap_part);
    for (size_t j = first; rc >= 0 && j < end; j++) {
        block_id id;
        mesh_store_at(st, j, &id, NULL);
        if (!block_wanted(s, id))
            continue;
        size_t rl;
        int err;
        const uint8_t *rec = feed_record(fd, id, s->coding, &rl, &err);
        rc = rec ? proto_append_record(&s->out, &mk, rec, rl) : err;
    }
    if (rc >= 0)
        rc = proto_finish(&s->out, &mk);
    if (rc < 0) {
        s->out.n = start;
        return rc;
    }
    s->hseq++;
    s->snap_begun = 1;
    s->snap_part++;
    if (last) {
        s->snap_active = 0;
        s->synced = 1;
        s->seq = s->snap_seq;
    } else {
        block_id id;
        mesh_store_at(st, end, &id, NULL);
        s->snap_cursor = id;
    }
    return 0;
}

/* Send the pending blocks' current state in one DELTA; resync if they do not fit. */
static int pending_flush(session *s)
{
    feed *fd = s->env->feed;
    uint64_t cur = feed_seq(fd);
    if (cur <= s->seq) {
        /* nothing newer than what the client holds: pending ids are stale marks */
        block_set_clear(&s->pending);
        return 0;
    }
    size_t n = s->pending.n;
    if (n > PROTO_MAX_BLOCKS) {
        sess_start_snapshot(s);
        return 0;
    }
    if (n > s->scratch_cap) {
        block_id *ns = realloc(s->scratch, n * sizeof *ns);
        if (!ns)
            return -PROTO_E_NOMEM;
        s->scratch = ns;
        s->scratch_cap = n;
    }
    n = block_set_take_sorted(&s->pending, s->scratch, n);
    proto_mark mk;
    size_t start = s->out.n;
    int rc = proto_begin_delta(&s->out, &mk, s->hseq, feed_epoch(fd), s->seq, cur);
    size_t bytes = 0;
    for (size_t i = 0; rc >= 0 && i < n; i++) {
        size_t rl;
        int err;
        const uint8_t *rec = feed_record(fd, s->scratch[i], s->coding, &rl, &err);
        if (!rec) {
            rc = err;
            break;
        }
        bytes += rl;
        if (bytes > msg_limit(s) - 64) {
            rc = -PROTO_E_TOOBIG;
            break;
        }
        rc = proto_append_record(&s->out, &mk, rec, rl);
    }
    if (rc >= 0)
        rc = proto_finish(&s->out, &mk);
    if (rc == -PROTO_E_TOOBIG || rc == -PROTO_E_LIMIT) {
        s->out.n = start;
        sess_start_snapshot(s);
        return 0;
    }
    if (rc < 0) {
        s->out.n = start;
        return rc;
    }
    s->hseq++;
    s->seq = cur;
    return 0;
}

/* Write, then refill from the snapshot cursor / pending set while the buffer is low. */
void sess_progress(session *s, uint64_t now_ns)
{
    sess_flush(s, now_ns);
    while (s->st == SESSION_LIVE && session_buffered(s) < out_limit(s) / 2) {
        int rc;
        if (s->snap_active)
            rc = snapshot_part(s);
        else if (s->synced && (s->pending.n || s->seq < feed_seq(s->env->feed)))
            rc = pending_flush(s);
        else
            break;
        if (rc < 0) {
            session_send_error(s, rc, "server failed to encode the mesh");
            break;
        }
        sess_flush(s, now_ns);
    }
    if (s->st == SESSION_CLOSING)
        sess_flush(s, now_ns);
}

void session_on_delta(session *s, const pub_delta *pd)
{
    if (s->st != SESSION_LIVE)
        return;
    if (s->snap_active) {
        if (s->snap_begun)
            for (size_t i = 0; i < pd->n; i++)
                if (pd->ids[i] < s->snap_cursor && add_pending(s, pd->ids[i]) < 0)
                    break;
        return;   /* blocks at or past the cursor go out in their current state anyway */
    }
    if (!s->region_on && s->pending.n == 0 && s->synced && s->seq == pd->base_seq) {
        pub_frame *f = feed_delta_frame(pd, s->coding);
        if (f && f->len >= PROTO_HEADER_SIZE && session_buffered(s) + f->len <= out_limit(s) &&
            sess_queue_shared(s, f, s->hseq) == 0) {
            s->hseq++;
            s->seq = pd->seq;
            return;
        }
    }
    for (size_t i = 0; i < pd->n; i++)
        if (add_pending(s, pd->ids[i]) < 0)
            break;
}
