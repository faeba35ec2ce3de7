#include "drivers/kinect_stream.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

int kinect_parse_header(const uint8_t *pkt, size_t len, kinect_pkt_header *h)
{
    if (len < KINECT_PKT_HEADER || pkt[0] != 'R' || pkt[1] != 'B') return -1;
    h->flag = pkt[3];
    h->seq = pkt[5];
    h->timestamp = (uint32_t)pkt[8] | (uint32_t)pkt[9] << 8 | (uint32_t)pkt[10] << 16 | (uint32_t)pkt[11] << 24;
    return 0;
}

void kinect_write_header(uint8_t *out, uint8_t flag, uint8_t seq, uint32_t timestamp)
{
    memset(out, 0, KINECT_PKT_HEADER);
    out[0] = 'R';
    out[1] = 'B';
    out[3] = flag;
    out[5] = seq;
    for (int i = 0; i < 4; i++) out[8 + i] = (uint8_t)(timestamp >> (8 * i));
}

int kinect_reasm_init(kinect_reassembler *r, uint8_t stream, size_t pkt_data, size_t frame_bytes)
{
    memset(r, 0, sizeof *r);
    if (!pkt_data || !frame_bytes) return -1;
    r->buf = malloc(frame_bytes);
    if (!r->buf) return -1;
    r->stream = stream;
    r->pkt_data = pkt_data;
    r->frame_bytes = frame_bytes;
    r->npkts = (frame_bytes + pkt_data - 1) / pkt_data;
    return 0;
}

void kinect_reasm_free(kinect_reassembler *r)
{
    free(r->buf);
    r->buf = NULL;
}

static void abandon(kinect_reassembler *r)
{
    if (r->in_frame) r->dropped_frames++;
    r->in_frame = 0;
}

int kinect_reasm_push(kinect_reassembler *r, const uint8_t *pkt, size_t len)
{
    if (len == 0) return 0;
    kinect_pkt_header h;
    if (kinect_parse_header(pkt, len, &h) < 0 || (h.flag & 0xf0) != r->stream) {
        r->bad_packets++;
        return 0;
    }
    uint8_t kind = h.flag & 0x0f;
    if (kind != KINECT_KIND_START && kind != KINECT_KIND_MIDDLE && kind != KINECT_KIND_END) {
        r->bad_packets++;
        return 0;
    }
    size_t dlen = len - KINECT_PKT_HEADER;
    if (dlen > r->pkt_data) {
        r->bad_packets++;
        abandon(r); /* its payload is lost to the frame */
        return 0;
    }
    if (r->in_frame && h.seq == r->last_seq) {
        r->duplicates++;
        return 0;
    }
    if (kind == KINECT_KIND_START) {
        abandon(r);
        r->in_frame = 1;
        r->got = 0;
        r->timestamp = h.timestamp;
    } else {
        if (!r->in_frame) return 0; /* not synchronised: wait for a start */
        if (h.seq != (uint8_t)(r->last_seq + 1)) {
            r->lost_packets += (uint8_t)(h.seq - r->last_seq - 1);
            abandon(r);
            return 0;
        }
    }
    r->last_seq = h.seq;
    size_t pos = r->got;
    size_t want = pos + 1 < r->npkts ? r->pkt_data : r->frame_bytes - pos * r->pkt_data;
    int last = pos + 1 == r->npkts;
    /* the kind must match the position: start at 0, end at the last, middle between */
    int kind_ok = pos == 0 ? kind == KINECT_KIND_START : (last ? kind == KINECT_KIND_END : kind == KINECT_KIND_MIDDLE);
    if (r->npkts == 1) kind_ok = kind == KINECT_KIND_START;
    if (!kind_ok || dlen < want) {
        if (!kind_ok && kind == KINECT_KIND_END) r->lost_packets += r->npkts - 1 - pos; /* ended early */
        abandon(r);
        return 0;
    }
    memcpy(r->buf + pos * r->pkt_data, pkt + KINECT_PKT_HEADER, want);
    r->got++;
    if (!last) return 0;
    r->in_frame = 0;
    r->frames++;
    return 1;
}

void kinect_unpack11(const uint8_t *packed, uint16_t *out, size_t n)
{
    uint32_t acc = 0;
    int bits = 0;
    for (size_t i = 0; i < n; i++) {
        while (bits < 11) {
            acc = (acc << 8) | *packed++;
            bits += 8;
        }
        bits -= 11;
        out[i] = (uint16_t)((acc >> bits) & 0x7ff);
    }
}

void kinect_pack11(const uint16_t *in, uint8_t *packed, size_t n)
{
    uint32_t acc = 0;
    int bits = 0;
    for (size_t i = 0; i < n; i++) {
        acc = (acc << 11) | (in[i] & 0x7ffu);
        bits += 11;
        while (bits >= 8) {
            bits -= 8;
            *packed++ = (uint8_t)(acc >> bits);
        }
    }
    if (bits) *packed = (uint8_t)(acc << (8 - bits));
}

uint16_t kinect_raw_to_mm(uint16_t raw)
{
    if (raw >= KINECT_DEPTH_NONE) return 0;
    double z = 0.1236 * tan(raw / 2842.5 + 1.1863);
    if (!(z >= 0.3 && z <= 10.0)) return 0;
    return (uint16_t)lround(z * 1000.0);
}
