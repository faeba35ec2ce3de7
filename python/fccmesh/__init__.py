"""fccmesh: a Python client of the fccmesh live mesh daemon.

A thin ctypes layer over libfccmesh (the C client library, <fccmesh.h>): connect to a
running fccmeshd, keep its live mesh, read it as numpy arrays.

    import fccmesh
    with fccmesh.Client("unix:/run/fccmeshd/fccmeshd.sock") as c:
        c.wait_idle(1.0)                  # the mesh complete and unchanged for 1 s
        vertices, triangles = c.mesh()    # float32 (N, 3) world coordinates, uint32 (M, 3)

The library is found through FCCMESH_LIBRARY_PATH (the .so file itself, or a folder holding
libfccmesh.so), else the system's library paths.
"""
import ctypes
import ctypes.util
import os
import time

import numpy as np

__all__ = ["Client", "Error", "load_library", "CODING_RAW", "CODING_MESHOPT", "CODING_ZSTD", "CODING_DELTA", "CODING_DIFF", "CODINGS_ALL"]

CODING_RAW, CODING_MESHOPT, CODING_ZSTD, CODING_DELTA, CODING_DIFF = 0, 1, 2, 3, 4
CODINGS_ALL = 31
STATE_NAMES = {0: "wait_snapshot", 1: "in_snapshot", 2: "live", 3: "closed"}
_ERROR_NAMES = {1: "E_MAGIC", 2: "E_VERSION", 3: "E_TYPE", 4: "E_FLAGS", 5: "E_TOOBIG", 6: "E_TRUNCATED",
                7: "E_LENGTH", 8: "E_LIMIT", 9: "E_INDEX", 10: "E_CANON", 11: "E_CODEC", 12: "E_VALUE",
                13: "E_NOMEM", 14: "E_STATE", 15: "E_AUTH", 16: "E_SEQ", 17: "E_FULL", 18: "E_IO",
                19: "E_TIMEOUT", 20: "E_ADDR"}


class Error(Exception):
    """A libfccmesh error: .code is the protocol's error number, .name its E_ name."""

    def __init__(self, code, text, detail=""):
        self.code = code
        self.name = _ERROR_NAMES.get(code, "E_%d" % code)
        super().__init__("%s (%s)%s" % (text, self.name, ": " + detail if detail else ""))


# ---- the C declarations (proto/fccmesh.h) ----

class _Block(ctypes.Structure):
    _fields_ = [("id", ctypes.c_uint64), ("revision", ctypes.c_uint64), ("nv", ctypes.c_uint32),
                ("nt", ctypes.c_uint32), ("keys", ctypes.POINTER(ctypes.c_int32)),
                ("triangles", ctypes.POINTER(ctypes.c_uint32))]


class _Stat(ctypes.Structure):
    _fields_ = [("key", ctypes.c_char_p), ("is_f64", ctypes.c_int), ("u64", ctypes.c_uint64),
                ("f64", ctypes.c_double)]


_ON_BLOCK = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_uint64, ctypes.c_uint64, ctypes.POINTER(_Block))
_ON_SNAPSHOT = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int, ctypes.c_uint64, ctypes.c_uint64)
_ON_DELTA = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_uint64, ctypes.c_uint64, ctypes.c_size_t)
_ON_RESYNC = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_uint64, ctypes.c_uint64)
_ON_STATS = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.POINTER(_Stat), ctypes.c_size_t)
_ON_PONG = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_uint64, ctypes.c_uint64)


class _Callbacks(ctypes.Structure):
    _fields_ = [("user", ctypes.c_void_p), ("on_block", _ON_BLOCK), ("on_snapshot", _ON_SNAPSHOT),
                ("on_delta", _ON_DELTA), ("on_resync", _ON_RESYNC), ("on_stats", _ON_STATS),
                ("on_pong", _ON_PONG)]


class _Options(ctypes.Structure):
    _fields_ = [("token", ctypes.c_char_p), ("codings", ctypes.c_uint32), ("name", ctypes.c_char_p),
                ("timeout_ms", ctypes.c_int), ("cb", _Callbacks), ("why", ctypes.c_char_p),
                ("why_len", ctypes.c_size_t)]


class _Info(ctypes.Structure):
    _fields_ = [("version", ctypes.c_int), ("lattice", ctypes.c_int), ("coding", ctypes.c_int),
                ("block_log2", ctypes.c_int), ("epoch", ctypes.c_uint64), ("seq", ctypes.c_uint64),
                ("s", ctypes.c_double), ("R", ctypes.c_double * 9), ("t", ctypes.c_double * 3),
                ("method", ctypes.c_char * 65), ("units", ctypes.c_char * 17), ("name", ctypes.c_char * 65)]


