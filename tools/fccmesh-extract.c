/* fccmesh-extract: digitise an analytic solid (or read a saved grid / daemon state), march it
 * with any registered extractor, write PLY/OBJ, print stats as one JSON line.
 *
 * Exit status: 0 ok; 1 I/O or file error (message on stderr); 2 bad flag or value (usage on
 * stderr). Run with --help for the flags.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "grid/grid.h"
#include "grid/grid_file.h"
#include "march/extractor.h"
#include "mesh/mesh_topology.h"
#include "sim/shape.h"
#include "tools/mesh_export.h"

#define DEFAULT_POINTS 16384ull
#define MAX_POINTS (1ull << 28)

static const char *prog = "fccmesh-extract";

static void usage(FILE *f)
{
    fprintf(f,
            "usage: %s [input] [options]\n"
            "input (default --shape ball):\n"
            "  --shape ball|torus|box|lshape|genus2  digitise an analytic solid\n"
            "  --grid FILE          read a grid saved with --save-grid\n"
            "  --state FILE         read the daemon's saved state (the same file format)\n"
            "shape options (lengths in lattice units unless --spacing says otherwise):\n"
            "  --points N           image of about N lattice points: the cube [0,n)^3 (default %llu)\n"
            "  --image-min x,y,z    integer lattice position of the image's first corner (default 0,0,0:\n"
            "                       the image is [x,x+n)*[y,y+n)*[z,z+n))\n"
            "  --lattice fcc|cubic  lattice of the image (default fcc)\n"
            "  --radius R           ball radius, torus major radius, box half-edge\n"
            "  --minor r            torus (and genus2) tube radius\n"
            "  --center x,y,z       world position of the shape (default: centre of the image)\n"
            "  --rotate ax,ay,az    lattice rotation R, degrees (R = Rz*Ry*Rx)\n"
            "  --offset x,y,z       translation t of the lattice (world = t + s*R*p)\n"
            "  --spacing S          world length of one lattice unit (default 1)\n"
            "marching and output:\n"
            "  --method NAME        extractor (default: the state file's method, else delaunay on fcc,\n"
            "                       sharp on cubic); its lattice must match the grid's\n"
            "  --out FILE.ply|FILE.obj  write the mesh (binary little-endian PLY, or OBJ)\n"
            "  --save-grid FILE     save the grid (docs/grid-file.md) before marching\n"
            "  --stats              print one JSON line of mesh and grid statistics\n"
            "  --help               this text\n"
            "methods:",
            prog, DEFAULT_POINTS);
    for (size_t i = 0; i < extractor_count(); i++)
        fprintf(f, " %s(%s)", extractor_at(i)->name, lattice_name(extractor_at(i)->lattice));
    if (!extractor_count())
        fprintf(f, " (none registered)");
    fprintf(f, "\nexit status: 0 ok, 1 file or I/O error, 2 bad flag or value\n");
}

static int bad(const char *fmt, const char *a, const char *b)
{
    fprintf(stderr, "%s: ", prog);
    fprintf(stderr, fmt, a, b);
    fprintf(stderr, "\n");
    usage(stderr);
    return 2;
}

static int parse_double(const char *s, double *out)
{
    if (!s || !*s)
        return -1;
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (*end || errno || !isfinite(v))
        return -1;
    *out = v;
    return 0;
}

static int parse_triple(const char *s, double out[3])
{
    char buf[256];
    if (!s || strlen(s) >= sizeof buf)
        return -1;
    strcpy(buf, s);
    char *p = buf;
    for (int i = 0; i < 3; i++) {
        char *comma = strchr(p, ',');
        if ((i < 2) != (comma != NULL))
            return -1;
        if (comma)
            *comma = 0;
        if (parse_double(p, &out[i]))
            return -1;
        p = comma ? comma + 1 : p;
    }
    return 0;
}

static int parse_count(const char *s, unsigned long long *out)
{
    if (!s || *s < '0' || *s > '9')
        return -1;
    char *end;
    errno = 0;
    unsigned long long v = strtoull(s, &end, 10);
    if (*end || errno)
        return -1;
    *out = v;
    return 0;
}

static void json_string(FILE *f, const char *s)
{
    fputc('"', f);
    for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
        if (*p == '"' || *p == '\\')
            fprintf(f, "\\%c", *p);
        else if (*p < 0x20)
            fprintf(f, "\\u%04x", *p);
        else
            fputc(*p, f);
    }
    fputc('"', f);
}

/* Edge n of the cube [0,n)^3 holding about N lattice points. */
static int image_edge(lattice_kind k, unsigned long long npts)
{
    double per = k == LATTICE_FCC ? 2.0 : 1.0;
    int n = (int)llround(cbrt(per * (double)npts));
    return n < 1 ? 1 : n;
}

