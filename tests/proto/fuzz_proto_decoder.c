/* libFuzzer harness for the protocol decoder. Input: one mode byte, then a byte stream.
 * The stream goes through the streaming decoder in chunks chosen by the mode byte, through
 * the whole-frame decoder, and through the block-record decoder. Every message that decodes
 * must re-encode (raw coding), decode again to an equal message, and re-encode to the same
 * bytes; nothing may crash, leak or read out of bounds. Built with -DFCCMESH_FUZZ=ON (clang). */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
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
    return 0;
}
