/* Generator of the sharp and dmc case tables (see cubic_cases.h and
 * docs/sharp-boundary.md). Everything is derived from the cube: faces from their normals,
 * face regions from the corner bits, components and curves by cancelling directed segments.
 *
 * Cell vertex ids: 0..7 corners, 8..19 edge midpoints (8 + edge index), 20.. centres.
 * Positions are kept doubled (corner 0/2, midpoint 1) until the table is written.
 */
#include "march/cubic/cubic_cases.h"
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include "mesh/mesh.h"
#include "march/cubic/cubic_build.h"

static int popcount8(unsigned v) { return __builtin_popcount(v & 255u); }

enum { MODE_SHARP, MODE_DMC };

#define MAXSEG 64
#define MAXPOLY 6

typedef struct seg { uint8_t a, b; } seg;

typedef struct face_region {
    int nseg;
    seg s[8];          /* directed boundary of the region, region on the left seen from outside */
    int npoly;         /* polygon vertices (for the flat case), CCW seen from outside */
    uint8_t poly[MAXPOLY];
} face_region;

int face_corner[6][4];   /* CCW seen from outside (cubic_build.h) */
static int edge_of[8][8];       /* corner pair -> edge index, -1 if not a cube edge */

static void geometry_init(void)
{
    int ne = 0;
    for (int i = 0; i < 8; i++)
        for (int j = 0; j < 8; j++)
            edge_of[i][j] = -1;
    for (int i = 0; i < 8; i++)
        for (int a = 0; a < 3; a++)
            if (!(i & (1 << a))) {
                int j = i | (1 << a);
                edge_of[i][j] = edge_of[j][i] = ne++;
            }
    for (int a = 0; a < 3; a++)
        for (int s = 0; s < 2; s++) {
            int b = (a + 1) % 3, c = (a + 2) % 3;
            /* (b,c) = (0,0),(1,0),(1,1),(0,1): CCW seen from +e_a since e_b x e_c = e_a */
            int uv[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
            int *f = face_corner[2 * a + s];
            for (int k = 0; k < 4; k++) {
                int q = k;
                if (!s)
                    q = (4 - k) % 4; /* reversed for the -e_a face */
                f[k] = (s << a) | (uv[q][0] << b) | (uv[q][1] << c);
            }
        }
}

static int mid_id(int i, int j) { return 8 + edge_of[i][j]; }

/* Face region for the sharp method: corners only. */
static void face_sharp(const int f[4], unsigned occ, unsigned sb, int thin, face_region *r)
{
    int n = 0, miss = -1;
    memset(r, 0, sizeof *r);
    for (int k = 0; k < 4; k++) {
        if (occ >> f[k] & 1)
            n++;
        else
            miss = k;
    }
    if (n == 4) {
        for (int k = 0; k < 4; k++) {
            r->s[r->nseg++] = (seg){(uint8_t)f[k], (uint8_t)f[(k + 1) % 4]};
            r->poly[r->npoly++] = (uint8_t)f[k];
        }
    } else if (n == 3) {
        int p1 = f[(miss + 1) % 4], rc = f[(miss + 2) % 4], p3 = f[(miss + 3) % 4];
        if ((sb >> rc & 1) && !thin)
            return; /* diagonal p1-p3 blocked by the boundary point rc (rule B), unless an arm is thin */
        r->s[0] = (seg){(uint8_t)p1, (uint8_t)rc};
        r->s[1] = (seg){(uint8_t)rc, (uint8_t)p3};
        r->s[2] = (seg){(uint8_t)p3, (uint8_t)p1};
        r->nseg = 3;
        r->poly[0] = (uint8_t)p1;
        r->poly[1] = (uint8_t)rc;
        r->poly[2] = (uint8_t)p3;
        r->npoly = 3;
    }
}

/* Face region for dmc: the object part of the face, cut at edge midpoints; two diagonal
 * object corners are joined. */
static void face_dmc(const int f[4], unsigned occ, face_region *r)
{
    memset(r, 0, sizeof *r);
    int o[4], n = 0;
    for (int k = 0; k < 4; k++)
        n += o[k] = occ >> f[k] & 1;
    if (!n)
        return;
    /* perimeter pieces */
    int exit_m[2], entry_m[2], nx = 0, nn = 0;
    for (int k = 0; k < 4; k++) {
        int a = f[k], b = f[(k + 1) % 4];
        if (o[k] && o[(k + 1) % 4])
            r->s[r->nseg++] = (seg){(uint8_t)a, (uint8_t)b};
        else if (o[k]) {
            r->s[r->nseg++] = (seg){(uint8_t)a, (uint8_t)mid_id(a, b)};
            exit_m[nx++] = mid_id(a, b);
        } else if (o[(k + 1) % 4]) {
            r->s[r->nseg++] = (seg){(uint8_t)mid_id(a, b), (uint8_t)b};
            entry_m[nn++] = mid_id(a, b);
        }
    }
    if (nx == 1) {
        r->s[r->nseg++] = (seg){(uint8_t)exit_m[0], (uint8_t)entry_m[0]};
    } else if (nx == 2) {
        /* perimeter order: exit_m[0] is followed (CCW) by entry_m[?]. Joining the two object
         * corners: the cut from an exit goes to the entry of the other arc, i.e. the entry
         * that comes right after it along the perimeter. */
        int perim[8], np = 0;
        for (int k = 0; k < 4; k++) {
            perim[np++] = f[k];
            perim[np++] = mid_id(f[k], f[(k + 1) % 4]);
        }
        for (int e = 0; e < 2; e++) {
            int pos = 0;
            while (perim[pos] != exit_m[e])
                pos++;
            int q = (pos + 1) % 8;
            while (perim[q] != entry_m[0] && perim[q] != entry_m[1])
                q = (q + 1) % 8;
            r->s[r->nseg++] = (seg){(uint8_t)exit_m[e], (uint8_t)perim[q]};
        }
    }
}

/* doubled position of a cell vertex id (corners and midpoints) */
static void vpos2(int id, int p[3])
{
    if (id < 8) {
        for (int a = 0; a < 3; a++)
            p[a] = 2 * (id >> a & 1);
        return;
    }
    int e = id - 8;
    for (int i = 0; i < 8; i++)
        for (int j = i + 1; j < 8; j++)
            if (edge_of[i][j] == e) {
                for (int a = 0; a < 3; a++)
                    p[a] = (i >> a & 1) + (j >> a & 1);
                return;
            }
}

void ct_put_tri(ct_builder *b, const int16_t v[3][3])
{
    if (b->n == b->cap) {
        uint32_t cap = b->cap ? 2 * b->cap : 4096;
        ct_tri *t = realloc(b->t, cap * sizeof *t);
        if (!t) {
            b->fail = 1;
            return;
        }
        b->t = t;
        b->cap = cap;
    }
    memcpy(b->t[b->n++].v, v, sizeof(int16_t[3][3]));
}

static void key_of(int id, const int16_t centre[3], int16_t out[3])
{
    if (id == 255) {
        memcpy(out, centre, 3 * sizeof *out);
        return;
    }
    int p[3];
    vpos2(id, p);
    for (int a = 0; a < 3; a++)
        out[a] = (int16_t)(p[a] * (VKEY_DEN / 2));
}

static void emit(ct_builder *b, int x, int y, int z, const int16_t centre[3])
{
    int16_t v[3][3];
    key_of(x, centre, v[0]);
    key_of(y, centre, v[1]);
    key_of(z, centre, v[2]);
    ct_put_tri(b, v);
}

static int coplanar(const uint8_t *cyc, int k)
{
    if (k <= 3)
        return 1;
    int p0[3], p1[3], p2[3];
    vpos2(cyc[0], p0);
    int nrm[3] = {0, 0, 0}, found = 0;
    for (int i = 1; i < k && !found; i++)
        for (int j = i + 1; j < k && !found; j++) {
            vpos2(cyc[i], p1);
            vpos2(cyc[j], p2);
            int u[3] = {p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]};
            int w[3] = {p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]};
            nrm[0] = u[1] * w[2] - u[2] * w[1];
            nrm[1] = u[2] * w[0] - u[0] * w[2];
            nrm[2] = u[0] * w[1] - u[1] * w[0];
            found = nrm[0] || nrm[1] || nrm[2];
        }
    for (int i = 1; i < k; i++) {
        vpos2(cyc[i], p1);
        if ((p1[0] - p0[0]) * nrm[0] + (p1[1] - p0[1]) * nrm[1] + (p1[2] - p0[2]) * nrm[2])
            return 0;
    }
    return 1;
}

