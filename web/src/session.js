// The viewer's protocol session over one WebSocket, with automatic reconnect (docs/protocol.md
// section 6): HELLO -> WELCOME -> SNAPSHOT BEGIN..END -> LIVE deltas; a gap (epoch or base_seq
// not what we hold) -> RESYNC and ignore deltas until the next snapshot; header sequence
// checked (E_SEQ). The block store applies per-block replace guarded by revision, with
// tombstones for removals, and reports every changed block to onBlock(id, block|null).
// No DOM here except WebSocket, so the same code runs under node's test runner.
import {
  TYPE, FLAG_BEGIN, FLAG_END, CODING, decodeMessage, encodeHello, encodeResync, encodeStatsRequest,
  encodePing, meshoptAvailable, ProtoError, errName,
} from './decoder.js';

export class BlockStore {
  constructor() { this.blocks = new Map(); this.revs = new Map(); this.triangles = 0; }
  clear(onBlock) {
    for (const id of this.blocks.keys()) onBlock?.(id, null);
    this.blocks.clear(); this.revs.clear(); this.triangles = 0;
  }
  // Returns true when the record changed the store.
  apply(b, onBlock) {
    const held = this.revs.get(b.id);
    if (held !== undefined && b.revision <= held) return false;
    this.revs.set(b.id, b.revision);
    this.put(b.id, b.nt ? b : null, onBlock);
    return true;
  }
  // Unconditional replace (b) or removal (null), for callers that order records themselves.
  put(id, b, onBlock) {
    const old = this.blocks.get(id);
    if (old) this.triangles -= old.nt;
    if (b) { this.blocks.set(id, b); this.triangles += b.nt; }
    else this.blocks.delete(id);
    if (old || b) onBlock?.(id, b);
  }
  get count() { return this.blocks.size; }
}

export class Session {
  // url: ws://host/ws; opts: {token, WebSocketImpl, onBlock, onState, onWelcome, onStats, onLog,
  //   reconnectMin, reconnectMax, statsEvery, pingEvery}
  constructor(url, opts = {}) {
    this.url = url;
    this.o = { reconnectMin: 250, reconnectMax: 4000, statsEvery: 1000, pingEvery: 1000, ...opts };
    this.WS = opts.WebSocketImpl || globalThis.WebSocket;
    this.store = new BlockStore();
    this.state = 'idle';       // idle, connecting, hello_sent, wait_snapshot, in_snapshot, live, resyncing, closed
    this.welcome = null;
    this.epoch = null;
    this.seq = null;           // delta sequence held
    this.daemonStats = {};
    this.counters = { connects: 0, snapshots: 0, deltas: 0, resyncs: 0, messages: 0, bytesIn: 0, errors: 0 };
    this.lastError = '';
    this.latencyMs = null;
    this.backoff = this.o.reconnectMin;
    this.stopped = false;
    this.ws = null;
  }

  start() { this.stopped = false; this._connect(); }
  stop() {
    this.stopped = true;
    clearTimeout(this._retry);
    this._clearTimers();
    if (this.ws) { try { this.ws.close(1000); } catch (e) { /* closing anyway */ } }
    this._setState('closed');
  }

  _setState(s) { if (this.state !== s) { this.state = s; this.o.onState?.(s, this); } }
  _log(m) { this.o.onLog?.(m); }
  _clearTimers() { clearInterval(this._statsTimer); clearInterval(this._pingTimer); }

  _send(bytesFn) {
    if (!this.ws || this.ws.readyState !== 1) return;
    this.ws.send(bytesFn(this.outSeq));
    this.outSeq = (this.outSeq + 1) >>> 0;
  }

  _connect() {
    if (this.stopped) return;
    this._setState('connecting');
    let ws;
    try { ws = new this.WS(this.url, 'fccmesh'); } catch (e) { this._scheduleReconnect(String(e)); return; }
    ws.binaryType = 'arraybuffer';
    this.ws = ws;
    this.outSeq = 0;
    this.inSeq = 0;
    ws.onopen = () => {
      this.counters.connects++;
      let codings = 1 << CODING.RAW | 1 << CODING.ZSTD | 1 << CODING.DELTA;
      if (meshoptAvailable()) codings |= 1 << CODING.MESHOPT;
      this._send((s) => encodeHello(s, { codings, token: this.o.token || '', name: 'fccmesh-viewer' }));
      this._setState('hello_sent');
    };
    ws.onmessage = (ev) => {
      if (typeof ev.data === 'string') { this._fatal(new ProtoError(14, 'text frame')); return; }
      this.counters.bytesIn += ev.data.byteLength;
      let msg;
      try {
        msg = decodeMessage(new Uint8Array(ev.data));
        if (msg.seq32 !== this.inSeq) throw new ProtoError(16, `header seq ${msg.seq32}, want ${this.inSeq}`);
        this.inSeq = (this.inSeq + 1) >>> 0;
        this._handle(msg);
      } catch (e) {
        this._fatal(e);
      }
    };
    ws.onerror = () => { /* onclose follows */ };
    ws.onclose = (ev) => {
      this._clearTimers();
      if (this.ws === ws) this.ws = null;
      this._scheduleReconnect(ev && ev.code ? `closed (${ev.code}${ev.reason ? ' ' + ev.reason : ''})` : 'closed');
    };
  }

