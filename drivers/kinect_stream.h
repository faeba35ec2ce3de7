/* Kinect v1 depth stream decoding, as pure functions (no USB): isochronous packet headers,
 * frame reassembly, 11-bit unpacking and the raw-to-millimetre conversion.
 *
 * Protocol facts (public, from the OpenKinect project's notes):
 *   - each isochronous packet starts with a 12-byte header: magic 'R' 'B', a pad byte, a flag
 *     byte, one unknown byte, an 8-bit sequence number, two unknown bytes, a 32-bit
 *     little-endian timestamp;
 *   - flag = stream | kind: stream 0x70 depth, 0x80 video; kind 1 start, 2 middle, 5 end of
 *     frame;
 *   - depth packets carry 1748 data bytes (1760 with the header); an 11-bit 640x480 frame is
 *     422400 bytes = 242 packets, the last one carrying the remaining 1132 bytes;
 *   - pixels are an MSB-first bitstream of 11-bit values, row-major; 2047 = no reading.
 *
 * Reassembly is strict: a frame is delivered only if its packets arrived as one unbroken run
 * start, middle..., end with consecutive sequence numbers and full payloads. A duplicate of the
 * previous packet is ignored; any gap, reordering, short or oversized payload, or a new start
 * abandons the frame in progress (counted in dropped_frames) and waits for the next start.
 * So a torn frame is never delivered. USB isochronous pipes do not reorder, so a reordered
 * packet means corruption anyway. */
#ifndef FCCMESH_DRIVERS_KINECT_STREAM_H
#define FCCMESH_DRIVERS_KINECT_STREAM_H
#include <stddef.h>
#include <stdint.h>

#define KINECT_DEPTH_W 640
#define KINECT_DEPTH_H 480
#define KINECT_DEPTH_BITS 11
#define KINECT_DEPTH_FRAME_BYTES (KINECT_DEPTH_W * KINECT_DEPTH_H * KINECT_DEPTH_BITS / 8) /* 422400 */
#define KINECT_PKT_HEADER 12
#define KINECT_DEPTH_PKT_DATA 1748
#define KINECT_DEPTH_PKT_SIZE (KINECT_PKT_HEADER + KINECT_DEPTH_PKT_DATA)                 /* 1760 */
#define KINECT_DEPTH_PKTS ((KINECT_DEPTH_FRAME_BYTES + KINECT_DEPTH_PKT_DATA - 1) / KINECT_DEPTH_PKT_DATA)
#define KINECT_STREAM_DEPTH 0x70
#define KINECT_STREAM_VIDEO 0x80
#define KINECT_KIND_START 0x1
#define KINECT_KIND_MIDDLE 0x2
#define KINECT_KIND_END 0x5
#define KINECT_DEPTH_NONE 2047          /* raw value: no reading */

typedef struct kinect_pkt_header {
    uint8_t flag;                       /* stream | kind */
    uint8_t seq;                        /* wraps at 256 */
    uint32_t timestamp;                 /* device clock */
} kinect_pkt_header;

/* 0 and *h filled, or -1 if len < 12 or the magic is not "RB". */
int kinect_parse_header(const uint8_t *pkt, size_t len, kinect_pkt_header *h);
/* Write a header (for tests and tools): 12 bytes at out. */
void kinect_write_header(uint8_t *out, uint8_t flag, uint8_t seq, uint32_t timestamp);

typedef struct kinect_reassembler {
    uint8_t *buf;                       /* frame_bytes: the frame being built / just completed */
    size_t frame_bytes, pkt_data, npkts;
    uint8_t stream;                     /* KINECT_STREAM_DEPTH */
    int in_frame;                       /* a start was seen and the run is unbroken */
    size_t got;                         /* packets of the current frame accepted */
    uint8_t last_seq;                   /* sequence of the last accepted packet */
    uint32_t timestamp;                 /* of the completed frame: its start packet's */
    /* counters */
    uint64_t frames;                    /* complete frames delivered */
    uint64_t dropped_frames;            /* started but abandoned (gap, short, reorder...) */
    uint64_t bad_packets;               /* bad magic, other stream, unknown kind, bad size */
    uint64_t lost_packets;              /* sequence gaps, in packets */
    uint64_t duplicates;                /* repeats of the previous packet, ignored */
} kinect_reassembler;

/* For the depth stream: kinect_reasm_init(r, KINECT_STREAM_DEPTH, KINECT_DEPTH_PKT_DATA,
 * KINECT_DEPTH_FRAME_BYTES). 0, or -1 if out of memory. */
int kinect_reasm_init(kinect_reassembler *r, uint8_t stream, size_t pkt_data, size_t frame_bytes);
void kinect_reasm_free(kinect_reassembler *r);
/* Feed one packet (header included; zero-length packets are ignored). 1 when a complete frame
 * is in r->buf (valid until the next push), else 0. */
int kinect_reasm_push(kinect_reassembler *r, const uint8_t *pkt, size_t len);

/* Unpack n 11-bit MSB-first values from packed (needs ceil(11n/8) bytes). */
void kinect_unpack11(const uint8_t *packed, uint16_t *out, size_t n);
/* Pack n values (low 11 bits each) the same way (for tests and tools). */
void kinect_pack11(const uint16_t *in, uint8_t *packed, size_t n);
/* Raw 11-bit reading to millimetres (0 for no reading or outside 0.3..10 m), with the
 * published approximation z = 0.1236 m * tan(raw / 2842.5 + 1.1863). */
uint16_t kinect_raw_to_mm(uint16_t raw);

#endif
