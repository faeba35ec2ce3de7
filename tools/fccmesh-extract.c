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
#include "base/version.h"
#include "grid/grid.h"
#include "base/clock.h"
#include "grid/grid_file.h"
#include "march/extractor.h"
#include "mesh/mesh_topology.h"
#include "sim/shape.h"
#include "march/surface_split.h"
#include "mesh/mesh_surface.h"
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
            "  --surface S          measured (default): what the views measured, open where nothing was;\n"
            "                       closed: with the fill that closes it (PLY face property measured,\n"
            "                       OBJ groups); slices and shapes are measured everywhere\n"
            "  --min-component N    measured components of fewer triangles are held back as fill\n"
            "                       (default " MESH_SURFACE_MIN_COMPONENT_STR "; 0 keeps all)\n"
            "  --save-grid FILE     save the grid (docs/grid-file.md) before marching\n"
            "  --stats              print one JSON line of mesh and grid statistics\n"
            "  --help               this text\n"
            "  --version            the version\n"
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

/* The flags as given (NULL: not given). */
typedef struct opts {
    const char *shape, *grid, *state, *method, *lattice, *out, *save_grid;
    const char *radius, *minor, *center, *rotate, *offset, *points, *spacing, *image_min;
    const char *surface, *min_component;
    int stats;
} opts;

/* The flags' values, checked. */
typedef struct params {
    const char *input; /* --grid or --state FILE; NULL: digitise sh */
    lattice_kind kind;
    shape sh;
    unsigned long long npts;
    double spacing, radius, minor, center[3], rot[3], offset[3];
    int image_min[3];
    mesh_format fmt;
    const extractor *ex; /* --method, else chosen once the grid is known */
    mesh_surface_kind surface;
    uint32_t min_component;
} params;

/* The grid to march and what --stats reports about it. */
typedef struct input_grid {
    grid_t *g;
    grid_meta *meta;
    unsigned long long points;
    long long object_points;
} input_grid;

/* Read argv into o. Returns -1 to go on, else the exit status (0 after --help, 2 on a bad
 * flag). */
static int parse_args(int argc, char **argv, opts *o)
{
    struct {
        const char *name;
        const char **val;
    } flags[] = {
        {"--shape", &o->shape},       {"--grid", &o->grid},       {"--state", &o->state},
        {"--method", &o->method},     {"--lattice", &o->lattice}, {"--out", &o->out},
        {"--save-grid", &o->save_grid}, {"--radius", &o->radius}, {"--minor", &o->minor},
        {"--center", &o->center},     {"--rotate", &o->rotate},   {"--offset", &o->offset},
        {"--points", &o->points},     {"--spacing", &o->spacing}, {"--image-min", &o->image_min},
        {"--surface", &o->surface},   {"--min-component", &o->min_component},
    };
    const size_t nflags = sizeof flags / sizeof flags[0];
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        }
        if (!strcmp(a, "--version")) {
            printf("fccmesh-extract %s\n", FCCMESH_VERSION);
            return 0;
        }
        if (!strcmp(a, "--stats")) {
            o->stats = 1;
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
    return -1;
}

