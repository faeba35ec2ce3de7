/* Generator of the fcc case tables (docs/fcc-geometry.md).
 *
 * Passes, per cell and configuration:
 *   1. faces: every crossed face contributes one boundary segment (triangle face: between the
 *      midpoints of the two edges at the odd corner; rhombus: its short diagonal), directed so
 *      that the object corner is on its right seen from outside the cell;
 *   2. loops: the directed segments chain into disjoint loops (every patch vertex is the end
 *      of exactly two segments);
 *   3. triangulation: each loop, read in a canonical order, is cut along forced chords (rd
 *      case (e)) and triangulated with minimum area avoiding chords that would lie on a face;
 *      triangles keep the loop's orientation (normals from object to background).
 * All coordinates are integers in half lattice units relative to the cell's anchor.
 */
#include "march/fcc/fcc_cases.h"
#include <math.h>
#include <pthread.h>
#include <string.h>

const int8_t FCC_OCTA_CORNERS[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
const int8_t FCC_TETRA_CORNERS[2][4][3] = {
    {{0, 0, 0}, {1, 1, 0}, {1, 0, 1}, {0, 1, 1}},
    {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}},
};

typedef struct face {
    int rhomb;      /* 0: triangle with corners c[0..2]; 1: rhombus with corners c[0..1] */
    int c[3];
    int sd[2][3];   /* rhombus: short diagonal ends */
} face;

typedef struct cell {
    int nc, nf;
    int c[6][3];    /* corners, half units */
    face f[12];
    double centre[3];
} cell;

typedef struct chord { int a[3], b[3]; } chord;

#define MAXLOOP 12

static int peq(const int *a, const int *b) { return a[0] == b[0] && a[1] == b[1] && a[2] == b[2]; }
static int pcmp(const int *a, const int *b)
{
    for (int i = 0; i < 3; i++)
        if (a[i] != b[i])
            return a[i] < b[i] ? -1 : 1;
    return 0;
}
static void pset(int *d, const int *s) { memcpy(d, s, 3 * sizeof *d); }
static void pmid(int *d, const int *a, const int *b)
{
    for (int i = 0; i < 3; i++)
        d[i] = (a[i] + b[i]) / 2;
}

static void cell_finish(cell *cl)
{
    for (int a = 0; a < 3; a++) {
        double s = 0;
        for (int i = 0; i < cl->nc; i++)
            s += cl->c[i][a];
        cl->centre[a] = s / cl->nc;
    }
}

/* octahedron (rd = 0) or rhombic dodecahedron (rd = 1) around the origin */
static void cell_octa(cell *cl, int rd)
{
    memset(cl, 0, sizeof *cl);
    cl->nc = 6;
    for (int i = 0; i < 6; i++)
        for (int a = 0; a < 3; a++)
            cl->c[i][a] = 2 * FCC_OCTA_CORNERS[i][a];
    if (!rd) {
        for (int s = 0; s < 8; s++) {
            face *f = &cl->f[cl->nf++];
            f->c[0] = (s & 1) ? 1 : 0;
            f->c[1] = (s & 2) ? 3 : 2;
            f->c[2] = (s & 4) ? 5 : 4;
        }
    } else {
        for (int i = 0; i < 6; i++)
            for (int j = i + 1; j < 6; j++) {
                if ((i ^ 1) == j)
                    continue;
                face *f = &cl->f[cl->nf++];
                f->rhomb = 1;
                f->c[0] = i;
                f->c[1] = j;
                int third = 3 - i / 2 - j / 2;
                for (int a = 0; a < 3; a++)
                    f->sd[0][a] = f->sd[1][a] = (cl->c[i][a] + cl->c[j][a]) / 2;
                f->sd[0][third] = -1;
                f->sd[1][third] = 1;
            }
    }
    cell_finish(cl);
}

static void cell_tetra(cell *cl, const int c[4][3])
{
    memset(cl, 0, sizeof *cl);
    cl->nc = 4;
    for (int i = 0; i < 4; i++)
        pset(cl->c[i], c[i]);
    for (int k = 0; k < 4; k++) {
        face *f = &cl->f[cl->nf++];
        int m = 0;
        for (int i = 0; i < 4; i++)
            if (i != k)
                f->c[m++] = i;
    }
    cell_finish(cl);
}

/* Is p a patch vertex lying on face f? */
static int on_face(const cell *cl, const face *f, const int *p)
{
    int m[3];
    if (f->rhomb)
        return peq(p, f->sd[0]) || peq(p, f->sd[1]);
    for (int i = 0; i < 3; i++)
        for (int j = i + 1; j < 3; j++) {
            pmid(m, cl->c[f->c[i]], cl->c[f->c[j]]);
            if (peq(m, p))
                return 1;
        }
    return 0;
}

