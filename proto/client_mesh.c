/* libfccmesh: the public views of what a client holds (proto/fccmesh.h): WELCOME as
 * fccmesh_info, counts, block views and the welded mesh. Through the store and WELCOME
 * accessors only, so a broker reader (client_mqtt.c) answers them as a daemon session does. */
#include "mesh/mesh_surface.h"
#include "proto/client.h"
#include <stdlib.h>
#include <string.h>

void fccmesh_get_info(const fccmesh_client *c, fccmesh_info *out)
{
    const proto_welcome *w = fccmesh_welcome(c);
    memset(out, 0, sizeof *out);
    out->version = w->version;
    out->lattice = w->lattice;
    out->coding = w->coding;
    out->block_log2 = w->block_log2;
    out->epoch = w->epoch;
    out->seq = w->seq;
    out->s = w->xf.s;
    memcpy(out->R, w->xf.R, sizeof out->R);
    memcpy(out->t, w->xf.t, sizeof out->t);
    memcpy(out->method, w->method, sizeof out->method);
    memcpy(out->units, w->units, sizeof out->units);
    memcpy(out->name, w->name, sizeof out->name);
}

size_t fccmesh_block_count(const fccmesh_client *c) { return mesh_store_count(fccmesh_store(c)); }
uint64_t fccmesh_triangle_count(const fccmesh_client *c) { return mesh_store_triangles(fccmesh_store(c)); }

size_t fccmesh_vertex_count(const fccmesh_client *c)
{
    mesh m = {0};
    if (mesh_store_union(fccmesh_store(c), &m))
        return 0;
    size_t nv = m.nv;
    mesh_free(&m);
    return nv;
}

int fccmesh_get_block(const fccmesh_client *c, size_t i, fccmesh_block *out)
{
    if (i >= mesh_store_count(fccmesh_store(c)))
        return -PROTO_E_VALUE;
    block_id id;
    uint64_t rev;
    const mesh *m = mesh_store_at(fccmesh_store(c), i, &id, &rev);
    fccmesh_block_view(id, rev, m, out);
    return 0;
}

/* The welded mesh m (taken) as the public mesh, in world or lattice coordinates. */
static int to_public(const fccmesh_client *c, int world, mesh *mp, fccmesh_mesh *out)
{
    mesh m = *mp;
    memset(mp, 0, sizeof *mp);
    out->vertices = malloc((m.nv ? m.nv : 1) * 3 * sizeof *out->vertices);
    out->triangles = malloc((m.nt ? m.nt : 1) * 3 * sizeof *out->triangles);
    if (!out->vertices || !out->triangles) {
        mesh_free(&m);
        fccmesh_mesh_free(out);
        return -PROTO_E_NOMEM;
    }
    const lattice_xf *xf = &fccmesh_welcome(c)->xf;
    for (uint32_t i = 0; i < m.nv; i++) {
        /* docs/protocol.md section 10: binary64, these operations in this order, then float */
        double p[3] = {(double)m.v[i].x / VKEY_DEN, (double)m.v[i].y / VKEY_DEN, (double)m.v[i].z / VKEY_DEN};
        for (int a = 0; a < 3; a++) {
            double w = p[a];
            if (world) {
                double r = xf->R[3 * a] * p[0] + xf->R[3 * a + 1] * p[1] + xf->R[3 * a + 2] * p[2];
                w = xf->t[a] + xf->s * r;
            }
            out->vertices[3 * i + a] = (float)w;
        }
    }
    memcpy(out->triangles, m.t, (size_t)m.nt * 3 * sizeof *out->triangles);
    out->nv = m.nv;
    out->nt = m.nt;
    mesh_free(&m);
    return 0;
}

int fccmesh_get_mesh(const fccmesh_client *c, int world, fccmesh_mesh *out)
{
    memset(out, 0, sizeof *out);
    mesh m = {0};
    if (mesh_store_union(fccmesh_store(c), &m))
        return -PROTO_E_NOMEM;
    return to_public(c, world, &m, out);
}

int fccmesh_get_surface(const fccmesh_client *c, int world, int surface, uint32_t min_component, fccmesh_mesh *out,
                        uint8_t **measured)
{
    memset(out, 0, sizeof *out);
    if (measured)
        *measured = NULL;
    if (surface != FCCMESH_SURFACE_MEASURED && surface != FCCMESH_SURFACE_CLOSED)
        return -PROTO_E_VALUE;
    mesh m = {0};
    uint8_t *k = NULL;
    if (mesh_store_union_kinds(fccmesh_store(c), &m, &k) || mesh_surface_tidy(&m, k, min_component, NULL) ||
        mesh_surface_pick(&m, &k, surface == FCCMESH_SURFACE_CLOSED ? MESH_SURFACE_CLOSED : MESH_SURFACE_MEASURED)) {
        mesh_free(&m);
        free(k);
        return -PROTO_E_NOMEM;
    }
    int r = to_public(c, world, &m, out);
    if (r || !measured)
        free(k);
    else
        *measured = k;
    return r;
}

uint64_t fccmesh_fill_triangle_count(const fccmesh_client *c) { return mesh_store_fill_triangles(fccmesh_store(c)); }

void fccmesh_free(void *p) { free(p); }

void fccmesh_mesh_free(fccmesh_mesh *m)
{
    if (!m)
        return;
    free(m->vertices);
    free(m->triangles);
    memset(m, 0, sizeof *m);
}

