#include <math.h>
/* fccmeshd: sources -> grid -> incremental mesh -> mesh deltas to clients (daemon.h).
 * Exit status: 0 after SIGTERM/SIGINT (state saved), 1 on a runtime error (source, bind,
 * state file), 2 on bad usage. */
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include "daemon/daemon.h"
#include "grid/task_pool.h"
#include "daemon/publisher.h"
#include "daemon/server.h"
#include "daemon/web_viewer.h"
#include "daemon/broker_pub.h"
#ifdef FCCMESH_HAVE_SYSTEMD
#include <systemd/sd-daemon.h>
#endif

static void notify(const char *what)
{
#ifdef FCCMESH_HAVE_SYSTEMD
    sd_notify(0, what);
#else
    (void)what;
#endif
}

/* A bad command line: the one-line reason and where the options are (not the whole usage,
 * which would bury the reason). */
static int usage_error(const char *msg)
{
    fprintf(stderr, "fccmeshd: %s\nusage: fccmeshd --source URI [--listen ADDR]... [options] (fccmeshd --help lists them)\n",
            msg);
    return 2;
}

/* Every start gets its own epoch: the wall clock in microseconds (below 2^53, exact in a
 * JavaScript number), never the loaded one. A run killed before any save cannot make the
 * next one reuse an epoch, as "loaded + 1" did. */
static uint64_t fresh_epoch(uint64_t loaded)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    uint64_t e = (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
    if (e <= loaded)
        e = loaded + 1;   /* a clock set back: still new */
    return e;
}

static void teardown(fccmeshd *d)
{
    server_free(d->srv);
    d->srv = NULL;
    for (int i = 0; i < d->n_cap; i++)
        if (d->cap[i].src && !d->cap[i].started) {
            source_close(d->cap[i].src);
            d->cap[i].src = NULL;
        }
    publisher_free(d->pub);
    frame_queue_free(d->frames);
    mesher_free(d->mesher);
    integrator_free(d->integ);
    task_pool_free(d->pool);
    grid_free(d->grid);
}

/* Stop capture and the worker: no more frames in, the publisher told, threads joined. */
static void stop_threads(fccmeshd *d)
{
    atomic_store(&d->stopping, 1);
    frame_queue_close(d->frames);
    publisher_shut(d->pub);
    capture_stop(d);
    worker_join(d);
    checkpoint_stop(d);   /* after the worker: no new copies; before the final save */
}

/* SIGTERM/SIGINT go to the server's signalfd: blocked in every thread, before any starts. */
static void block_signals(void)
{
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGTERM);
    sigaddset(&set, SIGINT);
    pthread_sigmask(SIG_BLOCK, &set, NULL);
    signal(SIGPIPE, SIG_IGN);
    signal(SIGXFSZ, SIG_IGN);   /* a save past the file-size limit fails with EFBIG, reported */
}

/* Flags and config file, --help/--version/--list-sources, the method. -1: go on; else the
 * exit status. */
static int configure(fccmeshd *d, int argc, char **argv, char *err, size_t errlen)
{
    if (config_from_args(&d->cfg, argc, argv, err, errlen))
        return usage_error(err);
    if (d->cfg.want_help) {
        config_usage(stdout);
        return 0;
    }
    if (d->cfg.want_version) {
        printf("fccmeshd %s (protocol versions %d..%d)\n", FCCMESHD_VERSION, PROTO_VERSION_MIN, PROTO_VERSION_MAX);
        return 0;
    }
    if (d->cfg.want_list_sources) {
        source_list_all(stdout);
        return 0;
    }
    if (config_validate(&d->cfg, err, errlen))
        return usage_error(err);
    d->ex = extractor_find(d->cfg.method);
    if (!d->ex) {
        char names[256] = "";
        for (size_t i = 0, k = 0; i < extractor_count() && k < sizeof names; i++)
            k += (size_t)snprintf(names + k, sizeof names - k, "%s%s", i ? ", " : "", extractor_at(i)->name);
        snprintf(err, errlen, "unknown --method '%s' (one of: %s)", d->cfg.method, names);
        return usage_error(err);
    }
    if (d->cfg.lattice[0] && strcmp(d->cfg.lattice, lattice_name(d->ex->lattice))) {
        snprintf(err, errlen, "--method %s works on the %s lattice, not --lattice %s", d->ex->name,
                 lattice_name(d->ex->lattice), d->cfg.lattice);
        return usage_error(err);
    }
    dlog_set_level(d->cfg.log_level);
    return -1;
}

