/* fccmesh-extract, run as a program (FCCMESH_BIN_DIR): bad flags and values exit 2 with the
 * usage; file errors exit 1 naming the file; --stats is one JSON line whose figures say the
 * torus/ball/genus-2 meshes are closed oriented manifolds with the right Euler characteristic
 * for every registered fcc method; --save-grid then --grid (or --state) reproduces the same
 * PLY byte for byte. Tests that need a method skip while none is registered for a lattice. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>
#include "grid/grid_file.h"
#include "march/extractor.h"

static char bin[1024], dir[256];

static int setup(void **state)
{
    const char *b = getenv("FCCMESH_BIN_DIR");
    snprintf(bin, sizeof bin, "%s/fccmesh-extract", b ? b : "build/bin");
    if (access(bin, X_OK)) {
        fprintf(stderr, "cannot run %s (set FCCMESH_BIN_DIR to the build's bin folder)\n", bin);
        return -1;
    }
    snprintf(dir, sizeof dir, "/tmp/fccmesh-cli-XXXXXX");
    return mkdtemp(dir) ? 0 : -1;
}

static int teardown(void **state)
{
    char cmd[300];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    return system(cmd) == 0 ? 0 : -1;
}

static void tmp(char *out, size_t n, const char *name) { snprintf(out, n, "%s/%s", dir, name); }

static char *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        *len = 0;
        return NULL;
    }
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = malloc((size_t)n + 1);
    assert_int_equal(fread(b, 1, (size_t)n, f), (size_t)n);
    b[n] = 0;
    fclose(f);
    *len = (size_t)n;
    return b;
}

typedef struct run_out {
    int status;        /* exit code, or 128+signal */
    char *out, *err;   /* captured stdout / stderr (NUL-terminated) */
} run_out;

static void run_free(run_out *r)
{
    free(r->out);
    free(r->err);
}

