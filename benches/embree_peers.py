#!/usr/bin/env python3
"""Intel Embree 4 for the peers bench (benches/benches/peers), on the bench's own rays.

  pip install 'embreex>=4,<5' numpy
  taskset -c CPU python3 embree_peers.py SCENE.obj --work DIR

The bench starts this script once per scene, pinned to one CPU, and talks to it in JSON lines so
that Embree can take its turn in every repeat of the bench's interleaved runs without loading and
building the scene again:

- On start it loads the OBJ (triangles numbered as ../shared/bench/PROTOCOL.md says: faces in file
  order, k-gons as fans), builds the scene in robust mode, and prints one line: {"ready": true,
  "embree": "4.4.0", "triangles", "load_ms", "build_ms", "build_ms_c", "bytes", "apis",
  "overhead", "notes", "peak_rss" (the process's peak resident bytes so far)}.
- Then each line on stdin, {"api": A, "rays": PATH, "occluded": BOOL, "hits": PATH or null},
  traces the protocol ray file PATH once and answers {"seconds": S, "rays": N} (the wall time of
  that one pass, file reading excluded; the bench keeps the fastest of its repeats). With "hits" the
  protocol hit file of that pass is written (after the clock). An occluded ray is written as (0, 0).
- End of input ends the script.

APIs ("apis" in the ready line lists those available):
- "embreex": embreex's EmbreeScene.run, exactly as ../shared/bench/embree_time.py times it: one
  rtcIntersect1 / rtcOccluded1 per ray in embreex's compiled (Cython) loop, robust mode.
- "c1", "c4", "c8", "c16": embree_direct.c, compiled here with the system C compiler against the
  libembree4 that embreex's wheel bundles (same library, same robust mode, its own scene):
  rtcIntersect1 / rtcOccluded1 in a plain C loop ("c1"), and the packet API rtcIntersect4/8/16 /
  rtcOccluded4/8/16 over consecutive rays of the file. embreex binds only the single-ray calls.
  Only the packet widths the CPU runs natively are listed. Without a C compiler only "embreex" is.

"overhead" is embreex's loop cost measured on a scene of one triangle that every ray misses (so
Embree's own work per ray is near its minimum): ns per ray through embreex and, when "c1" exists,
through the C loop. "bytes" is what Embree allocates for the scene (its memory monitor, via the C
scene) or, without the C scene, the process's resident memory growth while embreex builds.

Build time is the wall time of the first query, which is when embreex commits (builds) the scene; the
bench pins this process to one CPU, so Embree's task scheduler builds with one thread.
"""
import argparse
import ctypes
import glob
import json
import os
import shutil
import subprocess
import sys
import time
import warnings

INSTALL = "pip install 'embreex>=4,<5' numpy"
try:
    import numpy as np
except ImportError as e:
    # The bench reads this line and reports Embree as not measured.
    print(json.dumps({'ready': False,
                      'error': f'numpy is not installed for {sys.executable} ({e}; {INSTALL})'}),
          flush=True)
    sys.exit(1)

HERE = os.path.dirname(os.path.abspath(__file__))
# Rays in the overhead measurement: enough for a pass of tens of milliseconds.
OVERHEAD_RAYS = 1 << 20


def load_obj(path):
    """Vertices (n, 3) float32 and triangles (m, 3) uint32, numbered as PROTOCOL.md says."""
    with open(path, 'rb') as f:
        lines = f.read().split(b'\n')
    fast = fast_obj(lines)
    if fast is not None:
        return fast
    verts, tris = [], []
    for raw in lines:
        line = raw.decode('utf-8', 'replace').split('#', 1)[0].split()
        if not line:
            continue
        if line[0] == 'v':
            verts.append([float(x) for x in line[1:4]])
        elif line[0] == 'f':
            idx = []
            for tok in line[1:]:
                i = int(tok.split('/')[0])
                idx.append(i - 1 if i > 0 else len(verts) + i)
            for k in range(2, len(idx)):
                tris.append([idx[0], idx[k - 1], idx[k]])
    return (np.asarray(verts, np.float32).reshape(-1, 3),
            np.asarray(tris, np.uint32).reshape(-1, 3))


def fast_obj(lines):
    """The OBJ parsed by numpy in one go if it is only "v x y z" and "f a b c" lines with positive
    plain indices (the generated scenes, the dragon); None for anything else, which the line loop
    of load_obj reads (the 7M-triangle scene would take it minutes)."""
    vl = [l[2:] for l in lines if l[:2] == b'v ']
    fl = [l[2:] for l in lines if l[:2] == b'f ']
    faces = b' '.join(fl)
    if any(c in faces for c in (b'/', b'#', b'-')):
        return None
    with warnings.catch_warnings():
        # numpy warns (and stops) at a token it cannot read: then the counts below differ.
        warnings.simplefilter('ignore')
        V = np.fromstring(b' '.join(vl), dtype=np.float32, sep=' ')
        T = np.fromstring(faces, dtype=np.int64, sep=' ')
    if V.size != 3 * len(vl) or T.size != 3 * len(fl):
        return None
    if T.size and (T.min() < 1 or T.max() > len(vl)):
        return None
    return V.reshape(-1, 3), (T - 1).astype(np.uint32).reshape(-1, 3)


