// The JS decoder (web/src/decoder.js) against the protocol fixtures that the C encoder writes
// (tests/data/proto-fixtures/: NAME.bin + NAME.json, listed in index.json): every valid file
// decodes to exactly the described messages, every malformed one stops with the same error
// code as libfccmesh, after the same messages. Each stream is decoded whole, in 7-byte chunks
// and byte by byte (the streaming decoder must accept any chunking), with header seq checked
// from 0. Whole single-message files also go through decodeMessage (the WebSocket path), and
// the session's block store is checked on the snapshot + delta fixtures.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync, existsSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';
import {
  StreamDecoder, decodeMessage, decoderReady, ProtoError, TYPE_NAMES, LATTICE_NAMES, CODING_NAMES, blockCoords,
  isFillId, encodeHello, encodeResync, encodePing, encodeStatsRequest,
} from '../src/decoder.js';
import { BlockStore } from '../src/session.js';
import { weldedMesh, worldPosition } from '../src/export.js';

const here = dirname(fileURLToPath(import.meta.url));
const dir = process.env.FCCMESH_SOURCE_DIR
  ? join(process.env.FCCMESH_SOURCE_DIR, 'tests/data/proto-fixtures')
  : join(here, '../../tests/data/proto-fixtures');

const index = JSON.parse(readFileSync(join(dir, 'index.json'), 'utf8'));
await decoderReady;

const s64 = (v) => String(v);
const hex16 = (v) => v.toString(16).padStart(16, '0');
const triples = (a) => { const out = []; for (let i = 0; i < a.length; i += 3) out.push([a[i], a[i + 1], a[i + 2]]); return out; };

// Our decoded message in the fixture's JSON vocabulary.
function normal(m) {
  const o = { type: TYPE_NAMES[m.type], flags: m.flags, seq: m.seq32 };
  switch (o.type) {
    case 'HELLO':
      Object.assign(o, { version_min: m.versionMin, version_max: m.versionMax, codings: m.codings, token: m.token, name: m.name });
      break;
    case 'WELCOME':
      Object.assign(o, { version: m.version, lattice: LATTICE_NAMES[m.lattice], coding: CODING_NAMES[m.coding],
        block_log2: m.blockLog2, vkey_den: m.vkeyDen, epoch: s64(m.epoch), delta_seq: s64(m.seq), s: m.s, R: m.R, t: m.t,
        method: m.method, units: m.units, name: m.name });
      break;
    case 'SUBSCRIBE':
      Object.assign(o, { frame: m.frame, lo: m.lo, hi: m.hi });
      break;
    case 'SNAPSHOT':
    case 'DELTA':
      o.epoch = s64(m.epoch);
      if (o.type === 'DELTA') o.base_seq = s64(m.baseSeq);
      o.delta_seq = s64(m.seq);
      if (o.type === 'SNAPSHOT') o.part = m.part;
      o.blocks = m.blocks.map((b) => ({ id: hex16(b.id), block: blockCoords(b.id), revision: s64(b.revision),
        vertices: triples(b.keys), triangles: triples(b.tris) }));
      break;
    case 'RESYNC':
      Object.assign(o, { epoch: s64(m.epoch), delta_seq: s64(m.seq) });
      break;
    case 'STATS':
      o.entries = m.entries.map((e) => ({ key: e.key, kind: e.kind ? 'f64' : 'u64', value: e.kind ? e.value : s64(e.value) }));
      break;
    case 'PING':
    case 'PONG':
      Object.assign(o, { nonce: s64(m.nonce), time_ns: s64(m.timeNs) });
      break;
    case 'ERROR':
    case 'BYE':
      Object.assign(o, { code: m.code, text: m.text });
      break;
    case 'POSE':
      Object.assign(o, { timestamp_ns: s64(m.timestampNs), p: m.p, q: m.q, source: m.source });
      break;
  }
  return o;
}

