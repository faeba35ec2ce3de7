/* fccmesh-source: list the compiled-in frame sources, or read frames from one (optionally
 * recording them) and print its counters as JSON.
 *   fccmesh-source --list-sources
 *   fccmesh-source --source URI [--frames N] [--record FILE] [--stats] [--timeout MS]
 * Exit status: 0 at the end of the stream or after N frames, 1 on a source or recording
 * error (the frames before it were read and recorded), 2 on bad usage. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "base/version.h"
#include "drivers/record.h"
#include "base/clock.h"
#include "drivers/source.h"

static const char *prog = "fccmesh-source";

static void usage(FILE *f)
{
    fprintf(f,
            "usage: %s --list-sources\n"
            "       %s --source URI [--frames N] [--record FILE] [--stats] [--timeout MS]\n"
            "  --list-sources   the compiled-in source kinds and the devices each sees\n"
            "  --source URI     sim:KEY=VAL,...  replay:FILE[,rate=X][,delay=S]  v4l2:/dev/videoN ...\n"
            "  --frames N       stop after N frames (default: until the stream ends)\n"
            "  --record FILE    write every frame, losslessly, to FILE (see docs/recording.md)\n"
            "  --stats          add frame format, size and the measured rate to the JSON\n"
            "  --timeout MS     give up when no frame comes for MS milliseconds (default 5000)\n"
            "  --help           this text\n"
            "  --version        the version\n",
            prog, prog);
}

static int parse_u64(const char *s, unsigned long long *out)
{
    char *end;
    errno = 0;
    if (!s || !*s || *s == '-')
        return -1;
    *out = strtoull(s, &end, 10);
    return (*end || errno) ? -1 : 0;
}

static void json_string(const char *s)
{
    putchar('"');
    for (; *s; s++) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\')
            printf("\\%c", c);
        else if (c < 0x20)
            printf("\\u%04x", c);
        else
            putchar(c);
    }
    putchar('"');
}

int main(int argc, char **argv)
{
    const char *uri = NULL, *rec = NULL;
    unsigned long long max_frames = 0, timeout = 5000;
    int stats = 0, list = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(a, "--version")) {
            printf("fccmesh-source %s\n", FCCMESH_VERSION);
            return 0;
        } else if (!strcmp(a, "--list-sources"))
            list = 1;
        else if (!strcmp(a, "--stats"))
            stats = 1;
        else if (!strcmp(a, "--source") || !strcmp(a, "--record") || !strcmp(a, "--frames") ||
                 !strcmp(a, "--timeout")) {
            if (i + 1 >= argc) {
                fprintf(stderr, "%s: %s needs a value\n", prog, a);
                return 2;
            }
            const char *v = argv[++i];
            if (!strcmp(a, "--source"))
                uri = v;
            else if (!strcmp(a, "--record"))
                rec = v;
            else if (parse_u64(v, !strcmp(a, "--frames") ? &max_frames : &timeout) ||
                     (!strcmp(a, "--timeout") && timeout > 3600000)) {
                fprintf(stderr, "%s: bad %s '%s' (a non-negative integer)\n", prog, a, v);
                return 2;
            }
        } else {
            fprintf(stderr, "%s: unknown argument '%s'\n", prog, a);
            usage(stderr);
            return 2;
        }
    }
    if (list) {
        source_list_all(stdout);
        return 0;
    }
    if (!uri) {
        fprintf(stderr, "%s: give --source URI or --list-sources\n", prog);
        usage(stderr);
        return 2;
    }
    char err[300];
    source *s = source_open(uri, err, sizeof err);
    if (!s) {
        fprintf(stderr, "%s: %s\n", prog, err);
        return 1;
    }
    record_hints hints = {0};
    hints.has_volume = s->has_volume;
    memcpy(hints.volume, s->volume, sizeof hints.volume);
    hints.no_return_free = s->no_return_free;
    hints.has_edge_filter = 1;
    hints.edge_filter = s->edge_filter;
    record_writer *w = NULL;
    if (rec && !(w = record_writer_open_hints(rec, 0, &hints, err, sizeof err))) {
        fprintf(stderr, "%s: %s\n", prog, err);
        source_close(s);
        return 1;
    }
    int status = 0, r = 0;
    const char *end = "eof";
    frame f, last = {0};
    double t0 = fcc_now_s(), t_first = 0, t_last = 0;
    unsigned long long n = 0;
    if (source_start(s)) {
        fprintf(stderr, "%s: cannot start: %s\n", prog, s->err);
        status = 1;
        end = "error";
    }
    while (!status && (!max_frames || n < max_frames)) {
        r = source_next(s, &f, (int)timeout);
        if (r == 1) {
            if (!n)
                t_first = fcc_now_s();
            t_last = fcc_now_s();
            n++;
            last = f;
            if (w && record_writer_write(w, &f, err, sizeof err)) {
                fprintf(stderr, "%s: %s\n", prog, err);
                status = 1;
                end = "record_error";
            }
            continue;
        }
        if (r == SOURCE_EOF)
            break;
        if (r == 0) {
            fprintf(stderr, "%s: no frame for %llu ms\n", prog, timeout);
            end = "timeout";
        } else {
            fprintf(stderr, "%s: %s\n", prog, s->err);
            end = "error";
        }
        status = 1;
    }
    if (max_frames && n == max_frames)
        end = "frames";
    if (w && record_writer_close(w, err, sizeof err)) {
        fprintf(stderr, "%s: %s\n", prog, err);
        status = 1;
    }
    source_counters c;
    source_counters_get(s, &c);
    printf("{\"source\":");
    json_string(uri);
    if (s->name[0]) {
        printf(",\"name\":");
        json_string(s->name);
    }
    printf(",\"end\":\"%s\",\"frames\":%llu,\"malformed\":%llu,\"reopens\":%llu,\"timeouts\":%llu",
           end, (unsigned long long)c.frames, (unsigned long long)c.malformed, (unsigned long long)c.reopens,
           (unsigned long long)c.timeouts);
    /* the pose keys (docs/drivers.md "Poses"): frames dropped for want of a pose, and the stream's */
    printf(",\"no_pose\":%llu,\"no_pose_range\":%llu,\"no_pose_gap\":%llu,\"no_pose_late\":%llu",
           (unsigned long long)(c.no_pose_range + c.no_pose_gap + c.no_pose_late),
           (unsigned long long)c.no_pose_range, (unsigned long long)c.no_pose_gap, (unsigned long long)c.no_pose_late);
    if (source_pose_stream(s))
        printf(",\"poses_received\":%llu,\"poses_backwards\":%llu,\"pose_lag_ms\":%.3f,\"pose_lag_max_ms\":%.3f",
               (unsigned long long)c.poses_received, (unsigned long long)c.poses_backwards,
               (double)c.pose_lag_us / 1000.0, (double)c.pose_lag_us_max / 1000.0);
    if (stats) {
        printf(",\"seconds\":%.3f,\"fps\":%.2f", fcc_now_s() - t0, n > 1 ? (n - 1) / (t_last - t_first) : 0.0);
        if (n)
            printf(",\"format\":\"%s\",\"width\":%u,\"height\":%u,\"last_sequence\":%llu",
                   frame_format_name(last.format), last.width, last.height, (unsigned long long)last.sequence);
    }
    if (status && end[0] == 'e') {
        printf(",\"error\":");
        json_string(s->err);
    }
    printf("}\n");
    source_close(s);
    return status;
}
