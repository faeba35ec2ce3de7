/* fccmesh-cat: connect to fccmeshd with libfccmesh, keep the mesh from the snapshot and the
 * deltas, and write the welded mesh (the canonical union of the blocks) as PLY or OBJ.
 *
 *   fccmesh-cat --connect ADDR --out FILE.ply [--exit-when-idle SECONDS] [--stats] [--token T]
 *
 * It writes when the server closes (BYE), on SIGINT/SIGTERM, or - with --exit-when-idle -
 * once the mesh has been complete (LIVE) and unchanged for that many seconds.
 * --stats prints one JSON line: triangles, vertices, blocks, deltas, snapshots, bytes.
 * Exit status: 0 after writing; 1 connection, protocol or file error; 2 bad usage.
 */
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "base/version.h"
#include "proto/client.h"
#include "base/clock.h"
#include "mesh/mesh_surface.h"
#include "tools/mesh_export.h"

static volatile sig_atomic_t g_stop;
static void on_signal(int s) { g_stop = s; }

static void usage(FILE *f)
{
    fputs("usage: fccmesh-cat --connect ADDR --out FILE.ply|FILE.obj [--exit-when-idle SECONDS] [--stats]\n"
          "                   [--token T] [--surface measured|closed] [--min-component N]\n"
          "  --connect ADDR          tcp://HOST:PORT or unix:PATH of a running fccmeshd, or\n"
          "                          mqtt://HOST:PORT/PREFIX (mqtts://...?ca=FILE) of a broker it publishes to\n"
          "  --out FILE              where to write the welded mesh (PLY binary or OBJ, by extension)\n"
          "  --exit-when-idle S      write and exit once the mesh is complete and unchanged for S seconds\n"
          "                          (default: run until the server says BYE or a signal arrives)\n"
          "  --surface S             measured (default): what was seen, open where nothing was; closed:\n"
          "                          with the fill that closes it (PLY face property measured, OBJ groups)\n"
          "  --min-component N       measured components of fewer than N triangles are held back as fill\n"
          "                          (default " MESH_SURFACE_MIN_COMPONENT_STR "; 0 keeps every one)\n"
          "  --stats                 print one JSON line (triangles, vertices, blocks, deltas, bytes)\n"
          "  --token T               shared token for the server\n"
          "  --help                  this text\n"
          "  --version               the version\n"
          "exit status: 0 after writing, 1 connection/protocol/file error, 2 bad usage\n",
          f);
}

static int bad(const char *what, const char *arg)
{
    fprintf(stderr, "fccmesh-cat: %s%s%s\n", what, arg ? " " : "", arg ? arg : "");
    usage(stderr);
    return 2;
}

static double g_last_change;
static void on_block(void *u, fccmesh_block_id id, uint64_t rev, const fccmesh_block *m)
{
    (void)u;
    (void)id;
    (void)rev;
    (void)m;
    g_last_change = fcc_now_s();
}

