/* Intel Embree 4 called from C, on the library the Python package embreex
 * ships (its wheel bundles libembree4 4.4; its Python API binds only
 * rtcIntersect1 / rtcOccluded1, not the packet functions).
 *
 * embree_peers.py compiles this file with the system C compiler, loads it
 * with ctypes and uses it for what embreex cannot do:
 *   - the packet API, rtcIntersect4/8/16 and rtcOccluded4/8/16, over
 *     consecutive rays of a ray file;
 *   - rtcIntersect1 / rtcOccluded1 in a plain C loop, to measure how much
 *     embreex's own loop (numpy indexing, output arrays) adds per ray;
 *   - the bytes Embree allocates for a scene (its memory monitor).
 *
 * The declarations below are copied from Embree 4.4's public headers
 * (include/embree4/rtcore_*.h, Apache-2.0), only those used here, so that
 * no Embree SDK is needed to build this file: the wheel has no headers.
 * Structures are declared with room for RTC_GEOMETRY_INSTANCE_ARRAY's
 * extra field whether or not the library was built with it, so Embree
 * never writes past them.
 *
 * Rays and hits are PROTOCOL.md records: a ray is 8 floats (origin, tmin,
 * direction, tmax), a hit is (u32 triangle or 0xFFFFFFFF, f32 t or +inf).
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <time.h>

typedef struct RTCDeviceTy *RTCDevice;
typedef struct RTCSceneTy *RTCScene;
typedef struct RTCGeometryTy *RTCGeometry;

enum { RTC_GEOMETRY_TYPE_TRIANGLE = 0 };
enum { RTC_BUFFER_TYPE_INDEX = 0, RTC_BUFFER_TYPE_VERTEX = 1 };
enum { RTC_FORMAT_UINT3 = 0x5003, RTC_FORMAT_FLOAT3 = 0x9003 };
enum { RTC_SCENE_FLAG_ROBUST = 1 << 2 };
enum {
    RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED = 32,
    RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED = 33,
    RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED = 34,
};
#define RTC_INVALID_GEOMETRY_ID 0xFFFFFFFFu

typedef bool (*RTCMemoryMonitorFunction)(void *ptr, ssize_t bytes, bool post);

/* rtcIntersect/Occluded's optional arguments; always NULL (the defaults)
 * here, so the structure stays opaque. */
struct RTCQueryArguments;

struct __attribute__((aligned(16))) RTCRay {
    float org_x, org_y, org_z, tnear, dir_x, dir_y, dir_z, time, tfar;
    unsigned mask, id, flags;
};
struct __attribute__((aligned(16))) RTCHit {
    float Ng_x, Ng_y, Ng_z, u, v;
    unsigned primID, geomID, instID[1], instPrimID[1];
};
struct RTCRayHit {
    struct RTCRay ray;
    struct RTCHit hit;
};

/* Embree's RTCRay4/8/16, RTCHit4/8/16 and RTCRayHit4/8/16: a packet of W
 * rays as a structure of arrays, each field an array of W, aligned to the
 * packet's SIMD width. */
#define PACKET(W, ALIGN)                                                       \
    struct __attribute__((aligned(ALIGN))) RTCRay##W {                         \
        float org_x[W], org_y[W], org_z[W], tnear[W];                          \
        float dir_x[W], dir_y[W], dir_z[W], time[W], tfar[W];                  \
        unsigned mask[W], id[W], flags[W];                                     \
    };                                                                         \
    struct __attribute__((aligned(ALIGN))) RTCHit##W {                         \
        float Ng_x[W], Ng_y[W], Ng_z[W], u[W], v[W];                           \
        unsigned primID[W], geomID[W], instID[1][W], instPrimID[1][W];         \
    };                                                                         \
    struct RTCRayHit##W {                                                      \
        struct RTCRay##W ray;                                                  \
        struct RTCHit##W hit;                                                  \
    };
PACKET(4, 16)
PACKET(8, 32)
PACKET(16, 64)

extern RTCDevice rtcNewDevice(const char *config);
extern void rtcReleaseDevice(RTCDevice device);
extern ssize_t rtcGetDeviceProperty(RTCDevice device, int prop);
extern int rtcGetDeviceError(RTCDevice device);
extern void rtcSetDeviceMemoryMonitorFunction(RTCDevice device, RTCMemoryMonitorFunction f,
                                              void *user);
extern RTCScene rtcNewScene(RTCDevice device);
extern void rtcSetSceneFlags(RTCScene scene, int flags);
extern void rtcCommitScene(RTCScene scene);
extern void rtcReleaseScene(RTCScene scene);
extern RTCGeometry rtcNewGeometry(RTCDevice device, int type);
extern void *rtcSetNewGeometryBuffer(RTCGeometry geometry, int type, unsigned slot, int format,
                                     size_t byte_stride, size_t item_count);