function runStream(bytes, chunk) {
  const d = new StreamDecoder({ checkSeq: true, nextSeq: 0 });
  const msgs = [];
  let error = null;
  try {
    for (let i = 0; i < bytes.length; i += chunk) msgs.push(...d.push(bytes.subarray(i, Math.min(bytes.length, i + chunk))));
    d.end();
  } catch (e) {
    if (!(e instanceof ProtoError)) throw e;
    msgs.push(...(e.partial || []));
    error = e.errName;
  }
  return { msgs, error };
}

assert.ok(index.fixtures.length >= 40, `fixture set in ${dir} looks incomplete`);

for (const fx of index.fixtures) {
  test(`fixture ${fx.name}`, () => {
    const want = JSON.parse(readFileSync(join(dir, `${fx.name}.json`), 'utf8'));
    const bytes = new Uint8Array(readFileSync(join(dir, want.file)));
    assert.equal(bytes.length, want.bytes);
    for (const chunk of [bytes.length || 1, 7, 1]) {
      const got = runStream(bytes, chunk);
      assert.equal(got.error, want.error, `error with ${chunk}-byte chunks`);
      assert.equal(got.msgs.length, want.messages.length, `message count with ${chunk}-byte chunks`);
      got.msgs.forEach((m, i) => {
        const n = normal(m);
        for (const k of Object.keys(want.messages[i]))
          assert.ok(k in n, `the JS decoder yields no field '${k}' for ${want.messages[i].type}`);
        assert.deepEqual(n, want.messages[i], `message ${i}`);
      });
    }
    // the WebSocket path: a file holding exactly one message decodes the same as one frame
    if (want.messages.length === 1 && !want.error) {
      assert.deepEqual(normal(decodeMessage(bytes)), want.messages[0]);
    }
    if (want.messages.length === 0 && want.error && want.error !== 'E_SEQ') {
      assert.throws(() => decodeMessage(bytes), (e) => e instanceof ProtoError && e.errName === want.error);
    }
  });
}

// docs/protocol.md §10: world positions bit for bit, binary64 and the exported binary32
test('world coordinates match the C client bit for bit', () => {
  const withWorld = index.fixtures.map((fx) => JSON.parse(readFileSync(join(dir, `${fx.name}.json`), 'utf8')))
    .filter((want) => want.world);
  assert.ok(withWorld.length >= 1, 'no fixture lists world positions');
  const hex = (u, n) => u.toString(16).padStart(n, '0');
  for (const want of withWorld) {
    const msgs = runStream(new Uint8Array(readFileSync(join(dir, want.file))), 1 << 30).msgs;
    const w = msgs[0];
    assert.equal(TYPE_NAMES[w.type], 'WELCOME');
    const got = [];
    const f64 = new DataView(new ArrayBuffer(8));
    for (const m of msgs.slice(1)) for (const b of m.blocks || []) {
      const f32 = new Uint32Array(weldedMesh([b], w).positions.buffer);
      for (let i = 0; i < b.nv; i++) {
        const d = worldPosition(b.keys[3 * i], b.keys[3 * i + 1], b.keys[3 * i + 2], w).map((v) => {
          f64.setFloat64(0, v);
          return hex(f64.getBigUint64(0), 16);
        });
        got.push([...[...f32.subarray(3 * i, 3 * i + 3)].map((u) => hex(u, 8)), ...d]);
      }
    }
    assert.equal(got.length, want.world.length);
    assert.deepEqual(got, want.world);
  }
});

test('block store: snapshot then delta applies per-block replace by revision, removals drop blocks', () => {
  for (const coding of ['none', 'meshopt', 'zstd', 'delta']) {
    const snap = runStream(new Uint8Array(readFileSync(join(dir, `snapshot_s3_${coding}.bin`))), 1 << 30).msgs;
    const delta = runStream(new Uint8Array(readFileSync(join(dir, `delta_s3_${coding}.bin`))), 1 << 30).msgs;
    const store = new BlockStore();
    for (const m of snap) for (const b of m.blocks) store.apply(b);
    const tris = snap.flatMap((m) => m.blocks).reduce((s, b) => s + b.nt, 0);
    assert.equal(store.triangles, tris);
    assert.equal(store.count, snap.flatMap((m) => m.blocks).length);
    const changed = [];
    for (const m of delta) for (const b of m.blocks) store.apply(b, (id, blk) => changed.push([id, blk]));
    for (const [id, blk] of changed) {
      if (blk) assert.equal(store.blocks.get(id), blk);
      else assert.equal(store.blocks.has(id), false);
    }
    // replaying the same delta changes nothing (idempotent by revision)
    let again = 0;
    for (const m of delta) for (const b of m.blocks) if (store.apply(b)) again++;
    assert.equal(again, 0);
  }
});

