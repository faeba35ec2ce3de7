/* The Open3D peer of fccmesh-bench accuracy (see accuracy_peer.h). */
#include "bench/accuracy_peer.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "drivers/record.h"

#ifndef FCCMESH_SOURCE_DIR
#define FCCMESH_SOURCE_DIR "."
#endif

int peer_available(void)
{
    return system("/usr/bin/python3 -c 'import open3d' >/dev/null 2>&1") == 0;
}

/* The number after "key": in the script's JSON line; -1 if missing or null. */
static double json_num(const char *line, const char *key)
{
    char k[96];
    snprintf(k, sizeof k, "\"%s\":", key);
    const char *p = strstr(line, k);
    if (!p)
        return -1;
    char *end;
    double v = strtod(p + strlen(k), &end);
    return end == p + strlen(k) ? -1 : v;
}

/* Fuse recording rec with the script at (voxel, sdf_trunc m), the mesh written to ply: 0 with
 * its JSON line in line, or -1 with a message on stderr (who: the bench's name). */
static int run_script(const char *who, const char *rec, const char *ply, double voxel, double sdf_trunc, char *line,
                      size_t len)
{
    char cmd[1300];
    snprintf(cmd, sizeof cmd,
             "/usr/bin/python3 %s/bench/peer/open3d_tsdf.py --recording %s --out %s --voxel %.9g --sdf-trunc %.9g",
             FCCMESH_SOURCE_DIR, rec, ply, voxel, sdf_trunc);
    line[0] = 0;
    FILE *p = popen(cmd, "r");
    if (!p)
        return -1;
    if (!fgets(line, (int)len, p))
        line[0] = 0;
    int rc = pclose(p);
    if (rc || json_num(line, "integrate_ms_per_frame") < 0) {
        fprintf(stderr, "%s: the Open3D peer failed (%s)\n", who, cmd);
        unlink(ply);
        return -1;
    }
    return 0;
}

static void run_one(const char *rec, double voxel, double trunc, const sim_scene *sc, double s, const double *truth,
                    size_t nt, const uint8_t *seen, size_t nsamp, peer_result *pr)
{
    memset(pr, 0, sizeof *pr);
    pr->voxel = voxel;
    pr->sdf_trunc = trunc * voxel;
    char ply[320], line[4096];
    snprintf(ply, sizeof ply, "%s.o3d.ply", rec);
    if (run_script("accuracy", rec, ply, voxel, pr->sdf_trunc, line, sizeof line))
        return;
    pr->integrate_ms = json_num(line, "integrate_ms_per_frame");
    wmesh m;
    if (read_ply(ply, &m) == 0 && measure(sc, &m, s, truth, nt, seen, nsamp, &pr->acc) == 0) {
        world_topology(&m, &pr->components, &pr->boundary);
        pr->ok = 1;
    }
    wmesh_free(&m);
    unlink(ply);
}

void peer_run(const bench_frame *fr, int n, const double volume[6], const sim_scene *sc, double s,
              const double *truth, size_t ntruth, const uint8_t *seen, size_t nsamp, const double *voxel, int nvox,
              double trunc, peer_result *out)
{
    char dir[] = "/tmp/fccmesh-accuracy-XXXXXX", rec[300], err[256];
    for (int k = 0; k < nvox; k++)
        memset(&out[k], 0, sizeof out[k]);
    if (!mkdtemp(dir))
        return;
    snprintf(rec, sizeof rec, "%s/frames.fccrec", dir);
    record_hints h = {0};
    h.has_volume = 1;
    memcpy(h.volume, volume, sizeof h.volume);
    record_writer *w = record_writer_open_hints(rec, 1, &h, err, sizeof err);
    int ok = w != NULL;
    for (int i = 0; ok && i < n; i++)
        ok = record_writer_write(w, &fr[i].f, err, sizeof err) == 0;
    ok = w && record_writer_close(w, err, sizeof err) == 0 && ok;
    if (ok)
        for (int k = 0; k < nvox; k++)
            run_one(rec, voxel[k], trunc, sc, s, truth, ntruth, seen, nsamp, &out[k]);
    else
        fprintf(stderr, "accuracy: cannot write the peer's recording: %s\n", err);
    unlink(rec);
    rmdir(dir);
}

void peer_scale_run(const char *rec, double voxel, double trunc, peer_scale_result *out)
{
    memset(out, 0, sizeof *out);
    out->voxel = voxel;
    out->sdf_trunc = trunc * voxel;
    char ply[320], line[4096];
    snprintf(ply, sizeof ply, "%s.o3d.ply", rec);
    if (run_script("scale", rec, ply, voxel, out->sdf_trunc, line, sizeof line))
        return;
    out->integrate_ms = json_num(line, "integrate_ms_per_frame");
    out->rss_base = json_num(line, "rss_base_bytes");
    out->rss_integrated = json_num(line, "rss_integrated_bytes");
    out->hwm_integrated = json_num(line, "hwm_integrated_bytes");
    out->hwm = json_num(line, "hwm_bytes");
    out->triangles = json_num(line, "triangles");
    wmesh m;
    if (read_ply(ply, &m) == 0) {
        out->area_m2 = wmesh_area(&m, NULL, 0);
        out->ok = 1;
    } else
        fprintf(stderr, "scale: cannot read the Open3D peer's mesh %s\n", ply);
    wmesh_free(&m);
    unlink(ply);
}