class _Counters(ctypes.Structure):
    _fields_ = [(n, ctypes.c_uint64) for n in ("messages_in", "bytes_in", "bytes_out", "mesh_messages", "snapshots",
                                                "deltas", "blocks_changed", "resyncs", "stats")]


class _Mesh(ctypes.Structure):
    _fields_ = [("vertices", ctypes.POINTER(ctypes.c_float)), ("triangles", ctypes.POINTER(ctypes.c_uint32)),
                ("nv", ctypes.c_size_t), ("nt", ctypes.c_size_t)]


_lib = None


def load_library(path=None):
    """Load libfccmesh (once): path, else FCCMESH_LIBRARY_PATH, else the system's paths."""
    global _lib
    if _lib is not None and path is None:
        return _lib
    path = path or os.environ.get("FCCMESH_LIBRARY_PATH")
    candidates = []
    if path:
        if os.path.isdir(path):
            candidates += [os.path.join(path, n) for n in ("libfccmesh.so", "libfccmesh.so.0")]
        else:
            candidates.append(path)
    else:
        found = ctypes.util.find_library("fccmesh")
        candidates += [found] if found else []
        candidates.append("libfccmesh.so.0")
    errors = []
    for c in candidates:
        try:
            lib = ctypes.CDLL(c)
            break
        except OSError as e:
            errors.append(str(e))
    else:
        raise OSError("libfccmesh not found (set FCCMESH_LIBRARY_PATH): " + "; ".join(errors or ["no candidate"]))
    P = ctypes.c_void_p
    sig = {
        "fccmesh_strerror": (ctypes.c_char_p, [ctypes.c_int]),
        "fccmesh_connect": (ctypes.c_int, [ctypes.c_char_p, ctypes.POINTER(_Options), ctypes.POINTER(P)]),
        "fccmesh_close": (None, [P]),
        "fccmesh_poll": (ctypes.c_int, [P, ctypes.c_int]),
        "fccmesh_wait_live": (ctypes.c_int, [P, ctypes.c_int]),
        "fccmesh_wait_idle": (ctypes.c_int, [P, ctypes.c_int, ctypes.c_int]),
        "fccmesh_ping": (ctypes.c_int, [P, ctypes.c_uint64]),
        "fccmesh_request_stats": (ctypes.c_int, [P]),
        "fccmesh_send_pose": (ctypes.c_int, [P, ctypes.c_char_p, ctypes.c_uint64, ctypes.c_double * 3,
                                             ctypes.c_double * 4]),
        "fccmesh_resync": (ctypes.c_int, [P]),
        "fccmesh_fd": (ctypes.c_int, [P]),
        "fccmesh_get_state": (ctypes.c_int, [P]),
        "fccmesh_get_info": (None, [P, ctypes.POINTER(_Info)]),
        "fccmesh_get_counters": (None, [P, ctypes.POINTER(_Counters)]),
        "fccmesh_error_text": (ctypes.c_char_p, [P]),
        "fccmesh_block_count": (ctypes.c_size_t, [P]),
        "fccmesh_triangle_count": (ctypes.c_uint64, [P]),
        "fccmesh_vertex_count": (ctypes.c_size_t, [P]),
        "fccmesh_get_mesh": (ctypes.c_int, [P, ctypes.c_int, ctypes.POINTER(_Mesh)]),
        "fccmesh_mesh_free": (None, [ctypes.POINTER(_Mesh)]),
        "fccmesh_get_surface": (ctypes.c_int, [P, ctypes.c_int, ctypes.c_int, ctypes.c_uint32, ctypes.POINTER(_Mesh),
                                               ctypes.POINTER(ctypes.POINTER(ctypes.c_uint8))]),
        "fccmesh_fill_triangle_count": (ctypes.c_uint64, [P]),
        "fccmesh_free": (None, [ctypes.c_void_p]),
        "fccmesh_get_stats": (ctypes.c_size_t, [P, ctypes.POINTER(_Stat), ctypes.c_size_t]),
    }
    for name, (res, args) in sig.items():
        f = getattr(lib, name)
        f.restype = res
        f.argtypes = args
    if path is None:
        _lib = lib
    return lib


MIN_COMPONENT_DEFAULT = 32  # fccmesh.h FCCMESH_MIN_COMPONENT_DEFAULT