/* The grid: from --state if the file exists (*loaded = 1, its epoch and seq), else empty;
 * then the new epoch. 0, or 1 (the exit status) with the reason printed. */
static int open_grid(fccmeshd *d, int *loaded, uint64_t *epoch, uint64_t *seq, char *err, size_t errlen)
{
    /* --state: saves must be possible, checked now rather than lost at the first save */
    if (d->cfg.state[0]) {
        state_remove_stale(d->cfg.state);
        if (state_check(d->cfg.state, err, errlen)) {
            fprintf(stderr, "fccmeshd: --state %s\n", err);
            return 1;
        }
    }
    struct stat st;
    if (d->cfg.state[0] && stat(d->cfg.state, &st) == 0) {
        d->grid = state_load(d->cfg.state, d->ex->name, epoch, seq, err, errlen);
        if (!d->grid) {
            fprintf(stderr, "fccmeshd: --state %s\n", err);
            return 1;
        }
        if (grid_lattice(d->grid) != d->ex->lattice) {
            fprintf(stderr, "fccmeshd: --state %s holds a %s grid; --method %s needs %s\n", d->cfg.state,
                    lattice_name(grid_lattice(d->grid)), d->ex->name, lattice_name(d->ex->lattice));
            grid_free(d->grid);
            return 1;
        }
        if (grid_xf(d->grid)->s != d->cfg.spacing)
            dlog(LOG_INFO, "using the spacing %g of %s (not --spacing %g)", grid_xf(d->grid)->s, d->cfg.state,
                 d->cfg.spacing);
        *loaded = 1;
    } else {
        lattice_xf xf;
        xf_identity(&xf);
        xf.s = d->cfg.spacing;
        d->grid = grid_new(d->ex->lattice, &xf);
    }
    d->epoch = fresh_epoch(*loaded ? *epoch : 0);
    return 0;
}

/* Sources: an unreachable one is a clear error before anything listens. 0, or 1 (torn down). */
static int open_sources(fccmeshd *d, char *err, size_t errlen)
{
    for (int i = 0; i < d->cfg.n_source; i++) {
        d->cap[i].d = d;
        d->cap[i].index = i;
        d->cap[i].src = source_open_hint(d->cfg.source[i], (int)d->ex->lattice, err, errlen);
        if (!d->cap[i].src) {
            fprintf(stderr, "fccmeshd: cannot open source '%s': %s\n", d->cfg.source[i], err);
            d->n_cap = i;
            teardown(d);
            return 1;
        }
        d->n_cap = i + 1;
        source *src = d->cap[i].src;
        if (!src->name[0])
            snprintf(src->name, sizeof src->name, "source%d", i);
        src->pose_wait_ms = d->cfg.pose_wait_ms;
        for (int j = 0; j < i; j++)
            if (!strcmp(d->cap[j].src->name, src->name)) {
                fprintf(stderr, "fccmeshd: sources %d and %d are both named '%s' (give each its own name=)\n", j, i,
                        src->name);
                teardown(d);
                return 1;
            }
        /* slices are lattice points: they must be on the method's lattice */
        const int sl = d->cap[i].src->slice_lattice;
        if (sl >= 0 && sl != (int)d->ex->lattice) {
            fprintf(stderr, "fccmeshd: source '%s' gives slices on the %s lattice; --method %s works on the %s lattice\n",
                    d->cfg.source[i], lattice_name((lattice_kind)sl), d->ex->name, lattice_name(d->ex->lattice));
            teardown(d);
            return 1;
        }
    }
    return 0;
}

/* The integrator and, on a fresh grid, its minimum weight and working volume: --volume, else
 * the union of the sources' suggestions, else made from the first depth frame by the
 * integrator (docs/depth-fusion.md). 0, or 1 (torn down). */
