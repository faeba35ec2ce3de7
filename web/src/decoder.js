// The fccmesh wire protocol, version 1, in JavaScript: the browser's decoder (and the few
// encoders a client needs: HELLO, RESYNC, STATS request, PING). It follows docs/protocol.md
// and checks exactly what proto/proto_msg.c and proto/proto_block.c check, in the same order,
// so a malformed message yields the same error code as libfccmesh. Tested against the byte
// fixtures the C encoder writes (tests/data/proto-fixtures/, web/test/decoder.test.js).
//
//   await decoderReady;                       // meshoptimizer's WebAssembly decoder
//   const msg = decodeMessage(bytes);         // one whole frame (one WebSocket message)
//   const sd = new StreamDecoder(); sd.push(chunk) -> [msg...]; sd.end()
// Errors are thrown as ProtoError {code, name}. u64 fields are BigInt; block ids are BigInt.
// A decoded block: {id, revision, nv, nt, origin:[3], den, coding,
//   keys: Int32Array(3*nv) global vertex keys (1/840 lattice units), tris: Uint32Array(3*nt)}.
import { MeshoptDecoder } from 'meshoptimizer/decoder';
import { decompress as zstdDecompress } from 'fzstd';

export const MAGIC = [0x46, 0x43, 0x43, 0x4d]; // "FCCM"
export const VERSION = 1;       // header byte of every version-1 type
export const VERSION_MAX = 2;   // version 2 = version 1 + POSE (docs/protocol.md §3)
export const HEADER_SIZE = 16;
export const BLOCK_HEADER_SIZE = 44;
export const VKEY_DEN = 840;

export const LIMITS = {
  MAX_MESSAGE: 16 << 20,
  MAX_BLOCKS: 16384,
  MAX_BLOCK_VERTICES: 65536,
  MAX_BLOCK_TRIANGLES: 131072,
  MAX_MSG_VERTICES: 4 << 20,
  MAX_MSG_TRIANGLES: 8 << 20,
  MAX_TOKEN: 256,
  MAX_NAME: 64,
  MAX_UNITS: 16,
  MAX_TEXT: 1024,
  MAX_STATS: 64,
  MAX_STAT_KEY: 32,
};

export const TYPE = {
  HELLO: 1, WELCOME: 2, SUBSCRIBE: 3, SNAPSHOT: 4, DELTA: 5, RESYNC: 6,
  STATS: 7, PING: 8, PONG: 9, ERROR: 10, BYE: 11, POSE: 12,
};
export const TYPE_NAMES = [null, 'HELLO', 'WELCOME', 'SUBSCRIBE', 'SNAPSHOT', 'DELTA', 'RESYNC',
  'STATS', 'PING', 'PONG', 'ERROR', 'BYE', 'POSE'];
// The version that defined a type: its header version byte.
export const typeVersion = (t) => (t >= TYPE.HELLO && t <= TYPE.BYE ? 1 : t === TYPE.POSE ? 2 : 0);
export const FLAG_BEGIN = 1;
export const FLAG_END = 2;
export const CODING = { RAW: 0, MESHOPT: 1, ZSTD: 2, DELTA: 3 };
export const CODING_NAMES = ['none', 'meshopt', 'zstd', 'delta'];
export const LATTICE_NAMES = ['fcc', 'cubic'];

export const ERR = {
  E_MAGIC: 1, E_VERSION: 2, E_TYPE: 3, E_FLAGS: 4, E_TOOBIG: 5, E_TRUNCATED: 6, E_LENGTH: 7,
  E_LIMIT: 8, E_INDEX: 9, E_CANON: 10, E_CODEC: 11, E_VALUE: 12, E_NOMEM: 13, E_STATE: 14,
  E_AUTH: 15, E_SEQ: 16, E_FULL: 17, E_IO: 18, E_TIMEOUT: 19, E_ADDR: 20,
};
const ERR_NAMES = Object.fromEntries(Object.entries(ERR).map(([k, v]) => [v, k]));
export const errName = (code) => ERR_NAMES[Math.abs(code)] || `E_${code}`;

export class ProtoError extends Error {
  constructor(code, detail) {
    super(`${errName(code)}${detail ? ': ' + detail : ''}`);
    this.code = code;
    this.errName = errName(code);
  }
}
const fail = (code, detail) => { throw new ProtoError(code, detail); };

// meshoptimizer's decoder compiles WebAssembly asynchronously; await this before decoding
// meshopt-coded records (the viewer offers meshopt in HELLO only after it resolved).
export const decoderReady = MeshoptDecoder.ready.then(() => true, () => false);
let meshoptOk = false;
decoderReady.then((ok) => { meshoptOk = ok; });
export const meshoptAvailable = () => meshoptOk && MeshoptDecoder.supported;

