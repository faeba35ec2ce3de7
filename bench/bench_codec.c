/* fccmesh-bench codec [--method M] [--n N] [--reps R] [--input digitised|depth] [--codings none,meshopt,zstd,delta]
 * Block meshes of a torus digitised on an N^3 grid (sim/shape.h) and marched block by block
 * (march/incremental.h, every block dirty), i.e. exactly what the daemon publishes. Per block
 * coding (none / meshopt / zstd): bytes per triangle on the wire (one DELTA holding every
 * block: headers, record headers and bodies), encode and decode throughput in MB/s of the
 * in-memory meshes (12 B per vertex key + 12 B per triangle) against memcpy of the same bytes
 * in the same run, and the bytes per triangle of voxblox's layout (uint16 x,y,z per vertex,
 * three vertices per triangle: 18 B) and of nvblox's (float32 xyz per vertex + int32 indices)
 * for the same block meshes. One JSON line per coding. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "bench/benchlib.h"
#include "base/clock.h"
#include "march/incremental.h"
#include "proto/proto.h"
#include "sim/shape.h"

static double now(void) { return fcc_now_s(); }

/* The codings a comma-separated list names, as bits 1 << coding; -1 (reported) when an item
 * names none. */
static int codings_mask(const char *list)
{
    int mask = 0;
    for (const char *p = list; *p;) {
        const char *e = strchr(p, ',');
        const size_t k = e ? (size_t)(e - p) : strlen(p);
        int c = 0;
        while (c < PROTO_CODING_COUNT && (strlen(proto_coding_name(c)) != k || strncmp(p, proto_coding_name(c), k)))
            c++;
        if (c == PROTO_CODING_COUNT) {
            fprintf(stderr, "fccmesh-bench codec: unknown coding '%.*s' in --codings\n", (int)k, p);
            return -1;
        }
        mask |= 1 << c;
        p += k + (e != NULL);
    }
    return mask;
}

static int encode_all(const mesh_delta *d, proto_coding c, proto_buf *out)
{
    proto_mark mk;
    out->n = 0;
    int r = proto_begin_delta(out, &mk, 0, 1, 0, 1);
    for (size_t i = 0; !r && i < d->n; i++)
        r = proto_append_block(out, &mk, d->u[i].id, d->u[i].revision, &d->u[i].m, c);
    return r ? r : proto_finish(out, &mk);
}

