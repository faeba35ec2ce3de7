#!/usr/bin/python3
"""Open3D peer of the accuracy benchmark (issue 10, "Benchmark"; bench/peer/README.md).

Reads an fccmesh recording (docs/recording.md), fuses every depth frame (Z16 millimetres or
F32 metres) into Open3D's ScalableTSDFVolume and writes the extracted triangle mesh as PLY:

    /usr/bin/python3 bench/peer/open3d_tsdf.py --recording FILE --out MESH.ply \\
        --voxel METRES --sdf-trunc METRES [--depth-trunc METRES] [--threads N]

One JSON line on stdout: triangles, vertices, boundary_edges (edges used by exactly one
triangle), nonmanifold_edges (used by three or more), nonmanifold_vertices (Open3D's
get_non_manifold_vertices: triangles meeting only at a vertex), components (connected
components of the triangles by shared vertices), integrate_ms_per_frame (the integrate() calls only, not
reading or decompressing), extract_ms, and the run's frames / parameters; and the process's memory
from /proc/self/status (null where it cannot be read): rss_base_bytes (VmRSS with Open3D loaded and
the empty volume made, before the first frame), rss_integrated_bytes and hwm_integrated_bytes (VmRSS
and VmHWM after the last integrate(), before extraction), hwm_bytes (VmHWM at the end, extraction
included). Open3D does not report its volume's size, so the growth from rss_base_bytes to
hwm_integrated_bytes is the closest measure of it (the frames are read one at a time, but the
decoded images of the frame in hand count too).

    /usr/bin/python3 bench/peer/open3d_tsdf.py --self-test --recording FILE

parses the whole recording (no Open3D needed) and prints one JSON line with the frame count
per format and the first depth frame's size, intrinsics and pose. --check-pose (with Open3D)
unprojects the first depth frame both here and with Open3D's create_from_depth_image given the
extrinsic below, and fails unless the points agree.

Poses: a recording's pose is camera to world (world = R * camera + t; camera x right, y down,
z forward - Open3D's camera convention too). Open3D's integrate() takes the extrinsic, world
to camera, so it gets [R^T | -R^T t]. Intrinsics map unchanged: both put pixel (u, v)'s
centre at (u - cx) / fx, (v - cy) / fy. Exit status: 0 ok, 1 a bad recording or failed run,
2 bad arguments.
"""
import argparse
import json
import os
import struct
import subprocess
import sys
import time
import zlib

FILE_MAGIC = b"FCCMREC1"
FRAME_MAGIC = b"FRM1"
VERSION = 1
FILE_HEADER = 32
FRAME_HEADER = 196
MAX_FRAME_BYTES = 1 << 30
FORMATS = {1: "Z16", 2: "F32", 3: "Y16", 4: "GREY"}
BPP = {1: 2, 2: 4, 3: 2, 4: 1}
# the frame header after its magic, up to the CRC: format width height stride layer ts seq
# fx fy cx cy R[9] t[3] threshold reserved raw payload
FRAME_FMT = "<IIIIiQQ4d9d3dIIQQ"
assert struct.calcsize(FRAME_FMT) == 188


class RecordingError(Exception):
    pass


def zstd_compress_bound(n):
    return n + (n >> 8) + (((128 << 10) - n) >> 11 if n < (128 << 10) else 0)


class Decompressor:
    """One zstd frame of a known size, checksum checked: python3-zstandard, else the zstd CLI."""

    def __init__(self):
        try:
            import zstandard
            self._z = zstandard
            self._d = zstandard.ZstdDecompressor()
            self.kind = "python3-zstandard"
        except ImportError:
            self._z = None
            self.kind = "zstd-cli"

    def __call__(self, comp, raw_size):
        if self._z is not None:
            try:
                params = self._z.get_frame_parameters(comp)
            except self._z.ZstdError:
                raise ValueError("pixel data is not one zstd frame of the recorded size")
            if params.content_size != raw_size:
                raise ValueError("pixel data is not one zstd frame of the recorded size")
            try:
                out = self._d.decompress(comp, allow_extra_data=False)
            except TypeError:  # python3-zstandard before 0.20: no allow_extra_data
                out = self._d.decompress(comp)
            except self._z.ZstdError as e:
                raise ValueError("pixel data does not decompress (%s)" % e)
        else:
            try:
                p = subprocess.run(["zstd", "-q", "-d", "-c"], input=comp, capture_output=True)
            except FileNotFoundError:
                raise RecordingError("neither python3-zstandard nor the zstd command is installed")
            if p.returncode:
                raise ValueError("pixel data does not decompress (%s)" % p.stderr.decode(errors="replace").strip())
            out = p.stdout
        if len(out) != raw_size:
            raise ValueError("pixel data is not one zstd frame of the recorded size")
        return out


