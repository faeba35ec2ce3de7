/* Mesh export: a canonical mesh (mesh/mesh.h) to a file, vertices in world coordinates
 * (w = t + s*R*p of the grid's transform, p the key's lattice position), as float32.
 *   PLY: binary_little_endian 1.0; element vertex (float x, y, z); element face
 *        (list uchar int vertex_indices); one optional comment line.
 *   OBJ: "v x y z" lines (%.9g, which round-trips a float32), then "f a b c" (1-based).
 * With a per-triangle kind (mesh_export_kinds, docs/depth-fusion.md "Measured and fill") and
 * any fill triangle among them: PLY's face element gains "property uchar measured" (1 or 0);
 * OBJ writes "g measured" and its faces, then "g fill" and its faces. All measured: as above.
 * Orientation is kept (counter-clockwise seen from outside). The output is a function of
 * the mesh and transform only, so equal meshes give equal files byte for byte.
 * Files are written to a temp file beside the target and renamed over it.
 */
#ifndef FCCMESH_TOOLS_MESH_EXPORT_H
#define FCCMESH_TOOLS_MESH_EXPORT_H
#include <stddef.h>
#include "grid/lattice.h"
#include <stdint.h>
#include "mesh/mesh.h"

typedef enum { MESH_FORMAT_UNKNOWN = 0, MESH_FORMAT_PLY, MESH_FORMAT_OBJ } mesh_format;

/* By extension, case-insensitive: ".ply" / ".obj"; else MESH_FORMAT_UNKNOWN. */
mesh_format mesh_format_from_path(const char *path);

/* World position of vertex key k as float32 triple. */
void mesh_vertex_world(const lattice_xf *xf, vkey k, float out[3]);

/* Write m to path in the given format. comment (may be NULL; one line, no newline) goes
 * into the PLY header / an OBJ "#" line. 0, or -1 with "path: problem" in err. */
int mesh_export(const char *path, mesh_format f, const mesh *m, const lattice_xf *xf, const char *comment,
                char *err, size_t errlen);

/* The same with measured[i] (1 measured, 0 fill) per triangle; NULL: all measured. */
int mesh_export_kinds(const char *path, mesh_format f, const mesh *m, const uint8_t *measured,
                      const lattice_xf *xf, const char *comment, char *err, size_t errlen);

#endif
