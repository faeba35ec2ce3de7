/* STATS and POSE for the network thread (see server_int.h). */
#include "mesh/mesh_surface.h"
#include "daemon/server_int.h"
#include <stdio.h>
#include <string.h>

/* ---- stats ---- */

static void stat_u(proto_stats *st, const char *k, uint64_t v)
{
    if (st->n >= PROTO_MAX_STATS)
        return;
    proto_stat *e = &st->e[st->n++];
    snprintf(e->key, sizeof e->key, "%s", k);
    e->kind = PROTO_STAT_U64;
    e->v.u = v;
}

static void stat_f(proto_stats *st, const char *k, double v)
{
    if (st->n >= PROTO_MAX_STATS)
        return;
    proto_stat *e = &st->e[st->n++];
    snprintf(e->key, sizeof e->key, "%s", k);
    e->kind = PROTO_STAT_F64;
    e->v.f = v;
}

void srv_fill_stats(void *ud, proto_stats *st)
{
    server *s = ud;
    fccmeshd *d = s->d;
    const feed *fd = publisher_feed(d->pub);
    const mesh_store *ms = feed_store(fd);
    size_t pend = 0, mem = 0, queued = 0;
    for (int i = 0; i < s->nsess; i++) {
        size_t p = session_pending(s->sess[i]), q = session_buffered(s->sess[i]);
        if (p > pend)
            pend = p;
        if (q > queued)
            queued = q;
        mem += session_bytes(s->sess[i]);
    }
    st->n = 0;
    stat_u(st, "frames_in", atomic_load(&d->c.frames_in));
    frame_queue_stats qs;
    frame_queue_get_stats(d->frames, &qs);
    stat_u(st, "frames_dropped", qs.dropped);
    stat_u(st, "frames_bad", atomic_load(&d->c.frames_bad));
    stat_u(st, "frames_integrated", atomic_load(&d->c.frames_done));
    stat_u(st, "dirty_blocks", atomic_load(&d->c.dirty_blocks));
    stat_f(st, "march_ms", (double)atomic_load(&d->c.march_us_last) / 1000.0);
    stat_f(st, "march_ms_total", (double)atomic_load(&d->c.march_us_total) / 1000.0);
    stat_f(st, "integrate_ms_total", (double)atomic_load(&d->c.integrate_us_total) / 1000.0);
    stat_u(st, "frames_settled", atomic_load(&d->c.frames_settled));
    stat_u(st, "worker_seq", atomic_load(&d->c.worker_seq));
    stat_u(st, "blocks_held", atomic_load(&d->c.blocks_held));
    stat_u(st, "blocks_unheld", atomic_load(&d->c.blocks_unheld));
    stat_u(st, "flushes", atomic_load(&d->c.flushes));
    stat_u(st, "deltas", atomic_load(&d->c.deltas));
    stat_u(st, "diff_records", feed_diff_records(fd));
    stat_u(st, "clients", (uint64_t)s->nsess);
    stat_u(st, "clients_refused", s->refused);
    stat_u(st, "net_events", evloop_events(s->loop));
    stat_u(st, "clients_cut", s->errors);
    stat_u(st, "bytes_out", s->bytes_out);
    stat_u(st, "triangles", mesh_store_triangles(ms));
    const uint64_t fill = mesh_store_fill_triangles(ms);
    stat_u(st, "triangles_measured", mesh_store_triangles(ms) - fill);
    stat_u(st, "triangles_fill", fill);
    stat_u(st, "blocks", mesh_store_count(ms));
    stat_u(st, "block_ids", mesh_store_ids(ms));
    stat_u(st, "epoch", feed_epoch(fd));
    stat_u(st, "seq", feed_seq(fd));
    stat_u(st, "pending_max", pend);
    stat_u(st, "session_bytes", mem);
    stat_u(st, "client_queued_max", queued);
    stat_u(st, "sources_running", (uint64_t)atomic_load(&d->c.sources_running));
    stat_u(st, "checkpoints", atomic_load(&d->checkpoints));
    stat_u(st, "checkpoint_failures", atomic_load(&d->checkpoint_failures));
    stat_u(st, "checkpoint_frames", atomic_load(&d->checkpoint_frames));
    stat_f(st, "checkpoint_copy_ms", (double)atomic_load(&d->checkpoint_copy_us_last) / 1000.0);
    stat_f(st, "checkpoint_write_ms", (double)atomic_load(&d->checkpoint_write_us_last) / 1000.0);
    /* poses, in total and per source (sN_: the N-th --source) */
    uint64_t rx = 0, back = 0, nop = 0;
    for (int i = 0; i < d->n_cap; i++) {
        rx += d->cap[i].poses_rx;
        back += d->cap[i].poses_backwards;
        nop += atomic_load(&d->cap[i].no_pose);
    }
    stat_u(st, "poses_received", rx);
    stat_u(st, "poses_backwards", back);
    stat_u(st, "frames_no_pose", nop);
    /* several sources: the timestamp-order window (--reorder-ms) */
    stat_u(st, "frames_reordered", qs.reordered);
    stat_u(st, "frames_out_of_order", qs.out_of_order);
    stat_u(st, "frames_reorder_bound", qs.by_bound);
    for (int i = 0; i < d->n_cap && st->n + 5 <= PROTO_MAX_STATS; i++) {
        char k[PROTO_MAX_STAT_KEY + 1];
        snprintf(k, sizeof k, "s%d_frames", i);
        stat_u(st, k, atomic_load(&d->cap[i].frames));
        snprintf(k, sizeof k, "s%d_no_pose", i);
        stat_u(st, k, atomic_load(&d->cap[i].no_pose));
        snprintf(k, sizeof k, "s%d_poses", i);
        stat_u(st, k, d->cap[i].poses_rx);
        snprintf(k, sizeof k, "s%d_pose_lag_ms", i);
        stat_f(st, k, (double)atomic_load(&d->cap[i].pose_lag_us) / 1000.0);
        snprintf(k, sizeof k, "s%d_pose_lag_max_ms", i);
        stat_f(st, k, (double)atomic_load(&d->cap[i].pose_lag_us_max) / 1000.0);
    }
}

