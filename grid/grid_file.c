/* Grid files: encoder, strict decoder, atomic save. Layout in docs/grid-file.md. */
#include "grid/grid_file.h"
#include "grid/grid_meta_int.h"
#include "base/atomic_file.h"
#include "base/err.h"
#include "base/le.h"
#include <errno.h>
#include <fcntl.h>
#include <math.h>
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
        le_put32(h + OFF_VERSION, GRID_FILE_VERSION);
        le_put32(h + OFF_FLAGS, 0);
        h[OFF_LATTICE] = (uint8_t)grid_lattice(g);
        h[OFF_BLOCK_LOG2] = GRID_B_LOG2;
        int8_t lo, hi;
        grid_get_clamp(g, &lo, &hi);
        h[OFF_CLAMP_LO] = (uint8_t)lo;
        h[OFF_CLAMP_HI] = (uint8_t)hi;
        le_put32(h + OFF_META_COUNT, (uint32_t)nm);
        le_put64(h + OFF_BLOCK_COUNT, nb);
        const lattice_xf *xf = grid_xf(g);
        le_putf64(h + OFF_SPACING, xf->s);
        for (int i = 0; i < 9; i++)
            le_putf64(h + OFF_ROTATION + 8 * i, xf->R[i]);
        for (int i = 0; i < 3; i++)
            le_putf64(h + OFF_TRANSLATION + 8 * i, xf->t[i]);
        int vlo[3], vhi[3];
        if (grid_volume(g, vlo, vhi)) {
            h[OFF_HAS_VOLUME] = 1;
            for (int a = 0; a < 3; a++) {
                le_put32(h + OFF_VOLUME + 4 * a, (uint32_t)vlo[a]);
                le_put32(h + OFF_VOLUME + 12 + 4 * a, (uint32_t)vhi[a]);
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
        le_put16(e, (uint16_t)kl);
        le_put32(e + 2, (uint32_t)vl);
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
            le_put32(e + 4 * a, (uint32_t)b->b[a]);
        le_put32(e + 12, (uint32_t)z);
        o.n -= zcap - z;
    }
    uint8_t *c = ok ? ob_grow(&o, CHECKSUM_BYTES) : NULL;
    ok = c != NULL;
    if (ok) {
        le_put64(o.p + OFF_FILE_BYTES, o.n);
        le_put64(o.p + o.n - CHECKSUM_BYTES, XXH64(o.p, o.n - CHECKSUM_BYTES, 0));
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

/* Every message starts with the file's name, or "grid file". */
typedef struct decode_ctx {
    const uint8_t *buf;
    size_t end;            /* where the checksum starts */
    size_t at;             /* the next byte to read */
    const char *who;
    char *err;
    size_t errlen;
} decode_ctx;

/* The header's fields, checked. */
typedef struct file_header {
    lattice_kind kind;
    int8_t clo, chi;
    lattice_xf xf;
    unsigned has_volume, min_weight;
    int vlo[3], vhi[3];
    uint32_t nm;           /* metadata entries */
    uint64_t nb;           /* blocks */
} file_header;

/* Magic, version, length and checksum: is this a whole grid file of this version? 0 or -1. */
static int decode_envelope(const uint8_t *buf, size_t len, decode_ctx *c)
{
    if (!len)
        return fcc_err_at(c->err, c->errlen, c->who, "empty file (0 bytes), not a grid file");
    size_t mlen = len < 8 ? len : 8;
    if (memcmp(buf, GRID_FILE_MAGIC, mlen))
        return fcc_err_at(c->err, c->errlen, c->who, "not an fccmesh grid file (bad magic; expected \"%s\")",
                          GRID_FILE_MAGIC);
    if (len < OFF_VERSION + 4)
        return fcc_err_at(c->err, c->errlen, c->who, "truncated: %zu bytes, shorter than the %d-byte header", len,
                          HEADER_BYTES);
    uint32_t version = le_get32(buf + OFF_VERSION);
    if (version > GRID_FILE_VERSION)
        return fcc_err_at(c->err, c->errlen, c->who,
                          "format version %u is newer than this program reads (version %u); upgrade fccmesh",
                          version, GRID_FILE_VERSION);
    if (version == 0)
        return fcc_err_at(c->err, c->errlen, c->who, "bad format version 0");
    if (version < GRID_FILE_VERSION)
        return fcc_err_at(c->err, c->errlen, c->who,
                          "format version %u is older than this program reads (version %u: values with evidence "
                          "weights and a working volume); re-create the grid or state with this fccmesh",
                          version, GRID_FILE_VERSION);
    if (len < HEADER_BYTES + CHECKSUM_BYTES)
        return fcc_err_at(c->err, c->errlen, c->who,
                          "truncated: %zu bytes, shorter than the %d-byte header and checksum", len,
                          HEADER_BYTES + CHECKSUM_BYTES);
    uint64_t want = le_get64(buf + OFF_FILE_BYTES);
    if (want > len)
        return fcc_err_at(c->err, c->errlen, c->who, "truncated: %zu of %llu bytes", len, (unsigned long long)want);
    if (want < len)
        return fcc_err_at(c->err, c->errlen, c->who,
                          "%zu bytes where the header says %llu (trailing data or corrupt header)", len,
                          (unsigned long long)want);
    uint64_t stored = le_get64(buf + len - CHECKSUM_BYTES), sum = XXH64(buf, len - CHECKSUM_BYTES, 0);
    if (stored != sum)
        return fcc_err_at(c->err, c->errlen, c->who, "corrupt: checksum mismatch (stored %016llx, computed %016llx)",
                          (unsigned long long)stored, (unsigned long long)sum);
    return 0;
}

/* The bytes are what was written; still check every field, since a writer may be buggy. */
static int decode_header(decode_ctx *c, file_header *h)
{
    const uint8_t *buf = c->buf;
    uint32_t flags = le_get32(buf + OFF_FLAGS);
    if (flags)
        return fcc_err_at(c->err, c->errlen, c->who, "unknown header flags 0x%08x", flags);
    unsigned kind = buf[OFF_LATTICE];
    if (kind != LATTICE_FCC && kind != LATTICE_CUBIC)
        return fcc_err_at(c->err, c->errlen, c->who, "unknown lattice kind %u", kind);
    h->kind = (lattice_kind)kind;
    if (buf[OFF_BLOCK_LOG2] != GRID_B_LOG2)
        return fcc_err_at(c->err, c->errlen, c->who, "block edge 2^%u, this program uses 2^%d", buf[OFF_BLOCK_LOG2],
                          GRID_B_LOG2);
    h->clo = (int8_t)buf[OFF_CLAMP_LO];
    h->chi = (int8_t)buf[OFF_CLAMP_HI];
    if (h->clo > h->chi)
        return fcc_err_at(c->err, c->errlen, c->who, "bad clamp range %d..%d", h->clo, h->chi);
    lattice_xf *xf = &h->xf;
    xf->s = le_getf64(buf + OFF_SPACING);
    for (int i = 0; i < 9; i++)
        xf->R[i] = le_getf64(buf + OFF_ROTATION + 8 * i);
    for (int i = 0; i < 3; i++)
        xf->t[i] = le_getf64(buf + OFF_TRANSLATION + 8 * i);
    int finite = isfinite(xf->s) && xf->s > 0;
    for (int i = 0; i < 9; i++)
        finite = finite && isfinite(xf->R[i]);
    for (int i = 0; i < 3; i++)
        finite = finite && isfinite(xf->t[i]);
    if (!finite)
        return fcc_err_at(c->err, c->errlen, c->who, "bad transform (spacing must be > 0, all entries finite)");
    h->has_volume = buf[OFF_HAS_VOLUME];
    h->min_weight = buf[OFF_MIN_WEIGHT];
    for (int a = 0; a < 3; a++) {
        h->vlo[a] = (int32_t)le_get32(buf + OFF_VOLUME + 4 * a);
        h->vhi[a] = (int32_t)le_get32(buf + OFF_VOLUME + 12 + 4 * a);
    }
    int zero_ok = le_get16(buf + OFF_HAS_VOLUME + 2) == 0 && le_get32(buf + OFF_HAS_VOLUME + 4) == 0;
    for (int a = 0; a < 3 && zero_ok && !h->has_volume; a++)
        zero_ok = !h->vlo[a] && !h->vhi[a];
    if (h->has_volume > 1 || !h->min_weight || !zero_ok)
        return fcc_err_at(c->err, c->errlen, c->who, "bad volume fields (flag %u, min weight %u)", h->has_volume,
                          h->min_weight);
    for (int a = 0; a < 3 && h->has_volume; a++)
        if (h->vlo[a] > h->vhi[a] || h->vlo[a] <= -BLOCK_COORD_LIMIT || h->vhi[a] >= BLOCK_COORD_LIMIT)
            return fcc_err_at(c->err, c->errlen, c->who, "bad working volume (blocks %d..%d on axis %d)", h->vlo[a],
                              h->vhi[a], a);
    h->nm = le_get32(buf + OFF_META_COUNT);
    h->nb = le_get64(buf + OFF_BLOCK_COUNT);
    if (h->nm > GRID_META_COUNT_MAX)
        return fcc_err_at(c->err, c->errlen, c->who, "%u metadata entries, more than the limit %d", h->nm,
                          GRID_META_COUNT_MAX);
    if (h->nb > (c->end - c->at) / BLOCK_HEAD_BYTES)
        return fcc_err_at(c->err, c->errlen, c->who, "header claims %llu blocks, more than %zu bytes can hold",
                          (unsigned long long)h->nb, c->end - c->at);
    return 0;
}

/* nm metadata entries into meta. */
static int decode_meta(decode_ctx *c, uint32_t nm, grid_meta *meta)
{
    const uint8_t *buf = c->buf;
    size_t end = c->end;
    for (uint32_t i = 0; i < nm; i++) {
        if (end - c->at < META_HEAD_BYTES)
            return fcc_err_at(c->err, c->errlen, c->who, "metadata entry %u runs past the end", i);
        size_t kl = le_get16(buf + c->at), vl = le_get32(buf + c->at + 2);
        c->at += META_HEAD_BYTES;
        if (kl > end - c->at || vl > end - c->at - kl)
            return fcc_err_at(c->err, c->errlen, c->who, "metadata entry %u runs past the end", i);
        const char *k = (const char *)buf + c->at, *v = k + kl;
        if (!gmeta_key_valid(k, kl) || !gmeta_value_valid(v, vl))
            return fcc_err_at(c->err, c->errlen, c->who, "metadata entry %u: invalid key or value", i);
        if (gmeta_index(meta, k, kl) >= 0)
            return fcc_err_at(c->err, c->errlen, c->who, "metadata key \"%.*s\" appears twice", (int)kl, k);
        if (gmeta_set_n(meta, k, kl, v, vl))
            return fcc_err_at(c->err, c->errlen, c->who, "out of memory");
        c->at += kl + vl;
    }
    return 0;
}

/* On fcc, positions off the lattice hold the fixed filler: solid in the volume, else nothing. */
static int off_lattice_ok(const grid_block *b, int inv)
{
    /* the block origin is a multiple of GRID_B (even), so parity is that of the local coords */
    for (int lz = 0; lz < GRID_B; lz++)
        for (int ly = 0; ly < GRID_B; ly++)
            for (int lx = (ly + lz + 1) & 1; lx < GRID_B; lx += 2) {
                size_t q = (size_t)(lz * GRID_B + ly) * GRID_B + lx;
                if (inv ? (b->v[q] != -GRID_V_MAX || b->w[q] != GRID_W_MAX) : (b->v[q] || b->w[q]))
                    return 0;
            }
    return 1;
}

/* The nb blocks, strictly increasing by id, each one zstd frame of PAYLOAD_BYTES, into g. */
static int decode_blocks(decode_ctx *c, const file_header *h, grid_t *g)
{
    const uint8_t *buf = c->buf;
    size_t end = c->end;
    ZSTD_DCtx *dc = ZSTD_createDCtx();
    uint8_t *payload = malloc(PAYLOAD_BYTES);
    int rc = -1;
    if (!dc || !payload) {
        fcc_err_at(c->err, c->errlen, c->who, "out of memory");
        goto out;
    }
    block_id prev = 0;
    for (uint64_t i = 0; i < h->nb; i++) {
        unsigned long long bi = (unsigned long long)i;
        if (end - c->at < BLOCK_HEAD_BYTES) {
            fcc_err_at(c->err, c->errlen, c->who, "block %llu runs past the end", bi);
            goto out;
        }
        int32_t bc[3];
        for (int a = 0; a < 3; a++)
            bc[a] = (int32_t)le_get32(buf + c->at + 4 * a);
        size_t zl = le_get32(buf + c->at + 12);
        c->at += BLOCK_HEAD_BYTES;
        if (zl > end - c->at) {
            fcc_err_at(c->err, c->errlen, c->who, "block %llu runs past the end", bi);
            goto out;
        }
        for (int a = 0; a < 3; a++)
            if (bc[a] <= -BLOCK_COORD_LIMIT || bc[a] >= BLOCK_COORD_LIMIT) {
                fcc_err_at(c->err, c->errlen, c->who, "block %llu: coordinate %d out of range", bi, bc[a]);
                goto out;
            }
        block_id id = block_id_pack(bc[0], bc[1], bc[2]);
        if (i && id <= prev) {
            fcc_err_at(c->err, c->errlen, c->who, "block %llu (%d,%d,%d) out of order or repeated", bi, bc[0], bc[1],
                       bc[2]);
            goto out;
        }
        prev = id;
        const uint8_t *z = buf + c->at;
        if (ZSTD_getFrameContentSize(z, zl) != PAYLOAD_BYTES || ZSTD_findFrameCompressedSize(z, zl) != zl) {
            fcc_err_at(c->err, c->errlen, c->who, "block %llu (%d,%d,%d): payload is not one zstd frame of %d bytes",
                       bi, bc[0], bc[1], bc[2], PAYLOAD_BYTES);
            goto out;
        }
        int inv = (int)h->has_volume;
        for (int a = 0; a < 3; a++)
            inv = inv && bc[a] >= h->vlo[a] && bc[a] <= h->vhi[a];
        grid_block *b = grid_get_block(g, bc[0], bc[1], bc[2]);
        if (!b) {
            fcc_err_at(c->err, c->errlen, c->who, "out of memory");
            goto out;
        }
        size_t got = ZSTD_decompressDCtx(dc, payload, PAYLOAD_BYTES, z, zl);
        if (ZSTD_isError(got) || got != PAYLOAD_BYTES) {
            fcc_err_at(c->err, c->errlen, c->who, "block %llu (%d,%d,%d): bad zstd payload (%s)", bi, bc[0], bc[1],
                       bc[2], ZSTD_isError(got) ? ZSTD_getErrorName(got) : "short");
            goto out;
        }
        memcpy(b->v, payload, GRID_B_VOL);
        memcpy(b->w, payload + GRID_B_VOL, GRID_B_VOL);
        b->in_volume = (uint8_t)inv;
        if (h->kind == LATTICE_FCC && !off_lattice_ok(b, inv)) {
            fcc_err_at(c->err, c->errlen, c->who, "block %llu (%d,%d,%d): value at non-lattice position", bi, bc[0],
                       bc[1], bc[2]);
            goto out;
        }
        grid_block_recount(g, b);
        c->at += zl;
    }
    rc = 0;
out:
    ZSTD_freeDCtx(dc);
    free(payload);
    return rc;
}

/* Every block of the working volume must be in the file; then set the volume on g. */
static int decode_volume(decode_ctx *c, const file_header *h, grid_t *g)
{
    uint64_t want_nb = 1;
    for (int a = 0; a < 3; a++)
        want_nb *= (uint64_t)(h->vhi[a] - h->vlo[a] + 1);
    uint64_t have = 0;
    for (size_t i = 0; i < grid_block_count(g); i++)
        have += grid_block_at(g, i)->in_volume;
    if (have != want_nb)
        return fcc_err_at(c->err, c->errlen, c->who, "working volume of %llu blocks, but %llu of them are in the file",
                          (unsigned long long)want_nb, (unsigned long long)have);
    if (grid_set_volume(g, h->vlo, h->vhi, NULL))
        return fcc_err_at(c->err, c->errlen, c->who, "out of memory");
    return 0;
}

grid_t *grid_file_decode(const uint8_t *buf, size_t len, const char *name, grid_meta **meta_out, char *err,
                         size_t errlen)
{
    decode_ctx c = {.buf = buf, .who = name ? name : "grid file", .err = err, .errlen = errlen};
    if (decode_envelope(buf, len, &c))
        return NULL;
    c.end = len - CHECKSUM_BYTES;
    c.at = HEADER_BYTES;
    file_header h;
    if (decode_header(&c, &h))
        return NULL;
    grid_meta *meta = grid_meta_new();
    grid_t *g = grid_new(h.kind, &h.xf);
    if (!meta || !g) {
        fcc_err_at(err, errlen, c.who, "out of memory");
        goto bad;
    }
    grid_set_clamp(g, h.clo, h.chi);
    grid_set_min_weight(g, (uint8_t)h.min_weight);
    if (decode_meta(&c, h.nm, meta) || decode_blocks(&c, &h, g) || (h.has_volume && decode_volume(&c, &h, g)))
        goto bad;
    if (c.at != c.end) {
        fcc_err_at(err, errlen, c.who, "%zu unexplained bytes before the checksum", c.end - c.at);
        goto bad;
    }
    if (meta_out)
        *meta_out = meta;
    else
        grid_meta_free(meta);
    return g;
bad:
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
        fcc_err_at(err, errlen, path, "cannot encode the grid (out of memory)");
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
        fcc_err_at(err, errlen, path, "write failed: %s", strerror(e));
        return -1;
    }
    return atomic_file_commit(&af, err, errlen);
}

grid_t *grid_file_load(const char *path, grid_meta **meta, char *err, size_t errlen)
{
    int fd = open(path, O_RDONLY);
    if (fd < 0) {
        fcc_err_at(err, errlen, path, "cannot open: %s", strerror(errno));
        return NULL;
    }
    struct stat st;
    if (fstat(fd, &st)) {
        fcc_err_at(err, errlen, path, "cannot stat: %s", strerror(errno));
        close(fd);
        return NULL;
    }
    if (!S_ISREG(st.st_mode)) {
        fcc_err_at(err, errlen, path, "not a regular file");
        close(fd);
        return NULL;
    }
    size_t cap = st.st_size > 0 ? (size_t)st.st_size : 0, n = 0;
    uint8_t *buf = malloc(cap + 1);
    if (!buf) {
        fcc_err_at(err, errlen, path, "out of memory reading %zu bytes", cap);
        close(fd);
        return NULL;
    }
    /* read to EOF (the file may change size while we read; take what is there) */
    for (;;) {
        if (n == cap + 1) {
            size_t nc = 2 * (cap + 1);
            uint8_t *q = realloc(buf, nc);
            if (!q) {
                fcc_err_at(err, errlen, path, "out of memory");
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
            fcc_err_at(err, errlen, path, "read failed: %s", strerror(errno));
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