static int common_face(const cell *cl, const int *p, const int *q)
{
    for (int i = 0; i < cl->nf; i++)
        if (on_face(cl, &cl->f[i], p) && on_face(cl, &cl->f[i], q))
            return 1;
    return 0;
}

/* Boundary segment of face f for configuration cfg, object on the right seen from outside.
 * Returns 0 if the face is not crossed. */
static int face_segment(const cell *cl, const face *f, unsigned cfg, int P[3], int Q[3])
{
    int obj;
    if (f->rhomb) {
        int l0 = (cfg >> f->c[0]) & 1, l1 = (cfg >> f->c[1]) & 1;
        if (l0 == l1)
            return 0;
        pset(P, f->sd[0]);
        pset(Q, f->sd[1]);
        obj = l0 ? f->c[0] : f->c[1];
    } else {
        int l[3], o = -1;
        for (int i = 0; i < 3; i++)
            l[i] = (cfg >> f->c[i]) & 1;
        if (l[0] == l[1] && l[1] == l[2])
            return 0;
        for (int i = 0; i < 3; i++)
            if (l[i] != l[(i + 1) % 3] && l[i] != l[(i + 2) % 3])
                o = i;
        int j = (o + 1) % 3, k = (o + 2) % 3;
        pmid(P, cl->c[f->c[o]], cl->c[f->c[j]]);
        pmid(Q, cl->c[f->c[o]], cl->c[f->c[k]]);
        obj = l[o] ? f->c[o] : f->c[j];
    }
    double n[3] = {0, 0, 0};
    int ncorner = f->rhomb ? 2 : 3;
    for (int i = 0; i < ncorner; i++)
        for (int a = 0; a < 3; a++)
            n[a] += cl->c[f->c[i]][a] / (double)ncorner;
    for (int a = 0; a < 3; a++)
        n[a] -= cl->centre[a];
    const int *o3 = cl->c[obj];
    double u[3] = {Q[0] - P[0], Q[1] - P[1], Q[2] - P[2]}, v[3] = {o3[0] - P[0], o3[1] - P[1], o3[2] - P[2]};
    double cr[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    if (cr[0] * n[0] + cr[1] * n[1] + cr[2] * n[2] > 0) {
        int t[3];
        pset(t, P);
        pset(P, Q);
        pset(Q, t);
    }
    return 1;
}

/* loops[k][i] = i-th vertex of loop k; returns the number of loops or -1 */
static int cell_loops(const cell *cl, unsigned cfg, int loops[4][MAXLOOP][3], int len[4])
{
    int P[12][3], Q[12][3], ns = 0, used[12] = {0};
    for (int i = 0; i < cl->nf; i++)
        if (face_segment(cl, &cl->f[i], cfg, P[ns], Q[ns]))
            ns++;
    int nl = 0;
    for (int s = 0; s < ns; s++) {
        if (used[s])
            continue;
        if (nl == 4)
            return -1;
        int n = 0, cur = s;
        while (!used[cur]) {
            used[cur] = 1;
            if (n == MAXLOOP)
                return -1;
            pset(loops[nl][n++], P[cur]);
            int nxt = -1;
            for (int t = 0; t < ns; t++)
                if (peq(P[t], Q[cur]))
                    nxt = t;
            if (nxt < 0)
                return -1;
            cur = nxt;
        }
        if (cur != s)
            return -1;
        len[nl++] = n;
    }
    return nl;
}

static double tri_area(const int *a, const int *b, const int *c)
{
    double u[3], v[3];
    for (int i = 0; i < 3; i++) {
        u[i] = b[i] - a[i];
        v[i] = c[i] - a[i];
    }
    double x = u[1] * v[2] - u[2] * v[1], y = u[2] * v[0] - u[0] * v[2], z = u[0] * v[1] - u[1] * v[0];
    return 0.5 * sqrt(x * x + y * y + z * z);
}

static int emit(fcc_case *out, const int *a, const int *b, const int *c, int flip)
{
    if (out->n >= FCC_MAX_TRI)
        return -1;
    const int *t[3] = {a, flip ? c : b, flip ? b : c};
    for (int k = 0; k < 3; k++)
        for (int i = 0; i < 3; i++)
            out->v[out->n][k][i] = (int8_t)t[k][i];
    out->n++;
    return 0;
}

/* Minimum-area triangulation of polygon w[0..n-1]; a chord (non-edge) is allowed only if
 * its ends share no cell face. */
static int tri_dp(const cell *cl, int w[][3], int n, fcc_case *out, int flip)
{
    double cost[MAXLOOP][MAXLOOP];
    int split[MAXLOOP][MAXLOOP], ok[MAXLOOP][MAXLOOP];
    for (int i = 0; i < n; i++)
        for (int j = i + 1; j < n; j++)
            ok[i][j] = j == i + 1 || (i == 0 && j == n - 1) || !common_face(cl, w[i], w[j]);
    for (int d = 1; d < n; d++)
        for (int i = 0; i + d < n; i++) {
            int j = i + d;
            split[i][j] = -1;
            cost[i][j] = d == 1 ? 0 : INFINITY;
            if (d == 1 || !ok[i][j])
                continue;
            for (int k = i + 1; k < j; k++) {
                if (!ok[i][k] || !ok[k][j] || cost[i][k] == INFINITY || cost[k][j] == INFINITY)
                    continue;
                double c = cost[i][k] + cost[k][j] + tri_area(w[i], w[k], w[j]);
                if (c < cost[i][j] - 1e-9) {
                    cost[i][j] = c;
                    split[i][j] = k;
                }
            }
        }
    if (n < 3 || split[0][n - 1] < 0)
        return -1;
    int stack[MAXLOOP][2], sp = 0;
    stack[sp][0] = 0;
    stack[sp++][1] = n - 1;
    while (sp) {
        sp--;
        int i = stack[sp][0], j = stack[sp][1];
        if (j - i < 2)
            continue;
        int k = split[i][j];
        if (emit(out, w[i], w[k], w[j], flip))
            return -1;
        stack[sp][0] = i;
        stack[sp++][1] = k;
        stack[sp][0] = k;
        stack[sp++][1] = j;
    }
    return 0;
}

/* Triangulate w[0..n-1], first cutting along the forced chords found in it. */
static int tri_poly(const cell *cl, int w[][3], int n, const chord *forced, int nforced, fcc_case *out, int flip)
{
    for (int f = 0; f < nforced; f++) {
        int i = -1, j = -1;
        for (int k = 0; k < n; k++) {
            if (peq(w[k], forced[f].a) || peq(w[k], forced[f].b)) {
                if (i < 0)
                    i = k;
                else
                    j = k;
            }
        }
        if (i < 0 || j < 0 || j == i + 1 || (i == 0 && j == n - 1))
            continue;
        int a[MAXLOOP][3], b[MAXLOOP][3], na = 0, nb = 0;
        for (int k = i; k <= j; k++)
            pset(a[na++], w[k]);
        for (int k = j; k != i; k = (k + 1) % n)
            pset(b[nb++], w[k]);
        pset(b[nb++], w[i]);
        return tri_poly(cl, a, na, forced, nforced, out, flip) || tri_poly(cl, b, nb, forced, nforced, out, flip) ? -1 : 0;
    }
    return tri_dp(cl, w, n, out, flip);
}

/* Patches of configuration cfg of a cell, appended to out. */
static int cell_case(const cell *cl, unsigned cfg, const chord *forced, int nforced, fcc_case *out)
{
    int loops[4][MAXLOOP][3], len[4];
    int nl = cell_loops(cl, cfg, loops, len);
    if (nl < 0)
        return -1;
    for (int k = 0; k < nl; k++) {
        int n = len[k], m = 0;
        for (int i = 1; i < n; i++)
            if (pcmp(loops[k][i], loops[k][m]) < 0)
                m = i;
        int fwd = pcmp(loops[k][(m + 1) % n], loops[k][(m + n - 1) % n]) < 0;
        int w[MAXLOOP][3];
        for (int i = 0; i < n; i++)
            pset(w[i], loops[k][fwd ? (m + i) % n : (m - i + n) % n]);
        if (tri_poly(cl, w, n, forced, nforced, out, !fwd))
            return -1;
    }
    return 0;
}

/* rd case (e): object corners {apex, i, i^1}. Candidate c (0/1) is the rhombus {apex, i^c}
 * with i even (the + end of the axis). Returns 0 if cfg is not case (e). */
static int rd_case_e(unsigned cfg, int *apex, int *axis_plus)
{
    if (__builtin_popcount(cfg) != 3)
        return 0;
    for (int i = 0; i < 6; i += 2)
        if (((cfg >> i) & 3) == 3) {
            *axis_plus = i;
            for (int k = 0; k < 6; k++)
                if (k / 2 != i / 2 && ((cfg >> k) & 1))
                    *apex = k;
            return 1;
        }
    return 0;
}

static void rhomb_chord(const cell *cl, int i, int j, chord *ch)
{
    for (int f = 0; f < cl->nf; f++) {
        const face *fc = &cl->f[f];
        if ((fc->c[0] == i && fc->c[1] == j) || (fc->c[0] == j && fc->c[1] == i)) {
            pset(ch->a, fc->sd[0]);
            pset(ch->b, fc->sd[1]);
        }
    }
}

static fcc_tables TABLES;
static int tables_ok;
static pthread_once_t once = PTHREAD_ONCE_INIT;

static int generate(fcc_tables *t)
{
    memset(t, 0, sizeof *t);
    cell oc, rd, te;
    cell_octa(&oc, 0);
    cell_octa(&rd, 1);
    for (int p = 0; p < 2; p++) {
        int c[4][3];
        for (int i = 0; i < 4; i++)
            for (int a = 0; a < 3; a++)
                c[i][a] = 2 * FCC_TETRA_CORNERS[p][i][a];
        cell_tetra(&te, c);
        for (unsigned cfg = 0; cfg < 16; cfg++)
            if (cell_case(&te, cfg, NULL, 0, &t->tetra[p][cfg]))
                return -1;
    }
    /* Fig. 5: four tetrahedra (N, S, A, B) around the z diagonal N = +z, S = -z */
    static const int SPLIT[4][2] = {{0, 2}, {2, 1}, {1, 3}, {3, 0}};
    cell sub[4];
    for (int s = 0; s < 4; s++) {
        int c[4][3];
        pset(c[0], oc.c[4]);
        pset(c[1], oc.c[5]);
        pset(c[2], oc.c[SPLIT[s][0]]);
        pset(c[3], oc.c[SPLIT[s][1]]);
        cell_tetra(&sub[s], c);
    }
    for (unsigned cfg = 0; cfg < 64; cfg++) {
        if (cell_case(&oc, cfg, NULL, 0, &t->octa[cfg]))
            return -1;
        for (int s = 0; s < 4; s++) {
            unsigned sc = ((cfg >> 4) & 1) | ((cfg >> 5) & 1) << 1 | ((cfg >> SPLIT[s][0]) & 1) << 2 |
                          ((cfg >> SPLIT[s][1]) & 1) << 3;
            if (cell_case(&sub[s], sc, NULL, 0, &t->split[cfg]))
                return -1;
        }
        int apex = 0, ax = 0;
        if (!rd_case_e(cfg, &apex, &ax)) {
            if (cell_case(&rd, cfg, NULL, 0, &t->rd[cfg][0]))
                return -1;
            t->rd[cfg][1] = t->rd[cfg][0];
            t->rd_e2[cfg] = t->rd[cfg][0];
            continue;
        }
        t->rd_is_e[cfg] = 1;
        chord both[2];
        for (int c = 0; c < 2; c++) {
            rhomb_chord(&rd, apex, ax ^ c, &both[c]);
            for (int a = 0; a < 3; a++)
                t->rd_normal[cfg][c][a] = (int8_t)(FCC_OCTA_CORNERS[apex][a] + FCC_OCTA_CORNERS[ax ^ c][a]);
            if (cell_case(&rd, cfg, &both[c], 1, &t->rd[cfg][c]))
                return -1;
        }
        if (cell_case(&rd, cfg, both, 2, &t->rd_e2[cfg]))
            return -1;
    }
    return 0;
}

static void init(void) { tables_ok = generate(&TABLES) == 0; }

const fcc_tables *fcc_tables_get(void)
{
    pthread_once(&once, init);
    return tables_ok ? &TABLES : NULL;
}

void fcc_rd_choices(const lattice_xf *xf, uint8_t choice[64])
{
    const fcc_tables *t = fcc_tables_get();
    double one[3] = {1, 1, 1}, u[3];
    xf_rotate(xf, one, u);
    for (int cfg = 0; cfg < 64; cfg++) {
        choice[cfg] = 0;
        if (!t || !t->rd_is_e[cfg])
            continue;
        double d[2];
        for (int c = 0; c < 2; c++) {
            double n[3] = {t->rd_normal[cfg][c][0], t->rd_normal[cfg][c][1], t->rd_normal[cfg][c][2]}, rn[3];
            xf_rotate(xf, n, rn);
            d[c] = rn[0] * u[0] + rn[1] * u[1] + rn[2] * u[2];
        }
        choice[cfg] = d[1] > d[0];
    }
}
