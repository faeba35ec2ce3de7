// The fccmesh live viewer: one three.js BufferGeometry per block, updated from the protocol
// session; lit and shaded, OrbitControls, stats panel, change flash, PLY/glTF download.
// window.fccmesh exposes the live state for tests (triangles, blocks, state, frames drawn).
// ?ws=URL: the daemon's WebSocket (default: this page's host, /ws); ?mqtt=ws://HOST:PORT/PREFIX
// (or wss://): read the mesh from an MQTT broker's WebSocket listener instead (broker.js).
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import { GLTFExporter } from 'three/examples/jsm/exporters/GLTFExporter.js';
import mqtt from 'mqtt';
import { Session } from './session.js';
import { BrokerSession } from './broker.js';
import { decoderReady, VKEY_DEN, isFillId } from './decoder.js';
import { weldedMesh, plyBinary } from './export.js';

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);

// ---- scene ----
const canvas = $('view');
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x1b1f24);
const camera = new THREE.PerspectiveCamera(45, 1, 0.001, 1e6);
camera.position.set(3, 2, 4);
const controls = new OrbitControls(camera, canvas);
controls.enableDamping = true;
scene.add(new THREE.HemisphereLight(0xdfe8ff, 0x3a3028, 1.2));
const sun = new THREE.DirectionalLight(0xffffff, 2.0);
scene.add(sun);
scene.add(sun.target);
const fill = new THREE.DirectionalLight(0x8899bb, 0.6);
scene.add(fill);

// world = t + s * R * lattice; blocks sit inside this group in lattice units
const world = new THREE.Group();
world.matrixAutoUpdate = false;
scene.add(world);

const baseColor = new THREE.Color(0xc9b48a);
const fillColor = new THREE.Color(0x6f93c8);  // fill: the closure nobody measured, translucent
const flashColor = new THREE.Color(0xff7a30);
const meshes = new Map();  // block id -> THREE.Mesh
let flashOn = params.get('flash') !== '0';
let showFill = params.get('fill') !== '0';
let framesDrawn = 0, fitted = false, dirty = true;

function setTransform(w) {
  const m = new THREE.Matrix4();
  const R = w.R, s = w.s, t = w.t;
  m.set(s * R[0], s * R[1], s * R[2], t[0],
        s * R[3], s * R[4], s * R[5], t[1],
        s * R[6], s * R[7], s * R[8], t[2],
        0, 0, 0, 1);
  world.matrix.copy(m);
  world.matrixWorldNeedsUpdate = true;
}

function blockGeometry(b) {
  const pos = new Float32Array(b.nv * 3);
  for (let i = 0; i < b.nv; i++)
    for (let a = 0; a < 3; a++) pos[3 * i + a] = (b.keys[3 * i + a] - b.origin[a] * VKEY_DEN) / VKEY_DEN;
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(pos, 3));
  g.setIndex(new THREE.BufferAttribute(b.nv > 65535 ? b.tris : new Uint16Array(b.tris), 1));
  g.computeVertexNormals();
  g.computeBoundingSphere();
  return g;
}

function onBlock(id, b) {
  dirty = true;
  let m = meshes.get(id);
  if (!b) {
    if (m) { world.remove(m); m.geometry.dispose(); m.material.dispose(); meshes.delete(id); }
    return;
  }
  const g = blockGeometry(b);
  if (!m) {
    const isFill = typeof id === 'bigint' && isFillId(id);
    const mat = isFill
      ? new THREE.MeshStandardMaterial({ color: fillColor, roughness: 0.9, metalness: 0, side: THREE.DoubleSide,
        transparent: true, opacity: 0.22, depthWrite: false, emissive: flashColor, emissiveIntensity: 0 })
      : new THREE.MeshStandardMaterial({ color: baseColor, roughness: 0.62, metalness: 0.05,
        side: THREE.DoubleSide, emissive: flashColor, emissiveIntensity: 0 });
    m = new THREE.Mesh(g, mat);
    m.userData.fill = isFill;
    m.visible = !isFill || showFill;
    m.renderOrder = isFill ? 1 : 0;  // translucent fill after the measured surface
    m.matrixAutoUpdate = false;
    world.add(m);
    meshes.set(id, m);
  } else {
    m.geometry.dispose();
    m.geometry = g;
  }
  m.position.set(b.origin[0], b.origin[1], b.origin[2]);
  m.updateMatrix();
  m.userData.flashAt = performance.now();
}