int main(int argc, char **argv)
{
    const char *addr = NULL, *out = NULL, *token = NULL;
    double idle = -1;
    int stats = 0;
    mesh_surface_kind surface = MESH_SURFACE_MEASURED;
    uint32_t min_component = MESH_SURFACE_MIN_COMPONENT;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(a, "--version")) {
            printf("fccmesh-cat %s\n", FCCMESH_VERSION);
            return 0;
        } else if (!strcmp(a, "--stats")) {
            stats = 1;
        } else if (!strcmp(a, "--connect") || !strcmp(a, "--out") || !strcmp(a, "--token") ||
                   !strcmp(a, "--exit-when-idle") || !strcmp(a, "--surface") || !strcmp(a, "--min-component")) {
            if (i + 1 >= argc)
                return bad(a, "needs a value");
            const char *v = argv[++i];
            if (!strcmp(a, "--connect"))
                addr = v;
            else if (!strcmp(a, "--out"))
                out = v;
            else if (!strcmp(a, "--token"))
                token = v;
            else if (!strcmp(a, "--surface")) {
                if (mesh_surface_parse(v, &surface))
                    return bad("--surface: measured or closed, not", v);
            } else if (!strcmp(a, "--min-component")) {
                if (mesh_surface_parse_min_component(v, &min_component))
                    return bad("--min-component: not a number of triangles:", v);
            } else {
                char *end;
                errno = 0;
                idle = strtod(v, &end);
                if (end == v || *end || errno || !isfinite(idle) || idle < 0 || idle > 1e6)
                    return bad("--exit-when-idle: not a number of seconds:", v);
            }
        } else {
            return bad("unknown argument", a);
        }
    }
    if (!addr)
        return bad("--connect ADDR is required", NULL);
    if (!out)
        return bad("--out FILE is required", NULL);
    mesh_format fmt = mesh_format_from_path(out);
    if (fmt == MESH_FORMAT_UNKNOWN)
        return bad("--out must end in .ply or .obj:", out);

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    fccmesh_options o;
    memset(&o, 0, sizeof o);
    o.token = token;
    o.codings = FCCMESH_CODINGS_ALL;
    o.name = "fccmesh-cat";
    o.cb.on_block = on_block;
    char why[1100] = "";
    o.why = why;
    o.why_len = sizeof why;
    fccmesh_client *c = NULL;
    int rc = fccmesh_connect(addr, &o, &c);
    if (rc < 0) {
        /* the cause (no such socket, refused, bad scheme) or the server's ERROR text */
        fprintf(stderr, "fccmesh-cat: %s: %s%s%s\n", addr, proto_strerror(rc), why[0] ? ": " : "", why);
        return 1;
    }
    g_last_change = fcc_now_s();
    int status = 0;
    while (!g_stop) {
        rc = fccmesh_poll(c, 50);
        if (rc < 0) {
            if (fccmesh_get_state(c) == FCCMESH_CLOSED && rc == -PROTO_E_IO)
                break; /* orderly: BYE or end of stream after a complete state */
            fprintf(stderr, "fccmesh-cat: %s: %s%s%s\n", addr, proto_strerror(rc),
                    *fccmesh_error_text(c) ? ": " : "", fccmesh_error_text(c));
            status = 1;
            break;
        }
        if (idle >= 0 && fccmesh_get_state(c) == FCCMESH_LIVE && fcc_now_s() - g_last_change >= idle)
            break;
    }
    if (status == 0 && fccmesh_get_state(c) != FCCMESH_LIVE && fccmesh_get_state(c) != FCCMESH_CLOSED) {
        fprintf(stderr, "fccmesh-cat: %s: stopped before a complete snapshot arrived\n", addr);
        status = 1;
    }
    const mesh_store *st = fccmesh_store(c);
    mesh m = {0};
    uint8_t *measured = NULL;
    mesh_surface_stats ss = {0, 0, 0};
    if (status == 0 && (mesh_store_union_kinds(st, &m, &measured) ||
                        mesh_surface_tidy(&m, measured, min_component, &ss) ||
                        mesh_surface_pick(&m, &measured, surface))) {
        fprintf(stderr, "fccmesh-cat: out of memory welding the mesh\n");
        status = 1;
    }
    uint32_t nmeas = 0;
    for (uint32_t i = 0; measured && i < m.nt; i++)
        nmeas += measured[i];
    if (status == 0) {
        char err[512], comment[160];
        const proto_welcome *w = fccmesh_welcome(c);
        snprintf(comment, sizeof comment, "fccmesh-cat method=%s lattice=%s", w->method,
                 lattice_name((lattice_kind)w->lattice));
        if (mesh_export_kinds(out, fmt, &m, measured, &w->xf, comment, err, sizeof err)) {
            fprintf(stderr, "fccmesh-cat: %s\n", err);
            status = 1;
        } else if (stats) {
            fccmesh_counters k;
            fccmesh_get_counters(c, &k);
            uint64_t ep, sq;
            fccmesh_position(c, &ep, &sq);
            printf("{\"triangles\":%u,\"vertices\":%u,\"triangles_measured\":%u,\"triangles_fill\":%u,"
                   "\"surface\":\"%s\",\"fans_split\":%u,\"components_dropped\":%u,"
                   "\"blocks\":%zu,\"deltas\":%llu,\"snapshots\":%llu,"
                   "\"bytes\":%llu,\"bytes_per_triangle\":%.3f,\"epoch\":%llu,\"seq\":%llu,\"method\":\"%s\"}\n",
                   m.nt, m.nv, nmeas, m.nt - nmeas, surface == MESH_SURFACE_MEASURED ? "measured" : "closed",
                   ss.fans_split, ss.components_dropped, mesh_store_count(st), (unsigned long long)k.deltas, (unsigned long long)k.snapshots,
                   (unsigned long long)k.bytes_in, m.nt ? (double)k.bytes_in / m.nt : 0.0, (unsigned long long)ep,
                   (unsigned long long)sq, w->method);
        }
    }
    mesh_free(&m);
    free(measured);
    fccmesh_close(c);
    return status;
}
