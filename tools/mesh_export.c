/* PLY and OBJ writers. */
#include "tools/mesh_export.h"
#include "base/atomic_file.h"
#include "base/err.h"
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

mesh_format mesh_format_from_path(const char *path)
{
    size_t n = strlen(path);
    if (n > 4 && !strcasecmp(path + n - 4, ".ply"))
        return MESH_FORMAT_PLY;
    if (n > 4 && !strcasecmp(path + n - 4, ".obj"))
        return MESH_FORMAT_OBJ;
    return MESH_FORMAT_UNKNOWN;
}

void mesh_vertex_world(const lattice_xf *xf, vkey k, float out[3])
{
    double p[3], w[3];
    vkey_to_lattice(k, p);
    xf_to_world(xf, p, w);
    for (int i = 0; i < 3; i++)
        out[i] = (float)w[i];
}

static void put_f32le(unsigned char *p, float f)
{
    uint32_t v;
    memcpy(&v, &f, 4);
    for (int i = 0; i < 4; i++)
        p[i] = (unsigned char)(v >> (8 * i));
}

static void put_u32le(unsigned char *p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        p[i] = (unsigned char)(v >> (8 * i));
}

/* Writes the body; returns 0 or -1 (errno set by stdio). */
/* Whether any triangle is fill (measured may be NULL: all measured). */
static int any_fill(const mesh *m, const uint8_t *measured)
{
    for (uint32_t i = 0; measured && i < m->nt; i++)
        if (!measured[i])
            return 1;
    return 0;
}

static int write_ply(FILE *f, const mesh *m, const uint8_t *measured, const lattice_xf *xf, const char *comment)
{
    const int kinds = any_fill(m, measured);
    fprintf(f, "ply\nformat binary_little_endian 1.0\n");
    if (comment && *comment)
        fprintf(f, "comment %s\n", comment);
    fprintf(f,
            "element vertex %u\nproperty float x\nproperty float y\nproperty float z\n"
            "element face %u\nproperty list uchar int vertex_indices\n%send_header\n",
            m->nv, m->nt, kinds ? "property uchar measured\n" : "");
    unsigned char rec[14];
    for (uint32_t i = 0; i < m->nv; i++) {
        float w[3];
        mesh_vertex_world(xf, m->v[i], w);
        for (int a = 0; a < 3; a++)
            put_f32le(rec + 4 * a, w[a]);
        if (fwrite(rec, 12, 1, f) != 1)
            return -1;
    }
    rec[0] = 3;
    for (uint32_t i = 0; i < m->nt; i++) {
        for (int a = 0; a < 3; a++)
            put_u32le(rec + 1 + 4 * a, m->t[i][a]);
        rec[13] = (unsigned char)(kinds && measured[i] ? 1 : 0);
        if (fwrite(rec, kinds ? 14 : 13, 1, f) != 1)
            return -1;
    }
    return 0;
}

static int write_obj(FILE *f, const mesh *m, const uint8_t *measured, const lattice_xf *xf, const char *comment)
{
    const int kinds = any_fill(m, measured);
    if (comment && *comment)
        fprintf(f, "# %s\n", comment);
    for (uint32_t i = 0; i < m->nv; i++) {
        float w[3];
        mesh_vertex_world(xf, m->v[i], w);
        if (fprintf(f, "v %.9g %.9g %.9g\n", (double)w[0], (double)w[1], (double)w[2]) < 0)
            return -1;
    }
    /* with fill: the measured triangles as group "measured", then the fill as group "fill" */
    for (int g = kinds ? 1 : 2; g >= (kinds ? 0 : 2); g--) {
        if (g < 2 && fprintf(f, "g %s\n", g ? "measured" : "fill") < 0)
            return -1;
        for (uint32_t i = 0; i < m->nt; i++)
            if ((g == 2 || measured[i] == g) &&
                fprintf(f, "f %u %u %u\n", m->t[i][0] + 1, m->t[i][1] + 1, m->t[i][2] + 1) < 0)
                return -1;
    }
    return 0;
}

int mesh_export(const char *path, mesh_format fmt, const mesh *m, const lattice_xf *xf, const char *comment,
                char *err, size_t errlen)
{
    return mesh_export_kinds(path, fmt, m, NULL, xf, comment, err, errlen);
}

int mesh_export_kinds(const char *path, mesh_format fmt, const mesh *m, const uint8_t *measured,
                      const lattice_xf *xf, const char *comment, char *err, size_t errlen)
{
    if (fmt != MESH_FORMAT_PLY && fmt != MESH_FORMAT_OBJ) {
        fcc_err_at(err, errlen, path, "unknown mesh format (use .ply or .obj)");
        return -1;
    }
    if (comment && strchr(comment, '\n')) {
        fcc_err_at(err, errlen, path, "comment must be one line");
        return -1;
    }
    atomic_file af;
    FILE *f = atomic_file_open(&af, path, err, errlen);
    if (!f)
        return -1;
    int r = fmt == MESH_FORMAT_PLY ? write_ply(f, m, measured, xf, comment) : write_obj(f, m, measured, xf, comment);
    if (r) {
        int e = errno;
        atomic_file_abort(&af);
        fcc_err_at(err, errlen, path, "write failed: %s", strerror(e));
        return -1;
    }
    r = atomic_file_commit(&af, err, errlen);
    return r;
}
