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
