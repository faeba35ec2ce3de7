// The viewer in headless Chromium reading the mesh from a real Mosquitto (?mqtt=ws://...), fed by
// a real fccmeshd --publish; everything on free loopback ports, in a temp dir:
//   1. the page (opened while the scan runs) reaches LIVE over MQTT-over-WebSocket and shows
//      the WELCOME of PREFIX/meta;
//   2. once the scan has settled, it has drawn it, and its welded mesh (its PLY export) equals
//      fccmesh-cat's read directly from the daemon, triangle for triangle; nothing was skipped;
//   3. injected messages: three malformed ones (garbage on a block topic, a non-hex block
//      topic, garbage on meta) are skipped and counted; an older record of a block (same
//      epoch, lower revision) is ignored; an empty retained message and a newer removal record
//      remove their blocks; the page then equals fccmesh-cat reading the broker;
//   4. the broker is killed (the page leaves LIVE) and restarted empty on the same ports: the
//      daemon republishes, the page reconnects and again equals the daemon's mesh.
// Usage: node viewer_broker_chromium.mjs --daemon fccmeshd --cat fccmesh-cat --web-root BUILD/viewer
//        [--mosquitto /usr/sbin/mosquitto] [--source URI]
// Exit 0 pass, 1 fail, 77 (ctest SKIP_RETURN_CODE) when chromium or mosquitto is missing.
import { spawn } from 'node:child_process';
import { existsSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { createConnection, createServer } from 'node:net';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

const args = Object.fromEntries(process.argv.slice(2).reduce((a, v, i, all) => {
  if (v.startsWith('--')) a.push([v.slice(2), all[i + 1]]);
  return a;
}, []));
const CHROMIUM = process.env.FCCMESH_CHROMIUM || '/usr/bin/chromium';
const MOSQUITTO = args.mosquitto || '/usr/sbin/mosquitto';
for (const [what, p] of [['chromium', CHROMIUM], ['mosquitto', MOSQUITTO]]) {
  if (!existsSync(p)) { console.log(`SKIP: ${what} (${p}) not installed`); process.exit(77); }
}
const puppeteer = (await import('puppeteer-core')).default;
const mqtt = (await import('mqtt')).default;

const t0 = Date.now();
const log = (m) => console.log(`[${((Date.now() - t0) / 1000).toFixed(1)}s] ${m}`);
let failures = 0;
const check = (ok, what) => { log(`${ok ? 'ok  ' : 'FAIL'} ${what}`); if (!ok) failures++; return ok; };
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

function freePort() {
  return new Promise((res, rej) => {
    const s = createServer();
    s.listen(0, '127.0.0.1', () => { const p = s.address().port; s.close(() => res(p)); });
    s.on('error', rej);
  });
}
const canConnect = (port) => new Promise((res) => {
  const c = createConnection({ host: '127.0.0.1', port });
  c.on('connect', () => { c.destroy(); res(true); });
  c.on('error', () => res(false));
});
async function waitPort(port, ms) {
  for (const until = Date.now() + ms; Date.now() < until; await sleep(100)) if (await canConnect(port)) return true;
  return false;
}
function run(cmd, argv, ms) {
  return new Promise((res) => {
    const p = spawn(cmd, argv, { stdio: ['ignore', 'ignore', 'inherit'] });
    const timer = setTimeout(() => p.kill('SIGKILL'), ms);
    p.on('exit', (code) => { clearTimeout(timer); res(code); });
  });
}
function proc(cmd, argv) {
  const p = spawn(cmd, argv, { stdio: ['ignore', 'ignore', 'inherit'] });
  p.exited = new Promise((res) => p.on('exit', (code, sig) => res({ code, sig })));
  return p;
}
async function stopProc(p, sig = 'SIGTERM') {
  if (!p || p.exitCode !== null || p.signalCode !== null) return;
  p.kill(sig);
  const t = setTimeout(() => p.kill('SIGKILL'), 5000);
  await p.exited;
  clearTimeout(t);
}
// bounded waits stretch by FCCMESH_TEST_SLOW (x3 under FCCMESH_SANITIZED), as the C tests' do
const SLOW = Math.max(1, Number(process.env.FCCMESH_TEST_SLOW) || 1) * (process.env.FCCMESH_SANITIZED === '1' ? 3 : 1);
async function waitFor(page, fn, what, timeoutMs, arg) {
  const until = Date.now() + timeoutMs * SLOW;
  let last;
  while (Date.now() < until) {
    last = await page.evaluate(fn, arg).catch((e) => ({ error: String(e) }));
    if (last && last.ok) return last;
    await sleep(150);
  }
  log(`timed out waiting for ${what}: ${JSON.stringify(last)}`);
  return last || {};
}

// A binary PLY (ours or fccmesh-cat's) -> its triangles as sorted strings of vertex bit
// patterns, each rotated to start at its smallest vertex (orientation kept): equal for two
// meshes with the same triangles whatever the vertex and face order.
function plyTriangles(buf) {
  const end = buf.indexOf('end_header\n');
  const head = buf.toString('latin1', 0, end);
  const nv = +/element vertex (\d+)/.exec(head)[1], nt = +/element face (\d+)/.exec(head)[1];
  let o = end + 11;
  const v = [];
  for (let i = 0; i < nv; i++, o += 12) v.push(`${buf.readUInt32LE(o)}:${buf.readUInt32LE(o + 4)}:${buf.readUInt32LE(o + 8)}`);
  const t = [];
  for (let i = 0; i < nt; i++, o += 13) {
    const q = [v[buf.readUInt32LE(o + 1)], v[buf.readUInt32LE(o + 5)], v[buf.readUInt32LE(o + 9)]];
    const k = q.indexOf([...q].sort()[0]);
    t.push(`${q[k]} ${q[(k + 1) % 3]} ${q[(k + 2) % 3]}`);
  }
  return t.sort();
}
const sameTriangles = (a, b) => a.length === b.length && a.every((x, i) => x === b[i]);
async function catMesh(addr, file) {
  const rc = await run(args.cat, ['--connect', addr, '--out', file, '--exit-when-idle', '1'], 30000);
  return rc === 0 ? plyTriangles(readFileSync(file)) : null;
}
const pageMesh = async (page) => plyTriangles(Buffer.from(await page.evaluate(() => window.fccmesh.plyBase64()), 'base64'));
// waits until the page's mesh equals want (it may still be catching up)
async function pageEquals(page, want, ms) {
  let got = [];
  for (const until = Date.now() + ms; Date.now() < until; await sleep(300)) {
    got = await pageMesh(page);
    if (want && sameTriangles(got, want)) return { ok: true, n: got.length };
  }
  return { ok: false, n: got.length };
}

const dir = mkdtempSync(join(tmpdir(), 'fccmesh-viewer-broker-'));
const [mqttPort, wsPort, tcpPort, httpPort] = [await freePort(), await freePort(), await freePort(), await freePort()];
const PREFIX = 't';
// Debian's mosquitto 2.0 will not start with only a websockets listener; it ignores the bind
// address of one (it listens on all interfaces: we only ever connect to 127.0.0.1).
writeFileSync(join(dir, 'mosquitto.conf'), [
  '# generated by the fccmesh viewer broker test',
  `listener ${mqttPort} 127.0.0.1`,
  `listener ${wsPort}`, 'protocol websockets',
  `log_dest file ${join(dir, 'mosquitto.log')}`, 'allow_anonymous true', 'max_queued_messages 200000', 'max_inflight_messages 0', 'persistence false',
  ...(process.getuid?.() === 0 ? ['user root'] : []), ''].join('\n'));
const startBroker = () => proc(MOSQUITTO, ['-c', join(dir, 'mosquitto.conf')]);
const SOURCE = args.source || 'sim:scene=torus,mode=slices,fps=0';
let broker = null, daemon = null, browser = null, inject = null;
try {
  broker = startBroker();
  if (!check(await waitPort(mqttPort, 10000) && await waitPort(wsPort, 5000), `mosquitto up on ${mqttPort} (ws ${wsPort})`)) throw new Error('no broker');
  daemon = proc(args.daemon, ['--source', SOURCE, '--listen', `tcp://127.0.0.1:${tcpPort}`,
    '--http', `127.0.0.1:${httpPort}`, '--web-root', args['web-root'], '--log-level', 'warn',
    '--publish', `mqtt://127.0.0.1:${mqttPort}/${PREFIX}`, '--publish-id', 'viewer-test']);
  if (!check(await waitPort(httpPort, 10000), 'fccmeshd up')) throw new Error('no daemon');
  browser = await puppeteer.launch({
    executablePath: CHROMIUM, headless: true, userDataDir: join(dir, 'chromium'),
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      '--use-gl=swiftshader', '--enable-unsafe-swiftshader', '--window-size=1000,700'],
    defaultViewport: { width: 1000, height: 700 },
  });
  const page = await browser.newPage();
  page.on('pageerror', (e) => log(`page error: ${e.message}`));
  page.on('console', (m) => { if (m.type() === 'error') log(`console: ${m.text()}`); });
  await page.goto(`http://127.0.0.1:${httpPort}/?mqtt=ws://127.0.0.1:${wsPort}/${PREFIX}`, { waitUntil: 'load', timeout: 10000 });

  // 1. LIVE over the broker, WELCOME from PREFIX/meta
  const live = await waitFor(page, () => {
    const f = window.fccmesh;
    return f && { ok: f.source === 'mqtt' && f.state === 'live' && f.triangles > 0 && !!f.welcome, state: f.state, tris: f.triangles, welcome: f.welcome };
  }, 'LIVE over the broker', 20000);
  check(live.ok, `page LIVE over mqtt with ${live.tris} triangles, WELCOME ${live.welcome?.method} on ${live.welcome?.lattice}`);

  // 2. settled: the page's mesh equals the daemon's (fccmesh-cat over the socket)
  const settled = await waitFor(page, () => {
    const f = window.fccmesh, now = Date.now();
    const s = (window.__settle ||= { tris: -1, at: now });
    if (f.triangles !== s.tris || f.counters.messages !== s.msgs) Object.assign(s, { tris: f.triangles, msgs: f.counters.messages, at: now });
    return { ok: f.state === 'live' && now - s.at > 1500, tris: f.triangles };
  }, 'the scan to settle', 60000);
  check(settled.ok, `page settled at ${settled.tris} triangles`);
  // (a loaded machine may stall the scan past the settle time: then take the daemon's mesh again)
  let direct = null, eq1 = { ok: false };
  for (let i = 0; i < 4 && !eq1.ok; i++) {
    direct = await catMesh(`tcp://127.0.0.1:${tcpPort}`, join(dir, 'direct.ply'));
    eq1 = await pageEquals(page, direct, 8000);
  }
  check(direct && direct.length > 1000, `fccmesh-cat from the daemon: ${direct?.length} triangles`);
  check(eq1.ok, `page mesh (${eq1.n} triangles) == the daemon's (${direct?.length}), exact`);
  const drawn = await waitFor(page, () => ({ ok: window.fccmesh.drawnTriangles === window.fccmesh.triangles && window.fccmesh.framesDrawn > 0,
    drawn: window.fccmesh.drawnTriangles, meshes: window.fccmesh.drawnBlocks }), 'a frame drawn', 5000);
  check(drawn.ok, `drawn: ${drawn.drawn} triangles in ${drawn.meshes} block meshes`);
  const k1 = await page.evaluate(() => window.fccmesh.counters);
  check(k1.malformed === 0, `nothing skipped (${k1.malformed} malformed)`);

  // 3. injected messages, through a plain MQTT client on the TCP listener
  inject = await mqtt.connectAsync(`mqtt://127.0.0.1:${mqttPort}`, { clientId: 'fccmesh-viewer-test-inject', reconnectPeriod: 0 });
  const held = new Map();   // hex id -> current retained payload
  inject.on('message', (topic, payload) => { if (payload.length) held.set(topic.split('/').pop(), Buffer.from(payload)); });
  await inject.subscribeAsync(`${PREFIX}/blocks/+`, { qos: 1 });
  for (let i = 0; i < 50 && held.size < (await page.evaluate(() => window.fccmesh.blocks)); i++) await sleep(100);
  await inject.unsubscribeAsync(`${PREFIX}/blocks/+`);
  const ids = [...held.keys()].sort();
  check(ids.length >= 3, `${ids.length} retained blocks on the broker`);
  const [idA, idB, idC] = ids;
  const before = await page.evaluate(() => ({ tris: window.fccmesh.triangles, blocks: window.fccmesh.blocks, msgs: window.fccmesh.counters.messages }));
  // A removal record (nt = 0) for block id at revision rev, in the DELTA head of payload p
  const removalRecord = (p, hex, rev) => {
    const out = Buffer.alloc(16 + 28 + 44);
    p.copy(out, 0, 0, 16 + 24);             // header, epoch, base_seq, seq
    out.writeUInt32LE(28 + 44, 8);          // payload length
    out.writeUInt32LE(1, 16 + 24);          // one record
    out.writeBigUInt64LE(BigInt(`0x${hex}`), 44);
    out.writeBigUInt64LE(rev, 52);
    return out;
  };
  const revOf = (p) => p.readBigUInt64LE(16 + 28 + 8);
  const pub = (t, p, retain) => inject.publishAsync(`${PREFIX}/${t}`, p, { qos: 1, retain });
  await pub(`blocks/${idA}`, Buffer.from('not a protocol message'), false);
  await pub('blocks/not-a-block-id', held.get(idA), false);
  await pub('meta', Buffer.from([0x46, 0x43, 0x43, 0x4d, 1, 2]), false);
  await pub(`blocks/${idA}`, removalRecord(held.get(idA), idA, revOf(held.get(idA)) - 1n), false);  // older: ignored
  await pub(`blocks/${idB}`, Buffer.alloc(0), true);                                                 // removed
  await pub(`blocks/${idC}`, removalRecord(held.get(idC), idC, revOf(held.get(idC)) + 1n), true);   // newer removal
  const after = await waitFor(page, (b) => {
    const f = window.fccmesh;
    const shown = document.getElementById('s-malformed').textContent;
    return { ok: f.counters.messages >= b.msgs + 6 && shown === String(f.counters.malformed), msgs: f.counters.messages - b.msgs, malformed: f.counters.malformed,
      blocks: f.blocks, tris: f.triangles, log: document.getElementById('log').textContent,
      shown };
  }, 'the injected messages', 10000, before);
  check(after.malformed === 3 && after.shown === '3', `3 malformed messages skipped and shown (${after.malformed}, panel '${after.shown}': ${after.log})`);
  check(after.blocks === before.blocks - 2, `the empty message and the newer removal record removed 2 blocks (${before.blocks} -> ${after.blocks}); the older record did not`);
  const viaBroker = await catMesh(`mqtt://127.0.0.1:${mqttPort}/${PREFIX}`, join(dir, 'broker.ply'));
  const eq2 = await pageEquals(page, viaBroker, 5000);
  check(eq2.ok && viaBroker.length < direct.length, `page mesh (${eq2.n} triangles) == fccmesh-cat from the broker (${viaBroker?.length})`);
  // the newer record (ours, with the block's own triangles) brings block C back
  const restore = Buffer.from(held.get(idC));
  restore.writeBigUInt64LE(revOf(restore) + 2n, 16 + 28 + 8);
  await pub(`blocks/${idC}`, restore, true);
  const back1 = await waitFor(page, (n) => ({ ok: window.fccmesh.blocks === n, blocks: window.fccmesh.blocks }), 'block C back', 5000, before.blocks - 1);
  check(back1.ok, `a newer record restored a removed block (${back1.blocks} blocks)`);
  await inject.endAsync();
  inject = null;

  // 4. the broker dies and comes back empty: the daemon republishes, the page reconnects
  const k2 = await page.evaluate(() => window.fccmesh.counters);
  await stopProc(broker, 'SIGKILL');
  const down = await waitFor(page, () => ({ ok: window.fccmesh.state !== 'live', state: window.fccmesh.state }), 'not LIVE without the broker', 10000);
  check(down.ok, `without the broker the page shows '${down.state}'`);
  broker = startBroker();
  check(await waitPort(mqttPort, 10000), 'mosquitto restarted on the same ports');
  const back = await waitFor(page, (c) => {
    const f = window.fccmesh;
    return { ok: f.state === 'live' && f.counters.connects > c.connects && f.counters.snapshots > c.snapshots,
      state: f.state, connects: f.counters.connects, tris: f.triangles };
  }, 'reconnect', 30000, k2);
  check(back.ok, `reconnected (${back.connects} connects), LIVE with ${back.tris} triangles`);
  const eq3 = await pageEquals(page, direct, 20000);
  check(eq3.ok, `after the broker restart the page mesh (${eq3.n} triangles) == the daemon's again (${direct?.length})`);
} catch (e) {
  check(false, `harness error: ${e.stack || e}`);
} finally {
  if (failures && existsSync(join(dir, 'mosquitto.log')))
    console.log(`mosquitto.log (end):\n${readFileSync(join(dir, 'mosquitto.log'), 'utf8').split('\n').slice(-30).join('\n')}`);
  if (inject) await inject.endAsync(true).catch(() => {});
  if (browser) await browser.close().catch(() => {});
  await stopProc(daemon);
  await stopProc(broker);
  rmSync(dir, { recursive: true, force: true });
}
console.log(`${failures ? 0 : 1} passed, ${failures ? 1 : 0} failed`);
process.exit(failures ? 1 : 0);
