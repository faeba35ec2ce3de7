/* vtk_peer when VTK is not installed: no peer (bench/vtk/ replaces this file when it is). */
#include "bench/vtk_peer.h"
#ifndef FCCMESH_HAVE_VTK
int vtk_peer_available(void) { return 0; }
double vtk_flying_edges_s(const float *vol, int nx, int ny, int nz, double iso, int reps, size_t *triangles)
{
    (void)vol; (void)nx; (void)ny; (void)nz; (void)iso; (void)reps;
    *triangles = 0;
    return -1;
}
double vtk_discrete_flying_edges_s(const uint8_t *labels, int nx, int ny, int nz, int reps, size_t *triangles)
{
    (void)labels; (void)nx; (void)ny; (void)nz; (void)reps;
    *triangles = 0;
    return -1;
}
#endif