/* span one closed curve cyc[0..k) (k >= 3): a fan from its first vertex if planar, else a fan
 * round the centre vertex (the mean of its distinct corners) */
static unsigned span_cycle(ct_builder *b, int mode, const uint8_t *cyc, int k)
{
    int16_t centre[3] = {0, 0, 0};
    if (mode == MODE_DMC || coplanar(cyc, k)) {
        for (int j = 1; j + 1 < k; j++)
            emit(b, cyc[0], cyc[j + 1], cyc[j], centre);
        return 0;
    }
    unsigned distinct = 0;
    int sum[3] = {0, 0, 0}, nd = 0;
    for (int j = 0; j < k; j++)
        if (!(distinct >> cyc[j] & 1)) {
            distinct |= 1u << cyc[j];
            nd++;
            for (int a = 0; a < 3; a++)
                sum[a] += cyc[j] >> a & 1;
        }
    for (int a = 0; a < 3; a++)
        centre[a] = (int16_t)(sum[a] * (VKEY_DEN / nd));
    for (int j = 0; j < k; j++)
        emit(b, 255, cyc[(j + 1) % k], cyc[j], centre);
    return CT_CENTRE;
}

/* 1 if the directed segments s[0..ns) form one simple cycle of at most 6 corners */
static int single_cycle(const seg *s, int ns)
{
    if (ns < 3 || ns > 6)
        return 0;
    unsigned starts = 0;
    for (int i = 0; i < ns; i++) {
        if (starts >> s[i].a & 1)
            return 0;
        starts |= 1u << s[i].a;
    }
    int cur = 0, len = 0;
    do {
        int nxt = -1;
        for (int i = 0; i < ns; i++)
            if (s[i].a == s[cur].b)
                nxt = i;
        if (nxt < 0)
            return 0;
        cur = nxt;
        len++;
    } while (cur != 0 && len <= ns);
    return len == ns;
}

