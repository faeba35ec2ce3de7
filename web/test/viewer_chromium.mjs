// The viewer in real headless Chromium (Debian's /usr/bin/chromium, driven by puppeteer-core)
// against a real fccmeshd on the simulated sensor with --http on free loopback ports:
//   1. the page connects (WELCOME: method and lattice shown) and reaches LIVE;
//   2. it renders a non-empty frame: pixels of a screenshot differ from the background;
//   3. once the scan has settled, its triangle and block counts equal the daemon's STATS
//      (same delta seq);
//   4. killing the daemon shows a reconnecting state; a restarted daemon (same ports, new
//      epoch) is reconnected to and resynced: the page is LIVE again at the new daemon's seq with
//      the same triangle count as its STATS.
// Usage: node viewer_chromium.mjs --daemon BUILD/bin/fccmeshd --web-root BUILD/viewer [--screenshot OUT.png] [--source URI]
// Exit 0 pass, 1 fail, 77 (ctest SKIP_RETURN_CODE) when chromium is not installed.
import { spawn } from 'node:child_process';
import { existsSync, mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { createServer } from 'node:net';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { inflateSync } from 'node:zlib';

const args = Object.fromEntries(process.argv.slice(2).reduce((a, v, i, all) => {
  if (v.startsWith('--')) a.push([v.slice(2), all[i + 1]]);
  return a;
}, []));
const CHROMIUM = process.env.FCCMESH_CHROMIUM || '/usr/bin/chromium';
if (!existsSync(CHROMIUM)) {
  console.log(`SKIP: ${CHROMIUM} not installed (scripts/bootstrap installs Debian's chromium)`);
  process.exit(77);
}
const puppeteer = (await import('puppeteer-core')).default;

const t0 = Date.now();
const log = (m) => console.log(`[${((Date.now() - t0) / 1000).toFixed(1)}s] ${m}`);
let failures = 0;
const check = (ok, what) => { log(`${ok ? 'ok  ' : 'FAIL'} ${what}`); if (!ok) failures++; return ok; };

function freePort() {
  return new Promise((res, rej) => {
    const s = createServer();
    s.listen(0, '127.0.0.1', () => { const p = s.address().port; s.close(() => res(p)); });
    s.on('error', rej);
  });
}

const tcpPort = await freePort();
const httpPort = await freePort();
const SOURCE = args.source || 'sim:scene=torus,mode=slices,fps=60';
let daemon = null;
function startDaemon() {
  const d = spawn(args.daemon, ['--source', SOURCE, '--listen', `tcp://127.0.0.1:${tcpPort}`,
    '--http', `127.0.0.1:${httpPort}`, '--web-root', args['web-root'], '--stats-interval', '0.5',
    '--log-level', 'warn'], { stdio: ['ignore', 'inherit', 'inherit'] });
  d.exited = new Promise((res) => d.on('exit', (code, sig) => res({ code, sig })));
  return d;
}

// bounded waits stretch by FCCMESH_TEST_SLOW (x3 under FCCMESH_SANITIZED), as the C tests' do
const SLOW = Math.max(1, Number(process.env.FCCMESH_TEST_SLOW) || 1) * (process.env.FCCMESH_SANITIZED === '1' ? 3 : 1);
async function waitFor(page, fn, what, timeoutMs, arg) {
  const until = Date.now() + timeoutMs * SLOW;
  let last;
  while (Date.now() < until) {
    last = await page.evaluate(fn, arg).catch((e) => ({ error: String(e) }));
    if (last && last.ok) return last;
    await new Promise((r) => setTimeout(r, 150));
  }
  log(`timed out waiting for ${what}: ${JSON.stringify(last)}`);
  return last || {};
}

// Non-background pixels of a PNG screenshot (decoded here: 8-bit RGB/RGBA, no interlace).
function countForeground(png, bg) {
  let o = 8, w = 0, h = 0, ctype = 0;
  const idat = [];
  while (o < png.length) {
    const len = png.readUInt32BE(o), type = png.toString('ascii', o + 4, o + 8);
    const data = png.subarray(o + 8, o + 8 + len);
    if (type === 'IHDR') { w = data.readUInt32BE(0); h = data.readUInt32BE(4); ctype = data[9]; }
    if (type === 'IDAT') idat.push(data);
    o += 12 + len;
  }
  const bpp = ctype === 6 ? 4 : 3;
  const raw = inflateSync(Buffer.concat(idat));
  const stride = w * bpp, img = Buffer.alloc(h * stride);
  for (let y = 0; y < h; y++) {
    const f = raw[y * (stride + 1)], src = raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1));
    const out = img.subarray(y * stride, (y + 1) * stride), prev = y ? img.subarray((y - 1) * stride, y * stride) : null;
    for (let x = 0; x < stride; x++) {
      const a = x >= bpp ? out[x - bpp] : 0, b = prev ? prev[x] : 0, c = prev && x >= bpp ? prev[x - bpp] : 0;
      let v = src[x];
      if (f === 1) v += a; else if (f === 2) v += b; else if (f === 3) v += (a + b) >> 1;
      else if (f === 4) { const p = a + b - c, pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c); v += pa <= pb && pa <= pc ? a : pb <= pc ? b : c; }
      out[x] = v & 255;
    }
  }
  let n = 0;
  for (let i = 0; i < w * h; i++) {
    const r = img[i * bpp], g = img[i * bpp + 1], b = img[i * bpp + 2];
    if (Math.abs(r - bg[0]) + Math.abs(g - bg[1]) + Math.abs(b - bg[2]) > 30) n++;
  }
  return { n, total: w * h };
}

