/* The vertex split of `sharp` (cubic_split.h, docs/sharp-boundary.md "Split lattice points").
 *
 * The triangles at p are (p, u, w) with u, w relative to p in key units; their link edges
 * u -> w. p is one disc when every link vertex has one successor and the link is one cycle.
 * Otherwise the successor of a triangle (p, u, w) is the triangle (p, w, x) that shares the
 * edge p-w with it; where that edge has more than two triangles, they are sorted by angle
 * round the edge (the edge directed from its lexicographically smaller end, so both ends of a
 * lattice edge sort alike) and each triangle using the edge forwards is paired with the next
 * one using it backwards in the direction of its normal, across the background wedge between
 * them. The orbits of the successor are p's discs; each gets a copy of p moved by CS_DELTA
 * (max norm) along CS_TILT * (the sum of its link vertices) + (the sum of its triangles'
 * normals u x w).
 */
#include "march/cubic/cubic_split.h"
#include <stdlib.h>
#include <string.h>
#include "mesh/mesh.h"

typedef struct lt {
    int32_t u[3], w[3];
    uint8_t ci;
    uint16_t j; /* triangle index from the entry's first */
} lt;

static int gather(const cuberille_table *tb, const ct_entry *const cells[8], lt *L)
{
    int n = 0;
    for (int ci = 0; ci < 8; ci++) {
        const ct_entry *e = cells[ci];
        const int k = 7 - ci;
        if (!e || !(e->cmask >> k & 1))
            continue;
        const int kp[3] = {(k & 1) * VKEY_DEN, (k >> 1 & 1) * VKEY_DEN, (k >> 2 & 1) * VKEY_DEN};
        for (uint32_t t = e->first; t < e->first + e->n; t++) {
            if (!(tb->tcm[t] >> k & 1))
                continue;
            const int16_t(*v)[3] = tb->t[t].v;
            int j0 = 0;
            while (v[j0][0] != kp[0] || v[j0][1] != kp[1] || v[j0][2] != kp[2])
                j0++;
            if (n == CS_MAXT)
                return -1;
            for (int a = 0; a < 3; a++) {
                L[n].u[a] = v[(j0 + 1) % 3][a] - kp[a];
                L[n].w[a] = v[(j0 + 2) % 3][a] - kp[a];
            }
            L[n].ci = (uint8_t)ci;
            L[n].j = (uint16_t)(t - e->first);
            n++;
        }
    }
    return n;
}

static int veq(const int32_t a[3], const int32_t b[3]) { return a[0] == b[0] && a[1] == b[1] && a[2] == b[2]; }

/* 1 if the link u -> w of the n triangles is one cycle through distinct vertices */
static int one_disc(const lt *L, int n)
{
    int succ[CS_MAXT], from[CS_MAXT];
    for (int t = 0; t < n; t++) {
        succ[t] = -1;
        from[t] = -1;
    }
    /* link vertex t is L[t].u; the triangle starting at it */
    for (int t = 0; t < n; t++)
        for (int s = 0; s < t; s++)
            if (veq(L[s].u, L[t].u))
                return 0; /* two triangles leave the same link vertex: an edge in 4 or more */
    for (int t = 0; t < n; t++)
        for (int s = 0; s < n; s++)
            if (veq(L[s].u, L[t].w)) {
                succ[t] = s;
                from[s] = t;
            }
    for (int t = 0; t < n; t++)
        if (succ[t] < 0 || from[t] < 0)
            return 0; /* not closed */
    int len = 0, c = 0;
    do {
        c = succ[c];
        len++;
    } while (c != 0 && len <= n);
    return len == n;
}

typedef struct member {
    int t, fwd;
    int64_t x, y;
    int32_t r[3];
} member;

static int half(const member *m) { return m->y < 0 || (m->y == 0 && m->x < 0); }

/* angular order round the canonical edge direction; ties by direction, then third vertex */
static int before(const member *a, const member *b)
{
    int ha = half(a), hb = half(b);
    if (ha != hb)
        return ha < hb;
    int64_t c = a->x * b->y - a->y * b->x;
    if (c)
        return c > 0;
    if (a->fwd != b->fwd)
        return a->fwd < b->fwd; /* coincident sheets: the object between them, of zero width */
    for (int k = 0; k < 3; k++)
        if (a->r[k] != b->r[k])
            return a->r[k] < b->r[k];
    return 0;
}

