#include "sim/slice_scanner.h"
#include <math.h>
#include <string.h>

int sim_slicer_init(sim_slicer *s, const sim_scene *sc, lattice_kind kind, const lattice_xf *xf)
{
    s->kind = kind;
    s->xf = *xf;
    /* bounds of the scene's box corners in lattice coordinates */
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int c = 0; c < 8; c++) {
        double w[3] = {c & 1 ? sc->hi[0] : sc->lo[0], c & 2 ? sc->hi[1] : sc->lo[1], c & 4 ? sc->hi[2] : sc->lo[2]}, p[3];
        xf_to_lattice(xf, w, p);
        for (int a = 0; a < 3; a++)
            lo[a] = fmin(lo[a], p[a]), hi[a] = fmax(hi[a], p[a]);
    }
    for (int a = 0; a < 3; a++) {
        if (!(lo[a] > -4096 && hi[a] < 4096))
            return -1;
        s->lo[a] = (int)floor(lo[a]) - 1;
        s->hi[a] = (int)ceil(hi[a]) + 2;
    }
    s->width = (uint32_t)(s->hi[0] - s->lo[0]);
    s->height = (uint32_t)(s->hi[1] - s->lo[1]);
    return 0;
}

void sim_slicer_render(const sim_slicer *s, const sim_scene *sc, int k, int bpp, uint16_t on, uint8_t *out)
{
    for (uint32_t v = 0; v < s->height; v++)
        for (uint32_t u = 0; u < s->width; u++) {
            int x = s->lo[0] + (int)u, y = s->lo[1] + (int)v;
            uint16_t val = 0;
            if (lattice_is_point(s->kind, x, y, k)) {
                double p[3] = {x, y, k}, w[3];
                xf_to_world(&s->xf, p, w);
                if (sim_scene_sdf(sc, w, 0) < 0)
                    val = on;
            }
            size_t i = (size_t)v * s->width + u;
            if (bpp == 1)
                out[i] = (uint8_t)val;
            else
                memcpy(out + 2 * i, &val, 2);
        }
}
