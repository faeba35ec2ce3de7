/* Test harness for the daemon: spawn the real fccmeshd from FCCMESH_BIN_DIR (stderr to a temp
 * file, its "listening on ADDR" line parsed), stop it with bounded waits (SIGKILL as a last
 * resort, always), run other binaries, and a small protocol client on the proto/ codec that
 * keeps the mesh from SNAPSHOT + DELTA and fails loudly on any sequence gap.
 */
#ifndef FCCMESH_TESTS_DAEMON_HARNESS_H
#define FCCMESH_TESTS_DAEMON_HARNESS_H
#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>
#include "mesh/delta.h"
#include "proto/proto.h"

typedef struct daemon_proc {
    pid_t pid;
    char dir[256];          /* temp dir for sockets, logs, state */
    char log[300];          /* the daemon's stderr */
    char addr[200];         /* first listen address, as printed */
} daemon_proc;

/* Temp dir "fccmeshd-test-XXXXXX" under TMPDIR or /tmp; removed with its contents at exit. */
int harness_tmpdir(char *out, size_t n);
void harness_rmtree(const char *dir);      /* only a "fccmeshd-test-" dir */
/* Children spawned from now on get soft = hard limit value for resource (setrlimit);
 * value < 0 clears every such limit. */
void harness_child_rlimit(int resource, long long value);
const char *harness_bin(const char *name, char *out, size_t n);   /* FCCMESH_BIN_DIR/name */
int harness_sanitized(void);                                      /* FCCMESH_SANITIZED=1 */
/* The factor every bounded wait is stretched by: FCCMESH_TEST_SLOW (default 1, at least 1),
 * times 3 under FCCMESH_SANITIZED=1. Waits end as soon as their condition holds, so a large
 * factor costs time only when a test fails. */
double harness_slow(void);
int harness_ms(int ms);                                           /* ms * harness_slow() */
/* A count of short polls in a wait loop ("for (k < harness_polls(100) && !done) pump(20)"):
 * n * harness_slow(). */
int harness_polls(int n);

/* Start fccmeshd with args (NULL-terminated) plus "--listen unix:DIR/d.sock" when args
 * holds no --listen; wait up to 15 s (scaled) for it to listen. dir: reuse an existing dir or NULL
 * for a fresh one. 0 ok, -1 (it is killed). */
int daemon_start(daemon_proc *p, const char *dir, const char *const *args);
/* Send sig, wait up to timeout_ms (scaled by harness_slow) for exit, SIGKILL after. Exit status, 128+signal, or -1. */
int daemon_stop(daemon_proc *p, int sig, int timeout_ms);
int daemon_alive(const daemon_proc *p);
/* SIGKILL every daemon still running (also done at exit; for group teardowns). */
void harness_kill_all(void);
long daemon_rss_kb(const daemon_proc *p);   /* VmRSS from /proc, -1 if gone */
/* The daemon's stderr so far (malloc'd, NUL-terminated). */
char *daemon_log(const daemon_proc *p);

/* Run argv (argv[0] a path) with a timeout (scaled by harness_slow); stdout/stderr into files
 * (may be NULL). Exit status, or -1 on timeout / spawn failure. */
int run_cmd(const char *const *argv, int timeout_ms, const char *out_path, const char *err_path);
char *read_file_all(const char *path, size_t *len);   /* malloc'd, NUL-terminated */

/* Connect to "tcp://H:P" or "unix:PATH". fd or -1. */
int harness_connect(const char *addr);

/* Test client. */
typedef struct tclient {
    int fd;
    proto_decoder *dec;
    uint32_t hseq;          /* next header seq to send */
    mesh_store *store;
    uint64_t epoch, seq;
    int welcomed, in_snapshot, live;
    int gaps;               /* DELTA base != seq, or DELTA outside LIVE: must stay 0 */
    uint64_t base_hits;     /* diff records decoded against a held block */
    uint64_t base_misses;   /* diff records naming a revision not held (a gap): must stay 0 */
    int closed;             /* peer closed */
    int got_bye, error_code;
    uint64_t deltas, snapshots, bytes;
    proto_welcome welcome;
    proto_stats stats;      /* last STATS received */
    uint64_t stats_count;
    /* optional: sees every decoded message before the client applies it (set after open) */
    void (*on_msg)(struct tclient *c, const proto_msg *m);
    void *ud;
} tclient;

int tclient_open(tclient *c, const char *addr);            /* connect only */
int tclient_send(tclient *c, proto_msg *m);                 /* sets header seq */
int tclient_hello(tclient *c, const char *token, uint32_t codings);
/* Read and apply messages for up to timeout_ms (returns early on close). -1 on a decode
 * error, else 0. */
int tclient_pump(tclient *c, int timeout_ms);
/* Decode and apply n received bytes (any chunking). -1 on a decode error, else 0. */
int tclient_feed(tclient *c, const uint8_t *p, size_t n);
/* A STATS value by key (-1 if absent). */
int64_t tclient_stat(const tclient *c, const char *key);
/* Wait (up to timeout_ms, scaled by harness_slow) until the daemon has no source running, every captured frame is
 * settled and this client holds the worker's latest seq. 0 when quiet, -1 on timeout. */
int tclient_wait_quiet(tclient *c, int timeout_ms);
void tclient_close(tclient *c);
/* The client's mesh: union of its blocks. */
int tclient_mesh(const tclient *c, mesh *out);

#endif
