# The VTK peer of the extraction benchmarks (bench/vtk_peer.h): built only when Debian's
# libvtk9-dev is installed (FCCMESH_BOOTSTRAP_EXTRA=libvtk9-dev scripts/bootstrap). Without
# it nothing here happens and bench/vtk_peer_none.c supplies the "no peer" fallback.
# -DCMAKE_DISABLE_FIND_PACKAGE_VTK=ON builds without the peer even when VTK is installed.
find_package(VTK COMPONENTS CommonCore CommonDataModel CommonExecutionModel FiltersCore FiltersGeneral QUIET)
if(NOT VTK_FOUND)
  message(STATUS "fccmesh-bench: VTK not found, no Flying Edges peer")
  return()
endif()
message(STATUS "fccmesh-bench: VTK ${VTK_VERSION} Flying Edges peer")
enable_language(CXX)
# SHARED, not STATIC: fccmesh-bench is a C program in a directory without C++ enabled, so it is
# linked by the C driver, which does not add libstdc++; a shared peer carries its own C++
# runtime (and VTK) dependencies and links like any C library.
add_library(fccmesh_vtk_peer SHARED vtk_peer.cxx)
set_target_properties(fccmesh_vtk_peer PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON CXX_EXTENSIONS OFF)
# Imported VTK targets put their headers on the SYSTEM include path, so our -Werror does not
# apply to them.
target_link_libraries(fccmesh_vtk_peer PRIVATE VTK::CommonCore VTK::CommonDataModel
  VTK::CommonExecutionModel VTK::FiltersCore VTK::FiltersGeneral)
vtk_module_autoinit(TARGETS fccmesh_vtk_peer MODULES VTK::CommonCore VTK::CommonDataModel
  VTK::CommonExecutionModel VTK::FiltersCore VTK::FiltersGeneral)
# UBSan's vptr check needs the C++ UBSan runtime, which the C driver linking fccmesh-bench does
# not add; every other sanitizer check stays on.
if(FCCMESH_SANITIZE)
  target_compile_options(fccmesh_vtk_peer PRIVATE -fno-sanitize=vptr)
endif()
target_link_libraries(fccmesh-bench PRIVATE fccmesh_vtk_peer)
target_compile_definitions(fccmesh-bench PRIVATE FCCMESH_HAVE_VTK)