/* Run bin with NULL-terminated args; capture everything. */
static run_out run(const char *first, ...)
{
    const char *argv[64];
    int n = 0;
    argv[n++] = bin;
    va_list ap;
    va_start(ap, first);
    for (const char *a = first; a && n < 63; a = va_arg(ap, const char *))
        argv[n++] = a;
    va_end(ap);
    argv[n] = NULL;
    char po[300], pe[300];
    tmp(po, sizeof po, "stdout");
    tmp(pe, sizeof pe, "stderr");
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (!pid) {
        int fo = open(po, O_WRONLY | O_CREAT | O_TRUNC, 0644), fe = open(pe, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        dup2(fo, 1);
        dup2(fe, 2);
        execv(bin, (char *const *)argv);
        _exit(127);
    }
    int st;
    assert_int_equal(waitpid(pid, &st, 0), pid);
    run_out r;
    r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    size_t l;
    r.out = slurp(po, &l);
    r.err = slurp(pe, &l);
    assert_non_null(r.out);
    assert_non_null(r.err);
    return r;
}

/* ---- a small JSON reader for one flat object ---------------------------------------------- */

typedef struct jfield {
    char key[64];
    int type;          /* 'n' number, 'b' bool, 's' string */
    double num;
    int b;
    char str[512];
} jfield;

typedef struct jobj {
    jfield f[64];
    int n;
} jobj;

static const char *jstr(const char *p, char *out, size_t cap)
{
    if (*p++ != '"')
        return NULL;
    size_t k = 0;
    while (*p && *p != '"') {
        char c = *p++;
        if (c == '\\') {
            c = *p++;
            if (c == 'u') {
                unsigned u;
                if (sscanf(p, "%4x", &u) != 1)
                    return NULL;
                c = (char)u;
                p += 4;
            } else if (c != '"' && c != '\\' && c != '/') {
                return NULL;
            }
        }
        if (k + 1 < cap)
            out[k++] = c;
    }
    out[k] = 0;
    return *p == '"' ? p + 1 : NULL;
}

/* 0 if s is exactly one JSON object of scalars followed by one newline. */
static int jparse(const char *s, jobj *o)
{
    o->n = 0;
    const char *p = s;
    if (*p++ != '{')
        return -1;
    for (;;) {
        if (o->n == 64)
            return -1;
        jfield *f = &o->f[o->n];
        if (!(p = jstr(p, f->key, sizeof f->key)) || *p++ != ':')
            return -1;
        if (*p == '"') {
            f->type = 's';
            if (!(p = jstr(p, f->str, sizeof f->str)))
                return -1;
        } else if (!strncmp(p, "true", 4) || !strncmp(p, "false", 5)) {
            f->type = 'b';
            f->b = *p == 't';
            p += f->b ? 4 : 5;
        } else {
            char *e;
            f->type = 'n';
            f->num = strtod(p, &e);
            if (e == p)
                return -1;
            p = e;
        }
        o->n++;
        if (*p == ',') {
            p++;
            continue;
        }
        if (*p++ != '}')
            return -1;
        break;
    }
    return strcmp(p, "\n") ? -1 : 0;
}

static const jfield *jget(const jobj *o, const char *key, int type)
{
    for (int i = 0; i < o->n; i++)
        if (!strcmp(o->f[i].key, key)) {
            if (o->f[i].type != type)
                fail_msg("JSON field %s has the wrong type", key);
            return &o->f[i];
        }
    fail_msg("JSON field %s missing", key);
    return NULL;
}

static double jnum(const jobj *o, const char *k) { return jget(o, k, 'n')->num; }
static int jbool(const jobj *o, const char *k) { return jget(o, k, 'b')->b; }

static void stats_of(run_out *r, jobj *o)
{
    if (r->status)
        fail_msg("exit %d: %s", r->status, r->err);
    if (jparse(r->out, o))
        fail_msg("not one JSON line: '%s'", r->out);
    static const char *must[] = {"triangles", "vertices", "euler", "components", "boundary_edges",
                                 "nonmanifold_edges", "points", "object_points", "ms", "unmapped", "nonmanifold"};
    for (size_t i = 0; i < sizeof must / sizeof must[0]; i++)
        (void)jnum(o, must[i]);
    (void)jbool(o, "manifold");
    (void)jbool(o, "oriented");
    (void)jget(o, "method", 's');
    (void)jget(o, "lattice", 's');
}

static const extractor *first_method(lattice_kind k)
{
    for (size_t i = 0; i < extractor_count(); i++)
        if (extractor_at(i)->lattice == k)
            return extractor_at(i);
    return NULL;
}

/* ---- tests ----------------------------------------------------------------------------- */

static void expect_usage(run_out r, const char *what)
{
    if (r.status != 2)
        fail_msg("%s: exit %d, want 2 (stderr: %s)", what, r.status, r.err);
    if (!strstr(r.err, "usage:"))
        fail_msg("%s: no usage on stderr: %s", what, r.err);
    assert_string_equal(r.out, "");
    run_free(&r);
}

static void test_bad_flags_exit_2(void **state)
{
    expect_usage(run("--bogus", NULL), "unknown flag");
    expect_usage(run("--shape", NULL), "missing value");
    expect_usage(run("--shape", "cube", NULL), "bad shape");
    expect_usage(run("--radius", "-1", NULL), "negative radius");
    expect_usage(run("--radius", "3x", NULL), "junk after number");
    expect_usage(run("--radius", "nan", NULL), "nan radius");
    expect_usage(run("--minor", "0", NULL), "zero minor");
    expect_usage(run("--center", "1,2", NULL), "two coordinates");
    expect_usage(run("--center", "1,2,3,4", NULL), "four coordinates");
    expect_usage(run("--rotate", "a,b,c", NULL), "words as angles");
    expect_usage(run("--offset", "1,,3", NULL), "empty coordinate");
    expect_usage(run("--image-min", "1.5,0,0", NULL), "image corner not on integers");
    expect_usage(run("--image-min", "0,0", NULL), "image corner with two coordinates");
    expect_usage(run("--points", "0", NULL), "zero points");
    expect_usage(run("--points", "-5", NULL), "negative points");
    expect_usage(run("--points", "1e3", NULL), "points not an integer");
    expect_usage(run("--points", "99999999999", NULL), "too many points");
    expect_usage(run("--lattice", "bcc", NULL), "bad lattice");
    expect_usage(run("--spacing", "0", NULL), "zero spacing");
    expect_usage(run("--method", "no-such-method", NULL), "unknown method");
    expect_usage(run("--out", "mesh.stl", NULL), "bad output extension");
    expect_usage(run("--shape", "ball", "--shape", "torus", NULL), "flag twice");
    expect_usage(run("--grid", "a", "--state", "b", NULL), "grid and state");
    expect_usage(run("--grid", "a", "--shape", "ball", NULL), "grid and shape");
    expect_usage(run("--grid", "a", "--radius", "3", NULL), "shape flag with grid");
    expect_usage(run("--points=abc", NULL), "bad value with =");
    /* a method on the other lattice */
    for (size_t i = 0; i < extractor_count(); i++) {
        const extractor *ex = extractor_at(i);
        expect_usage(run("--lattice", ex->lattice == LATTICE_FCC ? "cubic" : "fcc", "--method", ex->name, NULL),
                     "method on the wrong lattice");
    }
    run_out h = run("--help", NULL);
    assert_int_equal(h.status, 0);
    assert_non_null(strstr(h.out, "--save-grid"));
    run_free(&h);
}

static void test_file_errors_exit_1(void **state)
{
    char p[300], q[300];
    tmp(p, sizeof p, "missing.grid");
    run_out r = run("--grid", p, "--save-grid", "/dev/null/x", NULL);
    assert_int_equal(r.status, 1);
    assert_non_null(strstr(r.err, p));
    run_free(&r);
    /* a foreign file */
    tmp(p, sizeof p, "foreign.grid");
    FILE *f = fopen(p, "wb");
    fputs("ply\nformat ascii 1.0\n", f);
    fclose(f);
    r = run("--state", p, "--save-grid", "/dev/null/x", NULL);
    assert_int_equal(r.status, 1);
    assert_non_null(strstr(r.err, p));
    assert_non_null(strstr(r.err, "bad magic"));
    run_free(&r);
    /* unwritable --save-grid */
    tmp(q, sizeof q, "no/such/folder/g.grid");
    r = run("--shape", "ball", "--points", "500", "--save-grid", q, NULL);
    assert_int_equal(r.status, 1);
    assert_non_null(strstr(r.err, q));
    run_free(&r);
    /* unwritable --out */
    const extractor *ex = first_method(LATTICE_FCC);
    if (ex) {
        tmp(q, sizeof q, "no/such/folder/m.ply");
        r = run("--shape", "ball", "--points", "500", "--method", ex->name, "--out", q, NULL);
        assert_int_equal(r.status, 1);
        assert_non_null(strstr(r.err, q));
        run_free(&r);
    }
}

/* --save-grid, then --grid and --state re-save the same bytes (no method needed). */
static void test_save_grid_then_grid_same_file(void **state)
{
    char a[300], b[300], c[300];
    tmp(a, sizeof a, "a.grid");
    tmp(b, sizeof b, "b.grid");
    tmp(c, sizeof c, "c.grid");
    run_out r = run("--shape", "genus2", "--points", "20000", "--rotate", "5,10,15", "--offset", "0.5,0,0.25",
                    "--spacing", "0.5", "--save-grid", a, NULL);
    assert_int_equal(r.status, 0);
    run_free(&r);
    r = run("--grid", a, "--save-grid", b, NULL);
    assert_int_equal(r.status, 0);
    run_free(&r);
    r = run("--state", b, "--save-grid", c, NULL);
    assert_int_equal(r.status, 0);
    run_free(&r);
    size_t la, lb, lc;
    char *ba = slurp(a, &la), *bb = slurp(b, &lb), *bc = slurp(c, &lc);
    assert_true(la > 152);
    assert_int_equal(la, lb);
    assert_int_equal(la, lc);
    assert_memory_equal(ba, bb, la);
    assert_memory_equal(ba, bc, la);
    free(ba);
    free(bb);
    free(bc);
    /* the file holds the transform and about 20000 points */
    char err[512];
    grid_meta *m = NULL;
    grid_t *g = grid_file_load(a, &m, err, sizeof err);
    assert_non_null(g);
    assert_true(grid_xf(g)->s == 0.5 && grid_xf(g)->t[0] == 0.5 && grid_xf(g)->t[2] == 0.25);
    uint64_t pts;
    assert_int_equal(grid_meta_get_u64(m, "points", &pts), 0);
    assert_true(pts > 19000 && pts < 21000);
    grid_free(g);
    grid_meta_free(m);
}

static void test_stats_closed_manifolds_every_fcc_method(void **state)
{
    if (!first_method(LATTICE_FCC))
        skip();
    struct {
        const char *shape, *rotate;
        int euler;
    } cases[] = {
        {"torus", NULL, 0}, {"torus", "17,29,41", 0}, {"ball", "3,-70,11", 2}, {"genus2", NULL, -2},
    };
    /* smaller images under the sanitizers (still r-regular enough for every case) */
    const char *npts = getenv("FCCMESH_SANITIZED") ? "24000" : "65536";
    double want = atof(npts);
    for (size_t i = 0; i < extractor_count(); i++) {
        const extractor *ex = extractor_at(i);
        if (ex->lattice != LATTICE_FCC)
            continue;
        for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
            run_out r = cases[c].rotate ? run("--shape", cases[c].shape, "--points", npts, "--rotate",
                                              cases[c].rotate, "--offset", "0.3,0.1,0.7", "--method", ex->name,
                                              "--stats", NULL)
                                        : run("--shape", cases[c].shape, "--points", npts, "--method", ex->name,
                                              "--stats", NULL);
            jobj o;
            stats_of(&r, &o);
            print_message("%s %s: %s", ex->name, cases[c].shape, r.out);
            assert_string_equal(jget(&o, "method", 's')->str, ex->name);
            assert_string_equal(jget(&o, "lattice", 's')->str, "fcc");
            assert_true(jbool(&o, "manifold"));
            assert_true(jbool(&o, "oriented"));
            assert_true(jnum(&o, "boundary_edges") == 0);
            assert_true(jnum(&o, "nonmanifold_edges") == 0);
            assert_true(jnum(&o, "euler") == cases[c].euler);
            assert_true(jnum(&o, "components") == 1);
            assert_true(jnum(&o, "triangles") > 100);
            assert_true(fabs(jnum(&o, "points") - want) < 0.05 * want); /* n = 51: 66326; n = 36: 23328 */
            assert_true(jnum(&o, "object_points") > 0 && jnum(&o, "object_points") < jnum(&o, "points"));
            run_free(&r);
        }
    }
}