// ---- little-endian reader with the C reader's sticky "ran past the end" flag ----
class Reader {
  constructor(u8) {
    this.u8 = u8;
    this.dv = new DataView(u8.buffer, u8.byteOffset, u8.byteLength);
    this.off = 0;
    this.bad = false;
  }
  get left() { return this.bad ? 0 : this.u8.length - this.off; }
  take(k) {
    if (this.bad || this.u8.length - this.off < k) { this.bad = true; return null; }
    const o = this.off; this.off += k; return o;
  }
  u8_() { const o = this.take(1); return o === null ? 0 : this.u8[o]; }
  u16() { const o = this.take(2); return o === null ? 0 : this.dv.getUint16(o, true); }
  u32() { const o = this.take(4); return o === null ? 0 : this.dv.getUint32(o, true); }
  u64() { const o = this.take(8); return o === null ? 0n : this.dv.getBigUint64(o, true); }
  f64() { const o = this.take(8); return o === null ? 0 : this.dv.getFloat64(o, true); }
}

const utf8 = new TextDecoder('utf-8');

function getStr(r, max) {
  const n = r.u16();
  if (r.bad) fail(ERR.E_LENGTH, 'string length');
  if (n > max) fail(ERR.E_LIMIT, `string of ${n} bytes (max ${max})`);
  const o = r.take(n);
  if (o === null) fail(ERR.E_LENGTH, 'string body');
  const bytes = r.u8.subarray(o, o + n);
  if (bytes.includes(0)) fail(ERR.E_VALUE, 'NUL in string');
  return utf8.decode(bytes);
}

// ---- header ----
export function parseHeader(u8) {
  for (let i = 0; i < 4; i++) if (u8[i] !== MAGIC[i]) fail(ERR.E_MAGIC);
  const dv = new DataView(u8.buffer, u8.byteOffset, HEADER_SIZE);
  const h = {
    version: u8[4], type: u8[5], flags: dv.getUint16(6, true),
    length: dv.getUint32(8, true), seq: dv.getUint32(12, true),
  };
  if (h.version < VERSION || h.version > VERSION_MAX) fail(ERR.E_VERSION, `version ${h.version}`);
  if (h.type < TYPE.HELLO || h.type > (h.version === 1 ? TYPE.BYE : TYPE.POSE)) fail(ERR.E_TYPE, `type ${h.type}`);
  if (typeVersion(h.type) !== h.version) fail(ERR.E_VERSION, `type ${h.type} with version ${h.version}`);
  const allowed = h.type === TYPE.SNAPSHOT ? (FLAG_BEGIN | FLAG_END) : 0;
  if (h.flags & ~allowed) fail(ERR.E_FLAGS, `flags ${h.flags}`);
  return h;
}

// ---- block records ----
const gcd = (a, b) => { while (b) { const t = a % b; a = b; b = t; } return a; };
const rawSize = (nv, nt, cw, iw) => nv * 3 * cw + nt * 3 * iw;

// Largest of a - a_prev, b - a, c - a over a canonical triangle list.
function maxIndexStep(t, nt) {
  let mx = 0, prev = 0;
  for (let i = 0; i < nt; i++) {
    const a = t[3 * i];
    mx = Math.max(mx, a - prev, t[3 * i + 1] - a, t[3 * i + 2] - a);
    prev = a;
  }
  return mx;
}

// The fixed part of a record at u8[off..end): checked as proto_block_peek does.
function parseRecordHead(u8, off, end) {
  if (end - off < BLOCK_HEADER_SIZE) fail(ERR.E_LENGTH, 'record header');
  const dv = new DataView(u8.buffer, u8.byteOffset + off, BLOCK_HEADER_SIZE);
  const h = {
    id: dv.getBigUint64(0, true),
    revision: dv.getBigUint64(8, true),
    nv: dv.getUint32(16, true),
    nt: dv.getUint32(20, true),
    origin: [dv.getInt32(24, true), dv.getInt32(28, true), dv.getInt32(32, true)],
    den: dv.getUint16(36, true),
    coding: dv.getUint8(38),
    cw: dv.getUint8(39) & 15,   // widths byte: cw | iw << 4
    iw: dv.getUint8(39) >> 4,
    bodyLen: dv.getUint32(40, true),
  };
  if (h.id >> 63n) fail(ERR.E_VALUE, 'block id bit 63');
  if (h.nv > LIMITS.MAX_BLOCK_VERTICES || h.nt > LIMITS.MAX_BLOCK_TRIANGLES) fail(ERR.E_LIMIT, 'block size');
  if (h.bodyLen > end - off - BLOCK_HEADER_SIZE) fail(ERR.E_LENGTH, 'record body');
  if (h.nt === 0) {
    if (h.nv || h.origin[0] || h.origin[1] || h.origin[2] || h.den || h.coding || h.cw || h.iw || h.bodyLen)
      fail(ERR.E_CANON, 'removal with non-zero fields');
    return h;
  }
  if (h.nv < 3) fail(ERR.E_INDEX, 'fewer than 3 vertices');
  if (h.coding >= 4) fail(ERR.E_CODEC, `coding ${h.coding}`);
  if (h.den === 0 || VKEY_DEN % h.den) fail(ERR.E_VALUE, `den ${h.den}`);
  if ((h.cw !== 1 && h.cw !== 2) || (h.iw !== 1 && h.iw !== 2)) fail(ERR.E_VALUE, `widths cw ${h.cw} iw ${h.iw}`);
  if (h.coding === CODING.RAW && h.bodyLen !== rawSize(h.nv, h.nt, h.cw, h.iw)) fail(ERR.E_LENGTH, 'raw body size');
  return h;
}

