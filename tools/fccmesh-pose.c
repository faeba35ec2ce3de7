/* fccmesh-pose: send poses to fccmeshd as POSE messages (protocol version 2), for integrators
 * to test a poses=stream source with.
 *
 *   fccmesh-pose --connect ADDR --source NAME [--token T] [--rate X] [FILE | -]
 *
 * Input is TUM trajectory lines, "timestamp tx ty tz qx qy qz qw" (seconds of the sensor's
 * clock, '#' comments), from FILE or standard input ("-" or no FILE). From a file the poses go
 * out in real time: spaced as their timestamps, divided by --rate (default 1; 0 = as fast as
 * possible). From standard input each line is sent as soon as it is read. A bad line is
 * reported with its line number and skipped. Before exiting the tool makes a PING round trip,
 * so every pose sent has been handled by the daemon.
 * Exit status: 0 all lines sent, 1 connection or protocol error (or bad lines), 2 bad usage. */
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "base/version.h"
#include "drivers/pose.h"
#include "proto/client.h"
#include "base/clock.h"

static volatile sig_atomic_t g_stop;
static void on_signal(int s) { g_stop = s; }
static int g_pong;
static void on_pong(void *u, uint64_t nonce, uint64_t rtt)
{
    (void)u;
    (void)rtt;
    if (nonce == 0x504f5345u)
        g_pong = 1;
}

static const char *etext(const fccmesh_client *c)
{
    const char *t = fccmesh_error_text(c);
    return t ? t : "";
}

static void usage(FILE *f)
{
    fputs("usage: fccmesh-pose --connect ADDR --source NAME [--token T] [--rate X] [FILE | -]\n"
          "  --connect ADDR   tcp://HOST:PORT or unix:PATH of a running fccmeshd\n"
          "  --source NAME    the daemon's source (its name=; default names are source0, source1, ...),\n"
          "                   opened with poses=stream\n"
          "  --token T        shared token for the server\n"
          "  --rate X         FILE: replay speed (default 1 = real time; 0 = as fast as possible)\n"
          "  FILE             TUM lines: timestamp tx ty tz qx qy qz qw (default or '-': standard input,\n"
          "                   each line sent as it is read)\n"
          "  --help           this text\n"
          "  --version        the version\n",
          f);
}