static int setup_fusion(fccmeshd *d, int loaded)
{
    integrate_opts io;
    integrate_default_opts(&io, grid_xf(d->grid)->s);
    if (d->cfg.truncation > 0)
        io.truncation = d->cfg.truncation;
    /* a pixel with no return is free space only if every source says so (sim without dropout) */
    io.no_return_free = d->n_cap ? 1e300 : 0;
    for (int i = 0; i < d->n_cap; i++)
        io.no_return_free = fmin(io.no_return_free, d->cap[i].src->no_return_free);
    if (d->cfg.no_return_free >= 0)
        io.no_return_free = d->cfg.no_return_free;
    d->hints.no_return_free = io.no_return_free;
    /* each frame is filtered as its source says (worker.c); --record records source 0's */
    for (int i = 0; i < d->n_cap; i++)
        d->cap[i].edge_filter = d->cap[i].src->edge_filter;
    d->hints.has_edge_filter = d->n_cap > 0;
    d->hints.edge_filter = d->n_cap ? d->cap[0].edge_filter : 0;
    d->integ = integrator_new(&io);
    /* the closure is not in the state file: also for a loaded grid (re-marched in full) */
    if (d->grid && grid_lattice(d->grid) == LATTICE_FCC && grid_set_closure(d->grid, d->cfg.closure, NULL) == -2) {
        fprintf(stderr, "fccmeshd: out of memory setting --closure\n");
        teardown(d);
        return 1;
    }
    if (!d->grid || loaded)
        return 0;
    grid_set_min_weight(d->grid, (uint8_t)d->cfg.min_weight);
    double vb[6];
    int have = 0;
    if (d->cfg.has_volume) {
        memcpy(vb, d->cfg.volume, sizeof vb);
        have = 1;
    } else {
        for (int i = 0; i < d->n_cap; i++) {
            const source *src = d->cap[i].src;
            if (!src->has_volume)
                continue;
            for (int a = 0; a < 3; a++) {
                vb[a] = have && vb[a] < src->volume[a] ? vb[a] : src->volume[a];
                vb[a + 3] = have && vb[a + 3] > src->volume[a + 3] ? vb[a + 3] : src->volume[a + 3];
            }
            have = 1;
        }
    }
    if (!have || d->ex->lattice != LATTICE_FCC)
        return 0;
    int blo[3], bhi[3];
    grid_volume_from_world(d->grid, vb, vb + 3, blo, bhi);
    int r = grid_set_volume(d->grid, blo, bhi, NULL);
    if (r) {
        fprintf(stderr, "fccmeshd: %s (--volume %g,%g,%g,%g,%g,%g at spacing %g)\n",
                r == -2 ? "out of memory creating the working volume" : "the working volume is too large", vb[0],
                vb[1], vb[2], vb[3], vb[4], vb[5], grid_xf(d->grid)->s);
        teardown(d);
        return 1;
    }
    dlog(LOG_INFO, "working volume %g,%g,%g .. %g,%g,%g m: %zu blocks", vb[0], vb[1], vb[2], vb[3], vb[4], vb[5],
         grid_block_count(d->grid));
    d->hints.has_volume = 1;
    memcpy(d->hints.volume, vb, sizeof vb);
    return 0;
}

/* Mesher, frame queue, publisher, thread pool and the bound listeners. 0, or 1 (torn down). */
static int build_pipeline(fccmeshd *d, int loaded, char *err, size_t errlen)
{
    d->mesher = d->grid ? mesher_new(d->grid, d->ex, d->epoch) : NULL;
    d->frames = frame_queue_new(d->cfg.queue_frames);
    if (d->frames)
        frame_queue_order(d->frames, d->n_cap, (uint64_t)d->cfg.reorder_ms * 1000000u);
    d->pub = publisher_new(d->epoch, 0, 4);
    d->pool = task_pool_new(d->cfg.threads > 0 ? d->cfg.threads : task_pool_cores());
    if (d->mesher)
        mesher_set_hold(d->mesher, d->cfg.hold_steps * MESHER_PLACE_STEP);
    if (d->pool && d->integ && d->mesher) {
        integrator_set_pool(d->integ, d->pool);
        if (mesher_set_pool(d->mesher, d->pool)) {
            mesher_free(d->mesher);
            d->mesher = NULL;
        }
    }
    if (!d->grid || !d->integ || !d->mesher || !d->frames || !d->pub || !d->pool ||
        ((loaded || grid_block_count(d->grid)) && mesher_mark_all(d->mesher))) {
        fprintf(stderr, "fccmeshd: out of memory\n");
        teardown(d);
        return 1;
    }
    d->srv = server_new(d, err, errlen);
    if (!d->srv) {
        fprintf(stderr, "fccmeshd: %s\n", err);
        teardown(d);
        return 1;
    }
    return 0;
}

