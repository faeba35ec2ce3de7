/* Test recordings for the pose tests: simulator frames re-stamped at t0 + k*dt, written with
 * their own poses (or stripped to the identity), and the same poses as a TUM file. Each pose
 * goes through its quaternion first (R = R(q(R_sim))), so the recording and the TUM file hold
 * bit-identical poses. */
#ifndef FCCMESH_TESTS_POSES_POSE_REC_H
#define FCCMESH_TESTS_POSES_POSE_REC_H
#include <stddef.h>
#include <stdint.h>
#include "base/frame.h"

typedef struct pose_rec_frame { uint64_t t_ns; frame_pose pose; double q[4]; } pose_rec_frame;

/* Write n frames of sim_uri to rec_path (poses kept, or identity if strip) and, if tum_path,
 * their poses as TUM lines. out (n entries, may be NULL) gets each frame's timestamp and pose.
 * 0 or -1 (message on stderr). */
int pose_rec_make(const char *sim_uri, int n, uint64_t t0, uint64_t dt, int strip, const char *rec_path,
                  const char *tum_path, pose_rec_frame *out);
/* The same writing only the frames k with bit k of keep set (all are read, timestamps and out
 * as above). */
int pose_rec_make_some(const char *sim_uri, int n, uint32_t keep, uint64_t t0, uint64_t dt, int strip,
                       const char *rec_path, const char *tum_path, pose_rec_frame *out);
/* "SECONDS" with nine decimals, exactly t_ns. */
void pose_rec_seconds(uint64_t t_ns, char *buf, size_t n);
#endif