static void test_points_and_centre(void **state)
{
    const extractor *ex = first_method(LATTICE_FCC);
    if (!ex)
        skip();
    /* 16384 fcc points is the cube [0,32)^3 exactly */
    run_out r = run("--shape", "torus", "--points", "16384", "--method", ex->name, "--stats", NULL);
    jobj o;
    stats_of(&r, &o);
    assert_true(jnum(&o, "points") == 16384);
    assert_true(jnum(&o, "euler") == 0 && jbool(&o, "manifold"));
    run_free(&r);
    /* a shape placed outside the image leaves nothing */
    r = run("--shape", "ball", "--points", "16384", "--center", "500,500,500", "--method", ex->name, "--stats",
            NULL);
    stats_of(&r, &o);
    assert_true(jnum(&o, "object_points") == 0 && jnum(&o, "triangles") == 0);
    run_free(&r);
    /* with --spacing the default radius scales: same object points as at spacing 1 */
    run_out a = run("--shape", "ball", "--points", "30000", "--method", ex->name, "--stats", NULL);
    run_out b = run("--shape", "ball", "--points", "30000", "--spacing", "0.01", "--method", ex->name, "--stats",
                    NULL);
    jobj oa, ob;
    stats_of(&a, &oa);
    stats_of(&b, &ob);
    assert_true(jnum(&oa, "object_points") == jnum(&ob, "object_points"));
    assert_true(jnum(&oa, "triangles") == jnum(&ob, "triangles"));
    run_free(&a);
    run_free(&b);
}