/* Threads, the listening lines tools wait for, --http, --publish. The viewer's bridge (NULL
 * without --http) in *web, the brokers (NULL without --publish) in *brokers; 0, or 1 (stopped
 * and torn down). */
static int start_running(fccmeshd *d, web_bridge **web, broker_set **brokers_out, char *err, size_t errlen)
{
    /* issue 16: --publish (broker_pub.h); before any delta is drained (server_run) */
    broker_set *brokers = broker_daemon_start(d, err, errlen);
    if (!brokers && err[0]) {
        fprintf(stderr, "fccmeshd: %s\n", err);
        teardown(d);
        return 1;
    }
    *brokers_out = brokers;
    if (checkpoint_start(d) || worker_start(d) || capture_start(d)) {
        broker_set_stop(brokers); /* issue 16 */
        stop_threads(d);
        teardown(d);
        return 1;
    }
    for (int i = 0; i < d->cfg.n_listen; i++) {
        char name[200];
        server_listen_name(d->srv, i, name, sizeof name);
        fprintf(stderr, "fccmeshd: listening on %s\n", name);   /* always: tools and tests read it */
    }
    /* --http: the browser viewer (web_viewer.h) */
    *web = web_viewer_start(d, err, errlen);
    if (!*web && err[0]) {
        fprintf(stderr, "fccmeshd: --http: %s\n", err);
        broker_set_stop(brokers); /* issue 16 */
        stop_threads(d);
        teardown(d);
        return 1;
    }
    return 0;
}

/* Serve until a signal, stop, save --state. The exit status. */
static int serve_and_stop(fccmeshd *d, web_bridge *web, broker_set *brokers, char *err, size_t errlen)
{
    notify("READY=1");
    int sig = server_run(d->srv);
    notify("STOPPING=1");
    web_bridge_stop(web); /* after server_run: the BYEs went out through it */
    broker_set_stop(brokers); /* issue 16: after server_run: no more deltas; bounded flush */
    if (sig > 0)
        dlog(LOG_INFO, "signal %d: stopping", sig);
    stop_threads(d);

    int status = sig > 0 ? 0 : 1;
    if (d->cfg.state[0]) {
        if (state_save(d->cfg.state, d, err, errlen)) {
            fprintf(stderr, "fccmeshd: cannot save state: %s\n", err);
            status = 1;
        } else {
            dlog(LOG_INFO, "state saved to %s (%zu blocks)", d->cfg.state, grid_block_count(d->grid));
        }
    }
    teardown(d);
    return status;
}

int main(int argc, char **argv)
{
    static fccmeshd D;
    fccmeshd *d = &D;
    char err[512];
    block_signals();
    int rc = configure(d, argc, argv, err, sizeof err);
    if (rc >= 0)
        return rc;
    uint64_t epoch = 0, seq = 0;
    int loaded = 0;
    if (open_grid(d, &loaded, &epoch, &seq, err, sizeof err) || open_sources(d, err, sizeof err) ||
        setup_fusion(d, loaded) || build_pipeline(d, loaded, err, sizeof err))
        return 1;
    if (loaded)
        dlog(LOG_INFO, "loaded %s: %zu blocks, %llu occupied points (epoch %llu seq %llu -> new epoch %llu, seq from 0)",
             d->cfg.state, grid_block_count(d->grid), (unsigned long long)grid_count_occupied(d->grid),
             (unsigned long long)epoch, (unsigned long long)seq, (unsigned long long)d->epoch);
    web_bridge *web = NULL;
    broker_set *brokers = NULL;
    if (start_running(d, &web, &brokers, err, sizeof err))
        return 1;
    dlog(LOG_INFO, "method %s on %s, spacing %g, epoch %llu, %d source(s)", d->ex->name,
         lattice_name(d->ex->lattice), grid_xf(d->grid)->s, (unsigned long long)d->epoch, d->n_cap);
    return serve_and_stop(d, web, brokers, err, sizeof err);
}
