/* PLY and OBJ export: the files parse back (with the small readers below, written from the
 * format specs) to the mesh's triangle list and to its vertex positions in world coordinates. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "tools/mesh_export.h"

typedef struct parsed {
    float *v;         /* 3 per vertex */
    uint32_t nv;
    uint32_t *t;      /* 3 per face */
    uint32_t nt;
    char comment[256];
    uint8_t *k;       /* per face: PLY's measured property, OBJ's group (1 measured, 0 fill, 2 none) */
    int has_k;        /* the PLY property / any OBJ group line */
} parsed;

static void parsed_free(parsed *p)
{
    free(p->v);
    free(p->t);
    free(p->k);
}

static uint8_t *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    uint8_t *b = malloc((size_t)n + 1);
    assert_int_equal(fread(b, 1, (size_t)n, f), (size_t)n);
    b[n] = 0;
    fclose(f);
    *len = (size_t)n;
    return b;
}

/* Strict reader for exactly the header mesh_export promises. */
static void read_ply(const char *path, parsed *out)
{
    size_t len;
    uint8_t *b = slurp(path, &len);
    memset(out, 0, sizeof *out);
    const char *end = strstr((const char *)b, "end_header\n");
    assert_non_null(end);
    size_t hlen = (size_t)(end - (const char *)b) + strlen("end_header\n");
    char *hdr = malloc(hlen + 1);
    memcpy(hdr, b, hlen);
    hdr[hlen] = 0;
    char *save = NULL;
    int line = 0, have_v = 0, have_f = 0, props = 0, list = 0;
    for (char *l = strtok_r(hdr, "\n", &save); l; l = strtok_r(NULL, "\n", &save), line++) {
        if (line == 0)
            assert_string_equal(l, "ply");
        else if (line == 1)
            assert_string_equal(l, "format binary_little_endian 1.0");
        else if (!strncmp(l, "comment ", 8))
            snprintf(out->comment, sizeof out->comment, "%s", l + 8);
        else if (sscanf(l, "element vertex %u", &out->nv) == 1)
            have_v = 1;
        else if (sscanf(l, "element face %u", &out->nt) == 1)
            have_f = 1;
        else if (!strcmp(l, "property float x") || !strcmp(l, "property float y") || !strcmp(l, "property float z"))
            props++, assert_true(have_v && !have_f);
        else if (!strcmp(l, "property list uchar int vertex_indices"))
            list++, assert_true(have_f);
        else if (!strcmp(l, "property uchar measured"))
            out->has_k = 1, assert_true(list == 1);
        else if (!strcmp(l, "end_header"))
            ;
        else
            fail_msg("unexpected PLY header line '%s'", l);
    }
    assert_true(have_v && have_f && props == 3 && list == 1);
    free(hdr);
    assert_int_equal(len, hlen + 12 * (size_t)out->nv + (13 + (size_t)out->has_k) * (size_t)out->nt);
    out->v = malloc(12 * (size_t)out->nv + 1);
    out->t = malloc(12 * (size_t)out->nt + 1);
    out->k = malloc((size_t)out->nt + 1);
    const uint8_t *p = b + hlen;
    for (uint32_t i = 0; i < 3 * out->nv; i++, p += 4) {
        uint32_t u = (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
        memcpy(&out->v[i], &u, 4);
    }
    for (uint32_t i = 0; i < out->nt; i++) {
        assert_int_equal(*p++, 3);
        for (int a = 0; a < 3; a++, p += 4)
            out->t[3 * i + a] = (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
        out->k[i] = out->has_k ? *p++ : 1;
        assert_true(out->k[i] <= 1);
    }
    free(b);
}

static void read_obj(const char *path, parsed *out)
{
    size_t len;
    uint8_t *b = slurp(path, &len);
    memset(out, 0, sizeof *out);
    size_t cv = 0, ct = 0;
    uint8_t group = 2;
    for (char *l = (char *)b; *l;) {
        char *nl = strchr(l, '\n');
        assert_non_null(nl); /* every line ends in a newline */
        *nl = 0;
        if (l[0] == '#') {
            snprintf(out->comment, sizeof out->comment, "%s", l + 2);
        } else if (l[0] == 'v' && l[1] == ' ') {
            if (out->nv == cv)
                out->v = realloc(out->v, 12 * (cv = cv ? 2 * cv : 64));
            char *e;
            float *d = &out->v[3 * out->nv++];
            d[0] = strtof(l + 2, &e);
            d[1] = strtof(e, &e);
            d[2] = strtof(e, &e);
            assert_true(*e == 0);
        } else if (l[0] == 'f' && l[1] == ' ') {
            if (out->nt == ct) {
                out->t = realloc(out->t, 12 * (ct = ct ? 2 * ct : 64));
                out->k = realloc(out->k, ct);
            }
            out->k[out->nt] = group;
            unsigned a, c, d;
            int used = 0;
            assert_int_equal(sscanf(l, "f %u %u %u%n", &a, &c, &d, &used), 3);
            assert_true(l[used] == 0);
            assert_true(a >= 1 && c >= 1 && d >= 1 && a <= out->nv && c <= out->nv && d <= out->nv);
            uint32_t *t = &out->t[3 * out->nt++];
            t[0] = a - 1;
            t[1] = c - 1;
            t[2] = d - 1;
        } else if (!strcmp(l, "g measured") || !strcmp(l, "g fill")) {
            group = l[2] == 'm';
            out->has_k = 1;
        } else {
            fail_msg("unexpected OBJ line '%s'", l);
        }
        l = nl + 1;
    }
    free(b);
}

/* A closed octahedron around the odd point (1,0,0) with vertices at the edge midpoints towards
 * its 6 corners (keys at halves), plus a lone triangle at quarter keys far away. */
static void sample_mesh(mesh *m)
{
    tri_soup s = {0};
    vkey ax[6] = {vkey_frac(1, 0, 0, 1, 0, 0, 2),  vkey_frac(1, 0, 0, -1, 0, 0, 2), vkey_frac(1, 0, 0, 0, 1, 0, 2),
                  vkey_frac(1, 0, 0, 0, -1, 0, 2), vkey_frac(1, 0, 0, 0, 0, 1, 2),  vkey_frac(1, 0, 0, 0, 0, -1, 2)};
    int px[2] = {0, 1}, py[2] = {2, 3}, pz[2] = {4, 5};
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++)
            for (int k = 0; k < 2; k++) {
                vkey a = ax[px[i]], b = ax[py[j]], c = ax[pz[k]];
                /* orientation by the sign pattern: outward when (i+j+k) even */
                if ((i + j + k) & 1)
                    assert_int_equal(soup_push(&s, a, c, b), 0);
                else
                    assert_int_equal(soup_push(&s, a, b, c), 0);
            }
    assert_int_equal(soup_push(&s, vkey_frac(-40, 7, 3, 1, 0, 0, 4), vkey_frac(-40, 7, 3, 0, 3, 0, 4),
                               vkey_frac(-40, 7, 3, 1, 1, 1, 4)), 0);
    assert_int_equal(mesh_from_soup(m, &s), 0);
    soup_free(&s);
    assert_int_equal(m->nv, 9);
    assert_int_equal(m->nt, 9);
}

static void sample_xf(lattice_xf *xf)
{
    xf_identity(xf);
    xf->s = 0.37;
    xf_set_rotation_deg(xf, 12, -40, 95);
    xf->t[0] = 3;
    xf->t[1] = -2.5;
    xf->t[2] = 0.125;
}

/* World position computed here, independently of the exporter: t + s * R * (key / 840). */
static void expect_positions(const parsed *p, const mesh *m, const lattice_xf *xf)
{
    assert_int_equal(p->nv, m->nv);
    for (uint32_t i = 0; i < m->nv; i++) {
        double q[3] = {m->v[i].x / 840.0, m->v[i].y / 840.0, m->v[i].z / 840.0};
        for (int r = 0; r < 3; r++) {
            double w = xf->t[r] + xf->s * (xf->R[3 * r] * q[0] + xf->R[3 * r + 1] * q[1] + xf->R[3 * r + 2] * q[2]);
            assert_true(fabs(p->v[3 * i + r] - w) <= 1e-6 * (1 + fabs(w)));
        }
    }
}

static void expect_triangles(const parsed *p, const mesh *m)
{
    assert_int_equal(p->nt, m->nt);
    for (uint32_t i = 0; i < m->nt; i++)
        for (int a = 0; a < 3; a++)
            assert_int_equal(p->t[3 * i + a], m->t[i][a]);
}

static void test_ply_parses_back(void **state)
{
    mesh m;
    sample_mesh(&m);
    lattice_xf xf;
    sample_xf(&xf);
    char path[] = "/tmp/fccmesh-export-XXXXXX.ply";
    int fd = mkstemps(path, 4);
    assert_true(fd >= 0);
    close(fd);
    char err[512];
    assert_int_equal(mesh_export(path, MESH_FORMAT_PLY, &m, &xf, "hello ply", err, sizeof err), 0);
    parsed p;
    read_ply(path, &p);
    assert_string_equal(p.comment, "hello ply");
    expect_triangles(&p, &m);
    expect_positions(&p, &m, &xf);
    parsed_free(&p);
    unlink(path);
    mesh_free(&m);
}

static void test_obj_parses_back_same_floats_as_ply(void **state)
{
    mesh m;
    sample_mesh(&m);
    lattice_xf xf;
    sample_xf(&xf);
    char pp[] = "/tmp/fccmesh-export-XXXXXX.ply", po[] = "/tmp/fccmesh-export-XXXXXX.OBJ";
    close(mkstemps(pp, 4));
    close(mkstemps(po, 4));
    char err[512];
    assert_int_equal(mesh_format_from_path(po), MESH_FORMAT_OBJ);
    assert_int_equal(mesh_export(pp, MESH_FORMAT_PLY, &m, &xf, NULL, err, sizeof err), 0);
    assert_int_equal(mesh_export(po, mesh_format_from_path(po), &m, &xf, "c", err, sizeof err), 0);
    parsed a, b;
    read_ply(pp, &a);
    read_obj(po, &b);
    expect_triangles(&b, &m);
    expect_positions(&b, &m, &xf);
    /* %.9g round-trips float32: the OBJ holds exactly the PLY's floats */
    assert_int_equal(a.nv, b.nv);
    assert_memory_equal(a.v, b.v, 12 * (size_t)a.nv);
    parsed_free(&a);
    parsed_free(&b);
    unlink(pp);
    unlink(po);
    mesh_free(&m);
}

static void test_empty_mesh_and_errors(void **state)
{
    mesh m = {0};
    lattice_xf xf;
    xf_identity(&xf);
    char path[] = "/tmp/fccmesh-export-XXXXXX.ply";
    close(mkstemps(path, 4));
    char err[512];
    assert_int_equal(mesh_export(path, MESH_FORMAT_PLY, &m, &xf, NULL, err, sizeof err), 0);
    parsed p;
    read_ply(path, &p);
    assert_int_equal(p.nv, 0);
    assert_int_equal(p.nt, 0);
    parsed_free(&p);
    unlink(path);
    assert_int_equal(mesh_format_from_path("x.stl"), MESH_FORMAT_UNKNOWN);
    assert_int_equal(mesh_format_from_path(".ply"), MESH_FORMAT_UNKNOWN);
    assert_int_equal(mesh_format_from_path("a.PlY"), MESH_FORMAT_PLY);
    assert_int_equal(mesh_export("/nonexistent-dir/x.ply", MESH_FORMAT_PLY, &m, &xf, NULL, err, sizeof err), -1);
    assert_non_null(strstr(err, "/nonexistent-dir/x.ply"));
    assert_int_equal(mesh_export("/tmp/x.ply", MESH_FORMAT_PLY, &m, &xf, "two\nlines", err, sizeof err), -1);
}

static void test_equal_meshes_equal_bytes(void **state)
{
    mesh a, b;
    sample_mesh(&a);
    sample_mesh(&b);
    lattice_xf xf;
    sample_xf(&xf);
    char p1[] = "/tmp/fccmesh-export-XXXXXX.ply", p2[] = "/tmp/fccmesh-export-XXXXXX.ply";
    close(mkstemps(p1, 4));
    close(mkstemps(p2, 4));
    char err[512];
    assert_int_equal(mesh_export(p1, MESH_FORMAT_PLY, &a, &xf, "x", err, sizeof err), 0);
    assert_int_equal(mesh_export(p2, MESH_FORMAT_PLY, &b, &xf, "x", err, sizeof err), 0);
    size_t l1, l2;
    uint8_t *b1 = slurp(p1, &l1), *b2 = slurp(p2, &l2);
    assert_int_equal(l1, l2);
    assert_memory_equal(b1, b2, l1);
    free(b1);
    free(b2);
    unlink(p1);
    unlink(p2);
    mesh_free(&a);
    mesh_free(&b);
}

/* Kinds: the PLY's measured property holds each face's flag in order; the OBJ has group
 * "measured" (first) and group "fill" holding exactly those faces; all measured: no property,
 * no groups. */
static void test_kinds(void **state)
{
    (void)state;
    mesh m;
    sample_mesh(&m);
    lattice_xf xf;
    sample_xf(&xf);
    static const uint8_t kinds[9] = {1, 0, 1, 1, 0, 0, 1, 1, 0}, all[9] = {1, 1, 1, 1, 1, 1, 1, 1, 1};
    char pp[] = "/tmp/fccmesh-export-XXXXXX.ply", po[] = "/tmp/fccmesh-export-XXXXXX.obj";
    close(mkstemps(pp, 4));
    close(mkstemps(po, 4));
    char err[512];
    for (int pass = 0; pass < 2; pass++) {
        const uint8_t *k = pass ? all : kinds;
        assert_int_equal(mesh_export_kinds(pp, MESH_FORMAT_PLY, &m, k, &xf, NULL, err, sizeof err), 0);
        assert_int_equal(mesh_export_kinds(po, MESH_FORMAT_OBJ, &m, k, &xf, NULL, err, sizeof err), 0);
        parsed a, b;
        read_ply(pp, &a);
        read_obj(po, &b);
        assert_int_equal(a.has_k, !pass);
        assert_int_equal(b.has_k, !pass);
        expect_triangles(&a, &m);
        expect_positions(&b, &m, &xf);
        assert_int_equal(b.nt, m.nt);
        for (uint32_t i = 0; i < m.nt; i++) {
            assert_int_equal(a.k[i], k[i]);
            int found = 0;
            for (uint32_t j = 0; j < b.nt; j++)
                if (b.t[3 * j] == m.t[i][0] && b.t[3 * j + 1] == m.t[i][1] && b.t[3 * j + 2] == m.t[i][2]) {
                    found++;
                    assert_int_equal(b.k[j], pass ? 2 : k[i]);
                }
            assert_int_equal(found, 1);
        }
        for (uint32_t j = 1; j < b.nt; j++) /* measured first, then fill */
            assert_true(b.k[j - 1] >= b.k[j]);
        parsed_free(&a);
        parsed_free(&b);
    }
    unlink(pp);
    unlink(po);
    mesh_free(&m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ply_parses_back),
        cmocka_unit_test(test_obj_parses_back_same_floats_as_ply),
        cmocka_unit_test(test_empty_mesh_and_errors),
        cmocka_unit_test(test_equal_meshes_equal_bytes),
        cmocka_unit_test(test_kinds),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