static void same_ply_via_grid(const extractor *ex, const char *shape, const char *lattice)
{
    char g[300], p1[300], p2[300], p3[300], o1[300];
    tmp(g, sizeof g, "m.grid");
    tmp(p1, sizeof p1, "m1.ply");
    tmp(p2, sizeof p2, "m2.ply");
    tmp(p3, sizeof p3, "m3.ply");
    tmp(o1, sizeof o1, "m1.obj");
    run_out r = run("--shape", shape, "--lattice", lattice, "--points", "40000", "--rotate", "0,0,30", "--method",
                    ex->name, "--save-grid", g, "--out", p1, NULL);
    if (r.status)
        fail_msg("%s", r.err);
    run_free(&r);
    r = run("--grid", g, "--method", ex->name, "--out", p2, NULL);
    assert_int_equal(r.status, 0);
    run_free(&r);
    r = run("--state", g, "--out", p3, "--stats", NULL); /* the method stored in the file */
    assert_int_equal(r.status, 0);
    jobj o;
    stats_of(&r, &o);
    assert_string_equal(jget(&o, "method", 's')->str, ex->name);
    run_free(&r);
    r = run("--grid", g, "--method", ex->name, "--out", o1, NULL);
    assert_int_equal(r.status, 0);
    run_free(&r);
    size_t l1, l2, l3, lo;
    char *b1 = slurp(p1, &l1), *b2 = slurp(p2, &l2), *b3 = slurp(p3, &l3), *bo = slurp(o1, &lo);
    assert_non_null(b1);
    assert_true(l1 > 300);
    assert_int_equal(l1, l2);
    assert_int_equal(l1, l3);
    assert_memory_equal(b1, b2, l1);
    assert_memory_equal(b1, b3, l1);
    assert_true(lo > 0 && !strncmp(bo, "# fccmesh-extract", 17));
    free(b1);
    free(b2);
    free(b3);
    free(bo);
}

