/* The peer library for extraction benchmarks: VTK's vtkFlyingEdges3D (scalar volume, iso
 * value) and vtkDiscreteFlyingEdges3D (label volume), single-threaded, timed around the
 * filter's Update() only. Built when Debian's libvtk9-dev is found; otherwise available()
 * is 0 and the timers return -1. */
#ifndef FCCMESH_BENCH_VTK_PEER_H
#define FCCMESH_BENCH_VTK_PEER_H
#include <stddef.h>
#include <stdint.h>

int vtk_peer_available(void);
/* vol: nx*ny*nz floats, x fastest. Best wall seconds over reps; *triangles set. */
double vtk_flying_edges_s(const float *vol, int nx, int ny, int nz, double iso, int reps, size_t *triangles);
/* labels: nx*ny*nz bytes (0 background, 1 object), x fastest. */
double vtk_discrete_flying_edges_s(const uint8_t *labels, int nx, int ny, int nz, int reps, size_t *triangles);
#endif
