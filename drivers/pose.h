/* Poses for real sensors (docs/drivers.md, "Poses"): quaternions, mounts, TUM trajectory files,
 * interpolation (linear position, slerp rotation) and a thread-safe live pose track.
 *
 * Conventions: a pose maps camera to world, world = R*cam + t (frame_pose). Quaternions are
 * (x, y, z, w), Hamilton, as in the TUM format. Timestamps are nanoseconds of the sensor's
 * clock. Interpolation never extrapolates: a time outside the samples, or between two samples
 * further apart than the gap limit, has no pose. */
#ifndef FCCMESH_DRIVERS_POSE_H
#define FCCMESH_DRIVERS_POSE_H
#include <pthread.h>
#include <stddef.h>
#include <stdint.h>
#include "base/frame.h"

#define POSE_QUAT_TOL 1e-6        /* |norm(q) - 1| allowed */

typedef struct pose_sample {
    uint64_t t_ns;
    double p[3];                  /* position, metres */
    double q[4];                  /* x, y, z, w; unit */
} pose_sample;

double pose_quat_norm(const double q[4]);
/* 0 if q is finite and unit within POSE_QUAT_TOL; -1 otherwise (*norm gets the norm). */
int pose_quat_check(const double q[4], double *norm);
void pose_quat_to_R(const double q[4], double R[9]);        /* q need not be exactly unit */
void pose_R_to_quat(const double R[9], double q[4]);        /* w >= 0 */
void pose_identity(frame_pose *p);
void pose_from_sample(const pose_sample *s, frame_pose *out);
/* out = a after b: world = Ra*(Rb*x + tb) + ta. out may alias a or b. */
void pose_compose(const frame_pose *a, const frame_pose *b, frame_pose *out);
/* Rotation by angle (radians, right-handed) about the unit axis through point c. */
void pose_axis_angle(const double axis[3], double angle, const double c[3], frame_pose *out);
/* Linear position, slerp rotation (shortest arc) at t in [a->t_ns, b->t_ns]. */
void pose_interp(const pose_sample *a, const pose_sample *b, uint64_t t_ns, pose_sample *out);

/* A trajectory: samples with strictly increasing timestamps. */
typedef struct pose_track {
    pose_sample *s;
    size_t n, cap;
} pose_track;

void pose_track_free(pose_track *t);
/* Append; -1 if t_ns is not after the last sample's (backwards or repeated), -2 out of memory. */
int pose_track_push(pose_track *t, const pose_sample *s);
enum { POSE_OK = 0, POSE_BEFORE = -1, POSE_AFTER = -2, POSE_GAP = -3 };
/* The pose at t_ns: POSE_OK, or why there is none (before the first sample, after the last,
 * in a gap longer than gap_ns). */
int pose_track_at(const pose_track *t, uint64_t t_ns, uint64_t gap_ns, pose_sample *out);
/* Read a TUM trajectory ("timestamp tx ty tz qx qy qz qw" per line, seconds, '#' comments,
 * blank lines ignored; timestamps strictly increasing). -1 with "FILE:LINE: why" in err. */
int pose_tum_load(const char *path, pose_track *t, char *err, size_t errlen);
/* One TUM line: 1 parsed, 0 blank/comment, -1 malformed (why in err). */
int pose_tum_parse_line(const char *line, pose_sample *s, char *err, size_t errlen);

/* A live track fed by POSE messages (one writer thread, one reader: the capture thread). Keeps
 * the last POSE_LIVE_KEEP samples. */
#define POSE_LIVE_KEEP 4096
typedef struct pose_live {
    pthread_mutex_t mu;
    pthread_cond_t cv;
    pose_sample *ring;            /* POSE_LIVE_KEEP samples */
    size_t head, n;               /* oldest at head */
    uint64_t received, backwards;
    uint64_t last_lag_ns;         /* frame timestamp -> newest pose timestamp when a frame was matched */
    int closed;
} pose_live;

int pose_live_init(pose_live *l);
void pose_live_destroy(pose_live *l);
/* 0 accepted, 1 dropped: not after the newest sample (counted in backwards). */
int pose_live_push(pose_live *l, const pose_sample *s);
/* Wait until samples bracket t_ns or deadline (CLOCK_MONOTONIC ns) passes: POSE_OK with the
 * interpolated pose, else why not (POSE_AFTER: no pose at or after t_ns arrived in time). */
int pose_live_wait(pose_live *l, uint64_t t_ns, uint64_t gap_ns, uint64_t deadline_ns, pose_sample *out);
void pose_live_close(pose_live *l);  /* wakes waiters */

#endif
