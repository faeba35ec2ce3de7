/* Triangle meshes over exact vertex keys.
 *
 * Every vertex of every extractor lies on the rational sub-lattice (1/VKEY_DEN) Z^3 of
 * lattice coordinates (edge midpoints: 1/2, rhombus and face centres: 1/4, the sharp method's
 * centre vertices: means of up to 8 points: 1/k, k <= 8; 840 = lcm(1..8) covers them all).
 * A key is that point times VKEY_DEN, so keys weld exactly across blocks.
 *
 * A canonical mesh has its vertices sorted by key (x, then y, then z) without duplicates,
 * each triangle rotated so that its smallest index comes first (orientation kept), and the
 * triangles sorted lexicographically. Two canonical meshes of the same surface are equal
 * byte for byte. Orientation: counter-clockwise seen from the background (normals point
 * from object to background).
 */
#ifndef FCCMESH_MESH_MESH_H
#define FCCMESH_MESH_MESH_H
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include "grid/lattice.h"

#define VKEY_DEN 840

typedef struct vkey { int32_t x, y, z; } vkey;

static inline vkey vkey_make(int32_t x, int32_t y, int32_t z) { return (vkey){x, y, z}; }
/* key of lattice point p + (nx,ny,nz)/d, exact when d divides VKEY_DEN */
static inline vkey vkey_frac(int px, int py, int pz, int nx, int ny, int nz, int d)
{
    int m = VKEY_DEN / d;
    return (vkey){px * VKEY_DEN + nx * m, py * VKEY_DEN + ny * m, pz * VKEY_DEN + nz * m};
}
static inline int vkey_cmp(const vkey *a, const vkey *b)
{
    if (a->x != b->x) return a->x < b->x ? -1 : 1;
    if (a->y != b->y) return a->y < b->y ? -1 : 1;
    if (a->z != b->z) return a->z < b->z ? -1 : 1;
    return 0;
}
static inline bool vkey_eq(vkey a, vkey b) { return a.x == b.x && a.y == b.y && a.z == b.z; }

/* Triangle t (three distinct indices) rotated so that its smallest index leads, orientation
 * kept: the canonical form's rotation. Selects, not branches (which rotation is a coin toss). */
static inline void tri_rotate_min(uint32_t t[3])
{
    const uint32_t a = t[0], b = t[1], c = t[2];
    const int bmin = b < a && b < c, cmin = c < a && c < b;
    t[0] = bmin ? b : cmin ? c : a;
    t[1] = bmin ? c : cmin ? a : b;
    t[2] = bmin ? a : cmin ? b : c;
}
/* lattice coordinates of a key */
void vkey_to_lattice(vkey k, double p[3]);

/* Triangle soup: what extractors emit. */
typedef struct tri_soup {
    vkey *k;         /* 3 keys per triangle */
    size_t n, cap;   /* triangles */
} tri_soup;

int soup_push(tri_soup *s, vkey a, vkey b, vkey c); /* 0, or -1 on OOM */
void soup_clear(tri_soup *s);
void soup_free(tri_soup *s);

struct mesh_share;
typedef struct mesh {
    vkey *v;
    uint32_t nv;
    uint32_t (*t)[3];
    uint32_t nt;
    /* NULL: v and t are this mesh's own. Else (mesh_share) they are shared, read-only, by
     * every mesh made from this one, and freed with the last of them (on any thread). A
     * mesh is moved by copying the struct and zeroing the source, as before. */
    struct mesh_share *share;
} mesh;

/* Canonical mesh from a soup (welds equal keys; degenerate triangles, i.e. with a repeated
 * key, are dropped). 0 or -1 on OOM. out is overwritten (not freed first). */
int mesh_from_soup(mesh *out, const tri_soup *s);
/* Make an indexed mesh canonical in place: its vertex keys must be unique (an element-welded
 * mesh, march/fcc/fcc_weld.h); sorts the vertices, rotates and sorts the triangles, drops
 * degenerate triangles and unused vertices. Equal to mesh_from_soup of its triangles.
 * 0, or -1 on OOM (m is then freed). */
int mesh_canonicalize(mesh *m);
/* Canonical union of n meshes (welded by key). */
int mesh_merge(mesh *out, const mesh *const *parts, size_t n);
int mesh_copy(mesh *out, const mesh *in);
/* out = in without copying the arrays: both hold them, read-only, until each is freed
 * (mesh_free drops a holder; the last frees the arrays). Neither may be changed in place
 * afterwards (mesh_canonicalize first copies a shared mesh). 0, -1 out of memory
 * (out is then empty, in unchanged), or -1 for out == in (nothing changes). */
int mesh_share(mesh *out, mesh *in);
void mesh_free(mesh *m);
bool mesh_equal(const mesh *a, const mesh *b);
/* Whether canonical b is canonical a with its vertices moved by at most tol key units on
 * every axis and the same triangles (mesh_near.c): 1 yes, 0 no, -1 out of memory. */
int mesh_near(const mesh *a, const mesh *b, int32_t tol);
/* The same rules through a given pairing: pair[i] is the vertex of a paired with b's i-th;
 * 1 if it is a bijection, every pair within tol and the renamed triangles a's; 0 if not (a
 * pairing mesh_near would search for may still exist), -1 out of memory. */
int mesh_near_paired(const mesh *a, const mesh *b, int32_t tol, const uint32_t *pair);
/* The canonical mesh of in's triangles i with flag[i] == want (and the vertices they use):
 * in's vertex and triangle order kept, so out is canonical when in is (mesh_select.c).
 * 0, or -1 out of memory (out empty). out is overwritten. */
int mesh_select(const mesh *in, const uint8_t *flag, uint8_t want, mesh *out);
/* The same in place (m's own, unshared arrays): m keeps the triangles with flag[i] == want
 * and their vertices, in order. 0, or -1 out of memory (m unchanged). */
int mesh_select_in_place(mesh *m, const uint8_t *flag, uint8_t want);
/* Append the mesh's triangles as keys to a soup. */
int mesh_to_soup(const mesh *m, tri_soup *s);
/* Bytes held by a mesh. */
size_t mesh_bytes(const mesh *m);

#endif