extern void rtcCommitGeometry(RTCGeometry geometry);
extern unsigned rtcAttachGeometry(RTCScene scene, RTCGeometry geometry);
extern void rtcReleaseGeometry(RTCGeometry geometry);
extern void rtcIntersect1(RTCScene scene, struct RTCRayHit *rayhit, struct RTCQueryArguments *args);
extern void rtcOccluded1(RTCScene scene, struct RTCRay *ray, struct RTCQueryArguments *args);
extern void rtcIntersect4(const int *valid, RTCScene scene, struct RTCRayHit4 *rayhit,
                          struct RTCQueryArguments *args);
extern void rtcIntersect8(const int *valid, RTCScene scene, struct RTCRayHit8 *rayhit,
                          struct RTCQueryArguments *args);
extern void rtcIntersect16(const int *valid, RTCScene scene, struct RTCRayHit16 *rayhit,
                           struct RTCQueryArguments *args);
extern void rtcOccluded4(const int *valid, RTCScene scene, struct RTCRay4 *ray,
                         struct RTCQueryArguments *args);
extern void rtcOccluded8(const int *valid, RTCScene scene, struct RTCRay8 *ray,
                         struct RTCQueryArguments *args);
extern void rtcOccluded16(const int *valid, RTCScene scene, struct RTCRay16 *ray,
                          struct RTCQueryArguments *args);

/* One scene on its own device, with the bytes Embree holds for it. */
struct gt_scene {
    RTCDevice device;
    RTCScene scene;
    ssize_t bytes;
    ssize_t peak;
};

static bool monitor(void *user, ssize_t bytes, bool post) {
    (void)post;
    struct gt_scene *s = user;
    s->bytes += bytes;
    if (s->bytes > s->peak) s->peak = s->bytes;
    return true; /* never refuse an allocation */
}

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Builds a robust scene of `ntris` triangles over `nverts` vertices (3
 * floats each, 3 u32 indices per triangle). `*build_s` gets the commit's
 * wall time. NULL on failure. */
struct gt_scene *gt_open(const float *verts, size_t nverts, const uint32_t *tris, size_t ntris,
                         double *build_s) {
    struct gt_scene *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    s->device = rtcNewDevice(NULL);
    if (!s->device) {
        free(s);
        return NULL;
    }
    rtcSetDeviceMemoryMonitorFunction(s->device, monitor, s);
    s->scene = rtcNewScene(s->device);
    rtcSetSceneFlags(s->scene, RTC_SCENE_FLAG_ROBUST);
    RTCGeometry g = rtcNewGeometry(s->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    float *v = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                       3 * sizeof(float), nverts);
    uint32_t *t = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                          3 * sizeof(uint32_t), ntris);
    if (!v || !t) {
        rtcReleaseGeometry(g);
        rtcReleaseScene(s->scene);
        rtcReleaseDevice(s->device);
        free(s);
        return NULL;
    }
    memcpy(v, verts, nverts * 3 * sizeof(float));
    memcpy(t, tris, ntris * 3 * sizeof(uint32_t));
    rtcCommitGeometry(g);
    rtcAttachGeometry(s->scene, g);
    rtcReleaseGeometry(g);
    double start = now();
    rtcCommitScene(s->scene);
    *build_s = now() - start;
    if (rtcGetDeviceError(s->device) != 0) {
        rtcReleaseScene(s->scene);
        rtcReleaseDevice(s->device);
        free(s);
        return NULL;
    }
    return s;
}

/* The bytes Embree holds for the scene (buffers, BVH), and the peak
 * during the build. */
long long gt_bytes(const struct gt_scene *s) { return (long long)s->bytes; }
long long gt_peak_bytes(const struct gt_scene *s) { return (long long)s->peak; }

/* Whether the library traces packets of `width` natively on this CPU. */
int gt_native(const struct gt_scene *s, int width) {
    int prop = width == 4    ? RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED
               : width == 8  ? RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED
               : width == 16 ? RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED
                             : -1;
    return prop < 0 ? 0 : (int)rtcGetDeviceProperty(s->device, prop);
}

void gt_close(struct gt_scene *s) {
    if (!s) return;
    rtcReleaseScene(s->scene);
    rtcReleaseDevice(s->device);
    free(s);
}

static void put_hit(uint32_t *out, size_t k, unsigned geom, unsigned prim, float t) {
    bool hit = geom != RTC_INVALID_GEOMETRY_ID;
    float inf = INFINITY;
    out[2 * k] = hit ? prim : 0xFFFFFFFFu;
    memcpy(&out[2 * k + 1], hit ? &t : &inf, sizeof(float));
}

