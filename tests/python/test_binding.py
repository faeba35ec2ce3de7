"""The Python binding (python/fccmesh) against a real fccmeshd, compared with fccmesh-cat.

Run by ctest with Debian's python3 (numpy from python3-numpy); FCCMESH_BIN_DIR names the
built programs, FCCMESH_LIBRARY_PATH the built libfccmesh.
"""
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import unittest

import numpy as np

import fccmesh

BIN = os.environ["FCCMESH_BIN_DIR"]


def read_ply(path, kinds=False):
    """Binary little-endian PLY as fccmesh-cat writes it: float x, y, z; uchar 3, uint ids; and,
    when fill was written, uchar measured. kinds=True also returns the measured flags (all
    True without the property)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    head = data[:end].decode()
    nv = int(head.split("element vertex ")[1].split()[0])
    nt = int(head.split("element face ")[1].split()[0])
    v = np.frombuffer(data, "<f4", nv * 3, end).reshape(nv, 3)
    has = "property uchar measured" in head
    rec = [("n", "u1"), ("i", "<u4", 3)] + ([("m", "u1")] if has else [])
    faces = np.frombuffer(data, np.dtype(rec), nt, end + nv * 12)
    assert (faces["n"] == 3).all()
    t = faces["i"].astype(np.uint32)
    if not kinds:
        return v, t
    return v, t, (faces["m"] == 1) if has else np.ones(nt, bool)


class Daemon:
    def __init__(self, source, *extra):
        self.dir = tempfile.mkdtemp(prefix="fccmesh-py-")
        self.addr = "unix:" + os.path.join(self.dir, "d.sock")
        self.log = open(os.path.join(self.dir, "log"), "wb")
        self.p = subprocess.Popen([os.path.join(BIN, "fccmeshd"), "--source", source, "--listen", self.addr,
                                   "--log-level", "warn", *extra], stderr=self.log)
        sock = self.addr[5:]
        for _ in range(300):
            if os.path.exists(sock):
                return
            time.sleep(0.05)
        self.stop()
        raise RuntimeError("fccmeshd did not start")

    def stop(self):
        if self.p.poll() is None:
            self.p.terminate()
            try:
                self.p.wait(10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()
        self.log.close()
        shutil.rmtree(self.dir, ignore_errors=True)


class BindingTest(unittest.TestCase):
    def test_mesh_equals_fccmesh_cat(self):
        d = Daemon("sim:scene=torus,mode=slices,fps=0")
        try:
            with fccmesh.Client(d.addr) as c:
                self.assertTrue(c.wait_idle(1.5, timeout=60))
                v, t = c.mesh()
                self.assertEqual(v.dtype, np.float32)
                self.assertEqual(t.dtype, np.uint32)
                self.assertEqual(v.shape[1], 3)
                self.assertGreater(len(t), 1000)
                self.assertEqual(len(t), c.triangle_count)
                self.assertEqual(len(v), c.vertex_count)
                self.assertEqual(c.state, "live")
                info = c.info
                self.assertEqual(info["lattice"], "fcc")
                self.assertEqual(info["coding"], "diff")    # all codings offered: the server's first choice
                st = c.stats()
                self.assertEqual(st["triangles"], len(t))
                self.assertEqual(st["blocks"], c.block_count)
                # lattice coordinates: the same mesh, other units
                vl, tl = c.mesh(world=False)
                self.assertTrue(np.array_equal(tl, t))
                s, R, tr = info["s"], np.array(info["R"]).reshape(3, 3), np.array(info["t"])
                self.assertLess(np.abs((vl.astype(np.float64) @ R.T) * s + tr - v).max(), 1e-5)
            out = os.path.join(d.dir, "cat.ply")
            r = subprocess.run([os.path.join(BIN, "fccmesh-cat"), "--connect", d.addr, "--out", out,
                                "--exit-when-idle", "1"], timeout=120)
            self.assertEqual(r.returncode, 0)
            cv, ct = read_ply(out)
            # bit for bit: the same welded, canonical mesh in the same world coordinates
            self.assertEqual(v.tobytes(), cv.astype("<f4").tobytes())
            self.assertTrue(np.array_equal(t, ct))
        finally:
            d.stop()

    def test_surfaces_and_mask(self):
        # a partial scan (one orbit, misses as no evidence): measured and fill both present
        d = Daemon("sim:scene=ball,mode=depth,path=orbit,orbit=16,orbit_height=0.4,frames=16,dropout=0.001,"
                   "width=160,height=120,fps=0")
        try:
            with fccmesh.Client(d.addr) as c:
                self.assertTrue(c.wait_idle(1.5, timeout=120))
                v, t, k = c.mesh(surface="closed", mask=True)
                self.assertEqual(k.dtype, bool)
                self.assertEqual(len(k), len(t))
                self.assertGreater(k.sum(), 1000)
                self.assertGreater((~k).sum(), 1000)
                self.assertEqual(len(t), c.triangle_count)   # closed: every record's triangles
                vm, tm, km = c.mesh(mask=True)               # the default: measured
                self.assertTrue(km.all())
                self.assertEqual(len(tm), k.sum())
                # the measured surface is the closed one's measured triangles, as positions
                a = {tuple(x) for x in v[t[k]].reshape(-1, 9).tolist()}
                b = {tuple(x) for x in vm[tm].reshape(-1, 9).tolist()}
                self.assertEqual(a, b)
                st = c.stats()
                self.assertEqual(st["triangles_measured"] + st["triangles_fill"], st["triangles"])
                self.assertEqual(st["triangles_fill"], c.fill_triangle_count)
                self.assertGreaterEqual(st["triangles_measured"], len(tm))   # tidying only moves to fill
                v0, t0 = c.mesh(surface="closed", min_component=0)
                self.assertEqual(len(t0), len(t))
                # min_component on the measured surface: 0 holds nothing back, a bound above every
                # component's size leaves nothing measured (and the closed mesh keeps them all)
                vz, tz = c.mesh(min_component=2 ** 32 - 1)
                self.assertEqual(len(tz), 0)
                self.assertEqual(len(c.mesh(surface="closed", min_component=2 ** 32 - 1)[1]), len(t))
                vm0, tm0 = c.mesh(min_component=0)
                self.assertGreaterEqual(len(tm0), len(tm))
                with self.assertRaises(ValueError):
                    c.mesh(surface="everything")
            for surface, (ev, et, ek) in (("closed", (v, t, k)), ("measured", (vm, tm, km))):
                out = os.path.join(d.dir, surface + ".ply")
                r = subprocess.run([os.path.join(BIN, "fccmesh-cat"), "--connect", d.addr, "--out", out,
                                    "--exit-when-idle", "1", "--surface", surface], timeout=120)
                self.assertEqual(r.returncode, 0)
                cv, ct, ck = read_ply(out, kinds=True)
                self.assertEqual(ev.tobytes(), cv.astype("<f4").tobytes())
                self.assertTrue(np.array_equal(et, ct))
                self.assertTrue(np.array_equal(ek, ck))
            for minc, (ev, et) in (("0", (vm0, tm0)), ("4294967295", (vz, tz))):
                out = os.path.join(d.dir, "min%s.ply" % minc)
                r = subprocess.run([os.path.join(BIN, "fccmesh-cat"), "--connect", d.addr, "--out", out,
                                    "--exit-when-idle", "1", "--min-component", minc], timeout=120)
                self.assertEqual(r.returncode, 0)
                cv, ct = read_ply(out)
                self.assertEqual(len(ct), len(et))
                self.assertEqual(ev.tobytes(), cv.astype("<f4").tobytes())
                self.assertTrue(np.array_equal(et, ct))
        finally:
            d.stop()

    def test_on_delta_and_errors(self):
        d = Daemon("sim:scene=torus,mode=slices,fps=40")
        try:
            seen = []
            with fccmesh.Client(d.addr, codings="zstd") as c:
                self.assertEqual(c.info["coding"], "zstd")
                c.on_delta(lambda epoch, seq, records: seen.append((seq, records)))
                self.assertTrue(c.wait_idle(1.5, timeout=60))
                self.assertGreater(len(seen), 0)
                self.assertTrue(all(r > 0 for _, r in seen))
                self.assertEqual([q for q, _ in seen], sorted(q for q, _ in seen))
                c.resync()   # a fresh snapshot on request
                c.wait_live(10)
                self.assertGreaterEqual(c.counters["snapshots"], 2)
                with self.assertRaises(fccmesh.Error) as e:
                    c.send_pose("nope", 1, (0, 0, 0), (0, 0, 0, 2))
                self.assertEqual(e.exception.name, "E_VALUE")
        finally:
            d.stop()
        with self.assertRaises(fccmesh.Error) as e:
            fccmesh.Client("unix:/nonexistent/fccmesh.sock")
        self.assertEqual(e.exception.name, "E_ADDR")
        with self.assertRaises(ValueError):
            fccmesh.Client("unix:/x", codings="lz4")


if __name__ == "__main__":
    r = unittest.main(exit=False, verbosity=2).result
    n = r.testsRun
    bad = len(r.failures) + len(r.errors)
    print("%d passed, %d failed" % (n - bad, bad))
    sys.exit(1 if bad or n == 0 else 0)