/* Build the patch of one cell; appends triangles to b, returns flags. thin: the unblocked
 * thin faces; claim: the diagonal faces whose bridge this cell carries (docs/sharp-boundary.md,
 * the diagonal-face rule); *unused gets the claimed faces whose bridge no curve could take. */
static unsigned build_cell(ct_builder *b, int mode, unsigned occ, unsigned sb, unsigned thin, unsigned claim, unsigned *unused)
{
    unsigned done = 0;
    *unused = 0;
    face_region fr[6];
    unsigned thin_rc = 0; /* right-angle corners of the unblocked thin faces: not kept sharp here */
    for (int f = 0; f < 6; f++) {
        if (thin >> f & 1) {
            int k = 0;
            while (occ >> face_corner[f][k] & 1)
                k++;
            thin_rc |= 1u << face_corner[f][(k + 2) % 4];
        }
        if (mode == MODE_SHARP)
            face_sharp(face_corner[f], occ, sb, (int)(thin >> f & 1), &fr[f]);
        else
            face_dmc(face_corner[f], occ, &fr[f]);
    }
    /* components of faces: joined when one face holds a->b and the other b->a */
    int comp[6];
    for (int f = 0; f < 6; f++)
        comp[f] = f;
    for (int f = 0; f < 6; f++)
        for (int g = f + 1; g < 6; g++)
            for (int i = 0; i < fr[f].nseg; i++)
                for (int j = 0; j < fr[g].nseg; j++)
                    if (fr[f].s[i].a == fr[g].s[j].b && fr[f].s[i].b == fr[g].s[j].a) {
                        int cf = comp[f], cg = comp[g];
                        for (int h = 0; h < 6; h++)
                            if (comp[h] == cg)
                                comp[h] = cf;
                    }
    unsigned flags = 0;
    for (int c = 0; c < 6; c++) {
        seg s[MAXSEG];
        int ns = 0, any = 0;
        unsigned corners = 0;
        for (int f = 0; f < 6; f++)
            if (comp[f] == c && fr[f].nseg) {
                any = 1;
                for (int i = 0; i < fr[f].nseg; i++) {
                    seg q = fr[f].s[i];
                    int k;
                    for (k = 0; k < ns; k++)
                        if (s[k].a == q.b && s[k].b == q.a)
                            break;
                    if (k < ns)
                        s[k] = s[--ns];
                    else
                        s[ns++] = q;
                    if (q.a < 8)
                        corners |= 1u << q.a;
                }
            }
        if (!any || !ns)
            continue; /* no face, or a closed component (the whole cube surface) */
        unsigned on_curve = 0;
        for (int i = 0; i < ns; i++)
            if (s[i].a < 8)
                on_curve |= 1u << s[i].a;
        int16_t centre[3] = {0, 0, 0};
        /* a claimed diagonal face whose corners p, q this curve passes once each */
        int sp = -1, sq = -1, sf = -1, split = 0;
        for (unsigned m = claim & ~done; m && sp < 0; m &= m - 1) {
            int f = __builtin_ctz(m), p = -1, q = -1, np = 0, nq = 0;
            for (int j = 0; j < 4; j++)
                if (occ >> face_corner[f][j] & 1) {
                    if (p < 0)
                        p = face_corner[f][j];
                    else
                        q = face_corner[f][j];
                }
            for (int i = 0; i < ns; i++) {
                np += s[i].a == p;
                nq += s[i].a == q;
            }
            if (np == 1 && nq == 1) {
                sp = p;
                sq = q;
                sf = f;
                done |= 1u << f;
                for (int i = 1; i < ns; i++)
                    if (s[i].a == p) {
                        seg t = s[0];
                        s[0] = s[i];
                        s[i] = t;
                    }
            }
        }
        /* flat needs every corner off the curve in S (thin right-angle corners excepted), and
         * a component with a thin face at least one corner off its curve: with all corners on
         * it, the thin faces' polygons would put the shared cube edges in this cuberille's
         * surface as creases, beside the neighbour's (the edges of 4 triangles at spikes);
         * it is spanned when its curve is one simple cycle of at most 6 corners */
        int has_thin = 0;
        for (int f = 0; f < 6; f++)
            has_thin |= comp[f] == c && (thin >> f & 1);
        has_thin = has_thin && single_cycle(s, ns);
        if (sp < 0 && mode == MODE_SHARP && !(has_thin && !(corners & ~on_curve)) &&
            !((corners & ~on_curve) & ~(sb & ~thin_rc))) {
            /* flat: the component's face polygons, turned to face into the cell */
            flags |= CT_FLAT;
            for (int f = 0; f < 6; f++)
                if (comp[f] == c && fr[f].npoly)
                    for (int j = 1; j + 1 < fr[f].npoly; j++)
                        emit(b, fr[f].poly[0], fr[f].poly[j + 1], fr[f].poly[j], centre);
            continue;
        }
        /* spanned: trace the curve into cycles */
        int used[MAXSEG] = {0}, ncyc = 0;
        for (int st = 0; st < ns; st++) {
            if (used[st])
                continue;
            uint8_t cyc[MAXSEG];
            int k = 0, cur = st;
            for (;;) {
                used[cur] = 1;
                cyc[k++] = s[cur].a;
                int nxt = -1, outs = 0;
                for (int i = 0; i < ns; i++)
                    if (s[i].a == s[cur].b) {
                        outs++;
                        if (!used[i] && nxt < 0)
                            nxt = i;
                    }
                if (outs > 1)
                    flags |= CT_REPEAT | CT_UNMAPPED;
                if (nxt < 0)
                    break;
                cur = nxt;
            }
            ncyc++;
            if (k < 3)
                continue;
            if (sp >= 0 && ncyc == 1 && cyc[0] == sp) {
                /* the bridge p-q of a claimed diagonal face: two curves p..q and q..p, each
                 * closed by the diagonal (the face's zero-width region, both directions) */
                int j = 1;
                while (j < k && cyc[j] != sq)
                    j++;
                if (j >= 2 && j <= k - 2) {
                    uint8_t c2[MAXSEG];
                    int k2 = 0;
                    for (int i = j; i < k; i++)
                        c2[k2++] = cyc[i];
                    c2[k2++] = cyc[0];
                    flags |= span_cycle(b, mode, cyc, j + 1);
                    flags |= span_cycle(b, mode, c2, k2);
                    split = 1;
                    continue;
                }
                *unused |= 1u << sf; /* not split after all */
                done &= ~(1u << sf);
            }
            if (k > 6 || ncyc > 1 + split)
                flags |= CT_UNMAPPED; /* longer than P6's hexagon, or a second curve */
            flags |= span_cycle(b, mode, cyc, k);
        }
    }
    *unused |= claim & ~done;
    return flags;
}