def read_recording(path):
    """Yield one dict per record: format, width, height, stride, layer, timestamp_ns,
    sequence, K (fx, fy, cx, cy), R (9, row-major), t (3), threshold, data (raw bytes).
    Raises RecordingError with the C reader's wording on a bad file or record."""
    try:
        f = open(path, "rb")
    except OSError as e:
        raise RecordingError("cannot open recording %s: %s" % (path, e.strerror))
    dec = Decompressor()
    with f:
        h = f.read(FILE_HEADER)
        why = None
        if len(h) != FILE_HEADER:
            why = "file shorter than its 32-byte header"
        elif h[:8] != FILE_MAGIC:
            why = "not an fccmesh recording (bad magic)"
        elif struct.unpack_from("<I", h, 28)[0] != zlib.crc32(h[:28]):
            why = "file header checksum mismatch"
        elif struct.unpack_from("<I", h, 8)[0] not in (1, 2):
            why = "unsupported recording version"
        elif struct.unpack_from("<I", h, 12)[0] != (FILE_HEADER if struct.unpack_from("<I", h, 8)[0] == 1 else 96):
            why = "unexpected file header size"
        hsize = FILE_HEADER
        if not why and struct.unpack_from("<I", h, 8)[0] == 2:
            ext = f.read(96 - FILE_HEADER)  # version 2: the source's hints (not needed here)
            hsize = 96
            if len(ext) != 96 - FILE_HEADER:
                why = "file shorter than its 96-byte header"
            elif struct.unpack_from("<I", ext, 60)[0] != zlib.crc32(ext[:60]):
                why = "file header extension checksum mismatch"
        if why:
            raise RecordingError("%s: %s" % (path, why))
        index, offset = 0, hsize

        def fail(why):
            raise RecordingError("record %d at byte %d: %s" % (index, offset, why))

        while True:
            h = f.read(FRAME_HEADER)
            if not h:
                return
            if len(h) != FRAME_HEADER:
                fail("truncated record header")
            if h[:4] != FRAME_MAGIC:
                fail("bad record magic (corrupt file)")
            if struct.unpack_from("<I", h, 192)[0] != zlib.crc32(h[:192]):
                fail("record header checksum mismatch (corrupt file)")
            v = struct.unpack_from(FRAME_FMT, h, 4)
            raw, comp = v[-2], v[-1]
            if raw > MAX_FRAME_BYTES or comp > zstd_compress_bound(raw):
                fail("record sizes out of range")
            data = f.read(comp)
            if len(data) != comp:
                fail("truncated pixel data")
            try:
                pixels = dec(data, raw)
            except ValueError as e:
                fail(str(e))
            yield {
                "index": index, "offset": offset,
                "format": v[0], "width": v[1], "height": v[2], "stride": v[3], "layer": v[4],
                "timestamp_ns": v[5], "sequence": v[6], "K": v[7:11], "R": v[11:20],
                "t": v[20:23], "threshold": v[23] & 0xFFFF, "data": pixels,
            }
            index += 1
            offset += FRAME_HEADER + comp


def frame_ok(fr):
    """The replay source's check (frame_validate): known format, stride and size agree."""
    bpp = BPP.get(fr["format"])
    return (bpp is not None and fr["width"] > 0 and fr["height"] > 0
            and fr["stride"] >= fr["width"] * bpp
            and len(fr["data"]) == fr["height"] * fr["stride"])


def depth_image(fr, np):
    """(height x width array, depth scale) of a depth frame, 0 = none: Z16 as uint16
    millimetres (scale 1000), F32 as float32 metres (scale 1, non-finite or negative -> 0)."""
    w, h, s = fr["width"], fr["height"], fr["stride"]
    bpp = BPP[fr["format"]]
    rows = np.ascontiguousarray(np.frombuffer(fr["data"], dtype=np.uint8).reshape(h, s)[:, : w * bpp])
    if fr["format"] == 1:
        return rows.view("<u2").astype(np.uint16), 1000.0
    d = rows.view("<f4").astype(np.float32)
    d[~np.isfinite(d) | (d < 0)] = 0
    return d, 1.0


def depth_metres(fr, np):
    """A depth frame as a height x width float64 array of z-depth in metres, 0 = none."""
    d, scale = depth_image(fr, np)
    return d.astype(np.float64) / scale


