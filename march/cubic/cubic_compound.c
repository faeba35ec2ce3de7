/* The compound configurations of the sharp table (docs/sharp-boundary.md): P7 (the
 * tetrahedron, 11 graphs), P8 (the 5-point star, 4 graphs) by the emptiness byte, and P9,
 * emitted as its non-manifold patch. Part of the generator in cubic_cases.c. */
#include "march/cubic/cubic_build.h"
#include <string.h>
#include "mesh/mesh.h"

/* ---- compound configurations P7, P8, P9 (docs/sharp-boundary.md) ---- */

static int popcount8(unsigned v) { return __builtin_popcount(v & 255u); }

/* emit the triangle (p, q, r) of key positions with its normal pointing away from the cube
 * centre (out > 0) or towards it (out < 0); both orientations if out == 0 */
static void emit_keys(ct_builder *b, const int16_t p[3], const int16_t q[3], const int16_t r[3], int out)
{
    const int h = VKEY_DEN / 2;
    long long u[3], w[3], c[3];
    for (int a = 0; a < 3; a++) {
        u[a] = q[a] - p[a];
        w[a] = r[a] - p[a];
        c[a] = (long long)p[a] + q[a] + r[a] - 3 * h;
    }
    long long n0 = u[1] * w[2] - u[2] * w[1], n1 = u[2] * w[0] - u[0] * w[2], n2 = u[0] * w[1] - u[1] * w[0];
    long long d = n0 * c[0] + n1 * c[1] + n2 * c[2];
    int16_t v[3][3];
    memcpy(v[0], p, sizeof v[0]);
    memcpy(v[1], q, sizeof v[1]);
    memcpy(v[2], r, sizeof v[2]);
    if (out == 0) {
        ct_put_tri(b, v);
        memcpy(v[1], r, sizeof v[1]);
        memcpy(v[2], q, sizeof v[2]);
        ct_put_tri(b, v);
        return;
    }
    if ((d < 0) == (out > 0)) {
        memcpy(v[1], r, sizeof v[1]);
        memcpy(v[2], q, sizeof v[2]);
    }
    ct_put_tri(b, v);
}

static void corner_key(int c, int16_t k[3])
{
    for (int a = 0; a < 3; a++)
        k[a] = (int16_t)((c >> a & 1) * VKEY_DEN);
}

static void emit_corners(ct_builder *b, int p, int q, int r, int out)
{
    int16_t kp[3], kq[3], kr[3];
    corner_key(p, kp);
    corner_key(q, kq);
    corner_key(r, kr);
    emit_keys(b, kp, kq, kr, out);
}

/* Isomorphism class of a graph on 4 vertices given by its edges (pairs of vertex ids 0..3),
 * numbered as the paper's Fig. 7 is read here: by edge count, then 2 edges: adjacent 3,
 * disjoint 4; 3 edges: triangle 5, star 6, path 7; 4 edges: 4-cycle 8, triangle + pendant 9;
 * 5 edges 10; 6 edges 11; no edge 1, one edge 2. */
static int graph4_class(const int (*edge)[2], int ne)
{
    int deg[4] = {0, 0, 0, 0};
    for (int i = 0; i < ne; i++) {
        deg[edge[i][0]]++;
        deg[edge[i][1]]++;
    }
    int maxd = 0, zeros = 0;
    for (int v = 0; v < 4; v++) {
        if (deg[v] > maxd)
            maxd = deg[v];
        zeros += !deg[v];
    }
    switch (ne) {
    case 0: return 1;
    case 1: return 2;
    case 2: return maxd == 2 ? 3 : 4;
    case 3: return zeros ? 5 : maxd == 3 ? 6 : 7;
    case 4: return maxd == 2 ? 8 : 9;
    case 5: return 10;
    default: return 11;
    }
}