static void test_save_grid_then_grid_same_ply(void **state)
{
    int any = 0;
    for (size_t i = 0; i < extractor_count(); i++) {
        const extractor *ex = extractor_at(i);
        same_ply_via_grid(ex, ex->lattice == LATTICE_FCC ? "torus" : "lshape", lattice_name(ex->lattice));
        any = 1;
    }
    if (!any)
        skip();
}

/* A state file as the daemon writes it (metadata method/epoch/sequence/source) is accepted. */
static void test_daemon_state_accepted(void **state)
{
    const extractor *ex = first_method(LATTICE_FCC);
    if (!ex)
        skip();
    char p[300], err[512];
    tmp(p, sizeof p, "daemon.state");
    grid_t *g = grid_new(LATTICE_FCC, NULL);
    for (int z = -20; z < 20; z++)
        for (int y = -20; y < 20; y++)
            for (int x = -20; x < 20; x++)
                if (fcc_is_point(x, y, z) && x * x + y * y + z * z < 100)
                    grid_set(g, x, y, z, 30, NULL);
    grid_meta *m = grid_meta_new();
    grid_meta_set(m, GRID_META_METHOD, ex->name);
    grid_meta_set_u64(m, GRID_META_EPOCH, 4);
    grid_meta_set_u64(m, GRID_META_SEQUENCE, 981);
    grid_meta_set(m, GRID_META_SOURCE, "sim:scene=ball,fps=30");
    assert_int_equal(grid_file_save(p, g, m, err, sizeof err), 0);
    run_out r = run("--state", p, "--stats", NULL);
    jobj o;
    stats_of(&r, &o);
    assert_string_equal(jget(&o, "method", 's')->str, ex->name);
    assert_true(jbool(&o, "manifold") && jnum(&o, "euler") == 2 && jnum(&o, "components") == 1);
    assert_true(jnum(&o, "object_points") == (double)grid_count_occupied(g));
    run_free(&r);
    grid_free(g);
    grid_meta_free(m);
}

static void test_cubic_methods_run(void **state)
{
    if (!first_method(LATTICE_CUBIC))
        skip();
    for (size_t i = 0; i < extractor_count(); i++) {
        const extractor *ex = extractor_at(i);
        if (ex->lattice != LATTICE_CUBIC)
            continue;
        run_out r = run("--shape", "box", "--lattice", "cubic", "--points", "27000", "--method", ex->name, "--stats",
                        NULL);
        jobj o;
        stats_of(&r, &o);
        assert_true(jnum(&o, "points") == 27000);
        assert_true(jnum(&o, "triangles") > 0);
        assert_string_equal(jget(&o, "lattice", 's')->str, "cubic");
        run_free(&r);
    }
    /* the cubic default method is sharp */
    if (extractor_find("sharp")) {
        run_out r = run("--shape", "lshape", "--lattice", "cubic", "--points", "8000", "--stats", NULL);
        jobj o;
        stats_of(&r, &o);
        assert_string_equal(jget(&o, "method", 's')->str, "sharp");
        run_free(&r);
    }
}

/* --surface and --min-component on a grid with fill: a ball of which only the half x < 0 was
 * observed (grid_set), in a working volume; the rest is unknown and not hidden, so the mesh
 * closes the half ball with a cap whose vertices are not measured; a speck (one point) is a
 * small measured component. closed: every triangle,
 * the same count whatever --min-component; measured (the default): the closed mesh's
 * measured triangles; a --min-component above every component's size leaves none measured,
 * 0 holds nothing back. */
static void surface_stats(const char *grid, const char *surface, const char *minc, jobj *o)
{
    const char *argv[8] = {"--grid", grid, "--stats", NULL, NULL, NULL, NULL, NULL};
    int n = 3;
    if (surface) {
        argv[n++] = "--surface";
        argv[n++] = surface;
    }
    if (minc) {
        argv[n++] = "--min-component";
        argv[n++] = minc;
    }
    run_out r = run(argv[0], argv[1], argv[2], argv[3], argv[4], argv[5], argv[6], NULL);
    stats_of(&r, o);
    run_free(&r);
}