static int64_t gcd64(int64_t a, int64_t b)
{
    a = a < 0 ? -a : a;
    b = b < 0 ? -b : b;
    while (b) {
        int64_t t = a % b;
        a = b;
        b = t;
    }
    return a;
}

/* the partner across edge p-q of in-triangle t (t = (p, u, q)): the out-triangle (p, q, x)
 * paired with it; -1 if none */
static int pair_at(const lt *L, int n, int t)
{
    const int32_t *q = L[t].w;
    int pos = 0;
    for (int a = 0; a < 3 && !pos; a++)
        pos = q[a] > 0 ? 1 : q[a] < 0 ? -1 : 0;
    /* canonical edge A -> B: A = p if q > 0 lexicographically, else A = p + q */
    int64_t d[3];
    for (int a = 0; a < 3; a++)
        d[a] = pos > 0 ? q[a] : -q[a];
    int64_t g = gcd64(gcd64(d[0], d[1]), d[2]);
    if (!g)
        return -1;
    for (int a = 0; a < 3; a++)
        d[a] /= g;
    int k = 0;
    for (int a = 1; a < 3; a++)
        if ((d[a] < 0 ? -d[a] : d[a]) < (d[k] < 0 ? -d[k] : d[k]))
            k = a;
    const int64_t dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    int64_t e[3], f[3];
    for (int a = 0; a < 3; a++)
        e[a] = (a == k ? dd : 0) - d[a] * d[k];
    f[0] = d[1] * e[2] - d[2] * e[1];
    f[1] = d[2] * e[0] - d[0] * e[2];
    f[2] = d[0] * e[1] - d[1] * e[0];
    member m[CS_MAXT];
    int nm = 0, nf = 0;
    for (int s = 0; s < n; s++) {
        const int out = veq(L[s].u, q), in = veq(L[s].w, q);
        if (!out && !in)
            continue;
        const int32_t *third = out ? L[s].w : L[s].u;
        member x;
        x.t = s;
        /* out: p -> q, forward when A = p; in: q -> p, forward when A = p + q */
        x.fwd = out ? pos > 0 : pos < 0;
        for (int a = 0; a < 3; a++)
            x.r[a] = pos > 0 ? third[a] : third[a] - q[a];
        x.x = x.r[0] * e[0] + x.r[1] * e[1] + x.r[2] * e[2];
        x.y = x.r[0] * f[0] + x.r[1] * f[1] + x.r[2] * f[2];
        nf += x.fwd;
        /* insertion sort */
        int i = nm++;
        while (i > 0 && before(&x, &m[i - 1])) {
            m[i] = m[i - 1];
            i--;
        }
        m[i] = x;
    }
    if (2 * nf != nm)
        return -1;
    /* each forward member pairs with the next backward one in increasing angle (the side its
     * normal faces), matched like brackets round the circle */
    int stack[CS_MAXT], sp = 0, partner[CS_MAXT], instack[CS_MAXT];
    for (int i = 0; i < nm; i++) {
        partner[i] = -1;
        instack[i] = 0;
    }
    for (int j = 0; j < 2 * nm; j++) {
        const int i = j % nm;
        if (m[i].fwd) {
            if (partner[i] < 0 && !instack[i]) {
                stack[sp++] = i;
                instack[i] = 1;
            }
        } else if (partner[i] < 0 && sp) {
            const int f2 = stack[--sp];
            instack[f2] = 0;
            partner[f2] = i;
            partner[i] = f2;
        }
    }
    for (int i = 0; i < nm; i++)
        if (m[i].t == t)
            return partner[i] < 0 ? -1 : m[partner[i]].t;
    return -1;
}

/* link vertices as small codes: the lattice point p + d, d in {-1,0,1}^3, is 13 + d.x + 3 d.y +
 * 9 d.z; centre c (< 4) of cuberille ci is 27 + 4 ci + c */