def _codings(codings):
    if codings in (None, "all"):
        return CODINGS_ALL
    if isinstance(codings, str):
        names = {"raw": CODING_RAW, "meshopt": CODING_MESHOPT, "zstd": CODING_ZSTD, "delta": CODING_DELTA, "diff": CODING_DIFF}
        mask = 0
        for n in codings.split(","):
            if n not in names:
                raise ValueError("unknown coding %r (raw, meshopt, zstd, delta, diff, all)" % n)
            mask |= 1 << names[n]
        return mask
    return int(codings)


class Client:
    """One connection to an fccmeshd (or any server of the fccmesh protocol).

    address: "unix:PATH" or "tcp://HOST:PORT"; token: the server's --token, if it has one;
    codings: "all", a comma list of raw/meshopt/zstd/delta/diff, or a mask of 1 << coding (raw is always
    offered). Not thread-safe: call it from one thread (callbacks run inside poll/wait_*).
    """

    def __init__(self, address, token=None, codings="all", name="fccmesh-python", timeout=5.0, library=None):
        self._lib = load_library(library)
        self._c = ctypes.c_void_p()
        self._delta_cb = None
        self._error = None
        # the C side keeps the options' callbacks: keep the ctypes thunks alive with the object
        self._thunk_delta = _ON_DELTA(self._on_delta)
        o = _Options()
        o.token = token.encode() if token else None
        o.codings = _codings(codings)
        o.name = name.encode() if name else None
        o.timeout_ms = max(1, int(timeout * 1000))
        o.cb.on_delta = self._thunk_delta
        why = ctypes.create_string_buffer(1100)
        o.why = ctypes.cast(why, ctypes.c_char_p)
        o.why_len = len(why)
        self._opt = o
        r = self._lib.fccmesh_connect(address.encode(), ctypes.byref(o), ctypes.byref(self._c))
        o.why, o.why_len = None, 0
        if r < 0:
            detail = why.value.decode(errors="replace")
            raise Error(-r, self._lib.fccmesh_strerror(r).decode(), address + (": " + detail if detail else ""))

    # ---- life ----
    def close(self):
        if self._c:
            self._lib.fccmesh_close(self._c)
            self._c = ctypes.c_void_p()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    def _check(self, r):
        if self._error is not None:
            e, self._error = self._error, None
            raise e
        if r < 0:
            text = (self._lib.fccmesh_error_text(self._c) or b"").decode(errors="replace")
            raise Error(-r, self._lib.fccmesh_strerror(r).decode(), text)
        return r

    def _handle(self):
        if not self._c:
            raise Error(18, "client closed")
        return self._c

    # ---- driving the connection ----
    def poll(self, timeout=0.0):
        """Read and apply what arrives within timeout seconds (None: wait). Returns the number
        of mesh messages (snapshot parts, deltas) applied."""
        ms = -1 if timeout is None else int(timeout * 1000)
        return self._check(self._lib.fccmesh_poll(self._handle(), ms))

    def wait_live(self, timeout=10.0):
        """Until the first complete snapshot is held. Raises Error(E_TIMEOUT) after timeout."""
        self._check(self._lib.fccmesh_wait_live(self._handle(), int(timeout * 1000)))

    def wait_idle(self, seconds=1.0, timeout=60.0):
        """Until the mesh is complete and no mesh update came for `seconds`. True when idle,
        False when `timeout` seconds passed first."""
        r = self._lib.fccmesh_wait_idle(self._handle(), int(seconds * 1000), int(timeout * 1000))
        if r == -19:
            return False
        self._check(r)
        return True

    def on_delta(self, callback):
        """callback(epoch, seq, records) after every applied DELTA (records: the block records
        it carried, removals included). None removes it."""
        self._delta_cb = callback

    def _on_delta(self, user, epoch, seq, records):
        if self._delta_cb is not None and self._error is None:
            try:
                self._delta_cb(epoch, seq, records)
            except Exception as e:   # raised again from the poll that ran the callback
                self._error = e

    # ---- the mesh ----
    def mesh(self, world=True, surface="measured", min_component=MIN_COMPONENT_DEFAULT, mask=False):
        """The mesh welded: (vertices float32 (N, 3), triangles uint32 (M, 3)); world
        coordinates (metres) or, world=False, lattice coordinates.

        surface="measured" (the default): what the views measured, open where nothing was seen,
        each vertex one fan, measured components of fewer than min_component triangles held
        back; surface="closed": with the fill that closes it. The same meshes fccmesh-cat
        writes with --surface, bit for bit. mask=True adds a third array, bool (M,): True for a
        measured triangle, False for fill (docs/depth-fusion.md, "Measured and fill")."""
        kinds = {"measured": 0, "closed": 1}
        if surface not in kinds:
            raise ValueError("surface must be 'measured' or 'closed', not %r" % (surface,))
        if not 0 <= int(min_component) < 2 ** 32:
            raise ValueError("min_component must be 0 .. 2^32-1")
        m = _Mesh()
        flags = ctypes.POINTER(ctypes.c_uint8)()
        self._check(self._lib.fccmesh_get_surface(self._handle(), 1 if world else 0, kinds[surface],
                                                  int(min_component), ctypes.byref(m), ctypes.byref(flags)))
        try:
            v = np.ctypeslib.as_array(m.vertices, shape=(m.nv * 3,)).reshape(m.nv, 3).copy() if m.nv else \
                np.zeros((0, 3), np.float32)
            t = np.ctypeslib.as_array(m.triangles, shape=(m.nt * 3,)).reshape(m.nt, 3).copy() if m.nt else \
                np.zeros((0, 3), np.uint32)
            k = np.ctypeslib.as_array(flags, shape=(m.nt,)).astype(bool) if m.nt and flags else \
                np.zeros((0,), bool)
        finally:
            self._lib.fccmesh_mesh_free(ctypes.byref(m))
            self._lib.fccmesh_free(ctypes.cast(flags, ctypes.c_void_p))
        v, t = v.astype(np.float32, copy=False), t.astype(np.uint32, copy=False)
        return (v, t, k) if mask else (v, t)

    @property
    def fill_triangle_count(self):
        """Triangles in fill records now (triangle_count less this are measured)."""
        return self._lib.fccmesh_fill_triangle_count(self._handle())

    @property
    def block_count(self):
        return self._lib.fccmesh_block_count(self._handle())

    @property
    def triangle_count(self):
        return self._lib.fccmesh_triangle_count(self._handle())

    @property
    def vertex_count(self):
        return self._lib.fccmesh_vertex_count(self._handle())

    @property
    def state(self):
        return STATE_NAMES.get(self._lib.fccmesh_get_state(self._handle()), "unknown")

    @property
    def info(self):
        """What the server said in WELCOME: method, lattice, spacing s, rotation R, translation t..."""
        i = _Info()
        self._lib.fccmesh_get_info(self._handle(), ctypes.byref(i))
        return {"version": i.version, "lattice": ("fcc", "cubic")[i.lattice] if i.lattice in (0, 1) else i.lattice,
                "coding": ("raw", "meshopt", "zstd", "delta", "diff")[i.coding] if 0 <= i.coding < 5 else i.coding,
                "block_log2": i.block_log2, "epoch": i.epoch, "seq": i.seq, "s": i.s, "R": list(i.R), "t": list(i.t),
                "method": i.method.decode(), "units": i.units.decode(), "name": i.name.decode()}

    @property
    def counters(self):
        k = _Counters()
        self._lib.fccmesh_get_counters(self._handle(), ctypes.byref(k))
        return {n: getattr(k, n) for n, _ in _Counters._fields_}

    # ---- requests ----
    def stats(self, timeout=2.0):
        """Ask the server for STATS and wait for them: a dict key -> int or float."""
        c = self._handle()
        before = self.counters["stats"]
        self._check(self._lib.fccmesh_request_stats(c))
        end = time.monotonic() + timeout
        while self.counters["stats"] == before:
            left = end - time.monotonic()
            if left <= 0:
                raise Error(19, "no STATS within %.1f s" % timeout)
            self.poll(min(left, 0.1))
        buf = (_Stat * 64)()
        n = self._lib.fccmesh_get_stats(c, buf, 64)
        return {buf[i].key.decode(): (buf[i].f64 if buf[i].is_f64 else buf[i].u64) for i in range(min(n, 64))}

    def ping(self, nonce=0):
        self._check(self._lib.fccmesh_ping(self._handle(), nonce))

    def send_pose(self, source, timestamp_ns, p, q):
        """POSE (protocol version 2): camera-to-world pose of the daemon's source `source` at
        the sensor time timestamp_ns: world = R(q) cam + p, q = (x, y, z, w)."""
        pp = (ctypes.c_double * 3)(*[float(x) for x in p])
        qq = (ctypes.c_double * 4)(*[float(x) for x in q])
        self._check(self._lib.fccmesh_send_pose(self._handle(), source.encode(), int(timestamp_ns), pp, qq))

    def resync(self):
        self._check(self._lib.fccmesh_resync(self._handle()))

    def fileno(self):
        return self._lib.fccmesh_fd(self._handle())
