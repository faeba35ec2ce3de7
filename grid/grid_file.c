/* Grid files: encoder, strict decoder, atomic save. Layout in docs/grid-file.md. */
#include "grid/grid_file.h"
#include "base/atomic_file.h"
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>
#include <zstd.h>

/* ---- layout ---------------------------------------------------------------------------- */

enum {
    OFF_MAGIC = 0,
    OFF_VERSION = 8,
    OFF_FLAGS = 12,
    OFF_FILE_BYTES = 16,
    OFF_LATTICE = 24,
    OFF_BLOCK_LOG2 = 25,
    OFF_CLAMP_LO = 26,
    OFF_CLAMP_HI = 27,
    OFF_META_COUNT = 28,
    OFF_BLOCK_COUNT = 32,
    OFF_SPACING = 40,
    OFF_ROTATION = 48,
    OFF_TRANSLATION = 120,
    OFF_HAS_VOLUME = 144,  /* version 2: u8 0/1, u8 min weight, u16 0, u32 0, i32 vlo[3], i32 vhi[3] */
    OFF_MIN_WEIGHT = 145,
    OFF_VOLUME = 152,
    HEADER_BYTES = 176,
    PAYLOAD_BYTES = 2 * GRID_B_VOL, /* int8 v[], then uint8 w[] */
    CHECKSUM_BYTES = 8,
    BLOCK_HEAD_BYTES = 16, /* i32 bx, by, bz; u32 payload bytes */
    META_HEAD_BYTES = 6,   /* u16 key bytes; u32 value bytes */
    ZSTD_LEVEL = 3,
};

#define BLOCK_COORD_LIMIT (GRID_COORD_LIMIT / GRID_B) /* |block coordinate| < this */

/* ---- metadata -------------------------------------------------------------------------- */

struct grid_meta {
    char **key, **val;
    size_t n, cap;
};

grid_meta *grid_meta_new(void) { return calloc(1, sizeof(grid_meta)); }

void grid_meta_free(grid_meta *m)
{
    if (!m)
        return;
    for (size_t i = 0; i < m->n; i++) {
        free(m->key[i]);
        free(m->val[i]);
    }
    free(m->key);
    free(m->val);
    free(m);
}

static int key_valid(const char *k, size_t n)
{
    if (n < 1 || n > GRID_META_KEY_MAX)
        return 0;
    for (size_t i = 0; i < n; i++) {
        char c = k[i];
        if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
              c == '.' || c == '-'))
            return 0;
    }
    return 1;
}

static int value_valid(const char *v, size_t n)
{
    return n <= GRID_META_VALUE_MAX && memchr(v, 0, n) == NULL;
}

static long meta_index(const grid_meta *m, const char *key, size_t klen)
{
    for (size_t i = 0; i < m->n; i++)
        if (strlen(m->key[i]) == klen && !memcmp(m->key[i], key, klen))
            return (long)i;
    return -1;
}

static char *dup_n(const char *s, size_t n)
{
    char *d = malloc(n + 1);
    if (d) {
        memcpy(d, s, n);
        d[n] = 0;
    }
    return d;
}

/* Set key (klen bytes) to value (vlen bytes); both already validated. */
static int meta_set_n(grid_meta *m, const char *key, size_t klen, const char *value, size_t vlen)
{
    char *v = dup_n(value, vlen);
    if (!v)
        return -2;
    long i = meta_index(m, key, klen);
    if (i >= 0) {
        free(m->val[i]);
        m->val[i] = v;
        return 0;
    }
    if (m->n == GRID_META_COUNT_MAX) {
        free(v);
        return -1;
    }
    if (m->n == m->cap) {
        size_t cap = m->cap ? 2 * m->cap : 8;
        char **nk = realloc(m->key, cap * sizeof *nk);
        if (!nk) {
            free(v);
            return -2;
        }
        m->key = nk;
        char **nv = realloc(m->val, cap * sizeof *nv);
        if (!nv) {
            free(v);
            return -2;
        }
        m->val = nv;
        m->cap = cap;
    }
    char *k = dup_n(key, klen);
    if (!k) {
        free(v);
        return -2;
    }
    m->key[m->n] = k;
    m->val[m->n] = v;
    m->n++;
    return 0;
}