function getW(u8, o, w) { return w === 1 ? u8[o] : u8[o] | (u8[o + 1] << 8); }

// Raw body -> local coordinates and triangles (indices checked as they are rebuilt).
function readRaw(h, u8, o, loc, t) {
  const cw = h.cw;
  for (let i = 0; i < h.nv * 3; i++, o += cw) loc[i] = getW(u8, o, cw);
  const iw = h.iw;
  let a = 0;
  for (let i = 0; i < h.nt; i++, o += 3 * iw)
    a = triStep(h.nv, t, i, a, getW(u8, o, iw), getW(u8, o + iw, iw), getW(u8, o + 2 * iw, iw));
}

// Triangle i from its index steps (da from the previous first index a, db and dc from its
// own), range-checked; returns its first index.
function triStep(nv, t, i, a, da, db, dc) {
  if (!db || !dc || db === dc) fail(ERR.E_INDEX, 'degenerate triangle');
  if (da >= nv - a || db >= nv - a - da || dc >= nv - a - da) fail(ERR.E_INDEX, 'index out of range');
  a += da;
  t[3 * i] = a; t[3 * i + 1] = a + db; t[3 * i + 2] = a + dc;
  return a;
}

function readMeshopt(h, u8, o, loc, t) {
  if (h.bodyLen < 4) fail(ERR.E_LENGTH, 'meshopt body');
  const vlen = new DataView(u8.buffer, u8.byteOffset + o, 4).getUint32(0, true);
  if (vlen > h.bodyLen - 4) fail(ERR.E_LENGTH, 'meshopt vertex stream');
  if (!meshoptAvailable()) fail(ERR.E_CODEC, 'meshopt decoder not ready');
  const stride = h.cw === 1 ? 4 : 8;
  const verts = new Uint8Array(h.nv * stride);
  try {
    MeshoptDecoder.decodeVertexBuffer(verts, h.nv, stride, u8.subarray(o + 4, o + 4 + vlen));
  } catch (e) { fail(ERR.E_CODEC, 'meshopt vertex stream does not decode'); }
  const vdv = new DataView(verts.buffer);
  for (let i = 0; i < h.nv; i++) {
    const q = i * stride;
    const pad = h.cw === 1 ? verts[q + 3] : vdv.getUint16(q + 6, true);
    if (pad) fail(ERR.E_CANON, 'meshopt vertex padding');
    for (let a = 0; a < 3; a++) loc[3 * i + a] = h.cw === 1 ? verts[q + a] : vdv.getUint16(q + 2 * a, true);
  }
  const idx = new Uint8Array(h.nt * 3 * 4);
  try {
    MeshoptDecoder.decodeIndexBuffer(idx, h.nt * 3, 4, u8.subarray(o + 4 + vlen, o + h.bodyLen));
  } catch (e) { fail(ERR.E_CODEC, 'meshopt index stream does not decode'); }
  const iv = new Uint32Array(idx.buffer);
  for (let i = 0; i < h.nt; i++) { // the codec may rotate triangles: smallest index first again
    const a = iv[3 * i], b = iv[3 * i + 1], c = iv[3 * i + 2];
    if (b < a && b < c) { t[3 * i] = b; t[3 * i + 1] = c; t[3 * i + 2] = a; }
    else if (c < a && c < b) { t[3 * i] = c; t[3 * i + 1] = a; t[3 * i + 2] = b; }
    else { t[3 * i] = a; t[3 * i + 1] = b; t[3 * i + 2] = c; }
  }
}

