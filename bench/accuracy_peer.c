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

static void run_one(const char *rec, double voxel, double trunc, const sim_scene *sc, double s, const double *truth,
                    size_t nt, const uint8_t *seen, size_t nsamp, peer_result *pr)
{
    memset(pr, 0, sizeof *pr);
    pr->voxel = voxel;
    pr->sdf_trunc = trunc * voxel;
    char ply[320], cmd[1300];
    snprintf(ply, sizeof ply, "%s.o3d.ply", rec);
    snprintf(cmd, sizeof cmd,
             "/usr/bin/python3 %s/bench/peer/open3d_tsdf.py --recording %s --out %s --voxel %.9g --sdf-trunc %.9g",
             FCCMESH_SOURCE_DIR, rec, ply, voxel, pr->sdf_trunc);
    FILE *p = popen(cmd, "r");
    if (!p)
        return;
    char line[4096] = "";
    if (!fgets(line, sizeof line, p))
        line[0] = 0;
    int rc = pclose(p);
    const char *k = strstr(line, "\"integrate_ms_per_frame\":");
    if (rc || !k) {
        fprintf(stderr, "accuracy: the Open3D peer failed (%s)\n", cmd);
        unlink(ply);
        return;
    }
    pr->integrate_ms = strtod(k + strlen("\"integrate_ms_per_frame\":"), NULL);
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