static unsigned long long image_points(lattice_kind k, int n)
{
    unsigned long long c = (unsigned long long)n * (unsigned long long)n * (unsigned long long)n;
    return k == LATTICE_FCC ? (c + (unsigned long long)(n & 1)) / 2 : c;
}

static unsigned long long grid_lattice_points(const grid_t *g)
{
    unsigned long long per = grid_lattice(g) == LATTICE_FCC ? GRID_B_VOL / 2 : GRID_B_VOL;
    return per * grid_block_count(g);
}

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

typedef struct opts {
    const char *shape, *grid, *state, *method, *lattice, *out, *save_grid;
    const char *radius, *minor, *center, *rotate, *offset, *points, *spacing, *image_min;
    int stats;
} opts;

int main(int argc, char **argv)
{
    opts o = {0};
    struct {
        const char *name;
        const char **val;
    } flags[] = {
        {"--shape", &o.shape},       {"--grid", &o.grid},       {"--state", &o.state},
        {"--method", &o.method},     {"--lattice", &o.lattice}, {"--out", &o.out},
        {"--save-grid", &o.save_grid}, {"--radius", &o.radius}, {"--minor", &o.minor},
        {"--center", &o.center},     {"--rotate", &o.rotate},   {"--offset", &o.offset},
        {"--points", &o.points},     {"--spacing", &o.spacing}, {"--image-min", &o.image_min},
    };
    const size_t nflags = sizeof flags / sizeof flags[0];
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        }
        if (!strcmp(a, "--stats")) {
            o.stats = 1;
            continue;
        }
        const char *eq = strchr(a, '=');
        size_t nl = eq ? (size_t)(eq - a) : strlen(a);
        size_t f = 0;
        while (f < nflags && !(strlen(flags[f].name) == nl && !strncmp(flags[f].name, a, nl)))
            f++;
        if (f == nflags)
            return bad("unknown flag '%s'%s", a, "");
        const char *v = eq ? eq + 1 : (i + 1 < argc ? argv[++i] : NULL);
        if (!v)
            return bad("%s needs a value%s", flags[f].name, "");
        if (*flags[f].val)
            return bad("%s given twice%s", flags[f].name, "");
        *flags[f].val = v;
    }

    /* ---- check flags and values --------------------------------------------------------- */
    const char *input = o.grid ? o.grid : o.state;
    if (o.grid && o.state)
        return bad("--grid and --state are alternatives; give one%s%s", "", "");
    if (input && o.shape)
        return bad("--shape and %s are alternatives; give one%s", o.grid ? "--grid" : "--state", "");
    if (input) {
        const char *shape_only[][2] = {{"--radius", o.radius}, {"--minor", o.minor},   {"--center", o.center},
                                       {"--rotate", o.rotate}, {"--offset", o.offset}, {"--points", o.points},
                                       {"--spacing", o.spacing}, {"--image-min", o.image_min}};
        for (size_t k = 0; k < sizeof shape_only / sizeof shape_only[0]; k++)
            if (shape_only[k][1])
                return bad("%s applies to --shape, not to a grid read from a file%s", shape_only[k][0], "");
    }
    lattice_kind kind = LATTICE_FCC;
    if (o.lattice && lattice_parse(o.lattice, &kind))
        return bad("bad --lattice '%s' (fcc or cubic)%s", o.lattice, "");
    shape sh = {.kind = SHAPE_BALL};
    if (o.shape && shape_parse(o.shape, &sh.kind))
        return bad("bad --shape '%s' (ball, torus, box, lshape or genus2)%s", o.shape, "");
    unsigned long long npts = DEFAULT_POINTS;
    if (o.points && (parse_count(o.points, &npts) || npts < 1 || npts > MAX_POINTS))
        return bad("bad --points '%s' (an integer from 1 to 2^28)%s", o.points, "");
    double spacing = 1, radius = 0, minor = 0, center[3], rot[3] = {0, 0, 0}, offset[3] = {0, 0, 0};
    if (o.spacing && (parse_double(o.spacing, &spacing) || spacing <= 0))
        return bad("bad --spacing '%s' (a number > 0)%s", o.spacing, "");
    if (o.radius && (parse_double(o.radius, &radius) || radius <= 0))
        return bad("bad --radius '%s' (a number > 0)%s", o.radius, "");
    if (o.minor && (parse_double(o.minor, &minor) || minor <= 0))
        return bad("bad --minor '%s' (a number > 0)%s", o.minor, "");
    if (o.center && parse_triple(o.center, center))
        return bad("bad --center '%s' (x,y,z)%s", o.center, "");
    if (o.rotate && parse_triple(o.rotate, rot))
        return bad("bad --rotate '%s' (ax,ay,az in degrees)%s", o.rotate, "");
    if (o.offset && parse_triple(o.offset, offset))
        return bad("bad --offset '%s' (x,y,z)%s", o.offset, "");
    int image_min[3] = {0, 0, 0};
    if (o.image_min) {
        double m[3];
        if (parse_triple(o.image_min, m))
            return bad("bad --image-min '%s' (x,y,z, integers)%s", o.image_min, "");
        for (int a = 0; a < 3; a++) {
            if (m[a] != floor(m[a]) || fabs(m[a]) > GRID_COORD_LIMIT / 2)
                return bad("bad --image-min '%s' (x,y,z, integers of magnitude up to 2^20)%s", o.image_min, "");
            image_min[a] = (int)m[a];
        }
    }
    mesh_format fmt = MESH_FORMAT_UNKNOWN;
    if (o.out && (fmt = mesh_format_from_path(o.out)) == MESH_FORMAT_UNKNOWN)
        return bad("bad --out '%s' (the name must end in .ply or .obj)%s", o.out, "");
    const extractor *ex = NULL;
    if (o.method && !(ex = extractor_find(o.method)))
        return bad("unknown --method '%s'%s (see the list of methods below)", o.method, "");

    /* ---- the grid ----------------------------------------------------------------------- */
    char err[512];
    grid_t *g = NULL;
    grid_meta *meta = NULL;
    unsigned long long points;
    long long object_points;
    if (input) {
        g = grid_file_load(input, &meta, err, sizeof err);
        if (!g) {
            fprintf(stderr, "%s: %s\n", prog, err);
            return 1;
        }
        kind = grid_lattice(g);
        lattice_kind want;
        if (o.lattice && !lattice_parse(o.lattice, &want) && want != kind) {
            grid_free(g);
            grid_meta_free(meta);
            return bad("--lattice %s, but the grid in the file is on the %s lattice", o.lattice, lattice_name(kind));
        }
        uint64_t mp;
        points = grid_meta_get_u64(meta, "points", &mp) ? grid_lattice_points(g) : mp;
        object_points = (long long)grid_count_occupied(g);
    } else {
        int n = image_edge(kind, npts);
        points = image_points(kind, n);
        lattice_xf xf;
        xf_identity(&xf);
        xf.s = spacing;
        xf_set_rotation_deg(&xf, rot[0], rot[1], rot[2]);
        for (int a = 0; a < 3; a++)
            xf.t[a] = offset[a];
        g = grid_new(kind, &xf);
        if (!g) {
            fprintf(stderr, "%s: out of memory\n", prog);
            return 1;
        }
        double ext = n * spacing; /* image edge in world units */
        switch (sh.kind) {
        case SHAPE_TORUS:
            sh.R = o.radius ? radius : 0.25 * ext;
            sh.r = o.minor ? minor : 0.4 * sh.R;
            break;
        case SHAPE_GENUS2:
            sh.R = o.radius ? radius : 0.16 * ext;
            sh.r = o.minor ? minor : 0.4 * sh.R;
            break;
        default:
            sh.R = o.radius ? radius : 0.3 * ext;
            sh.r = o.minor ? minor : 0;
            break;
        }
        if (o.center) {
            memcpy(sh.c, center, sizeof center);
        } else {
            double mid[3] = {image_min[0] + (n - 1) / 2.0, image_min[1] + (n - 1) / 2.0, image_min[2] + (n - 1) / 2.0};
            xf_to_world(&xf, mid, sh.c);
        }
        int lo[3] = {image_min[0], image_min[1], image_min[2]};
        int hi[3] = {lo[0] + n, lo[1] + n, lo[2] + n};
        object_points = shape_digitise(g, &sh, lo, hi, 1, NULL);
        if (object_points < 0) {
            fprintf(stderr, "%s: out of memory digitising the shape\n", prog);
            grid_free(g);
            return 1;
        }
        meta = grid_meta_new();
        char src[256];
        snprintf(src, sizeof src, "fccmesh-extract:shape=%s,R=%.17g,r=%.17g,c=%.17g,%.17g,%.17g",
                 shape_name(sh.kind), sh.R, sh.r, sh.c[0], sh.c[1], sh.c[2]);
        if (!meta || grid_meta_set(meta, GRID_META_SOURCE, src) || grid_meta_set_u64(meta, "points", points)) {
            fprintf(stderr, "%s: out of memory\n", prog);
            grid_free(g);
            grid_meta_free(meta);
            return 1;
        }
    }

    /* ---- method: explicit, else the file's, else the lattice's default ----------------- */
    int need_march = o.out || o.stats;
    if (!ex && need_march) {
        const char *stored = grid_meta_get(meta, GRID_META_METHOD);
        const extractor *se = stored ? extractor_find(stored) : NULL;
        if (se && se->lattice == kind)
            ex = se;
        else
            ex = extractor_find(kind == LATTICE_FCC ? "delaunay" : "sharp");
        if (!ex) {
            grid_free(g);
            grid_meta_free(meta);
            return bad("no --method given and the default for the %s lattice is not built in%s",
                       lattice_name(kind), "");
        }
    }
    if (ex && ex->lattice != kind) {
        grid_free(g);
        grid_meta_free(meta);
        return bad("--method %s works on the %s lattice", ex->name, lattice_name(ex->lattice));
    }

    int status = 0;
    if (o.save_grid) {
        if (ex && !input && grid_meta_set(meta, GRID_META_METHOD, ex->name))
            status = 1, fprintf(stderr, "%s: out of memory\n", prog);
        else if (grid_file_save(o.save_grid, g, meta, err, sizeof err))
            status = 1, fprintf(stderr, "%s: %s\n", prog, err);
    }

    if (!status && need_march) {
        mesh m;
        march_stats ms = {0};
        double t0 = now_ms();
        int r = march_welded(g, ex, &m, &ms); /* welded as marched, no sort (march/fcc/fcc_weld.h) */
        double dt = now_ms() - t0;
        /* files stay canonical (byte-comparable with the daemon's mesh): sorted after timing */
        if (!r)
            r = mesh_canonicalize(&m);
        if (r) {
            fprintf(stderr, "%s: out of memory while marching\n", prog);
            status = 1;
        }
        if (!status && o.out) {
            char comment[128];
            snprintf(comment, sizeof comment, "fccmesh-extract method=%s lattice=%s", ex->name, lattice_name(kind));
            if (mesh_export(o.out, fmt, &m, grid_xf(g), comment, err, sizeof err)) {
                fprintf(stderr, "%s: %s\n", prog, err);
                status = 1;
            }
        }
        if (!status && o.stats) {
            mesh_topology tp;
            if (mesh_topology_compute(&m, &tp)) {
                fprintf(stderr, "%s: out of memory computing the topology\n", prog);
                status = 1;
            } else {
                printf("{\"method\":");
                json_string(stdout, ex->name);
                printf(",\"lattice\":\"%s\",\"input\":", lattice_name(kind));
                if (input)
                    json_string(stdout, input);
                else
                    printf("\"%s\"", shape_name(sh.kind));
                printf(",\"points\":%llu,\"object_points\":%lld,\"blocks\":%zu", points, object_points,
                       grid_block_count(g));
                printf(",\"triangles\":%u,\"vertices\":%u,\"edges\":%llu,\"euler\":%lld,\"components\":%u",
                       tp.triangles, tp.vertices, (unsigned long long)tp.edges, (long long)tp.euler, tp.components);
                printf(",\"manifold\":%s,\"oriented\":%s,\"boundary_edges\":%llu,\"nonmanifold_edges\":%llu",
                       tp.manifold ? "true" : "false", tp.oriented ? "true" : "false",
                       (unsigned long long)tp.boundary_edges, (unsigned long long)tp.nonmanifold_edges);
                printf(",\"misoriented_edges\":%llu,\"nonmanifold_vertices\":%u",
                       (unsigned long long)tp.misoriented_edges, tp.nonmanifold_vertices);
                printf(",\"cells\":%llu,\"unmapped\":%llu,\"nonmanifold\":%llu,\"ms\":%.3f,\"ms_welded\":%.3f}\n",
                       (unsigned long long)ms.cells, (unsigned long long)ms.unmapped,
                       (unsigned long long)ms.nonmanifold, dt, dt);
                if (fflush(stdout) || ferror(stdout)) {
                    fprintf(stderr, "%s: cannot write the stats: %s\n", prog, strerror(errno));
                    status = 1;
                }
            }
        }
        if (!r)
            mesh_free(&m);
    }
    grid_free(g);
    grid_meta_free(meta);
    return status;
}