int srv_on_pose(void *ud, const proto_pose *p, char *why, size_t whylen)
{
    server *s = ud;
    fccmeshd *d = s->d;
    for (int i = 0; i < d->n_cap; i++) {
        capture_ctx *cx = &d->cap[i];
        if (!cx->src || strcmp(cx->src->name, p->source))
            continue;
        if (!source_pose_stream(cx->src)) {
            snprintf(why, whylen, "POSE for source '%s', which was not opened with poses=stream", p->source);
            return -PROTO_E_VALUE;
        }
        pose_sample ps;
        ps.t_ns = p->timestamp_ns;
        memcpy(ps.p, p->p, sizeof ps.p);
        memcpy(ps.q, p->q, sizeof ps.q);
        int r = source_push_pose(cx->src, &ps);
        if (r == 1) {
            cx->poses_backwards++;
            if (cx->poses_backwards <= 10 || cx->poses_backwards % 1000 == 0)
                dlog(LOG_WARN, "source %s: POSE at %.9f s is not after the previous one: dropped (%llu so far)",
                     p->source, (double)p->timestamp_ns * 1e-9, (unsigned long long)cx->poses_backwards);
        } else if (r == 0) {
            cx->poses_rx++;
        }
        return 0;
    }
    size_t k = (size_t)snprintf(why, whylen, "POSE for unknown source '%s' (sources:", p->source);
    for (int i = 0; i < d->n_cap && k < whylen; i++)
        k += (size_t)snprintf(why + k, whylen - k, " %s", d->cap[i].src ? d->cap[i].src->name : "?");
    if (k < whylen)
        snprintf(why + k, whylen - k, ")");
    return -PROTO_E_VALUE;
}