static cuberille_table T_SHARP, T_DMC;
static ct_entry *E_SHARP, *E_DMC, *E_CTX, *E_UB;
static uint8_t *TCM;
static uint8_t (*TV)[3];

/* corners among a pool triangle's vertices (a vertex at a corner has every coordinate 0 or
 * VKEY_DEN); an entry's cmask is the union over its triangles */
static uint8_t tri_corners(const ct_tri *t)
{
    unsigned m = 0;
    for (int j = 0; j < 3; j++) {
        int c = 0, ok = 1;
        for (int a = 0; a < 3; a++) {
            ok &= t->v[j][a] == 0 || t->v[j][a] == VKEY_DEN;
            c |= (t->v[j][a] == VKEY_DEN) << a;
        }
        if (ok)
            m |= 1u << c;
    }
    return (uint8_t)m;
}
/* cmask and the vertex codes TV of every entry's triangles; 0 if an entry has more than 4
 * distinct centres */
static int set_cmask(ct_entry *e, size_t n, const ct_tri *pool)
{
    for (size_t i = 0; i < n; i++) {
        unsigned m = 0;
        int nc = 0;
        const int16_t *cen[4];
        for (uint32_t t = e[i].first; t < e[i].first + e[i].n; t++) {
            m |= TCM[t];
            for (int j = 0; j < 3; j++) {
                const int16_t *v = pool[t].v[j];
                int c = 0, corner = 1;
                for (int a = 0; a < 3; a++) {
                    corner &= v[a] == 0 || v[a] == VKEY_DEN;
                    c |= (v[a] == VKEY_DEN) << a;
                }
                if (!corner) {
                    c = 0;
                    while (c < nc && memcmp(cen[c], v, 3 * sizeof *v))
                        c++;
                    if (c == nc) {
                        if (nc == 4)
                            return 0;
                        cen[nc++] = v;
                    }
                    c += 8;
                }
                TV[t][j] = (uint8_t)c;
            }
        }
        e[i].cmask = (uint8_t)m;
    }
    return 1;
}

