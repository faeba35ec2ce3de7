#include "march/surface_split.h"
#include <stdlib.h>
#include <string.h>
#include "march/fcc/fcc_place.h"

/* Whether g can hold fill at all: an fcc grid with a working volume (fused distances). */
static int splits(const grid_t *g)
{
    int lo[3], hi[3];
    return grid_lattice(g) == LATTICE_FCC && grid_volume(g, lo, hi);
}

int surface_classify(const grid_t *g, const mesh *m, uint8_t *measured)
{
    if (!splits(g)) {
        memset(measured, 1, m->nt);
        return 0;
    }
    uint8_t *vm = malloc(m->nv ? m->nv : 1);
    if (!vm)
        return -1;
    fcc_sampler s;
    fcc_sampler_init(&s, g);
    for (uint32_t i = 0; i < m->nv; i++)
        vm[i] = (uint8_t)fcc_key_measured(&s, m->v[i]);
    for (uint32_t i = 0; i < m->nt; i++)
        measured[i] = vm[m->t[i][0]] & vm[m->t[i][1]] & vm[m->t[i][2]];
    free(vm);
    return 0;
}

int surface_split(const grid_t *g, mesh *m, mesh *fill) { return surface_split_kinds(g, m, NULL, fill); }

int surface_split_kinds(const grid_t *g, mesh *m, const uint8_t *vm, mesh *fill)
{
    memset(fill, 0, sizeof *fill);
    if (!m->nt || !splits(g))
        return 0;
    uint8_t *tm = malloc(m->nt);
    if (!tm)
        return -1;
    if (vm)
        for (uint32_t i = 0; i < m->nt; i++)
            tm[i] = vm[m->t[i][0]] & vm[m->t[i][1]] & vm[m->t[i][2]];
    else if (surface_classify(g, m, tm)) {
        free(tm);
        return -1;
    }
    uint32_t nf = 0;
    for (uint32_t i = 0; i < m->nt; i++)
        nf += !tm[i];
    if (!nf) {
        free(tm);
        return 0;
    }
    if (mesh_select(m, tm, 0, fill)) {
        free(tm);
        return -1;
    }
    if (mesh_select_in_place(m, tm, 1)) {
        mesh_free(fill);
        free(tm);
        return -1;
    }
    free(tm);
    return 0;
}