int grid_meta_set(grid_meta *m, const char *key, const char *value)
{
    if (!m || !key || !value)
        return -1;
    size_t kl = strlen(key), vl = strlen(value);
    if (!key_valid(key, kl) || !value_valid(value, vl))
        return -1;
    return meta_set_n(m, key, kl, value, vl);
}

int grid_meta_set_u64(grid_meta *m, const char *key, uint64_t value)
{
    char buf[24];
    snprintf(buf, sizeof buf, "%llu", (unsigned long long)value);
    return grid_meta_set(m, key, buf);
}

const char *grid_meta_get(const grid_meta *m, const char *key)
{
    if (!m || !key)
        return NULL;
    long i = meta_index(m, key, strlen(key));
    return i >= 0 ? m->val[i] : NULL;
}

int grid_meta_get_u64(const grid_meta *m, const char *key, uint64_t *out)
{
    const char *v = grid_meta_get(m, key);
    if (!v || !*v || strlen(v) > 20)
        return -1;
    uint64_t x = 0;
    for (const char *p = v; *p; p++) {
        if (*p < '0' || *p > '9')
            return -1;
        unsigned d = (unsigned)(*p - '0');
        if (x > (UINT64_MAX - d) / 10)
            return -1;
        x = x * 10 + d;
    }
    *out = x;
    return 0;
}

int grid_meta_remove(grid_meta *m, const char *key)
{
    if (!m || !key)
        return -1;
    long i = meta_index(m, key, strlen(key));
    if (i < 0)
        return -1;
    free(m->key[i]);
    free(m->val[i]);
    memmove(m->key + i, m->key + i + 1, (m->n - (size_t)i - 1) * sizeof *m->key);
    memmove(m->val + i, m->val + i + 1, (m->n - (size_t)i - 1) * sizeof *m->val);
    m->n--;
    return 0;
}

size_t grid_meta_count(const grid_meta *m) { return m ? m->n : 0; }
const char *grid_meta_key_at(const grid_meta *m, size_t i) { return m && i < m->n ? m->key[i] : NULL; }
const char *grid_meta_value_at(const grid_meta *m, size_t i) { return m && i < m->n ? m->val[i] : NULL; }

/* ---- little-endian helpers ------------------------------------------------------------- */