// zstd frame header: the declared content size (or -1 when absent), as ZSTD_getFrameContentSize.
function zstdFrameInfo(u8) {
  if (u8.length < 5) return null;
  const magic = (u8[0] | (u8[1] << 8) | (u8[2] << 16) | (u8[3] << 24)) >>> 0;
  if (magic !== 0xfd2fb528) return null;
  const fhd = u8[4];
  const fcsFlag = fhd >> 6, single = (fhd >> 5) & 1, checksum = (fhd >> 2) & 1, didFlag = fhd & 3;
  if (fhd & 0x08) return null; // reserved bit
  const didSize = [0, 1, 2, 4][didFlag];
  const fcsSize = [single ? 1 : 0, 2, 4, 8][fcsFlag];
  let o = 5 + (single ? 0 : 1) + didSize;
  if (u8.length < o + fcsSize) return null;
  let size = -1;
  if (fcsSize) {
    size = 0;
    for (let i = fcsSize - 1; i >= 0; i--) size = size * 256 + u8[o + i];
    if (fcsSize === 2) size += 256;
  }
  o += fcsSize;
  return { contentSize: size, headerEnd: o, checksum };
}

// Bytes the frame occupies (ZSTD_findFrameCompressedSize), or -1 if it runs past the input.
function zstdFrameLength(u8, info) {
  let o = info.headerEnd;
  for (;;) {
    if (o + 3 > u8.length) return -1;
    const bh = u8[o] | (u8[o + 1] << 8) | (u8[o + 2] << 16);
    const last = bh & 1, type = (bh >> 1) & 3, size = bh >> 3;
    o += 3;
    if (type === 3) return -1; // reserved block type
    o += type === 1 ? 1 : size; // RLE blocks carry one byte
    if (o > u8.length) return -1;
    if (last) break;
  }
  if (info.checksum) o += 4;
  return o > u8.length ? -1 : o;
}

// One shortest LEB128 varint of at most 3 bytes at u8[o..end): its value times 4 plus its
// length in bytes (values are below 2^21: exact, and no position object to allocate).
function varintAt(u8, o, end) {
  if (o >= end) fail(ERR.E_CODEC, 'delta content ends early');
  const c0 = u8[o];
  if (c0 < 128) return c0 * 4 + 1;
  if (o + 1 >= end) fail(ERR.E_CODEC, 'delta content ends early');
  const c1 = u8[o + 1];
  if (c1 < 128) {
    if (!c1) fail(ERR.E_CODEC, 'delta varint not in its shortest form');
    return ((c0 & 127) | (c1 << 7)) * 4 + 2;
  }
  if (o + 2 >= end) fail(ERR.E_CODEC, 'delta content ends early');
  const c2 = u8[o + 2];
  if (c2 & 128) fail(ERR.E_CODEC, 'delta varint longer than 3 bytes');
  if (!c2) fail(ERR.E_CODEC, 'delta varint not in its shortest form');
  return ((c0 & 127) | ((c1 & 127) << 7) | (c2 << 14)) * 4 + 3;
}

// A zigzag step applied to coordinate x, range-checked.
function zigStep(x, z) {
  x += (z & 1) ? -((z + 1) / 2) : z / 2;
  if (x < 0 || x > 65535) fail(ERR.E_VALUE, 'delta coordinate out of range');
  return x;
}

// Delta content -> local coordinates and triangles; the content ends with the last triangle.
function readDelta(h, u8, loc, t) {
  const end = u8.length, nv = h.nv, nt = h.nt;
  let o = 0, x = 0, y = 0, z = 0, p;
  for (let i = 0; i < nv; i++) {
    p = varintAt(u8, o, end); o += p & 3; loc[3 * i] = x = zigStep(x, p >>> 2);
    p = varintAt(u8, o, end); o += p & 3; loc[3 * i + 1] = y = zigStep(y, p >>> 2);
    p = varintAt(u8, o, end); o += p & 3; loc[3 * i + 2] = z = zigStep(z, p >>> 2);
  }
  let a = 0;
  for (let i = 0; i < nt; i++) {
    p = varintAt(u8, o, end); o += p & 3; const da = p >>> 2;
    p = varintAt(u8, o, end); o += p & 3; const db = p >>> 2;
    p = varintAt(u8, o, end); o += p & 3;
    a = triStep(nv, t, i, a, da, db, p >>> 2);
  }
  if (o !== end) fail(ERR.E_CODEC, 'delta content longer than its mesh');
}

// zstd bodies (raw content) and delta bodies (varint content within its bounds).
function readZstd(h, u8, o, loc, t) {
  const body = u8.subarray(o, o + h.bodyLen);
  const delta = h.coding === CODING.DELTA;
  const rs = rawSize(h.nv, h.nt, h.cw, h.iw);
  const info = zstdFrameInfo(body);
  if (!info || info.contentSize < 0) fail(ERR.E_CODEC, 'zstd content size');
  const cs = info.contentSize;
  if (delta ? (cs < 3 * (h.nv + h.nt) || cs > 9 * (h.nv + h.nt)) : cs !== rs) fail(ERR.E_CODEC, 'zstd content size');
  const fl = zstdFrameLength(body, info);
  if (fl !== h.bodyLen) fail(ERR.E_CODEC, 'zstd frame does not fill the body');
  let raw;
  // No output buffer of ours: fzstd 0.1.1 compares its buffer argument with 1 using ==, which
  // turns a typed array into a string of all its elements (a record's whole content, every
  // record). Without one it sizes its own from the frame's content size, checked above.
  try { raw = zstdDecompress(body); } catch (e) { fail(ERR.E_CODEC, 'zstd frame does not decode'); }
  if (raw.length !== cs) fail(ERR.E_CODEC, 'zstd content size');
  if (delta) readDelta(h, raw, loc, t);
  else readRaw(h, raw, 0, loc, t);
}