int bench_codec(int argc, char **argv)
{
    const char *method = "rd", *input = "digitised", *codings = NULL;
    int n = 128, reps = 5;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--method") && i + 1 < argc)
            method = argv[++i];
        else if (!strcmp(argv[i], "--n") && i + 1 < argc)
            n = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--reps") && i + 1 < argc)
            reps = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--input") && i + 1 < argc)
            input = argv[++i];
        else if (!strcmp(argv[i], "--codings") && i + 1 < argc)
            codings = argv[++i];
        else {
            fprintf(stderr, "usage: fccmesh-bench codec [--method M] [--n N] [--reps R] [--input digitised|depth]\n"
                            "                          [--codings none,meshopt,zstd,delta] (default: all)\n"
                            "  depth: a torus fused from 60 simulated 320x240 views on a sphere at 1 cm\n");
            return 2;
        }
    }
    const int want = codings ? codings_mask(codings) : (1 << PROTO_CODING_COUNT) - 1;
    if (want < 0)
        return 2;
    const extractor *ex = extractor_find(method);
    if (!ex || n < 16 || reps < 1) {
        fprintf(stderr, "fccmesh-bench codec: unknown method '%s' or bad --n/--reps\n", method);
        return 2;
    }
    int depth = !strcmp(input, "depth");
    if (depth && ex->lattice != LATTICE_FCC) {
        fprintf(stderr, "fccmesh-bench codec: --input depth needs an fcc method\n");
        return 2;
    }
    grid_t *g = depth ? bench_scan_grid("torus", 0.01, "sphere", 60, 320, 240, 0) : grid_new(ex->lattice, NULL);
    shape t = {.kind = SHAPE_TORUS, .c = {n / 2.0 + 0.31, n / 2.0 - 0.17, n / 2.0 + 0.23}, .R = 0.3 * n, .r = 0.1 * n};
    int lo[3] = {0, 0, 0}, hi[3] = {n, n, n};
    mesher *ms = g ? mesher_new(g, ex, 1) : NULL;
    mesh_delta d = {0};
    if (!ms || (!depth && shape_digitise(g, &t, lo, hi, 0, NULL) < 0) || mesher_mark_all(ms) < 0 ||
        mesher_march(ms, &d) < 0) {
        fprintf(stderr, "fccmesh-bench codec: out of memory\n");
        return 1;
    }
    /* only non-empty blocks travel in a snapshot; keep those */
    size_t k = 0;
    uint64_t nt = 0, nv = 0;
    size_t mem = 0;
    for (size_t i = 0; i < d.n; i++) {
        if (!d.u[i].m.nt) {
            mesh_free(&d.u[i].m);
            continue;
        }
        d.u[k++] = d.u[i];
        nt += d.u[i].m.nt;
        nv += d.u[i].m.nv;
        mem += mesh_bytes(&d.u[i].m);
    }
    d.n = k;
    double mc = bench_memcpy_s(mem, 20);
    double memcpy_mb_s = mc > 0 ? mem / mc / 1e6 : 0;
    double nvblox = nt ? (12.0 * (double)nv + 12.0 * (double)nt) / (double)nt : 0;
    proto_buf buf = {0};
    for (int c = 0; c < PROTO_CODING_COUNT; c++) {
        if (!(want >> c & 1))
            continue;
        double best_enc = 1e30, best_dec = 1e30;
        int ok = 1;
        for (int r = 0; r < reps && ok; r++) {
            double t0 = now();
            if (encode_all(&d, (proto_coding)c, &buf)) {
                ok = 0;
                break;
            }
            double t1 = now();
            proto_msg m;
            if (proto_decode(buf.p, buf.n, &m)) {
                ok = 0;
                break;
            }
            double t2 = now();
            if (r == 0) { /* the decoded blocks are the marched ones */
                for (size_t i = 0; i < d.n && ok; i++)
                    ok = m.u.blocks.d.u[i].id == d.u[i].id && mesh_equal(&m.u.blocks.d.u[i].m, &d.u[i].m);
            }
            proto_msg_free(&m);
            if (t1 - t0 < best_enc)
                best_enc = t1 - t0;
            if (t2 - t1 < best_dec)
                best_dec = t2 - t1;
        }
        if (!ok) {
            fprintf(stderr, "fccmesh-bench codec: %s round trip failed\n", proto_coding_name(c));
            return 1;
        }
        double enc = mem / best_enc / 1e6, dec = mem / best_dec / 1e6;
        printf("{\"bench\": \"codec\", \"method\": \"%s\", \"shape\": \"torus\", \"input\": \"%s\", \"n\": %d, \"coding\": \"%s\", "
               "\"blocks\": %zu, \"triangles\": %llu, \"vertices\": %llu, \"wire_bytes\": %zu, "
               "\"bytes_per_triangle\": %.3f, \"mesh_bytes\": %zu, \"encode_mb_s\": %.1f, \"decode_mb_s\": %.1f, "
               "\"memcpy_mb_s\": %.1f, \"encode_vs_memcpy\": %.4f, \"decode_vs_memcpy\": %.4f, "
               "\"encode_mtri_s\": %.2f, \"decode_mtri_s\": %.2f, "
               "\"voxblox_bytes_per_triangle\": 18, \"nvblox_bytes_per_triangle\": %.3f, "
               "\"vs_voxblox\": %.3f, \"vs_nvblox\": %.3f}\n",
               method, input, n, proto_coding_name(c), d.n, (unsigned long long)nt, (unsigned long long)nv, buf.n,
               (double)buf.n / (double)nt, mem, enc, dec, memcpy_mb_s, enc / memcpy_mb_s, dec / memcpy_mb_s,
               nt / best_enc / 1e6, nt / best_dec / 1e6, nvblox, (double)buf.n / (double)nt / 18.0,
               (double)buf.n / (double)nt / nvblox);
        fflush(stdout);
    }
    proto_buf_free(&buf);
    mesh_delta_free(&d);
    mesher_free(ms);
    grid_free(g);
    return 0;
}
