/* One interface for every frame source, chosen by URI:
 *   sim:KEY=VAL,...   v4l2:/dev/videoN   libcamera:ID   usb:kinect[:SERIAL]   replay:FILE[,rate=X]
 *   tum:DIR (TUM RGB-D benchmark layout)
 * A backend is a small ops table (one file per backend); nothing else knows which runs.
 * next() returns 1 with a frame, 0 on timeout, SOURCE_EOF at the end of a finite stream, or
 * SOURCE_ERR with a message in src->err. Malformed frames are counted and skipped inside the
 * backend, never returned. */
#ifndef FCCMESH_DRIVERS_SOURCE_H
#define FCCMESH_DRIVERS_SOURCE_H
#include <stdint.h>
#include <stdio.h>
#include "base/frame.h"
#include "drivers/pose.h"

#define SOURCE_EOF (-2)
#define SOURCE_ERR (-1)

typedef struct source source;

typedef struct source_counters {
    uint64_t frames;       /* delivered */
    uint64_t malformed;    /* counted and dropped */
    uint64_t reopens;      /* device lost and reopened */
    uint64_t timeouts;
    /* poses (the keys every source takes, source.c; docs/drivers.md "Poses") */
    uint64_t no_pose_range;   /* dropped: outside the pose file's / stream's time range */
    uint64_t no_pose_gap;     /* dropped: in a gap between poses longer than pose_gap= */
    uint64_t no_pose_late;    /* dropped (poses=stream): no bracketing pose within --pose-wait */
    uint64_t poses_received;  /* poses=stream: POSE samples accepted */
    uint64_t poses_backwards; /* poses=stream: POSE samples dropped, timestamp not increasing */
    uint64_t pose_lag_us;     /* poses=stream: how long the last frame waited for its pose */
    uint64_t pose_lag_us_max;
} source_counters;

typedef struct source_ops {
    const char *scheme;                              /* "sim", "v4l2", ... */
    const char *summary;                             /* one line for --list-sources */
    int (*open)(source *s, const char *arg);         /* arg: the URI after "scheme:" */
    int (*start)(source *s);
    int (*next)(source *s, frame *out, int timeout_ms);
    int (*fd)(source *s);                            /* pollable fd, or -1 */
    void (*stop)(source *s);
    void (*close)(source *s);                        /* frees apidata */
    int (*list)(FILE *out);                          /* devices this backend can see */
} source_ops;

struct source {
    const source_ops *ops;
    void *apidata;          /* the backend's state */
    source_counters c;
    char err[256];
    int has_volume;         /* the backend suggests a working volume (sim: its scene's box) */
    double volume[6];       /* world metres: x0, y0, z0, x1, y1, z1 */
    double no_return_free;  /* > 0: a depth pixel with no return means nothing within this range */
    double edge_filter;     /* depth edge filter for this source's frames (integrate_opts.edge_filter):
                             * 0 off, SOURCE_EDGE_SENSOR the sensor model, > 0 a jump in metres.
                             * SOURCE_EDGE_SENSOR before open (real sensors, tum:); a backend's open
                             * may change it (sim: SIM_EDGE_FILTER_DEFAULT; replay: as recorded);
                             * edge_filter= in the URI overrides both */
    int lattice_hint;       /* set before open: the lattice the consumer marches on (lattice_kind),
                             * -1 none; sim slices follow it unless lattice= says otherwise */
    int slice_lattice;      /* set by open: the lattice_kind slice frames are on, -1 if the frames
                             * carry none (depth) or the backend cannot tell */
    char name[64];          /* name= (POSE messages address a source by it); "" until set */
    int pose_wait_ms;       /* poses=stream: how long a frame waits for poses (default 100) */
    int unpaced;            /* set by open: frames come as fast as they are read (a recording or
                             * dataset at rate=0, the simulator at fps=0), paced by no clock, so
                             * a consumer that falls behind should wait for it, not drop frames */
    char default_poses[512]; /* set by open: a TUM file to use as poses=FILE when no poses= is given
                              * (tum: its groundtruth.txt) */
};

/* Keys every source URI takes, handled here and never seen by the backend:
 *   name=NAME                     the source's name (POSE messages, STATS, logs)
 *   tx=,ty=,tz=,qx=,qy=,qz=,qw=   the mount M (metres, unit quaternion): pose = P * M, where P is
 *                                 the source's own pose, or the pose file's / stream's
 *   poses=FILE | poses=stream     replace P by a TUM file's pose at each frame's timestamp, or by
 *                                 POSE messages (source_push_pose); linear + slerp, never
 *                                 extrapolated; pose_gap=SECONDS (0.1): longer gaps drop frames
 *   turntable=DEG_PER_S,axis=X:Y:Z,axis_point=X:Y:Z
 *                                 the object turns, the camera stays: pose = T(-w*(t - t0)) * P * M,
 *                                 t0 the first frame's timestamp */
#define SOURCE_COMMON_KEYS                                                                                 \
    "name, tx, ty, tz, qx, qy, qz, qw, poses, pose_gap, turntable, axis, axis_point, edge_filter"
/*   edge_filter=0|off | on | METRES   the depth edge filter (docs/drivers.md "Depth edge filter"):
 *                                 off, the sensor model's jump, or a fixed jump in (0, 0.5] m
 *                                 (rounded to the micrometre) */
#define SOURCE_EDGE_SENSOR (-1.0) /* == DEPTH_EDGE_SENSOR (grid/depth_edges.h) */
/* Parse an edge_filter= value: 0 with *out set, or -1 with a message naming the key. */
int source_edge_filter_parse(const char *v, double *out, char *err, size_t errlen);
/* poses=stream: add a live pose. 0 accepted, 1 dropped (timestamp not after the last one;
 * counted), -1 the source does not take a pose stream. Thread-safe against source_next. */
int source_push_pose(source *s, const pose_sample *p);
int source_pose_stream(const source *s);   /* opened with poses=stream */
/* Wake a source_next waiting for poses (shutdown); frames still waiting are dropped. */
void source_pose_close(source *s);
/* The counters with the pose stream's received/backwards brought up to date. Call from the
 * thread that reads the source (or after it stopped). */
void source_counters_get(source *s, source_counters *out);
/* One line for logs: "12 frames, 3 dropped for want of a pose (range 1, gap 0, late 2), 400
 * poses received (0 backwards), pose lag 9.8 ms (max 21.0)"; the pose parts only where the
 * source has poses=. */
void source_counters_line(source *s, char *buf, size_t n);

/* Open by URI; NULL with a message in err if the scheme is unknown or open fails. */
source *source_open(const char *uri, char *err, size_t errlen);
/* The same with a lattice hint (source.lattice_hint; -1 none). */
source *source_open_hint(const char *uri, int lattice_hint, char *err, size_t errlen);
int source_start(source *s);
int source_next(source *s, frame *out, int timeout_ms);
int source_fd(source *s);
void source_close(source *s);              /* stops if started */
/* Print every compiled-in backend and the devices each sees. */
void source_list_all(FILE *out);

/* For a backend whose library was absent at build time: it still registers (so open() and
 * --list-sources say why) with only open and list, which answer through these.
 * source_not_built: err = "not built in (configure with HOW)", SOURCE_ERR.
 * source_not_built_list: "  (not built in: no LIB at build time)", 0 devices. */
int source_not_built(source *s, const char *how);
int source_not_built_list(FILE *out, const char *lib);

#endif
