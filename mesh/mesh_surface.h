/* The measured surface and the closed one (docs/depth-fusion.md, "Measured and fill").
 *
 * A block store holds each block's measured triangles under its id and its fill triangles
 * under block_id_fill(id). mesh_store_union_kinds welds them all into one canonical mesh with
 * a per-triangle kind; mesh_surface_tidy makes the measured part a manifold with boundary
 * whose vertices are each one fan, and holds back measured components smaller than a size
 * (they become fill, so the closed mesh is unchanged).
 */
#ifndef FCCMESH_MESH_MESH_SURFACE_H
#define FCCMESH_MESH_MESH_SURFACE_H
#include <stdint.h>
#include "mesh/delta.h"
#include "mesh/mesh.h"

/* Default of --min-component (fccmesh-cat, fccmesh-extract, the library): measured components
 * of fewer triangles are held back (docs/depth-fusion.md, "Flying pixels"). */
#define MESH_SURFACE_MIN_COMPONENT 32
#define MESH_SURFACE_MIN_COMPONENT_STR "32"

typedef enum mesh_surface_kind { MESH_SURFACE_MEASURED = 0, MESH_SURFACE_CLOSED = 1 } mesh_surface_kind;
/* "measured" / "closed" -> kind; -1 if neither. */
int mesh_surface_parse(const char *name, mesh_surface_kind *out);
/* A --min-component value: a whole number of triangles, 0 .. 2^32 - 1; -1 if it is not one. */
int mesh_surface_parse_min_component(const char *s, uint32_t *out);

typedef struct mesh_surface_stats {
    uint32_t fans_split;          /* measured triangles made fill: a vertex's smaller fans */
    uint32_t components_dropped;  /* measured components below min_component */
    uint32_t triangles_dropped;   /* their triangles */
} mesh_surface_stats;

/* The canonical union of every block of s (as mesh_store_union) and, in *measured (malloc'd,
 * nt bytes, NULL for an empty mesh), 1 for a triangle from a block's measured record and 0
 * for one from a fill record. 0 or -1 out of memory. */
int mesh_store_union_kinds(const mesh_store *s, mesh *out, uint8_t **measured);
/* Triangles held in fill records (the rest of mesh_store_triangles are measured). */
uint64_t mesh_store_fill_triangles(const mesh_store *s);
/* Tidy the measured flags of canonical m in place: at every vertex whose measured triangles
 * form several fans (edge-connected runs around it) the fan with the most triangles stays
 * measured (ties: the one holding the lowest triangle index), the others become fill, until
 * every vertex has at most one; then measured components (edge-connected) of fewer than
 * min_component triangles become fill. st may be NULL. 0 or -1 out of memory. */
int mesh_surface_tidy(const mesh *m, uint8_t *measured, uint32_t min_component, mesh_surface_stats *st);
/* The surface asked for, from the union and its flags: closed keeps m; measured replaces m by
 * its measured triangles (mesh_select) and measured by all ones. 0 or -1. */
int mesh_surface_pick(mesh *m, uint8_t **measured, mesh_surface_kind kind);

#endif
