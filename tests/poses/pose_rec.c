#include "tests/poses/pose_rec.h"
#include <inttypes.h>
#include <stdio.h>
#include <string.h>
#include "drivers/pose.h"
#include "drivers/record.h"
#include "drivers/source.h"

void pose_rec_seconds(uint64_t t_ns, char *buf, size_t n)
{
    snprintf(buf, n, "%" PRIu64 ".%09" PRIu64, t_ns / 1000000000u, t_ns % 1000000000u);
}

int pose_rec_make(const char *sim_uri, int n, uint64_t t0, uint64_t dt, int strip, const char *rec_path,
                  const char *tum_path, pose_rec_frame *out)
{
    return pose_rec_make_some(sim_uri, n, 0xffffffffu, t0, dt, strip, rec_path, tum_path, out);
}

int pose_rec_make_some(const char *sim_uri, int n, uint32_t keep, uint64_t t0, uint64_t dt, int strip,
                       const char *rec_path, const char *tum_path, pose_rec_frame *out)
{
    char err[512];
    source *s = source_open(sim_uri, err, sizeof err);
    if (!s) {
        fprintf(stderr, "pose_rec: %s\n", err);
        return -1;
    }
    record_hints h = {0};
    h.has_volume = s->has_volume;
    memcpy(h.volume, s->volume, sizeof h.volume);
    h.no_return_free = s->no_return_free;
    record_writer *w = record_writer_open_hints(rec_path, 0, &h, err, sizeof err);
    FILE *tf = tum_path ? fopen(tum_path, "w") : NULL;
    int rc = w && (!tum_path || tf) ? 0 : -1;
    if (tf)
        fprintf(tf, "# timestamp tx ty tz qx qy qz qw\n");
    for (int k = 0; k < n && !rc; k++) {
        frame f;
        int r = source_next(s, &f, 5000);
        if (r != 1) {
            rc = -1;
            break;
        }
        f.timestamp_ns = t0 + (uint64_t)k * dt;
        f.sequence = (uint64_t)k;
        double q[4];
        pose_R_to_quat(f.pose.R, q);
        frame_pose P;
        pose_quat_to_R(q, P.R);
        memcpy(P.t, f.pose.t, sizeof P.t);
        if (out) {
            out[k].t_ns = f.timestamp_ns;
            out[k].pose = P;
            memcpy(out[k].q, q, sizeof q);
        }
        if (k < 32 && !(keep >> k & 1))
            continue;
        if (strip)
            pose_identity(&f.pose);
        else
            f.pose = P;
        if (record_writer_write(w, &f, err, sizeof err))
            rc = -1;
        if (tf) {
            char ts[40];
            pose_rec_seconds(f.timestamp_ns, ts, sizeof ts);
            fprintf(tf, "%s %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", ts, P.t[0], P.t[1], P.t[2], q[0], q[1], q[2],
                    q[3]);
        }
    }
    if (w && record_writer_close(w, err, sizeof err))
        rc = -1;
    if (tf && fclose(tf))
        rc = -1;
    source_close(s);
    if (rc)
        fprintf(stderr, "pose_rec: failed writing %s\n", rec_path);
    return rc;
}