const userDir = mkdtempSync(join(tmpdir(), 'fccmesh-chromium-'));
let browser = null;
try {
  daemon = startDaemon();
  browser = await puppeteer.launch({
    executablePath: CHROMIUM,
    headless: true,
    userDataDir: userDir,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      '--use-gl=swiftshader', '--enable-unsafe-swiftshader', '--window-size=1000,700'],
    defaultViewport: { width: 1000, height: 700 },
  });
  const page = await browser.newPage();
  page.on('pageerror', (e) => log(`page error: ${e.message}`));
  page.on('console', (m) => { if (m.type() === 'error') log(`console: ${m.text()}`); });
  // the daemon may need a moment to bind: retry the first load
  for (let i = 0; i < 50; i++) {
    try { await page.goto(`http://127.0.0.1:${httpPort}/`, { waitUntil: 'load', timeout: 5000 }); break; }
    catch (e) { await new Promise((r) => setTimeout(r, 200)); }
  }

  // 1. connects
  const live = await waitFor(page, () => {
    const f = window.fccmesh;
    return f && { ok: f.state === 'live' && f.triangles > 0, state: f.state, tris: f.triangles, welcome: f.welcome };
  }, 'LIVE with triangles', 20000);
  check(live.ok, `page LIVE with ${live.tris} triangles`);
  check(live.welcome && live.welcome.method === 'delaunay' && live.welcome.lattice === 'fcc',
    `WELCOME shown: method ${live.welcome?.method}, lattice ${live.welcome?.lattice}, coding ${live.welcome?.coding}`);
  const shown = await page.evaluate(() => [document.getElementById('method').textContent, document.getElementById('lattice').textContent]);
  check(shown[0] === 'delaunay' && shown[1] === 'fcc', `panel shows method/lattice: ${shown.join(' / ')}`);

  // 3. settles to the daemon's STATS (the slice scan finishes, then the mesh is static)
  const same = await waitFor(page, () => {
    const f = window.fccmesh, d = f.daemonStats;
    return { ok: f.state === 'live' && d.triangles > 0 && String(d.seq) === f.seq && d.triangles === f.triangles && d.blocks === f.blocks,
      tris: f.triangles, dtris: d.triangles, blocks: f.blocks, dblocks: d.blocks, seq: f.seq, dseq: d.seq };
  }, 'page == daemon STATS', 30000);
  check(same.ok, `triangles ${same.tris} == daemon STATS ${same.dtris}, blocks ${same.blocks} == ${same.dblocks}, seq ${same.seq} == ${same.dseq}`);

  // 2. a non-empty frame, by pixels
  await page.evaluate(() => window.fccmesh.fitView());
  await new Promise((r) => setTimeout(r, 400));
  const drawn = await page.evaluate(() => ({ frames: window.fccmesh.framesDrawn, tris: window.fccmesh.drawnTriangles }));
  const shot = Buffer.from(await page.screenshot({ type: 'png' }));
  if (args.screenshot) writeFileSync(args.screenshot, shot);
  // the panel is in the top-left corner; the background colour is the scene's clear colour
  const fg = countForeground(shot, [0x1b, 0x1f, 0x24]);
  check(drawn.frames > 0 && drawn.tris > 0, `${drawn.frames} frames drawn, last with ${drawn.tris} triangles`);
  check(fg.n > fg.total * 0.05, `screenshot: ${fg.n} of ${fg.total} pixels are not background (panel + mesh)`);
  // the mesh alone: the right two thirds of the view hold no panel
  // the WebGL canvas's pixels that are not the clear colour
  const meshPixels = () => page.evaluate(() => {
    const c = document.getElementById('view');
    const g = c.getContext('webgl2') || c.getContext('webgl');
    const w = c.width, h = c.height, px = new Uint8Array(w * h * 4);
    g.readPixels(0, 0, w, h, g.RGBA, g.UNSIGNED_BYTE, px);
    let n = 0;
    for (let i = 0; i < w * h; i++) if (Math.abs(px[4 * i] - 0x1b) + Math.abs(px[4 * i + 1] - 0x1f) + Math.abs(px[4 * i + 2] - 0x24) > 30) n++;
    return { n, total: w * h };
  });
  const canvasFg = await meshPixels();
  check(canvasFg.n > canvasFg.total * 0.02, `WebGL canvas: ${canvasFg.n} of ${canvasFg.total} pixels are mesh`);

  // 3b. a scan with fill (--expect-fill): fill records drawn translucent, the toggle hides them
  if (args['expect-fill']) {
    const pixels = async () => (await meshPixels()).n;
    const fill = await page.evaluate(() => ({ fill: window.fccmesh.fillTriangles, dfill: window.fccmesh.daemonStats.triangles_fill,
      dmeas: window.fccmesh.daemonStats.triangles_measured, drawn: window.fccmesh.fillDrawn, shown: window.fccmesh.showFill,
      panel: document.getElementById('s-fill').textContent }));
    check(fill.fill > 0 && fill.fill === fill.dfill, `fill triangles ${fill.fill} == daemon STATS triangles_fill ${fill.dfill}`);
    check(fill.drawn > 0 && fill.shown, `${fill.drawn} fill blocks drawn`);
    check(fill.panel.includes(String(fill.dfill)), `panel shows measured / fill: ${fill.panel}`);
    await page.evaluate(() => window.fccmesh.fitView([0.3, 0.2, -0.9])); /* from below: where the fill is */
    await new Promise((r) => setTimeout(r, 400));
    const withFill = await pixels();
    if (args['fill-screenshot']) writeFileSync(args['fill-screenshot'], Buffer.from(await page.screenshot({ type: 'png' })));
    await page.click('#fill');
    await new Promise((r) => setTimeout(r, 400));
    const off = await page.evaluate(() => ({ drawn: window.fccmesh.fillDrawn, shown: window.fccmesh.showFill }));
    const without = await pixels();
    check(off.drawn === 0 && !off.shown, `fill toggle off: ${off.drawn} fill blocks drawn`);
    check(without < withFill, `fill hidden: ${without} mesh pixels, ${withFill} with fill`);
    await page.click('#fill');
    // a page opened with ?fill=0 creates its fill blocks hidden (not only the toggle hides them)
    const page2 = await browser.newPage();
    await page2.goto(`http://127.0.0.1:${httpPort}/?fill=0`, { waitUntil: 'load', timeout: 5000 * SLOW });
    const hidden = await waitFor(page2, () => {
      const f = window.fccmesh;
      return f && { ok: f.state === 'live' && f.fillTriangles > 0, fill: f.fillTriangles, drawn: f.fillDrawn, shown: f.showFill };
    }, 'LIVE with fill at ?fill=0', 20000);
    check(hidden.ok && hidden.drawn === 0 && !hidden.shown,
      `?fill=0: ${hidden.fill} fill triangles received, ${hidden.drawn} fill blocks drawn`);
    await page2.close();
  }

  // 4. kill and restart: reconnect and resync
  const before = await page.evaluate(() => ({ connects: window.fccmesh.counters.connects, snapshots: window.fccmesh.counters.snapshots }));
  daemon.kill('SIGKILL');
  await daemon.exited;
  const down = await waitFor(page, () => ({ ok: window.fccmesh.state !== 'live', state: window.fccmesh.state }), 'not LIVE after kill', 5000);
  check(down.ok, `after SIGKILL the page shows '${down.state}'`);
  await new Promise((r) => setTimeout(r, 500));
  daemon = startDaemon();
  const again = await waitFor(page, (b) => {
    const f = window.fccmesh, d = f.daemonStats;
    return { ok: f.state === 'live' && f.counters.connects > b.connects && f.counters.snapshots > b.snapshots &&
      d.triangles > 0 && String(d.seq) === f.seq && d.triangles === f.triangles && d.blocks === f.blocks,
    state: f.state, connects: f.counters.connects, tris: f.triangles, dtris: d.triangles, seq: f.seq, dseq: d.seq };
  }, 'reconnect + resync', 30000, before);
  check(again.ok, `reconnected (${again.connects} connects) and resynced: ${again.tris} triangles == daemon ${again.dtris} at seq ${again.seq}`);
} catch (e) {
  check(false, `harness error: ${e.stack || e}`);
} finally {
  if (browser) await browser.close().catch(() => {});
  if (daemon && daemon.exitCode === null) { daemon.kill('SIGTERM'); await daemon.exited; }
  rmSync(userDir, { recursive: true, force: true });
}
console.log(`${failures ? 0 : 1} passed, ${failures ? 1 : 0} failed`);
process.exit(failures ? 1 : 0);