static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}
static void put_u32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}
static void put_u64(uint8_t *p, uint64_t v)
{
    for (int i = 0; i < 8; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}
static void put_f64(uint8_t *p, double d)
{
    uint64_t v;
    memcpy(&v, &d, 8);
    put_u64(p, v);
}
static uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static uint64_t get_u64(const uint8_t *p)
{
    uint64_t v = 0;
    for (int i = 7; i >= 0; i--)
        v = (v << 8) | p[i];
    return v;
}
static double get_f64(const uint8_t *p)
{
    uint64_t v = get_u64(p);
    double d;
    memcpy(&d, &v, 8);
    return d;
}

/* ---- encoder --------------------------------------------------------------------------- */

typedef struct outbuf {
    uint8_t *p;
    size_t n, cap;
} outbuf;

static uint8_t *ob_grow(outbuf *o, size_t more)
{
    if (more > SIZE_MAX - o->n)
        return NULL;
    if (o->n + more > o->cap) {
        size_t cap = o->cap ? o->cap : 4096;
        while (cap < o->n + more)
            cap = cap > SIZE_MAX / 2 ? o->n + more : 2 * cap;
        uint8_t *q = realloc(o->p, cap);
        if (!q)
            return NULL;
        o->p = q;
        o->cap = cap;
    }
    uint8_t *at = o->p + o->n;
    o->n += more;
    return at;
}

static int cmp_block_ptr(const void *a, const void *b)
{
    block_id x = (*(const grid_block *const *)a)->id, y = (*(const grid_block *const *)b)->id;
    return x < y ? -1 : x > y;
}

int grid_file_encode(const grid_t *g, const grid_meta *meta, uint8_t **buf, size_t *len)
{
    size_t nb = grid_block_count(g), nm = grid_meta_count(meta);
    const grid_block **order = malloc((nb ? nb : 1) * sizeof *order);
    ZSTD_CCtx *cc = ZSTD_createCCtx();
    size_t zcap = ZSTD_compressBound(2 * GRID_B_VOL);
    outbuf o = {0};
    int ok = order && cc;
    for (size_t i = 0; ok && i < nb; i++)
        order[i] = grid_block_at(g, i);
    if (ok)
        qsort(order, nb, sizeof *order, cmp_block_ptr);

    uint8_t *h = ok ? ob_grow(&o, HEADER_BYTES) : NULL;
    ok = h != NULL;
    if (ok) {
        memset(h, 0, HEADER_BYTES);
        memcpy(h + OFF_MAGIC, GRID_FILE_MAGIC, 8);
        put_u32(h + OFF_VERSION, GRID_FILE_VERSION);
        put_u32(h + OFF_FLAGS, 0);
        h[OFF_LATTICE] = (uint8_t)grid_lattice(g);
        h[OFF_BLOCK_LOG2] = GRID_B_LOG2;
        int8_t lo, hi;
        grid_get_clamp(g, &lo, &hi);
        h[OFF_CLAMP_LO] = (uint8_t)lo;
        h[OFF_CLAMP_HI] = (uint8_t)hi;
        put_u32(h + OFF_META_COUNT, (uint32_t)nm);
        put_u64(h + OFF_BLOCK_COUNT, nb);
        const lattice_xf *xf = grid_xf(g);
        put_f64(h + OFF_SPACING, xf->s);
        for (int i = 0; i < 9; i++)
            put_f64(h + OFF_ROTATION + 8 * i, xf->R[i]);
        for (int i = 0; i < 3; i++)
            put_f64(h + OFF_TRANSLATION + 8 * i, xf->t[i]);
        int vlo[3], vhi[3];
        if (grid_volume(g, vlo, vhi)) {
            h[OFF_HAS_VOLUME] = 1;
            for (int a = 0; a < 3; a++) {
                put_u32(h + OFF_VOLUME + 4 * a, (uint32_t)vlo[a]);
                put_u32(h + OFF_VOLUME + 12 + 4 * a, (uint32_t)vhi[a]);
            }
        }
        h[OFF_MIN_WEIGHT] = grid_min_weight(g);
    }
    uint8_t *payload = ok ? malloc(PAYLOAD_BYTES) : NULL;
    ok = ok && payload;
    for (size_t i = 0; ok && i < nm; i++) {
        const char *k = grid_meta_key_at(meta, i), *v = grid_meta_value_at(meta, i);
        size_t kl = strlen(k), vl = strlen(v);
        uint8_t *e = ob_grow(&o, META_HEAD_BYTES + kl + vl);
        if (!(ok = e != NULL))
            break;
        put_u16(e, (uint16_t)kl);
        put_u32(e + 2, (uint32_t)vl);
        memcpy(e + META_HEAD_BYTES, k, kl);
        memcpy(e + META_HEAD_BYTES + kl, v, vl);
    }
    for (size_t i = 0; ok && i < nb; i++) {
        const grid_block *b = order[i];
        uint8_t *e = ob_grow(&o, BLOCK_HEAD_BYTES + zcap);
        if (!(ok = e != NULL))
            break;
        memcpy(payload, b->v, GRID_B_VOL);
        memcpy(payload + GRID_B_VOL, b->w, GRID_B_VOL);
        size_t z = ZSTD_compressCCtx(cc, e + BLOCK_HEAD_BYTES, zcap, payload, PAYLOAD_BYTES, ZSTD_LEVEL);
        if (!(ok = !ZSTD_isError(z)))
            break;
        for (int a = 0; a < 3; a++)
            put_u32(e + 4 * a, (uint32_t)b->b[a]);
        put_u32(e + 12, (uint32_t)z);
        o.n -= zcap - z;
    }
    uint8_t *c = ok ? ob_grow(&o, CHECKSUM_BYTES) : NULL;
    ok = c != NULL;
    if (ok) {
        put_u64(o.p + OFF_FILE_BYTES, o.n);
        put_u64(o.p + o.n - CHECKSUM_BYTES, XXH64(o.p, o.n - CHECKSUM_BYTES, 0));
        *buf = o.p;
        *len = o.n;
    } else {
        free(o.p);
    }
    ZSTD_freeCCtx(cc);
    free(payload);
    free(order);
    return ok ? 0 : -1;
}

/* ---- decoder --------------------------------------------------------------------------- */

static void fail(char *err, size_t errlen, const char *name, const char *fmt, ...)
{
    if (!err || !errlen)
        return;
    int k = snprintf(err, errlen, "%s: ", name ? name : "grid file");
    if (k < 0 || (size_t)k >= errlen)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err + k, errlen - (size_t)k, fmt, ap);
    va_end(ap);
}

