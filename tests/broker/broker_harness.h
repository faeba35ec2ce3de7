/* A real mosquitto broker for the broker tests: started on a free 127.0.0.1 port with a
 * generated configuration in a temporary folder (the daemon harness's, removed at exit),
 * stopped with bounded waits (SIGKILL as a last resort, and at exit in any case).
 */
#ifndef FCCMESH_TESTS_BROKER_HARNESS_H
#define FCCMESH_TESTS_BROKER_HARNESS_H
#include <sys/types.h>

typedef struct broker_proc {
    pid_t pid;
    int port;
    int persist;            /* persistence on (saved on SIGTERM, loaded at start) */
    char dir[256];
    char conf[300];
    char log[300];
} broker_proc;

/* The mosquitto binary (FCCMESH_MOSQUITTO_BIN), NULL if there is none. */
const char *broker_bin(void);
/* Start on port (0: a free one) in dir (NULL: a fresh temp dir). Waits up to 5 s for it to
 * accept connections. 0 or -1. */
int broker_start(broker_proc *b, const char *dir, int port, int persist);
/* Send sig and wait up to 3 s (then SIGKILL). */
void broker_stop(broker_proc *b, int sig);
/* Restart on the same port and folder. */
int broker_restart(broker_proc *b);
/* "mqtt://127.0.0.1:PORT/prefix" */
void broker_proc_url(const broker_proc *b, const char *prefix, char *out, size_t n);

#endif