/* faces with 3 object corners whose right-angle corner is a boundary point: their diagonal is
 * blocked (rule B) unless one of its arms is thin (ct_thin_faces) */
static unsigned thin_eligible(unsigned occ, unsigned sb)
{
    unsigned el = 0;
    for (int f = 0; f < 6; f++) {
        const int *fc = face_corner[f];
        int n = 0, miss = -1;
        for (int k = 0; k < 4; k++) {
            if (occ >> fc[k] & 1)
                n++;
            else
                miss = k;
        }
        if (n == 3 && (sb >> fc[(miss + 2) % 4] & 1))
            el |= 1u << f;
    }
    return el;
}
/* faces holding just two object corners, on a diagonal */
static unsigned diagonal_faces(unsigned occ)
{
    unsigned d = 0;
    for (int f = 0; f < 6; f++) {
        const int *fc = face_corner[f];
        unsigned m = (occ >> fc[0] & 1) | (occ >> fc[1] & 1) << 1 | (occ >> fc[2] & 1) << 2 | (occ >> fc[3] & 1) << 3;
        if (m == 5u || m == 10u)
            d |= 1u << f;
    }
    return d;
}
enum { NCTX = (2 + 8) * 64 };
static pthread_once_t ONCE = PTHREAD_ONCE_INIT;

