// Mesh export for the "download" buttons: the blocks welded by exact vertex key (keys are
// shared across block seams, design.md "Vertex keys are exact") into one indexed mesh in
// world coordinates, and a binary little-endian PLY writer.
import { VKEY_DEN, isFillId } from './decoder.js';

// The world position of vertex key (x, y, z) in binary64, with the operations in the order of
// docs/protocol.md §10 (so it equals libfccmesh's bit for bit); w null: lattice units.
export function worldPosition(x, y, z, w) {
  const p = [x / VKEY_DEN, y / VKEY_DEN, z / VKEY_DEN];
  if (!w) return p;
  const R = w.R;
  return [w.t[0] + w.s * ((R[0] * p[0] + R[1] * p[1]) + R[2] * p[2]),
          w.t[1] + w.s * ((R[3] * p[0] + R[4] * p[1]) + R[5] * p[2]),
          w.t[2] + w.s * ((R[6] * p[0] + R[7] * p[1]) + R[8] * p[2])];
}

// blocks: iterable of decoded blocks; w: WELCOME (s, R, t) or null for lattice units.
export function weldedMesh(blocks, w) {
  const index = new Map();  // "x,y,z" key -> welded vertex
  const pos = [];
  const tris = [];
  const measured = [];  // per triangle: 1 from a block's own record, 0 from a fill record
  for (const b of blocks) {
    const kind = typeof b.id === 'bigint' && isFillId(b.id) ? 0 : 1;
    const local = new Uint32Array(b.nv);
    for (let i = 0; i < b.nv; i++) {
      const x = b.keys[3 * i], y = b.keys[3 * i + 1], z = b.keys[3 * i + 2];
      const k = `${x},${y},${z}`;
      let v = index.get(k);
      if (v === undefined) {
        v = index.size;
        index.set(k, v);
        pos.push(...worldPosition(x, y, z, w));
      }
      local[i] = v;
    }
    for (let i = 0; i < b.nt * 3; i++) tris.push(local[b.tris[i]]);
    for (let i = 0; i < b.nt; i++) measured.push(kind);
  }
  return { positions: new Float32Array(pos), indices: new Uint32Array(tris), measured: new Uint8Array(measured) };
}

// With fill among the triangles (mesh.measured has a 0), the face element gains
// "property uchar measured" (1 or 0), as fccmesh-cat --surface closed writes.
export function plyBinary(mesh, comment = '') {
  const nv = mesh.positions.length / 3, nt = mesh.indices.length / 3;
  const kinds = mesh.measured !== undefined && mesh.measured.some((k) => k === 0);
  const head = 'ply\nformat binary_little_endian 1.0\n' +
    (comment ? `comment ${comment.replace(/\n/g, ' ')}\n` : '') +
    `element vertex ${nv}\nproperty float x\nproperty float y\nproperty float z\n` +
    `element face ${nt}\nproperty list uchar uint vertex_indices\n` +
    (kinds ? 'property uchar measured\n' : '') + 'end_header\n';
  const h = new TextEncoder().encode(head);
  const out = new Uint8Array(h.length + nv * 12 + nt * (kinds ? 14 : 13));
  out.set(h, 0);
  const dv = new DataView(out.buffer);
  let o = h.length;
  for (let i = 0; i < nv * 3; i++, o += 4) dv.setFloat32(o, mesh.positions[i], true);
  for (let i = 0; i < nt; i++) {
    dv.setUint8(o, 3); o += 1;
    for (let j = 0; j < 3; j++, o += 4) dv.setUint32(o, mesh.indices[3 * i + j], true);
    if (kinds) { dv.setUint8(o, mesh.measured[i]); o += 1; }
  }
  return out;
}
