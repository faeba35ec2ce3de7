#!/usr/bin/env python3
"""Read the live mesh of a running fccmeshd and hand it to Open3D (Debian python3-open3d):
write it with Open3D's own writer and print what Open3D makes of it.

    PYTHONPATH=python FCCMESH_LIBRARY_PATH=build/lib \
      /usr/bin/python3 python/examples/to_open3d.py unix:/tmp/fccmeshd.sock mesh-o3d.ply
"""
import sys

import numpy as np
import open3d as o3d

import fccmesh


def main():
    addr = sys.argv[1] if len(sys.argv) > 1 else "tcp://127.0.0.1:7878"
    out = sys.argv[2] if len(sys.argv) > 2 else "mesh-o3d.ply"
    with fccmesh.Client(addr) as c:
        if not c.wait_idle(1.0, timeout=120):
            print("the mesh is still changing; taking it as it is", file=sys.stderr)
        v, t = c.mesh()
        info = c.info
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v.astype(np.float64)),
                                  o3d.utility.Vector3iVector(t.astype(np.int32)))
    m.compute_vertex_normals()
    print("method %s: %d vertices, %d triangles, watertight %s, edge manifold %s" % (
        info["method"], len(m.vertices), len(m.triangles), m.is_watertight(), m.is_edge_manifold()))
    o3d.io.write_triangle_mesh(out, m)
    print("wrote", out)


if __name__ == "__main__":
    main()
