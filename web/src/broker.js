// The viewer reading the mesh from an MQTT broker (docs/broker.md) instead of a daemon's
// WebSocket: MQTT over WebSocket (Mosquitto's `protocol websockets` listener) with the `mqtt`
// package, which reconnects by itself. Topics under PREFIX: `meta` (retained WELCOME) and
// `blocks/<16 hex>` (retained DELTA of exactly that one record; an empty message = removed).
// A record replaces the held one if its epoch is newer, or the epoch is the same and its
// revision newer (as libfccmesh's broker reader does); an empty message clears the topic and
// what is held for it, as does a block's absence from a new snapshot. Payloads that do not decode, are not a
// DELTA of exactly one record of the block the topic names, or sit on another topic under
// blocks/, are skipped and counted (counters.malformed). The snapshot ends when our token comes
// back on PREFIX/sync/<name> (the broker sends the retained messages first), or after 1 s
// without messages when we may not publish there; blocks held from before a reconnect and
// not seen again by then were removed meanwhile. Same interface as Session (session.js) for
// main.js: store, state, welcome, seq, counters, start(), stop(). No DOM here.
import { TYPE, decodeMessage, ProtoError } from './decoder.js';
import { BlockStore } from './session.js';

// 'ws://host:port/site/hall1' -> {url: 'ws://host:port/mqtt', prefix: 'site/hall1'}
export function parseBrokerUrl(s, wsPath = '/mqtt') {
  const u = new URL(s);
  if (u.protocol !== 'ws:' && u.protocol !== 'wss:') throw new Error(`broker URL ${s}: want ws:// or wss://`);
  const prefix = decodeURIComponent(u.pathname).replace(/^\/+|\/+$/g, '');
  if (!prefix || /[+#\0]/.test(prefix) || prefix.startsWith('$') || prefix.split('/').some((l) => !l))
    throw new Error(`broker URL ${s}: the path is the topic prefix (no wildcards, no empty levels)`);
  return { url: `${u.protocol}//${u.host}${wsPath}`, prefix };
}

const HEX16 = /^[0-9a-f]{16}$/;
const SNAPSHOT_IDLE_MS = 1000;

function sameSpace(a, b) {
  return a.lattice === b.lattice && a.method === b.method && a.s === b.s && a.blockLog2 === b.blockLog2 &&
    a.R.every((x, i) => x === b.R[i]) && a.t.every((x, i) => x === b.t[i]);
}

export class BrokerSession {
  // url: ws[s]://host:port/PREFIX; opts: {connect (mqtt.connect), onBlock, onState, onWelcome,
  //   onLog, wsPath, username, password, reconnectMs}
  constructor(url, opts = {}) {
    this.o = { reconnectMs: 1000, ...opts };
    const p = parseBrokerUrl(url, opts.wsPath);
    this.url = p.url;
    this.prefix = p.prefix;
    this.name = `fccmesh-viewer-${Math.random().toString(16).slice(2, 10)}`;
    this.store = new BlockStore();
    this.held = new Map();       // block id -> {epoch, rev, gen}
    this.gen = 0;
    this.state = 'idle';         // idle, connecting, in_snapshot, live, reconnecting, closed
    this.welcome = null;
    this.epoch = null;
    this.seq = null;             // seq of the last applied record's DELTA
    this.daemonStats = {};       // no STATS over a broker
    this.latencyMs = null;
    this.counters = { connects: 0, snapshots: 0, deltas: 0, resyncs: 0, messages: 0, bytesIn: 0, errors: 0,
      malformed: 0, removals: 0 };
    this.lastError = '';
    this.client = null;
  }

  start() {
    this._setState('connecting');
    const c = this.o.connect(this.url, {
      clientId: this.name, clean: true, resubscribe: false, reconnectPeriod: this.o.reconnectMs,
      connectTimeout: 5000, protocolVersion: 4, username: this.o.username, password: this.o.password,
    });
    this.client = c;
    c.on('connect', () => this._connected());
    c.on('message', (topic, payload, packet) => this._message(topic, payload, packet));
    c.on('close', () => { clearTimeout(this._idle); if (this.state !== 'closed') this._setState('reconnecting'); });
    c.on('error', (e) => { this.counters.errors++; this.lastError = String(e?.message || e); this._log(`broker: ${this.lastError}`); });
  }

  stop() {
    clearTimeout(this._idle);
    this._setState('closed');
    if (this.client) this.client.end(true);
  }

  _setState(s) { if (this.state !== s) { this.state = s; this.o.onState?.(s, this); } }
  _log(m) { this.o.onLog?.(m); }

  _connected() {
    this.counters.connects++;
    this.gen++;
    this.synced = false;
    this._setState('in_snapshot');
    const p = this.prefix;
    this.token = `${Date.now().toString(16)}${Math.random().toString(16).slice(2, 10)}`.slice(0, 8);
    this.client.subscribe([`${p}/meta`, `${p}/blocks/#`, `${p}/sync/${this.name}`], { qos: 1 }, (err) => {
      if (err) { this._log(`subscribe: ${err.message || err}`); return; }
      this.client.publish(`${p}/sync/${this.name}`, this.token, { qos: 1, retain: false });
      this._armIdle();
    });
  }

  // without the echo (no publish rights on sync/): 1 s without messages ends the snapshot
  _armIdle() {
    clearTimeout(this._idle);
    if (!this.synced) this._idle = setTimeout(() => this._endSnapshot(), SNAPSHOT_IDLE_MS);
  }

  _endSnapshot() {
    if (this.synced) return;
    this.synced = true;
    clearTimeout(this._idle);
    for (const [id, h] of this.held) if (h.gen !== this.gen) { this._remove(id); this.held.delete(id); }
    this.counters.snapshots++;
    this._setState('live');
  }

  _remove(id) {
    if (!this.store.blocks.has(id)) return;
    this.counters.removals++;
    this.store.put(id, null, this.o.onBlock);
  }

  _malformed(why) {
    this.counters.malformed++;
    this._log(`skipped a broker message: ${why} (${this.counters.malformed} skipped)`);
  }

  _message(topic, payload, packet) {
    this.counters.messages++;
    this.counters.bytesIn += payload.length + topic.length;
    if (!this.synced) this._armIdle();
    const p = this.prefix;
    if (!topic.startsWith(`${p}/`)) return;
    const rest = topic.slice(p.length + 1);
    if (rest === 'meta') this._meta(payload);
    else if (rest.startsWith('blocks/')) this._block(rest.slice(7), payload, packet);
    else if (rest === `sync/${this.name}`) { if (payload.toString() === this.token) this._endSnapshot(); }
  }

  _meta(payload) {
    if (!payload.length) return;
    let w;
    try {
      w = decodeMessage(new Uint8Array(payload));
      if (w.type !== TYPE.WELCOME) throw new ProtoError(13, `${w.typeName} on meta`);
    } catch (e) { this._malformed(`meta: ${e.message}`); return; }
    if (this.welcome && !sameSpace(this.welcome, w)) {
      this._log(`meta from ${w.name} differs from ${this.welcome.name} (lattice, method or transform); kept the first`);
      return;
    }
    this.welcome = w;
    this.o.onWelcome?.(w, this);
  }

  _block(hex, payload, packet) {
    if (!HEX16.test(hex)) { this._malformed(`topic blocks/${hex}`); return; }
    const id = BigInt(`0x${hex}`);
    let h = this.held.get(id);
    if (!payload.length) {
      // the topic is cleared: whatever record comes next on it is the block's current one (a
      // broker that lost its store gets the daemon's records again at their old revisions)
      this.held.delete(id);
      this._remove(id);
      return;
    }
    let m;
    try {
      m = decodeMessage(new Uint8Array(payload));
      if (m.type !== TYPE.DELTA || m.blocks.length !== 1 || m.blocks[0].id !== id)
        throw new ProtoError(13, `not a DELTA of block ${hex} alone`);
    } catch (e) { this._malformed(`blocks/${hex}: ${e.message}`); return; }
    if (!h) this.held.set(id, h = { epoch: 0n, rev: 0n, gen: this.gen });
    h.gen = this.gen;
    const b = m.blocks[0];
    if (!(m.epoch > h.epoch || (m.epoch === h.epoch && b.revision > h.rev))) return;
    h.epoch = m.epoch;
    h.rev = b.revision;
    if (b.nt) this.store.put(id, b, this.o.onBlock);
    else this._remove(id);
    this.epoch = m.epoch;
    this.seq = m.seq;
    if (this.synced && !packet?.retain) this.counters.deltas++;
  }
}
