/* Canonical sub-meshes: the triangles a flag selects, with their vertices (mesh.h). */
#include <stdlib.h>
#include <string.h>
#include "mesh/mesh.h"

int mesh_select(const mesh *in, const uint8_t *flag, uint8_t want, mesh *out)
{
    memset(out, 0, sizeof *out);
    uint32_t nt = 0;
    for (uint32_t i = 0; i < in->nt; i++)
        nt += flag[i] == want;
    if (!nt)
        return 0;
    uint32_t *map = malloc((size_t)in->nv * sizeof *map);
    out->t = malloc((size_t)nt * sizeof *out->t);
    if (!map || !out->t) {
        free(map);
        free(out->t);
        out->t = NULL;
        return -1;
    }
    for (uint32_t i = 0; i < in->nv; i++)
        map[i] = 0;
    for (uint32_t i = 0; i < in->nt; i++)
        if (flag[i] == want)
            for (int c = 0; c < 3; c++)
                map[in->t[i][c]] = 1;
    uint32_t nv = 0;
    for (uint32_t i = 0; i < in->nv; i++)
        map[i] = map[i] ? nv++ : UINT32_MAX;
    out->v = malloc((size_t)nv * sizeof *out->v);
    if (!out->v) {
        free(map);
        free(out->t);
        out->t = NULL;
        return -1;
    }
    for (uint32_t i = 0; i < in->nv; i++)
        if (map[i] != UINT32_MAX)
            out->v[map[i]] = in->v[i];
    /* a monotone renaming keeps each triangle's smallest index first and the order sorted */
    uint32_t k = 0;
    for (uint32_t i = 0; i < in->nt; i++)
        if (flag[i] == want) {
            for (int c = 0; c < 3; c++)
                out->t[k][c] = map[in->t[i][c]];
            k++;
        }
    out->nv = nv;
    out->nt = nt;
    free(map);
    return 0;
}

int mesh_select_in_place(mesh *m, const uint8_t *flag, uint8_t want)
{
    const uint32_t words = (m->nv + 63) / 64;
    uint64_t *bits = calloc(words ? words : 1, sizeof *bits); /* the vertices the kept triangles use */
    uint32_t *base = malloc((words ? words : 1) * sizeof *base);
    if (!bits || !base) {
        free(bits);
        free(base);
        return -1;
    }
    uint32_t nt = 0;
    for (uint32_t i = 0; i < m->nt; i++)
        if (flag[i] == want) {
            if (nt != i)
                memcpy(m->t[nt], m->t[i], sizeof m->t[0]);
            for (int c = 0; c < 3; c++)
                bits[m->t[nt][c] >> 6] |= UINT64_C(1) << (m->t[nt][c] & 63);
            nt++;
        }
    /* a vertex's new index: the used vertices below it (a monotone renaming: still canonical) */
    uint32_t run = 0;
    for (uint32_t w = 0; w < words; w++) {
        base[w] = run;
        run += (uint32_t)__builtin_popcountll(bits[w]);
    }
    for (uint32_t i = 0; i < nt; i++)
        for (int c = 0; c < 3; c++) {
            const uint32_t v = m->t[i][c];
            m->t[i][c] = base[v >> 6] + (uint32_t)__builtin_popcountll(bits[v >> 6] & ((UINT64_C(1) << (v & 63)) - 1));
        }
    uint32_t nv = 0;
    for (uint32_t v = 0; v < m->nv; v++)
        if (bits[v >> 6] >> (v & 63) & 1)
            m->v[nv++] = m->v[v];
    free(bits);
    free(base);
    if (!nt) {
        mesh_free(m);
        return 0;
    }
    m->nv = nv;
    m->nt = nt;
    return 0;
}