/* Flag combinations and values -> p. 0, or 2 (usage printed). */
static int check_opts(const opts *o, params *p)
{
    memset(p, 0, sizeof *p);
    p->surface = MESH_SURFACE_MEASURED;
    p->min_component = MESH_SURFACE_MIN_COMPONENT;
    if (o->surface && mesh_surface_parse(o->surface, &p->surface))
        return bad("--surface: measured or closed, not '%s'%s", o->surface, "");
    if (o->min_component && mesh_surface_parse_min_component(o->min_component, &p->min_component))
        return bad("--min-component: not a number of triangles: '%s'%s", o->min_component, "");
    p->input = o->grid ? o->grid : o->state;
    if (o->grid && o->state)
        return bad("--grid and --state are alternatives; give one%s%s", "", "");
    if (p->input && o->shape)
        return bad("--shape and %s are alternatives; give one%s", o->grid ? "--grid" : "--state", "");
    if (p->input) {
        const char *shape_only[][2] = {{"--radius", o->radius}, {"--minor", o->minor},   {"--center", o->center},
                                       {"--rotate", o->rotate}, {"--offset", o->offset}, {"--points", o->points},
                                       {"--spacing", o->spacing}, {"--image-min", o->image_min}};
        for (size_t k = 0; k < sizeof shape_only / sizeof shape_only[0]; k++)
            if (shape_only[k][1])
                return bad("%s applies to --shape, not to a grid read from a file%s", shape_only[k][0], "");
    }
    p->kind = LATTICE_FCC;
    if (o->lattice && lattice_parse(o->lattice, &p->kind))
        return bad("bad --lattice '%s' (fcc or cubic)%s", o->lattice, "");
    p->sh = (shape){.kind = SHAPE_BALL};
    if (o->shape && shape_parse(o->shape, &p->sh.kind))
        return bad("bad --shape '%s' (ball, torus, box, lshape or genus2)%s", o->shape, "");
    p->npts = DEFAULT_POINTS;
    if (o->points && (parse_count(o->points, &p->npts) || p->npts < 1 || p->npts > MAX_POINTS))
        return bad("bad --points '%s' (an integer from 1 to 2^28)%s", o->points, "");
    p->spacing = 1;
    if (o->spacing && (parse_double(o->spacing, &p->spacing) || p->spacing <= 0))
        return bad("bad --spacing '%s' (a number > 0)%s", o->spacing, "");
    if (o->radius && (parse_double(o->radius, &p->radius) || p->radius <= 0))
        return bad("bad --radius '%s' (a number > 0)%s", o->radius, "");
    if (o->minor && (parse_double(o->minor, &p->minor) || p->minor <= 0))
        return bad("bad --minor '%s' (a number > 0)%s", o->minor, "");
    if (o->center && parse_triple(o->center, p->center))
        return bad("bad --center '%s' (x,y,z)%s", o->center, "");
    if (o->rotate && parse_triple(o->rotate, p->rot))
        return bad("bad --rotate '%s' (ax,ay,az in degrees)%s", o->rotate, "");
    if (o->offset && parse_triple(o->offset, p->offset))
        return bad("bad --offset '%s' (x,y,z)%s", o->offset, "");
    if (o->image_min) {
        double m[3];
        if (parse_triple(o->image_min, m))
            return bad("bad --image-min '%s' (x,y,z, integers)%s", o->image_min, "");
        for (int a = 0; a < 3; a++) {
            if (m[a] != floor(m[a]) || fabs(m[a]) > GRID_COORD_LIMIT / 2)
                return bad("bad --image-min '%s' (x,y,z, integers of magnitude up to 2^20)%s", o->image_min, "");
            p->image_min[a] = (int)m[a];
        }
    }
    p->fmt = MESH_FORMAT_UNKNOWN;
    if (o->out && (p->fmt = mesh_format_from_path(o->out)) == MESH_FORMAT_UNKNOWN)
        return bad("bad --out '%s' (the name must end in .ply or .obj)%s", o->out, "");
    if (o->method && !(p->ex = extractor_find(o->method)))
        return bad("unknown --method '%s'%s (see the list of methods below)", o->method, "");
    return 0;
}

/* The grid of --grid/--state; p->kind becomes the file's lattice. 0, 1 (file error) or 2
 * (--lattice contradicts the file). */
static int load_grid(const opts *o, params *p, input_grid *in)
{
    char err[512];
    in->g = grid_file_load(p->input, &in->meta, err, sizeof err);
    if (!in->g) {
        fprintf(stderr, "%s: %s\n", prog, err);
        return 1;
    }
    p->kind = grid_lattice(in->g);
    lattice_kind want;
    if (o->lattice && !lattice_parse(o->lattice, &want) && want != p->kind)
        return bad("--lattice %s, but the grid in the file is on the %s lattice", o->lattice, lattice_name(p->kind));
    uint64_t mp;
    in->points = grid_meta_get_u64(in->meta, "points", &mp) ? grid_lattice_points(in->g) : mp;
    in->object_points = (long long)grid_count_occupied(in->g);
    return 0;
}

/* The shape's size from the flags, else from the image edge ext (world units). */
static void shape_size(const opts *o, const params *p, double ext, shape *sh)
{
    switch (sh->kind) {
    case SHAPE_TORUS:
        sh->R = o->radius ? p->radius : 0.25 * ext;
        sh->r = o->minor ? p->minor : 0.4 * sh->R;
        break;
    case SHAPE_GENUS2:
        sh->R = o->radius ? p->radius : 0.16 * ext;
        sh->r = o->minor ? p->minor : 0.4 * sh->R;
        break;
    default:
        sh->R = o->radius ? p->radius : 0.3 * ext;
        sh->r = o->minor ? p->minor : 0;
        break;
    }
}