function fitView(from) {
  const box = new THREE.Box3();
  world.updateMatrixWorld(true);
  for (const m of meshes.values()) box.expandByObject(m);
  if (box.isEmpty()) return false;
  const c = box.getCenter(new THREE.Vector3());
  const r = Math.max(box.getSize(new THREE.Vector3()).length() / 2, 1e-6);
  const dir = (from ? new THREE.Vector3(from[0], from[1], from[2]) : new THREE.Vector3(0.55, 0.45, 0.7)).normalize();
  camera.position.copy(c).addScaledVector(dir, r * 2.6);
  camera.near = r / 100; camera.far = r * 100;
  camera.updateProjectionMatrix();
  controls.target.copy(c);
  controls.update();
  return true;
}

function resize() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== Math.floor(w * renderer.getPixelRatio()) || canvas.height !== Math.floor(h * renderer.getPixelRatio())) {
    renderer.setSize(w, h, false);
    camera.aspect = w / Math.max(h, 1);
    camera.updateProjectionMatrix();
    dirty = true;
  }
}

function animate() {
  requestAnimationFrame(animate);
  resize();
  if (controls.update()) dirty = true;
  const t = performance.now();
  for (const m of meshes.values()) {
    const age = t - (m.userData.flashAt || -1e9);
    const k = flashOn && age < 700 ? 1 - age / 700 : 0;
    if (m.material.emissiveIntensity !== k) { m.material.emissiveIntensity = k; dirty = true; }
  }
  if (!fitted && meshes.size && session.state === 'live') fitted = fitView();
  sun.position.copy(camera.position).add(new THREE.Vector3(1, 2, 1).multiplyScalar(camera.position.length() * 0.3));
  sun.target.position.copy(controls.target);
  fill.position.copy(controls.target).sub(camera.position).add(controls.target);
  if (dirty) {
    renderer.render(scene, camera);
    framesDrawn++;
    dirty = false;
    exposed.drawnTriangles = session.store.triangles;
    exposed.drawnBlocks = meshes.size;
  }
}

// ---- session ----
const wsUrl = params.get('ws') || `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws`;
const brokerUrl = params.get('mqtt');
const sessionOpts = {
  token: params.get('token') || '',
  connect: mqtt.connect,
  wsPath: params.get('mqttpath') || '/mqtt',
  username: params.get('user') || undefined,
  password: params.get('password') || undefined,
  onBlock,
  onState: (s) => { $('conn').textContent = s; $('conn').className = `conn ${s}`; exposed.state = s; },
  onWelcome: (w) => {
    setTransform(w);
    $('method').textContent = w.method;
    $('lattice').textContent = w.latticeName;
    $('coding').textContent = w.codingName;
    $('server').textContent = brokerUrl ? `${w.name} via ${brokerUrl}` : w.name;
    $('spacing').textContent = `${w.s} ${w.units}`;
    exposed.welcome = { method: w.method, lattice: w.latticeName, coding: w.codingName, name: w.name };
  },
  onLog: (m) => { $('log').textContent = m; },
};
let session;
try {
  session = brokerUrl ? new BrokerSession(brokerUrl, sessionOpts) : new Session(wsUrl, sessionOpts);
} catch (e) {
  $('log').textContent = String(e.message || e);
  session = new Session(wsUrl, sessionOpts);
  session.start = () => {};
}