function keyCmp(k, i, j) {
  for (let a = 0; a < 3; a++) {
    const x = k[3 * i + a], y = k[3 * j + a];
    if (x !== y) return x < y ? -1 : 1;
  }
  return 0;
}

function checkCanonical(keys, nv, t, nt) {
  for (let i = 1; i < nv; i++) if (keyCmp(keys, i - 1, i) >= 0) fail(ERR.E_CANON, 'vertex order');
  const used = new Uint8Array(nv);
  for (let i = 0; i < nt; i++) {
    const a = t[3 * i], b = t[3 * i + 1], c = t[3 * i + 2];
    if (a >= nv || b >= nv || c >= nv || a === b || b === c || a === c) fail(ERR.E_INDEX, 'triangle index');
    if (b < a || c < a) fail(ERR.E_CANON, 'triangle rotation');
    if (i) {
      const p0 = t[3 * i - 3], p1 = t[3 * i - 2], p2 = t[3 * i - 1];
      if (p0 > a || (p0 === a && (p1 > b || (p1 === b && p2 > c)))) fail(ERR.E_CANON, 'triangle order');
    }
    used[a] = used[b] = used[c] = 1;
  }
  for (let i = 0; i < nv; i++) if (!used[i]) fail(ERR.E_CANON, 'unused vertex');
}

// Local coordinates -> checked canonical mesh with global keys (proto_block.c finish()).
function finish(h, loc, t) {
  const q = VKEY_DEN / h.den;
  let g = h.den, mx = 0;
  const mn = [Infinity, Infinity, Infinity];
  for (let i = 0; i < h.nv * 3; i++) {
    const l = loc[i];
    if (g > 1) g = gcd(g, l);
    if (l > mx) mx = l;
    if (l < mn[i % 3]) mn[i % 3] = l;
  }
  if (g !== 1) fail(ERR.E_CANON, 'den is not the smallest');
  if ((h.cw === 2) !== (mx >= 256)) fail(ERR.E_CANON, 'coordinate width is not the smallest');
  for (let a = 0; a < 3; a++) if (mn[a] * q >= VKEY_DEN) fail(ERR.E_CANON, 'origin is not floor(min key)');
  const keys = new Int32Array(h.nv * 3);
  for (let i = 0; i < h.nv; i++) {
    for (let a = 0; a < 3; a++) {
      const k = h.origin[a] * VKEY_DEN + loc[3 * i + a] * q; // exact: |k| < 2^53
      if (k < -2147483648 || k > 2147483647) fail(ERR.E_VALUE, 'vertex key out of range');
      keys[3 * i + a] = k;
    }
  }
  checkCanonical(keys, h.nv, t, h.nt);
  if ((h.iw === 2) !== (maxIndexStep(t, h.nt) >= 256)) fail(ERR.E_CANON, 'index width is not the smallest');
  return keys;
}

// One record at u8[off..end): {block, used}.
export function decodeRecord(u8, off, end) {
  const h = parseRecordHead(u8, off, end);
  const used = BLOCK_HEADER_SIZE + h.bodyLen;
  const block = {
    id: h.id, revision: h.revision, nv: h.nv, nt: h.nt, origin: h.origin, den: h.den, coding: h.coding,
    keys: new Int32Array(0), tris: new Uint32Array(0),
  };
  if (!h.nt) return { block, used };
  const loc = new Uint32Array(h.nv * 3);
  const t = new Uint32Array(h.nt * 3);
  const bo = off + BLOCK_HEADER_SIZE;
  if (h.coding === CODING.RAW) readRaw(h, u8, bo, loc, t);
  else if (h.coding === CODING.MESHOPT) readMeshopt(h, u8, bo, loc, t);
  else readZstd(h, u8, bo, loc, t);
  block.keys = finish(h, loc, t);
  block.tris = t;
  return { block, used };
}