/* Choose the patches: each candidate patch covers some of the cuberille's boundary paths;
 * want[p] = 1 for the paths of G (continued by a non-empty neighbour), 0 for the others (to
 * be closed inside the cuberille). Minimise, in order: paths of G not covered; paths whose
 * coverage parity differs from want; paths not covered at all; patches; the subset index. */
static unsigned choose_patches(int npatch, const unsigned *cover, int npath, const int *want)
{
    unsigned best = 0;
    int b0 = 1 << 30, b1 = 0, b2 = 0, bn = 0;
    for (unsigned t = 0; t < 1u << npatch; t++) {
        int d0 = 0, d1 = 0, d2 = 0;
        for (int p = 0; p < npath; p++) {
            int c = 0;
            for (int i = 0; i < npatch; i++)
                c += (t >> i & 1) && (cover[i] >> p & 1);
            d0 += want[p] && c == 0;
            d1 += (c & 1) != want[p];
            d2 += c == 0;
        }
        int n = __builtin_popcount(t);
        int better = d0 != b0 ? d0 < b0 : d1 != b1 ? d1 < b1 : d2 != b2 ? d2 < b2 : n < bn;
        if (better) {
            best = t;
            b0 = d0;
            b1 = d1;
            b2 = d2;
            bn = n;
        }
    }
    return best;
}

/* 1 if every path is covered an even number of times: the chosen patches close up alone */
static int patches_closed(int npatch, const unsigned *cover, int npath, unsigned t)
{
    for (int p = 0; p < npath; p++) {
        int c = 0;
        for (int i = 0; i < npatch; i++)
            c += (t >> i & 1) && (cover[i] >> p & 1);
        if (c & 1)
            return 0;
    }
    return 1;
}

/* P7: tetrahedron tet (4 corners, pairwise face diagonals), emptiness byte eb */
void ct_build_p7(ct_builder *b, unsigned tet, unsigned eb, ct_entry *e)
{
    int vid[8], nv = 0, corner[4];
    for (int c = 0; c < 8; c++)
        if (tet >> c & 1) {
            vid[c] = nv;
            corner[nv++] = c;
        }
    /* path f: the tetrahedron's edge on face f */
    int edge[6][2], want[6], gl[6][2], ng = 0;
    for (int f = 0; f < 6; f++) {
        int k = 0;
        for (int j = 0; j < 4; j++)
            if (tet >> face_corner[f][j] & 1)
                edge[f][k++] = vid[face_corner[f][j]];
        want[f] = !(eb >> f & 1);
        if (want[f]) {
            gl[ng][0] = edge[f][0];
            gl[ng][1] = edge[f][1];
            ng++;
        }
    }
    /* patch i: the triangle without vertex i */
    unsigned cover[4];
    for (int i = 0; i < 4; i++) {
        cover[i] = 0;
        for (int f = 0; f < 6; f++)
            if (edge[f][0] != i && edge[f][1] != i)
                cover[i] |= 1u << f;
    }
    unsigned t = choose_patches(4, cover, 6, want);
    int closed = patches_closed(4, cover, 6, t);
    e->first = b->n;
    for (int i = 0; i < 4; i++)
        if (t >> i & 1) {
            int q[3], k = 0;
            for (int j = 0; j < 4; j++)
                if (j != i)
                    q[k++] = corner[j];
            emit_corners(b, q[0], q[1], q[2], closed ? 1 : 0);
        }
    e->n = (uint16_t)(b->n - e->first);
    e->flags = (uint8_t)(CT_P7 | (closed ? 0 : CT_NONMANIFOLD));
    e->cls = (uint8_t)graph4_class((const int(*)[2])gl, ng);
}

