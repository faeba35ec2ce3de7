/* libFuzzer harness for the protocol decoder. Input: one mode byte, then a byte stream.
 * The stream goes through the streaming decoder in chunks chosen by the mode byte, through
 * the whole-frame decoder, and through the block-record decoder, also against a base (a sample
 * block at revision 1, for diff records; the streaming decoder's DELTAs find it for any id).
 * Every message that decodes must re-encode (raw coding), decode again to an equal message, and
 * re-encode to the same bytes; a record decoded against the base must come back from a diff
 * over it; nothing may crash, leak or read out of bounds. Built with -DFCCMESH_FUZZ=ON (clang). */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <zstd.h>
#include "proto/proto.h"
#include "tests/proto/proto_samples.h"

static void check_reencode(const proto_msg *m)
{
    proto_buf a = {0}, b = {0};
    if (proto_encode(&a, m, PROTO_CODING_RAW))
        abort();   /* a decoded message is always encodable */
    proto_msg m2;
    if (proto_decode(a.p, a.n, &m2) || !msg_equal(m, &m2))
        abort();
    if (proto_encode(&b, &m2, PROTO_CODING_RAW) || a.n != b.n || memcmp(a.p, b.p, a.n))
        abort();
    proto_msg_free(&m2);
    proto_buf_free(&a);
    proto_buf_free(&b);
}

/* Whether two zstd frames hold the same content. */
static int same_content(const uint8_t *x, size_t xn, const uint8_t *y, size_t yn)
{
    unsigned long long cx = ZSTD_getFrameContentSize(x, xn), cy = ZSTD_getFrameContentSize(y, yn);
    if (cx != cy || cx == ZSTD_CONTENTSIZE_UNKNOWN || cx == ZSTD_CONTENTSIZE_ERROR)
        return 0;
    uint8_t *bx = malloc((size_t)cx + 1), *by = malloc((size_t)cy + 1);
    int same = bx && by && ZSTD_decompress(bx, (size_t)cx, x, xn) == cx && ZSTD_decompress(by, (size_t)cy, y, yn) == cy &&
               !memcmp(bx, by, (size_t)cx);
    free(bx);
    free(by);
    return same;
}

static mesh_delta bases;   /* sample blocks, made once */

static const mesh *the_base(void)
{
    if (!bases.n && (sample_blocks(&SAMPLE_SPECS[1], 1, &bases) || !bases.n))
        abort();
    return &bases.u[0].m;
}

static int base_of(void *u, uint64_t epoch, uint64_t base_seq, block_id id, uint64_t want, const mesh **m,
                   uint64_t *rev)
{
    (void)u, (void)epoch, (void)id, (void)want;
    if (base_seq & 1)
        return 1; /* odd bases: the receiver is elsewhere */
    *m = the_base();
    *rev = 1;
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!size)
        return 0;
    uint8_t mode = data[0];
    data++;
    size--;
    size_t chunk = mode & 0x80 ? (size ? size : 1) : (size_t)(1 + mode % 23);

    proto_decoder *d = proto_decoder_new(1u << 20);
    if (!d)
        return 0;
    if (mode & 0x40)
        proto_decoder_set_bases(d, &(proto_base_src){base_of, NULL});
    int r = 0;
    for (size_t pos = 0; pos < size && r >= 0;) {
        size_t n = chunk < size - pos ? chunk : size - pos;
        const uint8_t *p = data + pos;
        pos += n;
        proto_msg m;
        while ((r = proto_decoder_next(d, &p, &n, &m)) == 1) {
            size_t fl;
            const uint8_t *f = proto_decoder_frame(d, &fl);
            if (!f || fl < PROTO_HEADER_SIZE)
                abort();
            check_reencode(&m);
            proto_msg_free(&m);
        }
        if (r < 0 && (r < -PROTO_E_MAX || r == -PROTO_E_TRUNCATED))
            abort();   /* the streaming decoder reports truncation as pending bytes, not an error */
    }
    proto_decoder_free(d);

    proto_msg m;
    if (!proto_decode(data, size, &m)) {
        check_reencode(&m);
        proto_msg_free(&m);
    }

    block_id id;
    uint64_t rev;
    mesh bm;
    size_t used;
    if (!proto_block_decode(data, size, &id, &rev, &bm, &used)) {
        proto_buf a = {0};
        if (used > size || proto_block_encode(&a, id, rev, &bm, PROTO_CODING_RAW))
            abort();
        mesh_free(&bm);
        proto_buf_free(&a);
    }
    const mesh *base = the_base();
    if (!proto_block_decode_on(data, size, base, 1, &id, &rev, &bm, &used)) {
        proto_buf a = {0};
        mesh back;
        block_id id2;
        uint64_t rev2;
        size_t used2;
        if (used > size)
            abort();
        if (rev > 1) { /* a diff over the base decodes back to the mesh */
            if (proto_block_encode_diff(&a, id, rev, &bm, 1, base) ||
                proto_block_decode_on(a.p, a.n, base, 1, &id2, &rev2, &back, &used2) || !mesh_equal(&back, &bm))
                abort();
            mesh_free(&back);
            /* a decoded record naming the base is the encoder's: the same header and content */
            uint64_t want = 0, want2 = 0;
            if (used >= PROTO_BLOCK_HEADER_SIZE + 8 && data[38] == PROTO_CODING_DIFF &&
                !proto_block_base(data, used, &want) && want == 1) {
                if (proto_block_base(a.p, a.n, &want2) || want2 != 1 || memcmp(data + 16, a.p + 16, 24))
                    abort();
                if (!same_content(data + PROTO_BLOCK_HEADER_SIZE + 8, used - PROTO_BLOCK_HEADER_SIZE - 8,
                                  a.p + PROTO_BLOCK_HEADER_SIZE + 8, a.n - PROTO_BLOCK_HEADER_SIZE - 8))
                    abort();
            }
        }
        mesh_free(&bm);
        proto_buf_free(&a);
    }
    return 0;
}