def world_to_camera(R, t, np):
    """The Open3D extrinsic of a camera-to-world pose (world = R cam + t): [R^T | -R^T t]."""
    Rm = np.array(R, dtype=np.float64).reshape(3, 3)
    E = np.eye(4)
    E[:3, :3] = Rm.T
    E[:3, 3] = -Rm.T @ np.array(t, dtype=np.float64)
    return E


def mesh_topology(tris, nverts, np):
    """(boundary edges, non-manifold edges, components by shared vertices) of a triangle list."""
    if len(tris) == 0:
        return 0, 0, 0
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]).astype(np.int64)
    e.sort(axis=1)
    _, counts = np.unique(e[:, 0] * nverts + e[:, 1], return_counts=True)
    boundary = int(np.count_nonzero(counts == 1))
    nonmanifold = int(np.count_nonzero(counts > 2))
    # components: min-label hooking plus pointer jumping until nothing changes
    lab = np.arange(nverts, dtype=np.int64)
    a, b = e[:, 0], e[:, 1]
    while True:
        la, lb = lab[a], lab[b]
        if np.array_equal(la, lb):
            break
        m = np.minimum(la, lb)
        np.minimum.at(lab, la, m)
        np.minimum.at(lab, lb, m)
        while True:
            nxt = lab[lab]
            if np.array_equal(nxt, lab):
                break
            lab = nxt
    used = np.unique(tris)
    return boundary, nonmanifold, int(len(np.unique(lab[used])))


def self_test(args):
    counts, first, malformed, n = {}, None, 0, 0
    for fr in read_recording(args.recording):
        n += 1
        name = FORMATS.get(fr["format"], str(fr["format"]))
        counts[name] = counts.get(name, 0) + 1
        if not frame_ok(fr):
            malformed += 1
        elif first is None and fr["format"] in (1, 2):
            first = {"index": fr["index"], "format": name, "width": fr["width"],
                     "height": fr["height"], "K": list(fr["K"]), "R": list(fr["R"]),
                     "t": list(fr["t"])}
    print(json.dumps({"recording": args.recording, "frames": n, "formats": counts,
                      "malformed": malformed, "first_depth": first}))
    return 0


def check_pose(args, np, o3d):
    """Open3D's reading of the extrinsic against the recording's pose, on the first depth
    frame: each valid pixel unprojected here (world = R (z K^-1 (u, v, 1)) + t) and by
    Open3D's create_from_depth_image given world_to_camera(R, t) must agree."""
    for fr in read_recording(args.recording):
        if fr["format"] in (1, 2) and frame_ok(fr):
            break
    else:
        print("open3d_tsdf: %s has no depth frames" % args.recording, file=sys.stderr)
        return 1
    d, scale = depth_image(fr, np)
    z = d.astype(np.float64) / scale
    v, u = np.nonzero(z > 0)
    z = z[v, u]
    fx, fy, cx, cy = fr["K"]
    cam = np.stack([(u - cx) / fx * z, (v - cy) / fy * z, z], axis=1)
    ours = cam @ np.array(fr["R"]).reshape(3, 3).T + np.array(fr["t"])
    K = o3d.camera.PinholeCameraIntrinsic(fr["width"], fr["height"], fx, fy, cx, cy)
    pc = o3d.geometry.PointCloud.create_from_depth_image(
        o3d.geometry.Image(d), K, world_to_camera(fr["R"], fr["t"], np), depth_scale=scale,
        depth_trunc=1e9, stride=1)
    theirs = np.asarray(pc.points)  # row by row, like np.nonzero
    diff = float(np.abs(theirs - ours).max()) if theirs.shape == ours.shape and len(ours) else float("inf")
    ok = diff < 1e-6
    print(json.dumps({"check_pose": "ok" if ok else "MISMATCH", "frame": fr["index"],
                      "points": int(len(ours)), "max_diff_m": diff}))
    return 0 if ok else 1