static void build_all(void)
{
    geometry_init();
    ct_builder bs = {0}, bd = {0};
    E_SHARP = calloc(65536, sizeof *E_SHARP);
    E_DMC = calloc(256, sizeof *E_DMC);
    E_CTX = calloc(NCTX, sizeof *E_CTX);
    E_UB = NULL;
    if (!E_SHARP || !E_DMC || !E_CTX)
        goto fail;
    for (unsigned eb = 0; eb < 64; eb++) {
        ct_build_p7(&bs, 0x96u, eb, &E_CTX[eb]);
        ct_build_p7(&bs, 0x69u, eb, &E_CTX[64 + eb]);
        for (int a = 0; a < 8; a++)
            ct_build_p8(&bs, a, eb, &E_CTX[(2 + a) * 64 + eb]);
    }
    for (unsigned idx = 0; idx < 65536; idx++) {
        unsigned occ = idx & 255, sb = idx >> 8;
        if (sb & ~occ)
            continue;
        if (sb == occ) {
            int a = ct_p8_corner(occ);
            if (ct_is_tetra(occ) || a >= 0) {
                E_SHARP[idx].ctx = (uint16_t)(1 + (ct_is_tetra(occ) ? (occ == 0x96u ? 0 : 64) : (2 + a) * 64));
                E_SHARP[idx].flags = ct_is_tetra(occ) ? CT_P7 : CT_P8;
                continue;
            }
            if (ct_build_p9(&bs, occ, &E_SHARP[idx])) {
                E_SHARP[idx].diag = (uint8_t)diagonal_faces(occ); /* for its variants with a thin face */
                continue;
            }
        }
        unsigned unused;
        E_SHARP[idx].diag = (uint8_t)diagonal_faces(occ);
        E_SHARP[idx].first = bs.n;
        E_SHARP[idx].flags = (uint8_t)build_cell(&bs, MODE_SHARP, occ, sb, 0, 0, &unused);
        E_SHARP[idx].n = (uint16_t)(bs.n - E_SHARP[idx].first);
    }
    /* variants: for every subset U != 0 of the eligible thin faces and the claimable diagonal
     * faces, the regular construction with the diagonals of the thin faces unblocked and the
     * bridges of the claimed faces taken */
    uint32_t nub = 0;
    for (unsigned idx = 0; idx < 65536; idx++) {
        unsigned occ = idx & 255, sb = idx >> 8;
        if (sb & ~occ)
            continue;
        E_SHARP[idx].elig = (uint8_t)thin_eligible(occ, sb);
        unsigned vm = E_SHARP[idx].elig | E_SHARP[idx].diag;
        if (vm)
            nub += (1u << popcount8(vm)) - 1;
    }
    E_UB = calloc(nub ? nub : 1, sizeof *E_UB);
    if (!E_UB)
        goto fail;
    nub = 0;
    for (unsigned idx = 0; idx < 65536; idx++) {
        unsigned el = E_SHARP[idx].elig, dg = E_SHARP[idx].diag, vm = el | dg, occ = idx & 255, sb = idx >> 8;
        if (!vm || (sb & ~occ))
            continue;
        E_SHARP[idx].ub = nub + 1;
        unsigned nv = 1u << popcount8(vm);
        for (unsigned j = 1; j < nv; j++) {
            unsigned u = ct_pdep(j, vm), unused;
            ct_entry *e = &E_UB[nub++];
            if ((E_SHARP[idx].flags & CT_P9) && !(u & el)) {
                *e = E_SHARP[idx]; /* P9 claiming a bridge, no thin face: P9's own patch */
                e->ub = 0;
                e->diag = e->elig = 0;
                continue;
            }
            e->first = bs.n;
            e->flags = (uint8_t)build_cell(&bs, MODE_SHARP, occ, sb, u & el, u & dg, &unused);
            e->n = (uint16_t)(bs.n - e->first);
            e->dface = (uint8_t)unused;
            if (E_SHARP[idx].flags & (CT_P7 | CT_P8))
                e->dface = (uint8_t)diagonal_faces(occ); /* a compound configuration with a thin arm */
        }
    }
    for (unsigned occ = 0; occ < 256; occ++) {
        E_DMC[occ].first = bd.n;
        unsigned unused;
        E_DMC[occ].flags = (uint8_t)build_cell(&bd, MODE_DMC, occ, 0, 0, 0, &unused);
        E_DMC[occ].n = (uint16_t)(bd.n - E_DMC[occ].first);
    }
    if (bs.fail || bd.fail)
        goto fail;
    TCM = malloc(bs.n ? bs.n : 1);
    TV = malloc((bs.n ? bs.n : 1) * sizeof *TV);
    if (!TCM || !TV)
        goto fail;
    for (uint32_t t = 0; t < bs.n; t++)
        TCM[t] = tri_corners(&bs.t[t]);
    if (!set_cmask(E_SHARP, 65536, bs.t) || !set_cmask(E_CTX, NCTX, bs.t) || !set_cmask(E_UB, nub, bs.t))
        goto fail;
    T_SHARP = (cuberille_table){E_SHARP, bs.t, bs.n, E_CTX, NCTX, E_UB, nub, TCM, (const uint8_t(*)[3])TV, {{0}}};
    T_DMC = (cuberille_table){E_DMC, bd.t, bd.n, NULL, 0, NULL, 0, NULL, NULL, {{0}}};
    for (int f = 0; f < 6; f++)
        for (int k = 0; k < 4; k++)
            T_SHARP.fc[f][k] = T_DMC.fc[f][k] = (uint8_t)face_corner[f][k];
    return;
fail:
    free(E_SHARP);
    free(E_DMC);
    free(E_CTX);
    free(E_UB);
    free(TCM);
    free(TV);
    free(bs.t);
    free(bd.t);
    E_SHARP = E_DMC = E_CTX = E_UB = NULL;
    TCM = NULL;
    TV = NULL;
}

const cuberille_table *cuberille_table_sharp(void)
{
    pthread_once(&ONCE, build_all);
    return E_SHARP ? &T_SHARP : NULL;
}

const cuberille_table *cuberille_table_dmc(void)
{
    pthread_once(&ONCE, build_all);
    return E_DMC ? &T_DMC : NULL;
}
