/* A simulated slice scanner: emits a scene digitised on a lattice, one layer (z = k) per
 * frame. Pixel (u, v) of layer k samples lattice point (lo[0] + u, lo[1] + v, k) at world
 * position xf(p) and reads object iff the scene's signed distance there is negative - the
 * rule of shape_digitise, so integrating every layer rebuilds its grid exactly. On fcc the
 * pixels with u+v+k odd (no lattice point) read 0.
 */
#ifndef FCCMESH_SIM_SLICE_SCANNER_H
#define FCCMESH_SIM_SLICE_SCANNER_H
#include <stdint.h>
#include "grid/lattice.h"
#include "sim/scene.h"

typedef struct sim_slicer {
    lattice_kind kind;
    lattice_xf xf;
    int lo[3], hi[3];       /* lattice box scanned: [lo, hi); layers lo[2] .. hi[2]-1 */
    uint32_t width, height; /* hi - lo in x and y */
} sim_slicer;

/* Box: the scene's bounds in lattice units plus a margin of one point. -1 if too large. */
int sim_slicer_init(sim_slicer *s, const sim_scene *sc, lattice_kind kind, const lattice_xf *xf);
/* Layer k into out (width*height), pixel value `on` for object and 0 for background; bpp 1
 * or 2 bytes per pixel (host order, as frames are). */
void sim_slicer_render(const sim_slicer *s, const sim_scene *sc, int k, int bpp, uint16_t on, uint8_t *out);

#endif