/* P8: corner a with partners a^3, a^5, a^6 and antipode a^7, emptiness byte eb */
void ct_build_p8(ct_builder *b, int a, unsigned eb, ct_entry *e)
{
    const int x[3] = {a ^ 6, a ^ 5, a ^ 3}, ap = a ^ 7;
    /* paths 0..2: a - x[i] (on the face of a not crossing axis i... found by search);
     * paths 3..5: antipode - x[i] (cube edges, never continued by the graph) */
    int want[6] = {0, 0, 0, 0, 0, 0}, ng = 0;
    for (int f = 0; f < 6; f++) {
        int has_a = 0, which = -1;
        for (int j = 0; j < 4; j++) {
            has_a |= face_corner[f][j] == a;
            for (int i = 0; i < 3; i++)
                if (face_corner[f][j] == x[i])
                    which = i;
        }
        if (has_a && which >= 0 && !(eb >> f & 1)) {
            want[which] = 1;
            ng++;
        }
    }
    /* patch i: the skew quad a - x[j] - antipode - x[k], {j, k} = the two others than i */
    unsigned cover[3];
    for (int i = 0; i < 3; i++) {
        int j = (i + 1) % 3, k = (i + 2) % 3;
        cover[i] = 1u << j | 1u << k | 1u << (3 + j) | 1u << (3 + k);
    }
    unsigned t = choose_patches(3, cover, 6, want);
    int closed = patches_closed(3, cover, 6, t);
    e->first = b->n;
    for (int i = 0; i < 3; i++)
        if (t >> i & 1) {
            int cyc[4] = {a, x[(i + 1) % 3], ap, x[(i + 2) % 3]};
            int16_t k[4][3], ctr[3];
            for (int m = 0; m < 4; m++)
                corner_key(cyc[m], k[m]);
            for (int c = 0; c < 3; c++)
                ctr[c] = (int16_t)((k[0][c] + k[1][c] + k[2][c] + k[3][c]) / 4);
            for (int m = 0; m < 4; m++)
                emit_keys(b, ctr, k[m], k[(m + 1) % 4], closed ? 1 : 0);
        }
    e->n = (uint16_t)(b->n - e->first);
    e->flags = (uint8_t)(CT_P8 | CT_CENTRE | (closed ? 0 : CT_NONMANIFOLD));
    e->cls = (uint8_t)(1 + ng);
}

/* P9 (occ has 6 corners, the two missing ones w1, w2 a diagonal of face f): the square of
 * the opposite face split along its diagonal p'q' (the same chain as the flat patch), and
 * the rectangle p q q' p' through the cube meeting it at p'q', emitted two-sided: three
 * patches at one edge. Returns 1 if occ is P9. */
int ct_build_p9(ct_builder *b, unsigned occ, ct_entry *e)
{
    if (popcount8(occ) != 6)
        return 0;
    unsigned miss = ~occ & 255u;
    for (int f = 0; f < 6; f++) {
        const int *fc = face_corner[f];
        for (int d = 0; d < 2; d++) {
            if (miss != (1u << fc[d] | 1u << fc[d + 2]))
                continue;
            int axis = f / 2, p = fc[d + 1], q = fc[(d + 3) % 4];
            int pp = p ^ (1 << axis), qq = q ^ (1 << axis), w1 = fc[d] ^ (1 << axis), w2 = fc[d + 2] ^ (1 << axis);
            e->first = b->n;
            emit_corners(b, pp, w1, qq, -1);
            emit_corners(b, pp, w2, qq, -1);
            emit_corners(b, p, pp, qq, 0);
            emit_corners(b, p, qq, q, 0);
            e->n = (uint16_t)(b->n - e->first);
            e->flags = CT_P9 | CT_NONMANIFOLD | CT_FLAT;
            return 1;
        }
    }
    return 0;
}

int ct_is_tetra(unsigned occ) { return occ == 0x96u || occ == 0x69u; }
int ct_p8_corner(unsigned occ)
{
    for (int a = 0; a < 8; a++)
        if (occ == (1u << a | 1u << (a ^ 3) | 1u << (a ^ 5) | 1u << (a ^ 6) | 1u << (a ^ 7)))
            return a;
    return -1;
}