static void test_surface_and_min_component(void **state)
{
    (void)state;
    if (!extractor_find("delaunay"))
        skip();
    char p[300], err[512];
    tmp(p, sizeof p, "half.grid");
    grid_t *g = grid_new(LATTICE_FCC, NULL);
    const int blo[3] = {-2, -2, -2}, bhi[3] = {1, 1, 1};
    assert_int_equal(grid_set_volume(g, blo, bhi, NULL), 0);
    for (int z = -30; z < 30; z++)
        for (int y = -30; y < 30; y++)
            for (int x = -30; x < 0; x++)
                if (fcc_is_point(x, y, z))
                    grid_set(g, x, y, z, x * x + y * y + z * z < 144 ? 30 : -30, NULL);
    grid_set(g, -24, -24, -24, 30, NULL); /* a speck: one measured component of a few triangles */
    grid_meta *m = grid_meta_new();
    grid_meta_set(m, GRID_META_METHOD, "delaunay");
    assert_int_equal(grid_file_save(p, g, m, err, sizeof err), 0);
    grid_free(g);
    grid_meta_free(m);
    jobj def, meas, meas32, closed, closed0, closed_all, meas0, meas_all;
    surface_stats(p, NULL, NULL, &def);
    surface_stats(p, "measured", NULL, &meas);
    surface_stats(p, "measured", "32", &meas32);
    surface_stats(p, "closed", NULL, &closed);
    surface_stats(p, "closed", "0", &closed0);
    surface_stats(p, "closed", "4294967295", &closed_all);
    surface_stats(p, "measured", "0", &meas0);
    surface_stats(p, "measured", "4294967295", &meas_all);
    assert_string_equal(jget(&def, "surface", 's')->str, "measured");
    assert_string_equal(jget(&closed, "surface", 's')->str, "closed");
    const double nt = jnum(&closed, "triangles");
    print_message("half ball: %g triangles closed, %g measured (%g with --min-component 0)\n", nt,
                  jnum(&closed, "triangles_measured"), jnum(&closed0, "triangles_measured"));
    /* the closed mesh: a closed manifold, the same triangles whatever --min-component */
    assert_true(jbool(&closed, "manifold") && jnum(&closed, "boundary_edges") == 0);
    assert_true(jnum(&closed0, "triangles") == nt && jnum(&closed_all, "triangles") == nt);
    assert_true(jnum(&closed, "triangles_measured") + jnum(&closed, "triangles_fill") == nt);
    assert_true(jnum(&closed0, "triangles_fill") > 0); /* the cap */
    assert_true(jnum(&closed0, "triangles_measured") > 32);
    /* the default is the measured surface with --min-component 32 */
    assert_true(jnum(&def, "triangles") == jnum(&meas, "triangles"));
    assert_true(jnum(&meas, "triangles") == jnum(&meas32, "triangles"));
    assert_true(jnum(&meas, "triangles") == jnum(&closed, "triangles_measured"));
    assert_true(jnum(&meas, "triangles_fill") == 0 && jnum(&meas, "boundary_edges") > 0);
    /* 0 keeps every component, a bound above all of them none */
    assert_true(jnum(&meas0, "triangles") == jnum(&closed0, "triangles_measured"));
    assert_true(jnum(&meas0, "triangles") > jnum(&meas, "triangles")); /* the speck, held back by default */
    assert_true(jnum(&meas0, "triangles") - jnum(&meas, "triangles") < 32);
    assert_true(jnum(&meas0, "components") == jnum(&meas, "components") + 1);
    assert_true(jnum(&closed_all, "triangles_measured") == 0 && jnum(&meas_all, "triangles") == 0);
    unlink(p);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bad_flags_exit_2),
        cmocka_unit_test(test_file_errors_exit_1),
        cmocka_unit_test(test_save_grid_then_grid_same_file),
        cmocka_unit_test(test_stats_closed_manifolds_every_fcc_method),
        cmocka_unit_test(test_points_and_centre),
        cmocka_unit_test(test_save_grid_then_grid_same_ply),
        cmocka_unit_test(test_daemon_state_accepted),
        cmocka_unit_test(test_cubic_methods_run),
        cmocka_unit_test(test_surface_and_min_component),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