grid_t *grid_file_decode(const uint8_t *buf, size_t len, const char *name, grid_meta **meta_out, char *err,
                         size_t errlen)
{
    if (!len) {
        fail(err, errlen, name, "empty file (0 bytes), not a grid file");
        return NULL;
    }
    size_t mlen = len < 8 ? len : 8;
    if (memcmp(buf, GRID_FILE_MAGIC, mlen)) {
        fail(err, errlen, name, "not an fccmesh grid file (bad magic; expected \"%s\")", GRID_FILE_MAGIC);
        return NULL;
    }
    if (len < OFF_VERSION + 4) {
        fail(err, errlen, name, "truncated: %zu bytes, shorter than the %d-byte header", len, HEADER_BYTES);
        return NULL;
    }
    uint32_t version = get_u32(buf + OFF_VERSION);
    if (version > GRID_FILE_VERSION) {
        fail(err, errlen, name, "format version %u is newer than this program reads (version %u); upgrade fccmesh",
             version, GRID_FILE_VERSION);
        return NULL;
    }
    if (version == 0) {
        fail(err, errlen, name, "bad format version 0");
        return NULL;
    }
    if (version < GRID_FILE_VERSION) {
        fail(err, errlen, name,
             "format version %u is older than this program reads (version %u: values with evidence weights and "
             "a working volume); re-create the grid or state with this fccmesh",
             version, GRID_FILE_VERSION);
        return NULL;
    }
    if (len < HEADER_BYTES + CHECKSUM_BYTES) {
        fail(err, errlen, name, "truncated: %zu bytes, shorter than the %d-byte header and checksum", len,
             HEADER_BYTES + CHECKSUM_BYTES);
        return NULL;
    }
    uint64_t want = get_u64(buf + OFF_FILE_BYTES);
    if (want > len) {
        fail(err, errlen, name, "truncated: %zu of %llu bytes", len, (unsigned long long)want);
        return NULL;
    }
    if (want < len) {
        fail(err, errlen, name, "%zu bytes where the header says %llu (trailing data or corrupt header)", len,
             (unsigned long long)want);
        return NULL;
    }
    uint64_t stored = get_u64(buf + len - CHECKSUM_BYTES), sum = XXH64(buf, len - CHECKSUM_BYTES, 0);
    if (stored != sum) {
        fail(err, errlen, name, "corrupt: checksum mismatch (stored %016llx, computed %016llx)",
             (unsigned long long)stored, (unsigned long long)sum);
        return NULL;
    }

    /* The bytes are what was written; still check every field, since a writer may be buggy. */
    uint32_t flags = get_u32(buf + OFF_FLAGS);
    if (flags) {
        fail(err, errlen, name, "unknown header flags 0x%08x", flags);
        return NULL;
    }
    unsigned kind = buf[OFF_LATTICE];
    if (kind != LATTICE_FCC && kind != LATTICE_CUBIC) {
        fail(err, errlen, name, "unknown lattice kind %u", kind);
        return NULL;
    }
    if (buf[OFF_BLOCK_LOG2] != GRID_B_LOG2) {
        fail(err, errlen, name, "block edge 2^%u, this program uses 2^%d", buf[OFF_BLOCK_LOG2], GRID_B_LOG2);
        return NULL;
    }
    int8_t clo = (int8_t)buf[OFF_CLAMP_LO], chi = (int8_t)buf[OFF_CLAMP_HI];
    if (clo > chi) {
        fail(err, errlen, name, "bad clamp range %d..%d", clo, chi);
        return NULL;
    }
    lattice_xf xf;
    xf.s = get_f64(buf + OFF_SPACING);
    for (int i = 0; i < 9; i++)
        xf.R[i] = get_f64(buf + OFF_ROTATION + 8 * i);
    for (int i = 0; i < 3; i++)
        xf.t[i] = get_f64(buf + OFF_TRANSLATION + 8 * i);
    int finite = isfinite(xf.s) && xf.s > 0;
    for (int i = 0; i < 9; i++)
        finite = finite && isfinite(xf.R[i]);
    for (int i = 0; i < 3; i++)
        finite = finite && isfinite(xf.t[i]);
    if (!finite) {
        fail(err, errlen, name, "bad transform (spacing must be > 0, all entries finite)");
        return NULL;
    }
    unsigned has_volume = buf[OFF_HAS_VOLUME], min_weight = buf[OFF_MIN_WEIGHT];
    int vlo[3], vhi[3];
    for (int a = 0; a < 3; a++) {
        vlo[a] = (int32_t)get_u32(buf + OFF_VOLUME + 4 * a);
        vhi[a] = (int32_t)get_u32(buf + OFF_VOLUME + 12 + 4 * a);
    }
    int zero_ok = get_u16(buf + OFF_HAS_VOLUME + 2) == 0 && get_u32(buf + OFF_HAS_VOLUME + 4) == 0;
    for (int a = 0; a < 3 && zero_ok && !has_volume; a++)
        zero_ok = !vlo[a] && !vhi[a];
    if (has_volume > 1 || !min_weight || !zero_ok) {
        fail(err, errlen, name, "bad volume fields (flag %u, min weight %u)", has_volume, min_weight);
        return NULL;
    }
    for (int a = 0; a < 3 && has_volume; a++)
        if (vlo[a] > vhi[a] || vlo[a] <= -BLOCK_COORD_LIMIT || vhi[a] >= BLOCK_COORD_LIMIT) {
            fail(err, errlen, name, "bad working volume (blocks %d..%d on axis %d)", vlo[a], vhi[a], a);
            return NULL;
        }
    uint32_t nm = get_u32(buf + OFF_META_COUNT);
    uint64_t nb = get_u64(buf + OFF_BLOCK_COUNT);
    size_t end = len - CHECKSUM_BYTES, at = HEADER_BYTES;
    if (nm > GRID_META_COUNT_MAX) {
        fail(err, errlen, name, "%u metadata entries, more than the limit %d", nm, GRID_META_COUNT_MAX);
        return NULL;
    }
    if (nb > (end - at) / BLOCK_HEAD_BYTES) {
        fail(err, errlen, name, "header claims %llu blocks, more than %zu bytes can hold", (unsigned long long)nb,
             end - at);
        return NULL;
    }

    grid_meta *meta = grid_meta_new();
    grid_t *g = grid_new((lattice_kind)kind, &xf);
    ZSTD_DCtx *dc = ZSTD_createDCtx();
    uint8_t *payload = malloc(PAYLOAD_BYTES);
    if (!meta || !g || !dc || !payload) {
        fail(err, errlen, name, "out of memory");
        goto bad;
    }
    grid_set_clamp(g, clo, chi);
    grid_set_min_weight(g, (uint8_t)min_weight);

    for (uint32_t i = 0; i < nm; i++) {
        if (end - at < META_HEAD_BYTES) {
            fail(err, errlen, name, "metadata entry %u runs past the end", i);
            goto bad;
        }
        size_t kl = get_u16(buf + at), vl = get_u32(buf + at + 2);
        at += META_HEAD_BYTES;
        if (kl > end - at || vl > end - at - kl) {
            fail(err, errlen, name, "metadata entry %u runs past the end", i);
            goto bad;
        }
        const char *k = (const char *)buf + at, *v = k + kl;
        if (!key_valid(k, kl) || !value_valid(v, vl)) {
            fail(err, errlen, name, "metadata entry %u: invalid key or value", i);
            goto bad;
        }
        if (meta_index(meta, k, kl) >= 0) {
            fail(err, errlen, name, "metadata key \"%.*s\" appears twice", (int)kl, k);
            goto bad;
        }
        if (meta_set_n(meta, k, kl, v, vl)) {
            fail(err, errlen, name, "out of memory");
            goto bad;
        }
        at += kl + vl;
    }

    block_id prev = 0;
    for (uint64_t i = 0; i < nb; i++) {
        if (end - at < BLOCK_HEAD_BYTES) {
            fail(err, errlen, name, "block %llu runs past the end", (unsigned long long)i);
            goto bad;
        }
        int32_t bc[3];
        for (int a = 0; a < 3; a++)
            bc[a] = (int32_t)get_u32(buf + at + 4 * a);
        size_t zl = get_u32(buf + at + 12);
        at += BLOCK_HEAD_BYTES;
        if (zl > end - at) {
            fail(err, errlen, name, "block %llu runs past the end", (unsigned long long)i);
            goto bad;
        }
        for (int a = 0; a < 3; a++)
            if (bc[a] <= -BLOCK_COORD_LIMIT || bc[a] >= BLOCK_COORD_LIMIT) {
                fail(err, errlen, name, "block %llu: coordinate %d out of range", (unsigned long long)i, bc[a]);
                goto bad;
            }
        block_id id = block_id_pack(bc[0], bc[1], bc[2]);
        if (i && id <= prev) {
            fail(err, errlen, name, "block %llu (%d,%d,%d) out of order or repeated", (unsigned long long)i, bc[0],
                 bc[1], bc[2]);
            goto bad;
        }
        prev = id;
        const uint8_t *z = buf + at;
        if (ZSTD_getFrameContentSize(z, zl) != PAYLOAD_BYTES || ZSTD_findFrameCompressedSize(z, zl) != zl) {
            fail(err, errlen, name, "block %llu (%d,%d,%d): payload is not one zstd frame of %d bytes",
                 (unsigned long long)i, bc[0], bc[1], bc[2], PAYLOAD_BYTES);
            goto bad;
        }
        int inv = has_volume;
        for (int a = 0; a < 3; a++)
            inv = inv && bc[a] >= vlo[a] && bc[a] <= vhi[a];
        grid_block *b = grid_get_block(g, bc[0], bc[1], bc[2]);
        if (!b) {
            fail(err, errlen, name, "out of memory");
            goto bad;
        }
        size_t got = ZSTD_decompressDCtx(dc, payload, PAYLOAD_BYTES, z, zl);
        if (ZSTD_isError(got) || got != PAYLOAD_BYTES) {
            fail(err, errlen, name, "block %llu (%d,%d,%d): bad zstd payload (%s)", (unsigned long long)i, bc[0],
                 bc[1], bc[2], ZSTD_isError(got) ? ZSTD_getErrorName(got) : "short");
            goto bad;
        }
        memcpy(b->v, payload, GRID_B_VOL);
        memcpy(b->w, payload + GRID_B_VOL, GRID_B_VOL);
        b->in_volume = (uint8_t)inv;
        if (kind == LATTICE_FCC) {
            /* the block origin is a multiple of GRID_B (even), so parity is that of the local coords */
            for (int lz = 0; lz < GRID_B; lz++)
                for (int ly = 0; ly < GRID_B; ly++)
                    for (int lx = (ly + lz + 1) & 1; lx < GRID_B; lx += 2)
                        if (inv ? (b->v[(lz * GRID_B + ly) * GRID_B + lx] != -GRID_V_MAX ||
                                   b->w[(lz * GRID_B + ly) * GRID_B + lx] != GRID_W_MAX)
                                : (b->v[(lz * GRID_B + ly) * GRID_B + lx] || b->w[(lz * GRID_B + ly) * GRID_B + lx])) {
                            fail(err, errlen, name, "block %llu (%d,%d,%d): value at non-lattice position",
                                 (unsigned long long)i, bc[0], bc[1], bc[2]);
                            goto bad;
                        }
        }
        grid_block_recount(g, b);
        at += zl;
    }
    if (has_volume) { /* every block of the volume must be there */
        uint64_t want_nb = 1;
        for (int a = 0; a < 3; a++)
            want_nb *= (uint64_t)(vhi[a] - vlo[a] + 1);
        uint64_t have = 0;
        for (size_t i = 0; i < grid_block_count(g); i++)
            have += grid_block_at(g, i)->in_volume;
        if (have != want_nb) {
            fail(err, errlen, name, "working volume of %llu blocks, but %llu of them are in the file",
                 (unsigned long long)want_nb, (unsigned long long)have);
            goto bad;
        }
        if (grid_set_volume(g, vlo, vhi, NULL)) {
            fail(err, errlen, name, "out of memory");
            goto bad;
        }
    }
    if (at != end) {
        fail(err, errlen, name, "%zu unexplained bytes before the checksum", end - at);
        goto bad;
    }
    ZSTD_freeDCtx(dc);
    free(payload);
    if (meta_out)
        *meta_out = meta;
    else
        grid_meta_free(meta);
    return g;
bad:
    ZSTD_freeDCtx(dc);
    free(payload);
    grid_free(g);
    grid_meta_free(meta);
    return NULL;
}