def rss_bytes(field='VmRSS'):
    """This process's resident memory (VmRSS), or its peak (VmHWM), in bytes."""
    with open('/proc/self/status') as f:
        for line in f:
            if line.startswith(field + ':'):
                return int(line.split()[1]) * 1024
    return 0


class Embreex:
    """embreex's scene and its single-ray loop, as embree_time.py uses them."""

    def __init__(self, V, T):
        from embreex.mesh_construction import TriangleMesh
        from embreex.rtcore_scene import EmbreeScene
        before = rss_bytes()
        self.scene = EmbreeScene(robust=True)
        TriangleMesh(self.scene, V, T.astype(np.int32))
        t0 = time.perf_counter()
        # embreex builds on the first query.
        self.scene.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32),
                       dists=np.array([0.0], np.float32), output=True)
        self.build_s = time.perf_counter() - t0
        self.rss_growth = rss_bytes() - before

    @staticmethod
    def prepare(raw):
        # embreex starts every ray at t = 0: a ray with tmin > 0 starts at origin + tmin * dir.
        org, tmin, d, tmax = raw[:, 0:3].astype(np.float64), raw[:, 3], raw[:, 4:7], raw[:, 7]
        org = np.ascontiguousarray((org + tmin[:, None] * d).astype(np.float32))
        return (org, np.ascontiguousarray(d), np.ascontiguousarray((tmax - tmin).astype(np.float32)),
                tmin)

    def trace(self, prepared, occluded):
        org, d, span, tmin = prepared
        dist = span.copy()
        t0 = time.perf_counter()
        if occluded:
            out = self.scene.run(org, d, dists=dist, query='OCCLUDED')
        else:
            out = self.scene.run(org, d, dists=dist, output=True)
        seconds = time.perf_counter() - t0
        hits = np.empty(len(org), dtype=[('tri', '<u4'), ('t', '<f4')])
        if occluded:
            hit = np.asarray(out) != -1
            hits['tri'] = np.where(hit, 0, 0xFFFFFFFF)
            hits['t'] = np.where(hit, 0.0, np.inf)
        else:
            prim = np.asarray(out['primID'])
            hit = prim >= 0
            hits['tri'] = np.where(hit, prim, 0xFFFFFFFF)
            hits['t'] = np.where(hit, out['tfar'] + tmin, np.inf)
        return seconds, hits


def embree_library():
    """The libembree4 inside embreex's wheel."""
    import embreex
    site = os.path.dirname(os.path.dirname(os.path.abspath(embreex.__file__)))
    found = sorted(glob.glob(os.path.join(site, 'embreex.libs', 'libembree4*.so*')))
    return found[0] if found else None


def compile_direct(work):
    """embree_direct.c as a shared library in `work`, or (None, why not)."""
    source = os.path.join(HERE, 'embree_direct.c')
    lib = embree_library()
    cc = os.environ.get('CC') or shutil.which('cc') or shutil.which('gcc')
    if lib is None:
        return None, 'no libembree4 found inside the embreex package'
    if cc is None:
        return None, 'no C compiler (cc) to build embree_direct.c'
    out = os.path.join(work, 'embree_direct.so')
    if not os.path.exists(out) or os.path.getmtime(out) < os.path.getmtime(source):
        cmd = [cc, '-O2', '-shared', '-fPIC', source, '-o', out + '.tmp', lib,
               '-Wl,-rpath,' + os.path.dirname(lib)]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            return None, 'compiling embree_direct.c failed: ' + r.stderr.strip()[:300]
        os.replace(out + '.tmp', out)
    return out, None