/* A new grid with the shape p->sh digitised in the image cube, and its metadata. 0 or 1. */
static int make_shape_grid(const opts *o, params *p, input_grid *in)
{
    int n = image_edge(p->kind, p->npts);
    in->points = image_points(p->kind, n);
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = p->spacing;
    xf_set_rotation_deg(&xf, p->rot[0], p->rot[1], p->rot[2]);
    for (int a = 0; a < 3; a++)
        xf.t[a] = p->offset[a];
    in->g = grid_new(p->kind, &xf);
    if (!in->g) {
        fprintf(stderr, "%s: out of memory\n", prog);
        return 1;
    }
    shape *sh = &p->sh;
    shape_size(o, p, n * p->spacing, sh);
    const int *im = p->image_min;
    if (o->center) {
        memcpy(sh->c, p->center, sizeof p->center);
    } else {
        double mid[3] = {im[0] + (n - 1) / 2.0, im[1] + (n - 1) / 2.0, im[2] + (n - 1) / 2.0};
        xf_to_world(&xf, mid, sh->c);
    }
    int lo[3] = {im[0], im[1], im[2]};
    int hi[3] = {lo[0] + n, lo[1] + n, lo[2] + n};
    in->object_points = shape_digitise(in->g, sh, lo, hi, 1, NULL);
    if (in->object_points < 0) {
        fprintf(stderr, "%s: out of memory digitising the shape\n", prog);
        return 1;
    }
    in->meta = grid_meta_new();
    char src[256];
    snprintf(src, sizeof src, "fccmesh-extract:shape=%s,R=%.17g,r=%.17g,c=%.17g,%.17g,%.17g", shape_name(sh->kind),
             sh->R, sh->r, sh->c[0], sh->c[1], sh->c[2]);
    if (!in->meta || grid_meta_set(in->meta, GRID_META_SOURCE, src) ||
        grid_meta_set_u64(in->meta, "points", in->points)) {
        fprintf(stderr, "%s: out of memory\n", prog);
        return 1;
    }
    return 0;
}

/* The method: explicit, else the file's, else the lattice's default (only when marching);
 * its lattice must be the grid's. 0 or 2. */
static int choose_method(params *p, const input_grid *in, int need_march)
{
    if (!p->ex && need_march) {
        const char *stored = grid_meta_get(in->meta, GRID_META_METHOD);
        const extractor *se = stored ? extractor_find(stored) : NULL;
        if (se && se->lattice == p->kind)
            p->ex = se;
        else
            p->ex = extractor_find(p->kind == LATTICE_FCC ? "delaunay" : "sharp");
        if (!p->ex)
            return bad("no --method given and the default for the %s lattice is not built in%s",
                       lattice_name(p->kind), "");
    }
    if (p->ex && p->ex->lattice != p->kind)
        return bad("--method %s works on the %s lattice", p->ex->name, lattice_name(p->ex->lattice));
    return 0;
}

/* --save-grid (a shape's grid records the method). 0 or 1. */
static int save_grid(const opts *o, const params *p, input_grid *in)
{
    char err[512];
    if (p->ex && !p->input && grid_meta_set(in->meta, GRID_META_METHOD, p->ex->name)) {
        fprintf(stderr, "%s: out of memory\n", prog);
        return 1;
    }
    if (grid_file_save(o->save_grid, in->g, in->meta, err, sizeof err)) {
        fprintf(stderr, "%s: %s\n", prog, err);
        return 1;
    }
    return 0;
}

/* --out. 0 or 1. */
static int write_mesh(const opts *o, const params *p, const input_grid *in, const mesh *m, const uint8_t *measured)
{
    char comment[128], err[512];
    snprintf(comment, sizeof comment, "fccmesh-extract method=%s lattice=%s", p->ex->name, lattice_name(p->kind));
    if (mesh_export_kinds(o->out, p->fmt, m, measured, grid_xf(in->g), comment, err, sizeof err)) {
        fprintf(stderr, "%s: %s\n", prog, err);
        return 1;
    }
    return 0;
}