const exposed = {
  state: 'idle', welcome: null, drawnTriangles: 0, drawnBlocks: 0,
  get triangles() { return session.store.triangles; },
  // triangles in fill records (the rest are measured), and whether fill is drawn
  get fillTriangles() { let n = 0; for (const [id, b] of session.store.blocks) if (isFillId(id)) n += b.nt; return n; },
  get fillDrawn() { let n = 0; for (const m of meshes.values()) if (m.userData.fill && m.visible) n++; return n; },
  get showFill() { return showFill; },
  get blocks() { return session.store.count; },
  get framesDrawn() { return framesDrawn; },
  get daemonStats() { return { ...session.daemonStats }; },
  get counters() { return { ...session.counters }; },
  get latencyMs() { return session.latencyMs; },
  get seq() { return session.seq === null ? null : String(session.seq); },
  get source() { return brokerUrl ? 'mqtt' : 'ws'; },
  // the welded mesh as the PLY download writes it, base64 (tests compare it with fccmesh-cat's)
  plyBase64: () => {
    const ply = plyBinary(weldedMesh(session.store.blocks.values(), session.welcome), '');
    let s = '';
    for (let i = 0; i < ply.length; i += 0x8000) s += String.fromCharCode(...ply.subarray(i, i + 0x8000));
    return btoa(s);
  },
  // from: an optional direction [x, y, z] (world) to look from; default from above one side
  fitView: (from) => { fitted = fitView(from); dirty = true; return fitted; },
};
window.fccmesh = exposed;

function fmt(n) { return n === undefined || n === null ? '–' : typeof n === 'number' && !Number.isInteger(n) ? n.toFixed(2) : String(n); }
setInterval(() => {
  const d = session.daemonStats;
  $('s-frames').textContent = fmt(d.frames_in);
  $('s-dropped').textContent = fmt(d.frames_dropped);
  $('s-clients').textContent = fmt(d.clients);
  $('s-tris').textContent = fmt(session.store.triangles);
  $('s-dtris').textContent = fmt(d.triangles);
  $('s-fill').textContent = d.triangles_fill === undefined ? '–' : `${fmt(d.triangles_measured)} / ${fmt(d.triangles_fill)}`;
  $('s-blocks').textContent = fmt(session.store.count);
  $('s-deltas').textContent = fmt(session.counters.deltas);
  $('s-latency').textContent = session.latencyMs === null ? '–' : `${session.latencyMs.toFixed(1)} ms`;
  $('s-march').textContent = d.march_ms === undefined ? '–' : `${d.march_ms.toFixed(2)} ms`;
  $('s-resyncs').textContent = fmt(session.counters.resyncs);
  $('s-malformed').textContent = fmt(session.counters.malformed);
}, 250);

// ---- controls ----
$('flash').checked = flashOn;
$('flash').addEventListener('change', (e) => { flashOn = e.target.checked; dirty = true; });
$('fit').addEventListener('click', () => { fitted = fitView(); dirty = true; });
$('fill').checked = showFill;
$('fill').addEventListener('change', (e) => {
  showFill = e.target.checked;
  for (const m of meshes.values()) if (m.userData.fill) m.visible = showFill;
  dirty = true;
});

function download(name, blob) {
  const a = document.createElement('a');
  a.href = URL.createObjectURL(blob);
  a.download = name;
  document.body.appendChild(a);
  a.click();
  setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
}
$('dl-ply').addEventListener('click', () => {
  const w = session.welcome;
  const mesh = weldedMesh(session.store.blocks.values(), w);
  download('fccmesh.ply', new Blob([plyBinary(mesh, `fccmesh viewer: ${w ? w.method + ' on ' + w.latticeName : ''}`)]));
});
$('dl-gltf').addEventListener('click', () => {
  new GLTFExporter().parse(world, (glb) => download('fccmesh.glb', new Blob([glb])),
    (err) => { $('log').textContent = `glTF export failed: ${err}`; }, { binary: true });
});

decoderReady.then(() => session.start());
animate();