function decodeBlocks(h, r, msg) {
  msg.epoch = r.u64();
  if (h.type === TYPE.DELTA) { msg.baseSeq = r.u64(); msg.seq = r.u64(); }
  else { msg.seq = r.u64(); msg.part = r.u32(); }
  const n = r.u32();
  if (r.bad) fail(ERR.E_LENGTH, 'block message head');
  if (h.type === TYPE.DELTA && msg.baseSeq >= msg.seq) fail(ERR.E_VALUE, 'base_seq >= seq');
  if (h.type === TYPE.SNAPSHOT && ((h.flags & FLAG_BEGIN) !== 0) !== (msg.part === 0)) fail(ERR.E_VALUE, 'BEGIN vs part');
  if (n > LIMITS.MAX_BLOCKS) fail(ERR.E_LIMIT, 'block count');
  if (n * BLOCK_HEADER_SIZE > r.left) fail(ERR.E_LENGTH, 'block count vs payload');
  // first pass: fixed parts, ids, totals
  const u8 = r.u8, start = r.off, end = r.u8.length;
  let off = start, snv = 0, snt = 0, prev = 0n;
  for (let i = 0; i < n; i++) {
    const rh = parseRecordHead(u8, off, end);
    if (i && rh.id <= prev) fail(ERR.E_CANON, 'block ids not increasing');
    prev = rh.id;
    if (h.type === TYPE.SNAPSHOT && !rh.nt) fail(ERR.E_VALUE, 'removal in a snapshot');
    snv += rh.nv; snt += rh.nt;
    if (snv > LIMITS.MAX_MSG_VERTICES || snt > LIMITS.MAX_MSG_TRIANGLES) fail(ERR.E_LIMIT, 'message totals');
    off += BLOCK_HEADER_SIZE + rh.bodyLen;
  }
  if (off !== end) fail(ERR.E_LENGTH, 'trailing bytes after the records');
  msg.blocks = [];
  off = start;
  for (let i = 0; i < n; i++) {
    const { block, used } = decodeRecord(u8, off, end);
    msg.blocks.push(block);
    off += used;
  }
  return msg;
}

const finiteAll = (a) => a.every((x) => Number.isFinite(x));