int cs_one_disc(const cuberille_table *tb, const ct_entry *const cells[8])
{
    uint8_t succ[64];
    memset(succ, 0xff, sizeof succ);
    int n = 0, first = -1;
    for (int ci = 0; ci < 8; ci++) {
        const ct_entry *e = cells[ci];
        const int k = 7 - ci;
        if (!e || !(e->cmask >> k & 1))
            continue;
        for (uint32_t t = e->first; t < e->first + e->n; t++) {
            if (!(tb->tcm[t] >> k & 1))
                continue;
            const uint8_t *tv = tb->tv[t];
            const int j0 = tv[0] == k ? 0 : tv[1] == k ? 1 : 2;
            int c[2];
            for (int h = 0; h < 2; h++) {
                const int v = tv[(j0 + 1 + h) % 3];
                c[h] = v < 8 ? 13 + ((v & 1) - (k & 1)) + 3 * ((v >> 1 & 1) - (k >> 1 & 1)) + 9 * ((v >> 2 & 1) - (k >> 2 & 1))
                             : 27 + 4 * ci + (v - 8);
            }
            if (succ[c[0]] != 0xff)
                return 0;
            succ[c[0]] = (uint8_t)c[1];
            first = c[0];
            n++;
        }
    }
    if (first < 0)
        return 1;
    int len = 0, c = first;
    do {
        c = succ[c];
        if (c == 0xff)
            return 0;
        len++;
    } while (c != first && len <= n);
    return len == n;
}

int cs_split(const cuberille_table *tb, const ct_entry *const cells[8], int me, int16_t (*off)[3])
{
    lt L[CS_MAXT];
    const int n = gather(tb, cells, L);
    if (n <= 0 || one_disc(L, n))
        return 0;
    int next[CS_MAXT], orb[CS_MAXT], norb = 0;
    for (int t = 0; t < n; t++) {
        int cnt = 0, s1 = -1;
        for (int s = 0; s < n; s++)
            if (veq(L[s].u, L[t].w)) {
                cnt++;
                s1 = s;
            }
        next[t] = cnt == 1 ? s1 : pair_at(L, n, t);
        if (next[t] < 0)
            return 0;
        orb[t] = -1;
    }
    for (int t = 0; t < n; t++) {
        if (orb[t] >= 0)
            continue;
        int c = t, guard = 0;
        while (orb[c] < 0 && guard++ <= n) {
            orb[c] = norb;
            c = next[c];
        }
        if (c != t)
            return 0; /* the successor is not a permutation */
        norb++;
    }
    if (norb < 2)
        return 0;
    int16_t dl[CS_MAXT][3];
    for (int o = 0; o < norb; o++) {
        int64_t s[3] = {0, 0, 0}, nr[3] = {0, 0, 0}, mx = 0;
        for (int t = 0; t < n; t++)
            if (orb[t] == o) {
                const int32_t *u = L[t].u, *w = L[t].w;
                for (int a = 0; a < 3; a++)
                    s[a] += u[a] + w[a];
                nr[0] += (int64_t)u[1] * w[2] - (int64_t)u[2] * w[1];
                nr[1] += (int64_t)u[2] * w[0] - (int64_t)u[0] * w[2];
                nr[2] += (int64_t)u[0] * w[1] - (int64_t)u[1] * w[0];
            }
        for (int a = 0; a < 3; a++) /* towards the link's sum, tilted by the normals' */
            s[a] = s[a] * CS_TILT + nr[a];
        for (int a = 0; a < 3; a++)
            if ((s[a] < 0 ? -s[a] : s[a]) > mx)
                mx = s[a] < 0 ? -s[a] : s[a];
        for (int a = 0; a < 3; a++)
            dl[o][a] = (int16_t)(mx ? s[a] * CS_DELTA / mx : 0);
        for (int i = 0; i < o; i++)
            if (dl[i][0] == dl[o][0] && dl[i][1] == dl[o][1] && dl[i][2] == dl[o][2]) {
                dl[o][0]++; /* distinct copies */
                i = -1;
            }
    }
    for (int t = 0; t < n; t++)
        if (L[t].ci == me)
            for (int a = 0; a < 3; a++)
                off[L[t].j][a] = dl[orb[t]][a];
    return 1;
}
