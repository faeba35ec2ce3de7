/* fccmeshd's configuration: defaults, an optional config file, then command-line flags.
 *
 * The config file holds `key = value` lines whose keys are the long flag names without the
 * dashes (`listen = tcp://127.0.0.1:7878`); `#` starts a comment; blank lines are skipped;
 * a flag without a value is written `allow-remote = true`. Repeated keys `listen` and
 * `source` accumulate. Flags override the file: a list given on the command line replaces
 * the file's list; scalars given on the command line win whatever their order.
 *
 * Listen addresses: `tcp://HOST:PORT` (HOST an IPv4 address, `[IPv6]` or `localhost`;
 * PORT 0 picks a free port) or `unix:PATH`. Only loopback hosts are accepted unless
 * allow_remote is set. Every error is a message in err; nothing here exits or prints.
 */
#ifndef FCCMESH_DAEMON_CONFIG_H
#define FCCMESH_DAEMON_CONFIG_H
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#define CONFIG_MAX_LISTEN 8
#define CONFIG_MAX_SOURCES 4
#define CONFIG_MAX_ORIGINS 8
#define CONFIG_MAX_PUBLISH 4   /* issue 16: --publish targets (broker_pub.h) */

typedef enum { LISTEN_TCP = 1, LISTEN_UNIX = 2 } listen_kind;

typedef struct listen_addr {
    listen_kind kind;
    char host[64];          /* tcp: numeric host as given (no brackets) */
    int port;               /* tcp: 0..65535 */
    int family;             /* tcp: AF_INET or AF_INET6 */
    char path[108];         /* unix: socket path */
} listen_addr;

typedef enum { LOG_ERROR = 0, LOG_WARN = 1, LOG_INFO = 2, LOG_DEBUG = 3 } log_level;

typedef struct daemon_config {
    char source[CONFIG_MAX_SOURCES][512]; /* source URIs */
    int n_source;
    char listen_text[CONFIG_MAX_LISTEN][160]; /* as given; parsed by config_validate */
    int n_listen;
    listen_addr listen[CONFIG_MAX_LISTEN];   /* filled by config_validate */
    char method[32];        /* extractor name (march/extractor.h) */
    char lattice[16];       /* "" = the method's lattice; else must match it */
    double spacing;         /* world length of one lattice unit (metres) */
    int has_volume;         /* --volume X0,Y0,Z0,X1,Y1,Z1: the working volume (world metres) */
    double volume[6];
    double truncation;      /* --truncation M: signed-distance truncation, 0 = 3 spacings */
    double no_return_free;  /* --no-return-free M: no-return pixels see free space this far (-1 = the sources' word) */
    int min_weight;         /* --min-weight N: observations before a point counts (default 2) */
    unsigned closure;       /* --closure hull|volume: GRID_CLOSURE_* where hidden space counts (default hull) */
    char state[512];        /* --state FILE, "" = none */
    char token[256];        /* shared token required in HELLO, "" = none */
    char record[512];       /* --record FILE: record the source's frames, "" = off */
    char http[160];         /* --http HOST:PORT: browser viewer + WebSocket, "" = off (web_bridge.h) */
    char web_root[512];     /* --web-root DIR: viewer files, "" = the built/installed bundle */
    char http_origin[CONFIG_MAX_ORIGINS][160]; /* --http-origin ORIGIN: WebSocket origins accepted besides loopback */
    int n_http_origin;
    int max_clients;
    int threads;           /* --threads: 0 = the cores */
    int hold_steps;         /* --hold-steps: small vertex moves held back, in placement steps (0 = off) */
    int pose_wait_ms;       /* --pose-wait: poses=stream frames wait this long for POSE messages */
    int reorder_ms;         /* --reorder-ms: several sources: hold a frame this long for timestamp order */
    uint32_t max_message;   /* bytes, largest message accepted from or sent to a client */
    double idle_timeout;    /* seconds without a complete message in or a byte out before a client is cut off (0 = never) */
    double handshake_timeout; /* seconds a connection has to complete its HELLO (0 = no limit) */
    double checkpoint_interval; /* seconds between background --state checkpoints (0 = off) */
    double stats_interval;  /* seconds between periodic STATS (0 = only on request) */
    int queue_frames;       /* capacity of the capture -> worker queue */
    uint32_t client_buffer; /* per-client output buffer bound, bytes */
    int allow_remote;
    log_level log_level;
    /* issue 16: --publish, --region (daemon/broker_pub.h parses and checks these) */
    char publish[CONFIG_MAX_PUBLISH][512];
    int n_publish;
    char publish_ca[512], publish_user[256], publish_password_file[512], publish_id[65];
    int has_region;
    double region[6];
    /* actions, not settings */
    int want_help, want_version, want_list_sources;
    char config_file[512];
} daemon_config;

void config_defaults(daemon_config *c);
/* Set one key (a long flag name without dashes) from text. Lists (listen, source)
 * accumulate. 0, or -1 with a message. */
int config_set(daemon_config *c, const char *key, const char *value, char *err, size_t errlen);
/* Parse config-file text (name for messages). 0, or -1 with "name:LINE: problem". */
int config_parse_text(daemon_config *c, const char *text, const char *name, char *err, size_t errlen);
int config_load_file(daemon_config *c, const char *path, char *err, size_t errlen);
/* Defaults, then --config FILE if given, then the flags. 0 ok, -1 bad usage (message). */
int config_from_args(daemon_config *c, int argc, char **argv, char *err, size_t errlen);
/* Checks that need the whole picture (a source, a listener, loopback unless allow_remote);
 * parses listen_text into listen. 0 or -1 with a message. */
int config_validate(daemon_config *c, char *err, size_t errlen);

/* Parse a listen address; allow_remote permits non-loopback hosts. 0 or -1 with message. */
int listen_addr_parse(const char *text, int allow_remote, listen_addr *out, char *err, size_t errlen);
/* "tcp://127.0.0.1:7878" / "unix:/run/x.sock" */
void listen_addr_format(const listen_addr *a, char *out, size_t n);
int log_level_parse(const char *s, log_level *out);

/* The usage text (for --help and for bad flags). */
void config_usage(FILE *out);

/* The option table everything above reads (flags, config file, --help). */
typedef struct daemon_option {
    const char *key;        /* the long name, without "--" */
    const char *arg;        /* its value's name in --help, NULL for a switch */
    unsigned where;         /* 1: allowed in a config file (and by config_set) */
    const char *example;    /* a value config_set accepts (tests), NULL for actions */
    const char *help;       /* --help text, lines separated by '\n' */
} daemon_option;
const daemon_option *config_options(size_t *n);

#endif