// Payload of a message whose header was parsed (proto_decode_payload).
export function decodePayload(h, payload) {
  if (h.length > LIMITS.MAX_MESSAGE) fail(ERR.E_TOOBIG);
  const r = new Reader(payload);
  const msg = { type: h.type, typeName: TYPE_NAMES[h.type], flags: h.flags, seq32: h.seq };
  switch (h.type) {
    case TYPE.HELLO: {
      msg.versionMin = r.u16(); msg.versionMax = r.u16(); msg.codings = r.u32();
      const reserved = r.u32();
      if (r.bad) fail(ERR.E_LENGTH);
      if (reserved || !msg.versionMin || msg.versionMin > msg.versionMax) fail(ERR.E_VALUE, 'versions');
      msg.token = getStr(r, LIMITS.MAX_TOKEN);
      msg.name = getStr(r, LIMITS.MAX_NAME);
      break;
    }
    case TYPE.WELCOME: {
      msg.version = r.u16(); msg.lattice = r.u8_(); msg.coding = r.u8_(); msg.blockLog2 = r.u8_();
      let z = r.u8_(); z |= r.u16();
      msg.vkeyDen = r.u32();
      z |= r.u32();
      msg.epoch = r.u64(); msg.seq = r.u64();
      msg.s = r.f64();
      msg.R = []; for (let i = 0; i < 9; i++) msg.R.push(r.f64());
      msg.t = []; for (let i = 0; i < 3; i++) msg.t.push(r.f64());
      if (r.bad) fail(ERR.E_LENGTH);
      if (z || msg.version < 1 || msg.version > VERSION_MAX || msg.lattice > 1 || msg.coding >= 4 ||
          msg.blockLog2 < 1 || msg.blockLog2 > 12 || msg.vkeyDen !== VKEY_DEN ||
          !(msg.s > 0) || !finiteAll([msg.s]) || !finiteAll(msg.R) || !finiteAll(msg.t)) fail(ERR.E_VALUE, 'WELCOME field');
      msg.method = getStr(r, LIMITS.MAX_NAME);
      msg.units = getStr(r, LIMITS.MAX_UNITS);
      msg.name = getStr(r, LIMITS.MAX_NAME);
      msg.latticeName = LATTICE_NAMES[msg.lattice];
      msg.codingName = CODING_NAMES[msg.coding];
      break;
    }
    case TYPE.SUBSCRIBE: {
      msg.frame = r.u8_();
      const pad = r.take(7);
      msg.lo = [r.f64(), r.f64(), r.f64()];
      msg.hi = [r.f64(), r.f64(), r.f64()];
      if (r.bad) fail(ERR.E_LENGTH);
      if (msg.frame > 2 || r.u8.subarray(pad, pad + 7).some((b) => b) || !finiteAll(msg.lo) || !finiteAll(msg.hi))
        fail(ERR.E_VALUE, 'SUBSCRIBE field');
      for (let i = 0; i < 3; i++)
        if (msg.lo[i] > msg.hi[i] || (msg.frame === 0 && (msg.lo[i] !== 0 || msg.hi[i] !== 0))) fail(ERR.E_VALUE, 'region');
      break;
    }
    case TYPE.SNAPSHOT:
    case TYPE.DELTA:
      return decodeBlocks(h, r, msg);
    case TYPE.RESYNC:
      msg.epoch = r.u64(); msg.seq = r.u64();
      break;
    case TYPE.STATS: {
      const n = r.u16();
      if (r.bad) fail(ERR.E_LENGTH);
      if (n > LIMITS.MAX_STATS) fail(ERR.E_LIMIT, 'stats count');
      msg.stats = {};
      msg.entries = [];
      for (let i = 0; i < n; i++) {
        const k = r.u8_();
        if (r.bad) fail(ERR.E_LENGTH);
        if (!k || k > LIMITS.MAX_STAT_KEY) fail(ERR.E_LIMIT, 'stats key length');
        const ko = r.take(k);
        const kind = r.u8_();
        const vo = r.take(8);
        if (r.bad) fail(ERR.E_LENGTH);
        const key = r.u8.subarray(ko, ko + k);
        for (const c of key)
          if (!((c >= 0x61 && c <= 0x7a) || (c >= 0x30 && c <= 0x39) || c === 0x5f)) fail(ERR.E_VALUE, 'stats key');
        if (kind > 1) fail(ERR.E_VALUE, 'stats kind');
        const name = utf8.decode(key);
        const value = kind === 0 ? r.dv.getBigUint64(vo, true) : r.dv.getFloat64(vo, true);
        msg.entries.push({ key: name, kind, value });
        msg.stats[name] = kind === 0 ? Number(value) : value;
      }
      break;
    }
    case TYPE.PING:
    case TYPE.PONG:
      msg.nonce = r.u64(); msg.timeNs = r.u64();
      break;
    case TYPE.ERROR:
    case TYPE.BYE:
      msg.code = r.u16();
      if (r.bad) fail(ERR.E_LENGTH);
      msg.text = getStr(r, LIMITS.MAX_TEXT);
      break;
    case TYPE.POSE: {
      msg.timestampNs = r.u64();
      msg.p = [r.f64(), r.f64(), r.f64()];
      msg.q = [r.f64(), r.f64(), r.f64(), r.f64()];
      if (r.bad) fail(ERR.E_LENGTH);
      msg.source = getStr(r, LIMITS.MAX_NAME);
      if (!finiteAll(msg.p) || !finiteAll(msg.q) || !msg.source) fail(ERR.E_VALUE, 'POSE field');
      const n = Math.hypot(...msg.q);
      if (!(Math.abs(n - 1) <= 1e-6)) fail(ERR.E_VALUE, 'POSE quaternion not unit');
      break;
    }
    default:
      fail(ERR.E_TYPE);
  }
  if (r.bad || r.left) fail(ERR.E_LENGTH, 'short or trailing payload');
  return msg;
}

const asU8 = (b) => (b instanceof Uint8Array ? b : new Uint8Array(b.buffer ? b.buffer : b, b.byteOffset || 0, b.byteLength));

// One whole frame: exactly header + payload (proto_decode; a WebSocket message).
export function decodeMessage(bytes) {
  const u8 = asU8(bytes);
  if (u8.length < HEADER_SIZE) {
    for (let i = 0; i < Math.min(u8.length, 4); i++) if (u8[i] !== MAGIC[i]) fail(ERR.E_MAGIC);
    fail(ERR.E_TRUNCATED);
  }
  const h = parseHeader(u8);
  if (h.length > LIMITS.MAX_MESSAGE) fail(ERR.E_TOOBIG);
  if (u8.length - HEADER_SIZE < h.length) fail(ERR.E_TRUNCATED);
  if (u8.length - HEADER_SIZE > h.length) fail(ERR.E_LENGTH, 'frame longer than header + length');
  return decodePayload(h, u8.subarray(HEADER_SIZE));
}

