/* vtk_peer with VTK (bench/vtk_peer.h): vtkFlyingEdges3D and vtkDiscreteFlyingEdges3D, one
 * thread, timed around Update() only.
 *
 * - The caller's volume is wrapped without a copy (vtkAOSDataArrayTemplate::SetArray with
 *   save=1, so VTK never frees it) as the point scalars of a vtkImageData of nx*ny*nz points,
 *   spacing 1, origin 0: the sample grid of our cubic lattice.
 * - vtkSMPTools runs on its Sequential backend (set once, before the first filter).
 * - Both filters are asked for positions and triangles only (no normals, gradients, scalars
 *   or interpolated attributes): the same output as our extractors, and VTK's cheapest path,
 *   so a ratio ours/theirs is never flattered by making VTK do extra work.
 * - Each rep runs a fresh filter on the same image, so nothing is cached between reps; the
 *   best wall time over reps is returned, and *triangles is the output's polygon count (all
 *   triangles: checked on the connectivity).
 * Bad arguments (null pointers, a dimension < 2, reps < 1) or a VTK failure give -1 and
 * *triangles = 0, never an exception across the C boundary. */
extern "C" {
#include "bench/vtk_peer.h"
#include "base/clock.h" /* header-only: the library stands alone */
}

#include <cstdio>
#include <ctime>
#include <exception>

#include <vtkCellArray.h>
#include <vtkDiscreteFlyingEdges3D.h>
#include <vtkFloatArray.h>
#include <vtkFlyingEdges3D.h>
#include <vtkImageData.h>
#include <vtkPointData.h>
#include <vtkPolyData.h>
#include <vtkSMPTools.h>
#include <vtkSmartPointer.h>
#include <vtkUnsignedCharArray.h>

namespace {

void use_one_thread()
{
    static bool done = false;
    if (done)
        return;
    done = true;
    if (!vtkSMPTools::SetBackend("Sequential"))
        std::fprintf(stderr, "vtk_peer: SMP backend 'Sequential' unavailable, using '%s' with 1 thread\n",
                     vtkSMPTools::GetBackend());
    vtkSMPTools::Initialize(1);
}

bool dims_ok(const void *vol, int nx, int ny, int nz, int reps, size_t *triangles)
{
    if (!triangles)
        return false;
    *triangles = 0;
    return vol && nx >= 2 && ny >= 2 && nz >= 2 && reps >= 1;
}

vtkSmartPointer<vtkImageData> image_of(vtkDataArray *scalars, int nx, int ny, int nz)
{
    auto img = vtkSmartPointer<vtkImageData>::New();
    img->SetDimensions(nx, ny, nz);
    img->SetOrigin(0, 0, 0);
    img->SetSpacing(1, 1, 1);
    img->GetPointData()->SetScalars(scalars);
    return img;
}

/* Triangle count of a filter output, or -1 if it holds anything but triangles. */
long long triangle_count(vtkPolyData *out)
{
    if (!out)
        return -1;
    vtkCellArray *polys = out->GetPolys();
    long long n = polys ? (long long)polys->GetNumberOfCells() : 0;
    if (polys && (long long)polys->GetNumberOfConnectivityIds() != 3 * n)
        return -1;
    if (out->GetNumberOfVerts() || out->GetNumberOfLines() || out->GetNumberOfStrips())
        return -1;
    return n;
}

/* Runs a fresh Filter on img reps times; best Update() seconds, or -1. */
template <class Filter, class Setup>
double best_update_s(vtkImageData *img, int reps, Setup setup, size_t *triangles)
{
    double best = -1;
    for (int r = 0; r < reps; r++) {
        auto f = vtkSmartPointer<Filter>::New();
        f->SetInputData(img);
        f->ComputeNormalsOff();
        f->ComputeGradientsOff();
        f->ComputeScalarsOff();
        f->InterpolateAttributesOff();
        setup(f.Get());
        double t0 = fcc_now_s();
        f->Update();
        double t = fcc_now_s() - t0;
        long long n = triangle_count(f->GetOutput());
        if (n < 0)
            return -1;
        *triangles = (size_t)n;
        if (best < 0 || t < best)
            best = t;
    }
    return best;
}

} // namespace

extern "C" int vtk_peer_available(void) { return 1; }

extern "C" double vtk_flying_edges_s(const float *vol, int nx, int ny, int nz, double iso, int reps,
                                     size_t *triangles)
{
    if (!dims_ok(vol, nx, ny, nz, reps, triangles))
        return -1;
    try {
        use_one_thread();
        auto a = vtkSmartPointer<vtkFloatArray>::New();
        a->SetArray(const_cast<float *>(vol), (vtkIdType)nx * ny * nz, 1); /* read only */
        auto img = image_of(a, nx, ny, nz);
        double s = best_update_s<vtkFlyingEdges3D>(
            img, reps, [iso](vtkFlyingEdges3D *f) { f->SetValue(0, iso); }, triangles);
        if (s < 0)
            *triangles = 0;
        return s;
    } catch (const std::exception &e) {
        std::fprintf(stderr, "vtk_peer: %s\n", e.what());
    } catch (...) {
        std::fprintf(stderr, "vtk_peer: unknown exception\n");
    }
    *triangles = 0;
    return -1;
}

extern "C" double vtk_discrete_flying_edges_s(const uint8_t *labels, int nx, int ny, int nz, int reps,
                                              size_t *triangles)
{
    if (!dims_ok(labels, nx, ny, nz, reps, triangles))
        return -1;
    try {
        use_one_thread();
        auto a = vtkSmartPointer<vtkUnsignedCharArray>::New();
        a->SetArray(const_cast<uint8_t *>(labels), (vtkIdType)nx * ny * nz, 1); /* read only */
        auto img = image_of(a, nx, ny, nz);
        double s = best_update_s<vtkDiscreteFlyingEdges3D>(
            img, reps, [](vtkDiscreteFlyingEdges3D *f) { f->SetValue(0, 1.0); }, triangles);
        if (s < 0)
            *triangles = 0;
        return s;
    } catch (const std::exception &e) {
        std::fprintf(stderr, "vtk_peer: %s\n", e.what());
    } catch (...) {
        std::fprintf(stderr, "vtk_peer: unknown exception\n");
    }
    *triangles = 0;
    return -1;
}