  _fatal(e) {
    this.counters.errors++;
    this.lastError = e instanceof ProtoError ? `${e.errName}: ${e.message}` : String(e);
    this._log(`protocol error: ${this.lastError}`);
    if (this.ws) { try { this.ws.close(1002); } catch (x) { /* gone */ } }
  }

  _scheduleReconnect(why) {
    if (this.stopped) return;
    this._setState('reconnecting');
    this._log(`connection ${why}; retrying in ${this.backoff} ms`);
    clearTimeout(this._retry);
    this._retry = setTimeout(() => this._connect(), this.backoff);
    this.backoff = Math.min(this.backoff * 2, this.o.reconnectMax);
  }

  _handle(m) {
    this.counters.messages++;
    const st = this.state;
    if (st === 'hello_sent' && !(m.type === TYPE.WELCOME || m.type === TYPE.ERROR || m.type === TYPE.BYE))
      throw new ProtoError(14, `${m.typeName} before WELCOME`);
    switch (m.type) {
      case TYPE.WELCOME:
        if (st !== 'hello_sent') throw new ProtoError(14, 'second WELCOME');
        this.welcome = m;
        this.backoff = this.o.reconnectMin;
        this.lastError = '';
        this._setState('wait_snapshot');
        this.o.onWelcome?.(m, this);
        this._statsTimer = setInterval(() => this._send(encodeStatsRequest), this.o.statsEvery);
        this._pingTimer = setInterval(() => this._ping(), this.o.pingEvery);
        this._send(encodeStatsRequest);
        this._ping();
        break;
      case TYPE.SNAPSHOT:
        if (m.flags & FLAG_BEGIN) {
          this.store.clear(this.o.onBlock);
          this._setState('in_snapshot');
        } else if (st !== 'in_snapshot') {
          throw new ProtoError(14, 'SNAPSHOT part without BEGIN');
        }
        for (const b of m.blocks) this.store.apply(b, this.o.onBlock);
        if (m.flags & FLAG_END) {
          this.epoch = m.epoch;
          this.seq = m.seq;
          this.counters.snapshots++;
          this._setState('live');
        }
        break;
      case TYPE.DELTA:
        if (st === 'resyncing') return;       // ignored until the next snapshot
        if (st !== 'live') throw new ProtoError(14, `DELTA in state ${st}`);
        if (m.epoch !== this.epoch || m.baseSeq !== this.seq) {
          this.counters.resyncs++;
          this._log(`gap: delta ${m.baseSeq}->${m.seq} (epoch ${m.epoch}) on ${this.seq} (epoch ${this.epoch}); resync`);
          this._send((s) => encodeResync(s, this.epoch ?? 0n, this.seq ?? 0n));
          this._setState('resyncing');
          return;
        }
        for (const b of m.blocks) this.store.apply(b, this.o.onBlock);
        this.seq = m.seq;
        this.counters.deltas++;
        this.o.onDelta?.(m, this);
        break;
      case TYPE.STATS:
        Object.assign(this.daemonStats, m.stats);
        this.o.onStats?.(this.daemonStats, this);
        break;
      case TYPE.PING:
        this._send((s) => { const p = encodePing(s, m.nonce, m.timeNs); p[5] = TYPE.PONG; return p; });
        break;
      case TYPE.PONG: {
        const sent = this._pings?.get(m.nonce);
        if (sent !== undefined) { this.latencyMs = now() - sent; this._pings.delete(m.nonce); }
        break;
      }
      case TYPE.ERROR:
        this.lastError = `server ERROR ${errName(m.code)}: ${m.text}`;
        this._log(this.lastError);
        break;
      case TYPE.BYE:
        this._log(`server BYE ${m.code}: ${m.text}`);
        break;
      default:
        throw new ProtoError(14, `unexpected ${m.typeName}`);
    }
  }

  _ping() {
    this._pings ||= new Map();
    this._nonce = (this._nonce || 0n) + 1n;
    if (this._pings.size > 16) this._pings.clear();
    this._pings.set(this._nonce, now());
    const n = this._nonce;
    this._send((s) => encodePing(s, n, BigInt(Math.round(now() * 1e6))));
  }
}

const now = () => (globalThis.performance ? performance.now() : Date.now());