int main(int argc, char **argv)
{
    const char *addr = NULL, *src = NULL, *token = NULL, *path = NULL;
    double rate = 1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help")) {
            usage(stdout);
            return 0;
        }
        if (!strcmp(a, "--version")) {
            printf("fccmesh-pose %s\n", FCCMESH_VERSION);
            return 0;
        }
        if (!strcmp(a, "-") || a[0] != '-') {
            if (path) {
                usage(stderr);
                return 2;
            }
            path = a;
            continue;
        }
        if (i + 1 >= argc) {
            fprintf(stderr, "fccmesh-pose: %s needs a value\n", a);
            return 2;
        }
        const char *v = argv[++i];
        if (!strcmp(a, "--connect"))
            addr = v;
        else if (!strcmp(a, "--source"))
            src = v;
        else if (!strcmp(a, "--token"))
            token = v;
        else if (!strcmp(a, "--rate")) {
            char *end;
            rate = strtod(v, &end);
            if (*end || !(rate >= 0)) {
                fprintf(stderr, "fccmesh-pose: --rate %s: expected a number >= 0\n", v);
                return 2;
            }
        } else {
            fprintf(stderr, "fccmesh-pose: unknown option %s\n", a);
            usage(stderr);
            return 2;
        }
    }
    if (!addr || !src) {
        usage(stderr);
        return 2;
    }
    int from_stdin = !path || !strcmp(path, "-");
    FILE *in = from_stdin ? stdin : fopen(path, "r");
    if (!in) {
        fprintf(stderr, "fccmesh-pose: %s: %s\n", path, strerror(errno));
        return 1;
    }
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    signal(SIGPIPE, SIG_IGN);
    fccmesh_options o;
    memset(&o, 0, sizeof o);
    o.token = token;
    o.codings = FCCMESH_CODINGS_ALL;
    o.name = "fccmesh-pose";
    o.cb.on_pong = on_pong;
    fccmesh_client *c;
    int r = fccmesh_connect(addr, &o, &c);
    if (r) {
        fprintf(stderr, "fccmesh-pose: %s: %s\n", addr, proto_strerror(r));
        return 1;
    }
    if (fccmesh_welcome(c)->version < 2) {
        fprintf(stderr, "fccmesh-pose: %s speaks protocol version 1 only (POSE needs 2)\n", addr);
        fccmesh_close(c);
        return 1;
    }
    /* no mesh wanted: an empty region keeps the snapshot small (the server reads a client only
     * while its output drains) */
    fccmesh_region none = {1, {2000000, 2000000, 2000000}, {2000000, 2000000, 2000000}};
    r = fccmesh_subscribe(c, &none);
    if (r) {
        fprintf(stderr, "fccmesh-pose: %s: %s\n", addr, proto_strerror(r));
        fccmesh_close(c);
        return 1;
    }
    char line[1024];
    unsigned long ln = 0, sent = 0, bad = 0;
    uint64_t t0_pose = 0, t0_wall = 0;
    int have_t0 = 0, rc = 0;
    while (!g_stop && fgets(line, sizeof line, in)) {
        ln++;
        pose_sample s;
        char why[200];
        int pr = pose_tum_parse_line(line, &s, why, sizeof why);
        if (pr == 0)
            continue;
        if (pr < 0) {
            fprintf(stderr, "fccmesh-pose: %s:%lu: %s (skipped)\n", from_stdin ? "stdin" : path, ln, why);
            bad++;
            continue;
        }
        if (!from_stdin && rate > 0) {
            if (!have_t0) {
                t0_pose = s.t_ns;
                t0_wall = fcc_now_ns();
                have_t0 = 1;
            }
            uint64_t due = t0_wall + (s.t_ns > t0_pose ? (uint64_t)((double)(s.t_ns - t0_pose) / rate) : 0);
            for (uint64_t n = fcc_now_ns(); n < due && !g_stop; n = fcc_now_ns()) {
                uint64_t w = due - n;
                int ms = (int)(w / 1000000u);
                if (fccmesh_poll(c, ms > 50 ? 50 : ms) < 0)
                    break;
                if (w < 1000000u) {
                    struct timespec ts = {0, (long)w};
                    nanosleep(&ts, NULL);
                }
            }
        }
        r = fccmesh_send_pose(c, src, s.t_ns, s.p, s.q);
        if (r == 0 && fccmesh_poll(c, 0) < 0)
            r = -PROTO_E_IO;
        if (r) {
            fprintf(stderr, "fccmesh-pose: line %lu: %s%s%s\n", ln, proto_strerror(r), etext(c)[0] ? ": " : "", etext(c));
            rc = 1;
            break;
        }
        sent++;
    }
    if (!rc) {
        /* a PING answered means the daemon has handled every POSE before it */
        r = fccmesh_ping(c, 0x504f5345u);
        uint64_t end = fcc_now_ns() + 10000000000ull;
        while (!r && !g_pong && fcc_now_ns() < end)
            if ((r = fccmesh_poll(c, 100)) > 0)
                r = 0;
        if (r < 0 || !g_pong) {
            fprintf(stderr, "fccmesh-pose: %s: %s%s%s\n", addr, r < 0 ? proto_strerror(r) : "no answer to PING",
                    etext(c)[0] ? ": " : "", etext(c));
            rc = 1;
        }
    }
    fprintf(stderr, "fccmesh-pose: sent %lu poses to %s of %s (%lu bad lines)\n", sent, src, addr, bad);
    fccmesh_close(c);
    if (!from_stdin)
        fclose(in);
    return rc ? rc : bad ? 1 : 0;
}