def proc_status_bytes(key):
    """VmRSS, VmHWM, ... of this process in bytes, or None (not Linux, unreadable)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def fuse(args):
    if args.threads:
        os.environ["OMP_NUM_THREADS"] = str(args.threads)  # before Open3D loads OpenMP
    try:
        import numpy as np
        import open3d as o3d
    except ImportError as e:
        print("open3d_tsdf: %s (install python3-open3d, run with /usr/bin/python3)" % e, file=sys.stderr)
        return 1
    if args.check_pose:
        return check_pose(args, np, o3d)
    vol = o3d.pipelines.integration.ScalableTSDFVolume(
        voxel_length=args.voxel, sdf_trunc=args.sdf_trunc,
        color_type=o3d.pipelines.integration.TSDFVolumeColorType.NoColor)
    trunc = args.depth_trunc if args.depth_trunc is not None else 1e9
    rss_base = proc_status_bytes("VmRSS")
    frames = skipped = 0
    integrate_s = 0.0
    colours = {}  # NoColor ignores the colour image, but RGBDImage wants one of the depth's size
    for fr in read_recording(args.recording):
        if fr["format"] not in (1, 2):
            continue  # slices: not a depth camera's
        if not frame_ok(fr):
            skipped += 1
            continue
        w, h = fr["width"], fr["height"]
        d, scale = depth_image(fr, np)
        depth = o3d.geometry.Image(d)
        if (w, h) not in colours:
            colours[(w, h)] = o3d.geometry.Image(np.zeros((h, w, 3), dtype=np.uint8))
        colour = colours[(w, h)]
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            colour, depth, depth_scale=scale, depth_trunc=trunc, convert_rgb_to_intensity=False)
        fx, fy, cx, cy = fr["K"]
        K = o3d.camera.PinholeCameraIntrinsic(w, h, fx, fy, cx, cy)
        E = world_to_camera(fr["R"], fr["t"], np)
        t0 = time.perf_counter()
        vol.integrate(rgbd, K, E)
        integrate_s += time.perf_counter() - t0
        frames += 1
    if not frames:
        print("open3d_tsdf: %s has no depth frames" % args.recording, file=sys.stderr)
        return 1
    rss_integrated, hwm_integrated = proc_status_bytes("VmRSS"), proc_status_bytes("VmHWM")
    t0 = time.perf_counter()
    mesh = vol.extract_triangle_mesh()
    extract_s = time.perf_counter() - t0
    tris = np.asarray(mesh.triangles)
    nv = len(mesh.vertices)
    boundary, nonmanifold, comps = mesh_topology(tris, nv, np)
    pinched = len(mesh.get_non_manifold_vertices()) if len(tris) else 0
    if not o3d.io.write_triangle_mesh(args.out, mesh, write_ascii=False, compressed=False,
                                      write_vertex_normals=False, write_vertex_colors=False):
        print("open3d_tsdf: cannot write %s" % args.out, file=sys.stderr)
        return 1
    print(json.dumps({
        "method": "open3d_scalable_tsdf", "open3d": o3d.__version__, "frames": frames,
        "skipped": skipped, "voxel": args.voxel, "sdf_trunc": args.sdf_trunc,
        "depth_trunc": args.depth_trunc, "threads": args.threads,
        "triangles": int(len(tris)), "vertices": int(nv), "boundary_edges": boundary,
        "nonmanifold_edges": nonmanifold, "nonmanifold_vertices": pinched, "components": comps,
        "integrate_ms_per_frame": round(1000.0 * integrate_s / frames, 3),
        "extract_ms": round(1000.0 * extract_s, 3), "out": args.out,
        "rss_base_bytes": rss_base, "rss_integrated_bytes": rss_integrated,
        "hwm_integrated_bytes": hwm_integrated, "hwm_bytes": proc_status_bytes("VmHWM")}))
    return 0


def positive(s):
    v = float(s)
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError("must be a positive number of metres")
    return v


def main(argv):
    p = argparse.ArgumentParser(description="Fuse an fccmesh recording with Open3D's ScalableTSDFVolume.")
    p.add_argument("--recording", required=True, metavar="FILE")
    p.add_argument("--out", metavar="MESH.ply")
    p.add_argument("--voxel", type=positive, metavar="METRES")
    p.add_argument("--sdf-trunc", type=positive, metavar="METRES")
    p.add_argument("--depth-trunc", type=positive, metavar="METRES",
                   help="ignore depths beyond this (default: use every depth)")
    p.add_argument("--threads", type=int, default=1, metavar="N",
                   help="OMP_NUM_THREADS for Open3D (default 1; 0 = leave the environment alone)")
    p.add_argument("--self-test", action="store_true",
                   help="only parse the recording; print frame counts and the first pose")
    p.add_argument("--check-pose", action="store_true",
                   help="check Open3D's extrinsic convention on the first depth frame (needs Open3D)")
    args = p.parse_args(argv)
    if not args.self_test and not args.check_pose and (args.out is None or args.voxel is None or args.sdf_trunc is None):
        p.error("--out, --voxel and --sdf-trunc are required (unless --self-test)")
    try:
        return self_test(args) if args.self_test else fuse(args)
    except RecordingError as e:
        print("open3d_tsdf: %s" % e, file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
