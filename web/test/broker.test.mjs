// The viewer's broker session (web/src/broker.js) against a fake MQTT client, with block records
// taken from the C encoder's fixtures and framed as the daemon frames them for the broker (a
// DELTA of one record, docs/broker.md): the snapshot ends on the echo of our sync token; records
// apply per block by (epoch, revision); empty messages and absence from a new snapshot remove
// blocks; malformed payloads and topics are skipped and counted.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { EventEmitter } from 'node:events';
import { readFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { decoderReady } from '../src/decoder.js';
import { BrokerSession, parseBrokerUrl } from '../src/broker.js';

const here = dirname(fileURLToPath(import.meta.url));
const dir = process.env.FCCMESH_SOURCE_DIR
  ? join(process.env.FCCMESH_SOURCE_DIR, 'tests/data/proto-fixtures')
  : join(here, '../../tests/data/proto-fixtures');
await decoderReady;

// The records of a snapshot fixture: [{id, rec: Buffer (44-byte head + body)}]
function records(name) {
  const f = readFileSync(join(dir, name)), out = [];
  for (let o = 0; o < f.length;) {
    const len = f.readUInt32LE(o + 8), end = o + 16 + len;
    const n = f.readUInt32LE(o + 16 + 20);
    let r = o + 16 + 24;
    for (let i = 0; i < n; i++) {
      const size = 44 + f.readUInt32LE(r + 40);
      out.push({ id: f.readBigUInt64LE(r), rec: Buffer.from(f.subarray(r, r + size)) });
      r += size;
    }
    o = end;
  }
  return out;
}
// A broker block payload: DELTA (epoch, base_seq 0, seq) of one record, revision rev.
function payload(rec, epoch, rev, seq = 7n) {
  const r = Buffer.from(rec);
  r.writeBigUInt64LE(rev, 8);
  const out = Buffer.alloc(16 + 28 + r.length);
  out.write('FCCM', 0, 'latin1');
  out[4] = 1; out[5] = 5;
  out.writeUInt32LE(28 + r.length, 8);
  out.writeBigUInt64LE(epoch, 16);
  out.writeBigUInt64LE(seq, 32);
  out.writeUInt32LE(1, 40);
  r.copy(out, 44);
  return out;
}
const removal = (id, epoch, rev) => {
  const r = Buffer.alloc(44);
  r.writeBigUInt64LE(id, 0);
  return payload(r, epoch, rev);
};
const hex = (id) => id.toString(16).padStart(16, '0');

class FakeClient extends EventEmitter {
  constructor() { super(); this.subs = []; this.echo = true; }
  subscribe(topics, opts, cb) { this.subs.push(...topics); queueMicrotask(() => cb(null)); }
  publish(topic, p) { if (this.echo) queueMicrotask(() => this.emit('message', topic, Buffer.from(p), { retain: false })); }
  end() { this.emit('close'); }
  msg(topic, p, retain = true) { this.emit('message', topic, Buffer.from(p), { retain }); }
}
const tick = () => new Promise((r) => setTimeout(r, 0));
function session(echo = true) {
  const c = new FakeClient();
  c.echo = echo;
  const changed = [];
  const s = new BrokerSession('ws://127.0.0.1:9001/site/hall1', { connect: () => c, onBlock: (id, b) => changed.push([id, b]) });
  s.start();
  return { s, c, changed };
}
const P = 'site/hall1';

test('broker URL: the path is the prefix', () => {
  assert.deepEqual(parseBrokerUrl('ws://h:9001/site/hall1'), { url: 'ws://h:9001/mqtt', prefix: 'site/hall1' });
  assert.deepEqual(parseBrokerUrl('wss://h/t/', '/'), { url: 'wss://h/', prefix: 't' });
  for (const bad of ['ws://h:1/', 'ws://h:1/a/+', 'ws://h:1/a//b', 'mqtt://h:1/a', 'ws://h:1/$SYS'])
    assert.throws(() => parseBrokerUrl(bad), bad);
});

test('broker session: snapshot, order by (epoch, revision), removals, malformed', async () => {
  const recs = records('snapshot_s3_none.bin');
  assert.ok(recs.length >= 3);
  const [a, b, c] = recs;
  const { s, c: cl, changed } = session();
  cl.emit('connect');
  assert.equal(s.state, 'in_snapshot');
  assert.deepEqual(cl.subs, [`${P}/meta`, `${P}/blocks/#`, `${P}/sync/${s.name}`]);
  cl.msg(`${P}/meta`, readFileSync(join(dir, 'welcome.bin')));
  assert.ok(s.welcome);
  for (const r of recs) cl.msg(`${P}/blocks/${hex(r.id)}`, payload(r.rec, 10n, 5n));
  assert.equal(s.store.count, recs.length);
  await tick(); await tick();       // the echo of the sync token
  assert.equal(s.state, 'live');
  const tris = s.store.triangles;
  // same or older revision of the same epoch: ignored; an older epoch: ignored
  cl.msg(`${P}/blocks/${hex(a.id)}`, removal(a.id, 10n, 5n), false);
  cl.msg(`${P}/blocks/${hex(a.id)}`, removal(a.id, 10n, 4n), false);
  cl.msg(`${P}/blocks/${hex(a.id)}`, removal(a.id, 9n, 99n), false);
  assert.ok(s.store.blocks.has(a.id));
  // a newer epoch wins whatever its revision; a newer revision removes
  cl.msg(`${P}/blocks/${hex(a.id)}`, removal(a.id, 11n, 1n), false);
  assert.ok(!s.store.blocks.has(a.id));
  cl.msg(`${P}/blocks/${hex(b.id)}`, removal(b.id, 10n, 6n), false);
  assert.ok(!s.store.blocks.has(b.id));
  // an empty message removes; a record after it applies again
  cl.msg(`${P}/blocks/${hex(c.id)}`, Buffer.alloc(0), false);
  assert.ok(!s.store.blocks.has(c.id));
  cl.msg(`${P}/blocks/${hex(c.id)}`, payload(c.rec, 10n, 5n), false);
  assert.ok(s.store.blocks.has(c.id));
  assert.equal(s.counters.deltas, 3);
  assert.equal(s.counters.malformed, 0);
  // malformed: garbage, a record of another block, a bad topic, a non-WELCOME meta
  cl.msg(`${P}/blocks/${hex(c.id)}`, Buffer.from('garbage'), false);
  cl.msg(`${P}/blocks/${hex(c.id)}`, payload(a.rec, 12n, 1n), false);
  cl.msg(`${P}/blocks/${hex(c.id)}/x`, payload(c.rec, 12n, 1n), false);
  cl.msg(`${P}/meta`, payload(c.rec, 12n, 1n), false);
  assert.equal(s.counters.malformed, 4);
  assert.ok(s.store.blocks.has(c.id));
  const nA = recs.find((r) => r.id === a.id), nB = recs.find((r) => r.id === b.id);
  assert.equal(s.store.triangles, tris - nA.rec.readUInt32LE(20) - nB.rec.readUInt32LE(20));
  assert.ok(changed.length >= recs.length + 4);

  // a reconnect to a broker that has only c: the others are dropped at the end of its snapshot,
  // and a record at an old revision after a removal by absence applies
  cl.emit('close');
  assert.equal(s.state, 'reconnecting');
  cl.emit('connect');
  cl.msg(`${P}/blocks/${hex(c.id)}`, payload(c.rec, 10n, 5n));
  await tick(); await tick();
  assert.equal(s.state, 'live');
  assert.deepEqual([...s.store.blocks.keys()], [c.id]);
  const d = recs[3] || a;
  if (d !== a) {
    cl.msg(`${P}/blocks/${hex(d.id)}`, payload(d.rec, 10n, 5n), false);
    assert.ok(s.store.blocks.has(d.id));
  }
  s.stop();
  assert.equal(s.state, 'closed');
});

test('broker session: without the echo, 1 s of quiet ends the snapshot', async () => {
  const [a] = records('snapshot_s3_meshopt.bin');
  const { s, c } = session(false);
  c.emit('connect');
  c.msg(`${P}/blocks/${hex(a.id)}`, payload(a.rec, 1n, 1n));
  await tick();
  assert.equal(s.state, 'in_snapshot');
  await new Promise((r) => setTimeout(r, 1200));
  assert.equal(s.state, 'live');
  assert.equal(s.store.count, 1);
  s.stop();
});