/* --stats: one JSON line on stdout. 0 or 1. */
static int print_stats(const params *p, const input_grid *in, const mesh *m, const uint8_t *measured,
                       const march_stats *ms, double dt)
{
    uint32_t nmeas = 0;
    for (uint32_t i = 0; measured && i < m->nt; i++)
        nmeas += measured[i];
    mesh_topology tp;
    if (mesh_topology_compute(m, &tp)) {
        fprintf(stderr, "%s: out of memory computing the topology\n", prog);
        return 1;
    }
    printf("{\"method\":");
    json_string(stdout, p->ex->name);
    printf(",\"lattice\":\"%s\",\"input\":", lattice_name(p->kind));
    if (p->input)
        json_string(stdout, p->input);
    else
        printf("\"%s\"", shape_name(p->sh.kind));
    printf(",\"points\":%llu,\"object_points\":%lld,\"blocks\":%zu", in->points, in->object_points,
           grid_block_count(in->g));
    printf(",\"triangles\":%u,\"vertices\":%u,\"edges\":%llu,\"euler\":%lld,\"components\":%u", tp.triangles,
           tp.vertices, (unsigned long long)tp.edges, (long long)tp.euler, tp.components);
    printf(",\"manifold\":%s,\"oriented\":%s,\"boundary_edges\":%llu,\"nonmanifold_edges\":%llu",
           tp.manifold ? "true" : "false", tp.oriented ? "true" : "false", (unsigned long long)tp.boundary_edges,
           (unsigned long long)tp.nonmanifold_edges);
    printf(",\"misoriented_edges\":%llu,\"nonmanifold_vertices\":%u", (unsigned long long)tp.misoriented_edges,
           tp.nonmanifold_vertices);
    printf(",\"surface\":\"%s\",\"triangles_measured\":%u,\"triangles_fill\":%u",
           p->surface == MESH_SURFACE_MEASURED ? "measured" : "closed", nmeas, m->nt - nmeas);
    printf(",\"cells\":%llu,\"unmapped\":%llu,\"nonmanifold\":%llu,\"ms\":%.3f,\"ms_welded\":%.3f}\n",
           (unsigned long long)ms->cells, (unsigned long long)ms->unmapped, (unsigned long long)ms->nonmanifold, dt,
           dt);
    if (fflush(stdout) || ferror(stdout)) {
        fprintf(stderr, "%s: cannot write the stats: %s\n", prog, strerror(errno));
        return 1;
    }
    return 0;
}

/* March (timed to the welded mesh), canonicalise, then --out and --stats. 0 or 1. */
static int march_and_report(const opts *o, const params *p, const input_grid *in)
{
    mesh m;
    march_stats ms = {0};
    double t0 = fcc_now_s();
    int r = march_welded(in->g, p->ex, &m, &ms); /* welded as marched, no sort (march/fcc/fcc_weld.h) */
    double dt = 1e3 * (fcc_now_s() - t0);
    /* files stay canonical (byte-comparable with the daemon's mesh): sorted after timing */
    if (!r)
        r = mesh_canonicalize(&m);
    /* each triangle's kind (docs/depth-fusion.md, "Measured and fill"), then the surface asked for */
    uint8_t *measured = NULL;
    if (!r && m.nt && !(measured = malloc(m.nt)))
        r = -1;
    if (!r && m.nt)
        r = surface_classify(in->g, &m, measured) || mesh_surface_tidy(&m, measured, p->min_component, NULL) ||
            mesh_surface_pick(&m, &measured, p->surface);
    if (r) {
        mesh_free(&m);
        free(measured);
        fprintf(stderr, "%s: out of memory while marching\n", prog);
        return 1;
    }
    int status = 0;
    if (o->out)
        status = write_mesh(o, p, in, &m, measured);
    if (!status && o->stats)
        status = print_stats(p, in, &m, measured, &ms, dt);
    mesh_free(&m);
    free(measured);
    return status;
}

int main(int argc, char **argv)
{
    opts o = {0};
    int status = parse_args(argc, argv, &o);
    if (status >= 0)
        return status;
    params p;
    if (check_opts(&o, &p))
        return 2;
    input_grid in = {0};
    status = p.input ? load_grid(&o, &p, &in) : make_shape_grid(&o, &p, &in);
    int need_march = o.out || o.stats;
    if (!status)
        status = choose_method(&p, &in, need_march);
    if (!status && o.save_grid)
        status = save_grid(&o, &p, &in);
    if (!status && need_march)
        status = march_and_report(&o, &p, &in);
    grid_free(in.g);
    grid_meta_free(in.meta);
    return status;
}