/* ---- files ----------------------------------------------------------------------------- */

int grid_file_save(const char *path, const grid_t *g, const grid_meta *meta, char *err, size_t errlen)
{
    uint8_t *buf;
    size_t len;
    if (grid_file_encode(g, meta, &buf, &len)) {
        fail(err, errlen, path, "cannot encode the grid (out of memory)");
        return -1;
    }
    atomic_file af;
    FILE *f = atomic_file_open(&af, path, err, errlen);
    if (!f) {
        free(buf);
        return -1;
    }
    int ok = fwrite(buf, 1, len, f) == len;
    int e = errno;
    free(buf);
    if (!ok) {
        atomic_file_abort(&af);
        fail(err, errlen, path, "write failed: %s", strerror(e));
        return -1;
    }
    return atomic_file_commit(&af, err, errlen);
}

grid_t *grid_file_load(const char *path, grid_meta **meta, char *err, size_t errlen)
{
    int fd = open(path, O_RDONLY);
    if (fd < 0) {
        fail(err, errlen, path, "cannot open: %s", strerror(errno));
        return NULL;
    }
    struct stat st;
    if (fstat(fd, &st)) {
        fail(err, errlen, path, "cannot stat: %s", strerror(errno));
        close(fd);
        return NULL;
    }
    if (!S_ISREG(st.st_mode)) {
        fail(err, errlen, path, "not a regular file");
        close(fd);
        return NULL;
    }
    size_t cap = st.st_size > 0 ? (size_t)st.st_size : 0, n = 0;
    uint8_t *buf = malloc(cap + 1);
    if (!buf) {
        fail(err, errlen, path, "out of memory reading %zu bytes", cap);
        close(fd);
        return NULL;
    }
    /* read to EOF (the file may change size while we read; take what is there) */
    for (;;) {
        if (n == cap + 1) {
            size_t nc = 2 * (cap + 1);
            uint8_t *q = realloc(buf, nc);
            if (!q) {
                fail(err, errlen, path, "out of memory");
                free(buf);
                close(fd);
                return NULL;
            }
            buf = q;
            cap = nc - 1;
        }
        ssize_t r = read(fd, buf + n, cap + 1 - n);
        if (r < 0) {
            if (errno == EINTR)
                continue;
            fail(err, errlen, path, "read failed: %s", strerror(errno));
            free(buf);
            close(fd);
            return NULL;
        }
        if (r == 0)
            break;
        n += (size_t)r;
    }
    close(fd);
    grid_t *g = grid_file_decode(buf, n, path, meta, err, errlen);
    free(buf);
    return g;
}