// Bytes in any chunking -> whole messages (proto_stream.c). Errors are sticky.
export class StreamDecoder {
  constructor({ maxLength = LIMITS.MAX_MESSAGE, checkSeq = false, nextSeq = 0 } = {}) {
    this.maxLength = Math.min(maxLength || LIMITS.MAX_MESSAGE, LIMITS.MAX_MESSAGE);
    this.checkSeq = checkSeq;
    this.nextSeq = nextSeq;
    this.head = new Uint8Array(HEADER_SIZE);
    this.have = 0;
    this.h = null;
    this.body = null;
    this.err = null;
  }
  // Returns the messages completed by this chunk; throws (sticky) on the first error, with the
  // messages this chunk completed before it in error.partial.
  push(chunk) {
    if (this.err) throw this.err;
    const u8 = asU8(chunk);
    const out = [];
    let p = 0;
    try {
      while (p < u8.length) {
        if (this.have < HEADER_SIZE) {
          const b = u8[p++];
          if (this.have < 4 && b !== MAGIC[this.have]) fail(ERR.E_MAGIC);
          this.head[this.have++] = b;
          if (this.have === HEADER_SIZE) {
            this.h = parseHeader(this.head);
            if (this.h.length > this.maxLength) fail(ERR.E_TOOBIG);
            if (this.checkSeq && this.h.seq !== this.nextSeq) fail(ERR.E_SEQ, `seq ${this.h.seq}, want ${this.nextSeq}`);
            this.body = new Uint8Array(this.h.length);
          }
        } else {
          const got = this.have - HEADER_SIZE;
          const k = Math.min(this.h.length - got, u8.length - p);
          this.body.set(u8.subarray(p, p + k), got);
          this.have += k;
          p += k;
        }
        if (this.have >= HEADER_SIZE && this.have === HEADER_SIZE + this.h.length) {
          out.push(decodePayload(this.h, this.body));
          this.have = 0;
          this.body = null;
          this.nextSeq = (this.nextSeq + 1) >>> 0;
        }
      }
    } catch (e) {
      this.err = e;
      e.partial = out;
      throw e;
    }
    return out;
  }
  get pending() { return this.have; }
  // End of stream: inside a message is E_TRUNCATED.
  end() { if (!this.err && this.have) { this.err = new ProtoError(ERR.E_TRUNCATED); throw this.err; } }
}

// ---- the few messages a viewer sends ----
function frame(type, seq, payload) {
  const out = new Uint8Array(HEADER_SIZE + payload.length);
  out.set(MAGIC, 0);
  out[4] = VERSION; out[5] = type;
  const dv = new DataView(out.buffer);
  dv.setUint16(6, 0, true);
  dv.setUint32(8, payload.length, true);
  dv.setUint32(12, seq >>> 0, true);
  out.set(payload, HEADER_SIZE);
  return out;
}

const utf8enc = new TextEncoder();
export function encodeHello(seq, { versionMin = 1, versionMax = 1, codings = 1, token = '', name = 'fccmesh-viewer' } = {}) {
  const t = utf8enc.encode(token), n = utf8enc.encode(name);
  if (t.length > LIMITS.MAX_TOKEN || n.length > LIMITS.MAX_NAME) throw new ProtoError(ERR.E_LIMIT);
  const p = new Uint8Array(12 + 2 + t.length + 2 + n.length);
  const dv = new DataView(p.buffer);
  dv.setUint16(0, versionMin, true); dv.setUint16(2, versionMax, true);
  dv.setUint32(4, codings >>> 0, true); dv.setUint32(8, 0, true);
  dv.setUint16(12, t.length, true); p.set(t, 14);
  dv.setUint16(14 + t.length, n.length, true); p.set(n, 16 + t.length);
  return frame(TYPE.HELLO, seq, p);
}
export function encodeResync(seq, epoch, dseq) {
  const p = new Uint8Array(16);
  const dv = new DataView(p.buffer);
  dv.setBigUint64(0, BigInt(epoch), true); dv.setBigUint64(8, BigInt(dseq), true);
  return frame(TYPE.RESYNC, seq, p);
}
export function encodeStatsRequest(seq) { return frame(TYPE.STATS, seq, new Uint8Array(2)); }
export function encodePing(seq, nonce, timeNs) {
  const p = new Uint8Array(16);
  const dv = new DataView(p.buffer);
  dv.setBigUint64(0, BigInt(nonce), true); dv.setBigUint64(8, BigInt(timeNs), true);
  return frame(TYPE.PING, seq, p);
}
export function encodeBye(seq, reason = 0, text = '') {
  const t = utf8enc.encode(text);
  const p = new Uint8Array(4 + t.length);
  const dv = new DataView(p.buffer);
  dv.setUint16(0, reason, true); dv.setUint16(2, t.length, true); p.set(t, 4);
  return frame(TYPE.BYE, seq, p);
}

// Block id (BigInt) -> block coordinates [bx, by, bz] (signed 21-bit fields, grid/grid.h).
export function blockCoords(id) {
  const f = (s) => { let v = Number((id >> BigInt(s)) & 0x1fffffn); if (v & 0x100000) v -= 0x200000; return v; };
  return [f(0), f(21), f(42)];
}

// Fill records (docs/protocol.md §5.1): bits 61 and 62 of the id differ. A fill record holds
// the triangles that close the surface where nothing was measured; its block's own id holds
// the measured ones.
export function isFillId(id) { return (((id >> 61n) ^ (id >> 62n)) & 1n) === 1n; }