test('the messages the viewer sends decode as the C side expects them to', () => {
  const h = normal(decodeMessage(encodeHello(0, { codings: 7, token: 'tok', name: 'fccmesh-viewer' })));
  assert.deepEqual(h, { type: 'HELLO', flags: 0, seq: 0, version_min: 1, version_max: 1, codings: 7, token: 'tok', name: 'fccmesh-viewer' });
  assert.deepEqual(normal(decodeMessage(encodeResync(1, 99n, 10n))), { type: 'RESYNC', flags: 0, seq: 1, epoch: '99', delta_seq: '10' });
  assert.deepEqual(normal(decodeMessage(encodePing(2, 5n, 6n))), { type: 'PING', flags: 0, seq: 2, nonce: '5', time_ns: '6' });
  assert.deepEqual(normal(decodeMessage(encodeStatsRequest(3))), { type: 'STATS', flags: 0, seq: 3, entries: [] });
  // byte-exact against the C encoder's fixtures where the content matches
  const cResync = new Uint8Array(readFileSync(join(dir, 'resync.bin')));
  assert.deepEqual(encodeResync(0, 99n, 10n), cResync);
  const cPing = new Uint8Array(readFileSync(join(dir, 'ping.bin')));
  assert.deepEqual(encodePing(0, 16045690984503111693n, 123456789012345n), cPing);
  if (existsSync(join(dir, 'hello.bin'))) {
    const cHello = new Uint8Array(readFileSync(join(dir, 'hello.bin')));
    assert.deepEqual(encodeHello(0, { codings: 7, token: 's3cret-token', name: 'fccmesh-test/0.1' }), cHello);
  }
});

// Fill ids (grid/grid.h): a block id packs three 21-bit two's complement coordinates (x low);
// its fill record's id has bit 61 flipped. Packed here, not with the decoder's code: a real id
// is never fill, whatever the signs (negative z sets bits 61 and 62), its fill id always is.
test('isFillId: fill ids of blocks with either sign of every coordinate', () => {
  const m = (1n << 21n) - 1n;
  const pack = (x, y, z) => (BigInt.asUintN(64, BigInt(x)) & m) | ((BigInt.asUintN(64, BigInt(y)) & m) << 21n) |
    ((BigInt.asUintN(64, BigInt(z)) & m) << 42n);
  for (const z of [-131072, -3, -1, 0, 1, 5, 131071])
    for (const xy of [[0, 0], [-2, 7], [9, -1]]) {
      const id = pack(xy[0], xy[1], z);
      assert.equal(isFillId(id), false, `block (${xy}, ${z})`);
      assert.equal(isFillId(id ^ (1n << 61n)), true, `fill of block (${xy}, ${z})`);
    }
});

// weldedMesh (the viewer's PLY export): each triangle's kind is its record's, 1 for a block's
// own record and 0 for a fill record, in the order the blocks are given.
test('weldedMesh: measured flags by record kind', () => {
  const real = 5n, fill = 5n ^ (1n << 61n);
  const tri = (id, off) => ({ id, nv: 3, nt: 1, keys: new Int32Array([off, 0, 0, off + 840, 0, 0, off, 840, 0]),
    tris: new Uint32Array([0, 1, 2]) });
  const m = weldedMesh([tri(real, 0), tri(fill, 1680), tri(real, 3360), tri(fill, 5040)], null);
  assert.equal(m.indices.length, 12);
  assert.deepEqual([...m.measured], [1, 0, 1, 0]);
});