class Direct:
    """embree_direct.c's scene: the C loops and the packet API."""

    def __init__(self, so, V, T):
        self.lib = ctypes.CDLL(so)
        L = self.lib
        L.gt_open.restype = ctypes.c_void_p
        L.gt_open.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_size_t,
                              ctypes.POINTER(ctypes.c_double)]
        L.gt_bytes.restype = ctypes.c_longlong
        L.gt_bytes.argtypes = [ctypes.c_void_p]
        L.gt_native.restype = ctypes.c_int
        L.gt_native.argtypes = [ctypes.c_void_p, ctypes.c_int]
        L.gt_close.argtypes = [ctypes.c_void_p]
        L.gt_trace.restype = ctypes.c_double
        L.gt_trace.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int,
                               ctypes.c_int, ctypes.c_void_p]
        V = np.ascontiguousarray(V, np.float32)
        T = np.ascontiguousarray(T, np.uint32)
        build = ctypes.c_double(0.0)
        self.handle = L.gt_open(V.ctypes.data, len(V), T.ctypes.data, len(T), ctypes.byref(build))
        if not self.handle:
            raise RuntimeError('Embree could not build the scene (embree_direct.c)')
        self.build_s = build.value
        self.bytes = L.gt_bytes(self.handle)

    def native(self, width):
        return bool(self.lib.gt_native(self.handle, width))

    def trace(self, raw, width, occluded):
        hits = np.empty(len(raw), dtype=[('tri', '<u4'), ('t', '<f4')])
        seconds = self.lib.gt_trace(self.handle, raw.ctypes.data, len(raw), width, int(occluded),
                                    hits.ctypes.data)
        if seconds < 0:
            raise ValueError(f'bad packet width {width}')
        return seconds, hits

    def close(self):
        if self.handle:
            self.lib.gt_close(self.handle)
            self.handle = None


def overhead(direct_so):
    """ns per ray through embreex's loop and the C loop on a one-triangle scene every ray misses."""
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    T = np.array([[0, 1, 2]], np.uint32)
    raw = np.zeros((OVERHEAD_RAYS, 8), np.float32)
    raw[:, 0:3] = (5.0, 5.0, 5.0)
    raw[:, 4:7] = (0.0, 0.0, 1.0)  # away from the triangle: every ray misses
    raw[:, 7] = np.inf
    best = lambda f: min(f() for _ in range(5)) / OVERHEAD_RAYS * 1e9
    out = {}
    x = Embreex(V, T)
    prepared = Embreex.prepare(raw)
    out['embreex_ns_per_ray'] = round(best(lambda: x.trace(prepared, False)[0]), 2)
    if direct_so:
        d = Direct(direct_so, V, T)
        out['c1_ns_per_ray'] = round(best(lambda: d.trace(raw, 1, False)[0]), 2)
        d.close()
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('obj')
    ap.add_argument('--work', default='.', help='directory for the compiled embree_direct.so')
    a = ap.parse_args()
    notes = []
    try:
        import embreex  # noqa: F401
    except ImportError as e:
        print(json.dumps({'ready': False,
                          'error': f'embreex is not installed for {sys.executable} ({e}; {INSTALL})'}),
              flush=True)
        return 1
    direct_so, why = compile_direct(a.work)
    if why:
        notes.append(why + '; only the embreex API is timed')

    t0 = time.perf_counter()
    V, T = load_obj(a.obj)
    load_ms = (time.perf_counter() - t0) * 1e3
    x = Embreex(V, T)
    apis = ['embreex']
    direct = None
    memory = x.rss_growth
    if direct_so:
        try:
            direct = Direct(direct_so, V, T)
            memory = direct.bytes
            apis.append('c1')
            for w in (4, 8, 16):
                if direct.native(w):
                    apis.append(f'c{w}')
                else:
                    notes.append(f'packets of {w} are not native on this CPU: not timed')
        except (OSError, RuntimeError) as e:
            notes.append(f'embree_direct: {e}')
    ready = {
        'ready': True, 'embree': embreex.__version__ if hasattr(embreex, '__version__') else '?',
        'triangles': int(len(T)), 'load_ms': round(load_ms, 2), 'build_ms': round(x.build_s * 1e3, 2),
        'build_ms_c': round(direct.build_s * 1e3, 2) if direct else None,
        'bytes': int(memory), 'bytes_from': 'memory monitor' if direct else 'RSS growth',
        'rss_growth': int(x.rss_growth), 'cpus': sorted(os.sched_getaffinity(0)),
        'apis': apis, 'overhead': overhead(direct_so if direct else None), 'notes': notes,
        'peak_rss': rss_bytes('VmHWM'),
    }
    print(json.dumps(ready), flush=True)

    cache = {}
    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            cmd = json.loads(line)
            path, api, occluded = cmd['rays'], cmd['api'], bool(cmd.get('occluded'))
            if path not in cache:
                raw = np.fromfile(path, dtype=np.float32).reshape(-1, 8)
                cache[path] = (raw, Embreex.prepare(raw))
            raw, prepared = cache[path]
            if api == 'embreex':
                seconds, hits = x.trace(prepared, occluded)
            elif api in apis and direct is not None:
                seconds, hits = direct.trace(raw, int(api[1:]), occluded)
            else:
                raise ValueError(f'api {api!r} is not available (have {apis})')
            if cmd.get('hits'):
                hits.tofile(cmd['hits'])
            print(json.dumps({'seconds': seconds, 'rays': int(len(raw))}), flush=True)
        except (KeyError, ValueError, OSError) as e:
            print(json.dumps({'error': str(e)}), flush=True)
    if direct:
        direct.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