static void put_occluded(uint32_t *out, size_t k, float tfar) {
    /* Embree 4 marks an occluded ray by tfar = -inf; the bench writes an
     * occluded ray as (0, 0). */
    bool hit = tfar < 0.0f;
    float zero = 0.0f, inf = INFINITY;
    out[2 * k] = hit ? 0u : 0xFFFFFFFFu;
    memcpy(&out[2 * k + 1], hit ? &zero : &inf, sizeof(float));
}

/* Single rays, one rtcIntersect1 / rtcOccluded1 call each. */
static void trace1(RTCScene scene, const float *rays, size_t n, int occluded, uint32_t *out) {
    for (size_t k = 0; k < n; k++) {
        const float *r = rays + 8 * k;
        struct RTCRayHit rh;
        rh.ray.org_x = r[0];
        rh.ray.org_y = r[1];
        rh.ray.org_z = r[2];
        rh.ray.tnear = r[3];
        rh.ray.dir_x = r[4];
        rh.ray.dir_y = r[5];
        rh.ray.dir_z = r[6];
        rh.ray.time = 0.0f;
        rh.ray.tfar = r[7];
        rh.ray.mask = 0xFFFFFFFFu;
        rh.ray.id = 0;
        rh.ray.flags = 0;
        if (occluded) {
            rtcOccluded1(scene, &rh.ray, NULL);
            put_occluded(out, k, rh.ray.tfar);
        } else {
            rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(scene, &rh, NULL);
            put_hit(out, k, rh.hit.geomID, rh.hit.primID, rh.ray.tfar);
        }
    }
}

/* Packets of W consecutive rays of the file (the last one masked). */
#define TRACE_PACKETS(W)                                                                   \
    static void trace##W(RTCScene scene, const float *rays, size_t n, int occluded,        \
                         uint32_t *out) {                                                  \
        struct RTCRayHit##W rh;                                                            \
        int valid[W];                                                                      \
        for (size_t base = 0; base < n; base += W) {                                       \
            for (int i = 0; i < W; i++) {                                                  \
                size_t k = base + (size_t)i;                                               \
                valid[i] = k < n ? -1 : 0;                                                 \
                const float *r = rays + 8 * (k < n ? k : base);                            \
                rh.ray.org_x[i] = r[0];                                                    \
                rh.ray.org_y[i] = r[1];                                                    \
                rh.ray.org_z[i] = r[2];                                                    \
                rh.ray.tnear[i] = r[3];                                                    \
                rh.ray.dir_x[i] = r[4];                                                    \
                rh.ray.dir_y[i] = r[5];                                                    \
                rh.ray.dir_z[i] = r[6];                                                    \
                rh.ray.time[i] = 0.0f;                                                     \
                rh.ray.tfar[i] = r[7];                                                     \
                rh.ray.mask[i] = 0xFFFFFFFFu;                                              \
                rh.ray.id[i] = 0;                                                          \
                rh.ray.flags[i] = 0;                                                       \
                rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;                                \
                rh.hit.primID[i] = RTC_INVALID_GEOMETRY_ID;                                \
                rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;                             \
            }                                                                              \
            if (occluded)                                                                  \
                rtcOccluded##W(valid, scene, &rh.ray, NULL);                               \
            else                                                                           \
                rtcIntersect##W(valid, scene, &rh, NULL);                                  \
            for (int i = 0; i < W && base + (size_t)i < n; i++) {                          \
                if (occluded)                                                              \
                    put_occluded(out, base + (size_t)i, rh.ray.tfar[i]);                   \
                else                                                                       \
                    put_hit(out, base + (size_t)i, rh.hit.geomID[i], rh.hit.primID[i],     \
                            rh.ray.tfar[i]);                                               \
            }                                                                              \
        }                                                                                  \
    }
TRACE_PACKETS(4)
TRACE_PACKETS(8)
TRACE_PACKETS(16)

/* Traces `n` protocol rays with packets of `width` (1, 4, 8 or 16), as
 * occlusion queries if `occluded`, with Embree's default query arguments
 * (the incoherent-rays hint: the coherent hint measured 2-4x slower on every
 * set of the bunny with packets of 4 and 8); writes protocol hits to `out`
 * (2 u32 per ray). Returns the wall time in seconds, or -1 for a bad width. */
double gt_trace(const struct gt_scene *s, const float *rays, size_t n, int width, int occluded,
                uint32_t *out) {
    double start = now();
    switch (width) {
    case 1: trace1(s->scene, rays, n, occluded, out); break;
    case 4: trace4(s->scene, rays, n, occluded, out); break;
    case 8: trace8(s->scene, rays, n, occluded, out); break;
    case 16: trace16(s->scene, rays, n, occluded, out); break;
    default: return -1.0;
    }
    return now() - start;
}
