/* fccmeshd configuration: defaults, config file, flags (see config.h). */
#include "daemon/config.h"
#include "base/err.h"
#include "daemon/web_bridge.h"
#include "proto/addr.h"
#include "daemon/broker_pub.h"
#include "grid/grid.h"
#include <arpa/inet.h>
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>

void config_defaults(daemon_config *c)
{
    memset(c, 0, sizeof *c);
    snprintf(c->method, sizeof c->method, "delaunay");
    c->min_weight = 1;
    c->closure = GRID_CLOSURE_HULL | GRID_CLOSURE_VOLUME;
    c->no_return_free = -1;
    c->spacing = 0.02;
    c->max_clients = 64;
    c->threads = 0; /* the cores */
    c->hold_steps = 2;
    c->max_message = 16u << 20;
    c->idle_timeout = 300;
    c->handshake_timeout = 5;
    c->pose_wait_ms = 100;
    c->reorder_ms = 50;
    c->checkpoint_interval = 60;
    c->stats_interval = 5;
    c->queue_frames = 8;
    c->client_buffer = 4u << 20;
    c->log_level = LOG_INFO;
}

int log_level_parse(const char *s, log_level *out)
{
    static const char *names[] = {"error", "warn", "info", "debug"};
    for (int i = 0; i < 4; i++)
        if (strcmp(s, names[i]) == 0) {
            *out = (log_level)i;
            return 0;
        }
    return -1;
}

static int copy_str(char *dst, size_t n, const char *v, const char *key, char *err, size_t errlen)
{
    size_t l = strlen(v);
    if (l >= n)
        return fcc_err(err, errlen, "--%s: value too long (at most %zu bytes)", key, n - 1);
    memcpy(dst, v, l + 1);
    return 0;
}

static int parse_double(const char *v, double lo, double hi, double *out, const char *key, char *err, size_t errlen)
{
    char *end;
    errno = 0;
    double d = strtod(v, &end);
    if (end == v || *end || errno || !isfinite(d) || d < lo || d > hi)
        return fcc_err(err, errlen, "--%s: '%s' is not a number in [%g, %g]", key, v, lo, hi);
    *out = d;
    return 0;
}

static int parse_long(const char *v, long lo, long hi, long *out, const char *key, char *err, size_t errlen)
{
    char *end;
    errno = 0;
    long d = strtol(v, &end, 10);
    if (end == v || *end || errno || d < lo || d > hi)
        return fcc_err(err, errlen, "--%s: '%s' is not an integer in [%ld, %ld]", key, v, lo, hi);
    *out = d;
    return 0;
}

static int parse_bool(const char *v, int *out, const char *key, char *err, size_t errlen)
{
    if (!strcmp(v, "true") || !strcmp(v, "yes") || !strcmp(v, "1") || !strcmp(v, "on"))
        *out = 1;
    else if (!strcmp(v, "false") || !strcmp(v, "no") || !strcmp(v, "0") || !strcmp(v, "off"))
        *out = 0;
    else
        return fcc_err(err, errlen, "--%s: '%s' is not true/false", key, v);
    return 0;
}

/* Every option, once: the flag parser (is_known, is_switch), the config file (which takes
 * the OPT_FILE ones), config_set (which refuses a key not here) and --help all read this
 * table; the man page is held to --help by tests/docs/test_man_pages.c and config_set to the
 * table by tests/daemon/test_daemon_config.c (every entry's example is accepted). */
#define OPT_FILE 1u   /* allowed in a config file */
static const daemon_option OPTIONS[] = {
    {"source", "URI", OPT_FILE, "sim:scene=torus,mode=slices",
     "frame source (repeatable): sim:scene=torus,mode=slices, v4l2:/dev/video0,\nreplay:FILE, ... (see --list-sources)"},
    {"listen", "ADDR", OPT_FILE, "unix:/tmp/fccmeshd-test.sock", "tcp://127.0.0.1:7878 (default) or unix:PATH (repeatable)"},
    {"allow-remote", NULL, OPT_FILE, "true", "permit non-loopback listen addresses"},
    {"method", "NAME", OPT_FILE, "rd", "surface method: delaunay (default), tetra, rd, rd-e2, sharp, dmc"},
    {"lattice", "fcc|cubic", OPT_FILE, "fcc", "check the lattice of the method"},
    {"spacing", "S", OPT_FILE, "0.01", "world length of one lattice unit in metres (default 0.02)"},
    {"volume", "X0,Y0,Z0,X1,Y1,Z1", OPT_FILE, "-1,-1,-1,1,1,1",
     "depth: the working volume in world metres (default: the sim\nscene's box, else made from the first depth frame)"},
    {"truncation", "M", OPT_FILE, "0.05", "depth: signed-distance truncation in metres (default 3 spacings)"},
    {"min-weight", "N", OPT_FILE, "3", "depth: observations before a point counts as seen (default 1)"},
    {"closure", "hull|volume", OPT_FILE, "volume",
     "depth: hidden space counts as solid only inside the hull of what was\nmeasured (hull, default) or in the whole working volume (volume)"},
    {"no-return-free", "M", OPT_FILE, "4",
     "depth: a pixel with no return sees free space up to M metres (default:\nwhat the sources say; sim without dropout: its range; else 0 = off)"},
    {"state", "FILE", OPT_FILE, "/tmp/fccmeshd-test.fccm", "load the grid at start, save it on SIGTERM/SIGINT and at checkpoints"},
    {"checkpoint-interval", "SEC", OPT_FILE, "30",
     "save --state in the background this often (default 60,\n0 = only at a clean stop)"},
    {"token", "T", OPT_FILE, "s3cret", "shared token clients must present in HELLO"},
    {"threads", "N", OPT_FILE, "2",
     "threads that integrate and re-march dirty blocks (default: the cores;\nresults are bit-identical for any N)"},
    {"max-clients", "N", OPT_FILE, "16", "(default 64)"},
    {"max-message", "BYTES", OPT_FILE, "1048576", "largest message in or out (default and maximum 16777216)"},
    {"idle-timeout", "SEC", OPT_FILE, "60",
     "cut off clients that sent no complete message and were sent nothing\nthis long (default 300, 0 = never)"},
    {"handshake-timeout", "SEC", OPT_FILE, "2",
     "close connections without a complete HELLO this long after\nconnecting (default 5, 0 = no limit)"},
    {"stats-interval", "SEC", OPT_FILE, "1", "periodic STATS to clients (default 5, 0 = on request only)"},
    {"queue-frames", "N", OPT_FILE, "16", "capture -> worker queue length; full drops the oldest (default 8)"},
    {"client-buffer", "BYTES", OPT_FILE, "1048576", "per-client output bound, replies included (default 4194304)"},
    {"record", "FILE", OPT_FILE, "/tmp/fccmeshd-test.fccrec", "record the source's frames for replay:FILE"},
    {"hold-steps", "N", OPT_FILE, "1",
     "depth: a block whose re-march keeps its triangles and moves no vertex\nmore than N placement steps (1/40 lattice unit) is not re-sent until\nit moves more or the worker idles 100 ms (default 2, 0 = send all)"},
    {"reorder-ms", "MS", OPT_FILE, "20",
     "several sources: integrate frames in timestamp order, holding one at\nmost this long for the other sources (default 50, 0 = arrival order)"},
    {"pose-wait", "MS", OPT_FILE, "50",
     "poses=stream sources: hold a frame this long for POSE messages that\nbracket its timestamp, then interpolate or drop it (default 100)"},
    {"http", "HOST:PORT", OPT_FILE, "127.0.0.1:8080",
     "serve the browser viewer and its WebSocket (e.g. 127.0.0.1:8080; off\nunless given; loopback unless --allow-remote)"},
    {"web-root", "DIR", OPT_FILE, "/tmp", "viewer files to serve (default: the built or installed bundle)"},
    {"http-origin", "ORIGIN", OPT_FILE, "http://viewer.example:8080",
     "a WebSocket Origin accepted besides the loopback ones, e.g.\nhttp://viewer.example:8080 (repeatable)"},
    {"publish", "URL", OPT_FILE, "mqtt://127.0.0.1:1883/fccmesh",
     "mqtt://HOST:PORT/PREFIX or mqtts://...: publish every block as a retained\nmessage on PREFIX/blocks/<id>, PREFIX/meta (repeatable; docs/broker.md)"},
    {"publish-ca", "FILE", OPT_FILE, "/etc/ssl/certs/ca-certificates.crt", "CA certificate(s) for mqtts:// (default: the system's)"},
    {"publish-user", "NAME", OPT_FILE, "scanner", "broker login name"},
    {"publish-password-file", "FILE", OPT_FILE, "/tmp/fccmeshd-test.pw", "a file holding the broker password (needs --publish-user)"},
    {"publish-id", "NAME", OPT_FILE, "daemon1",
     "this daemon's name under PREFIX/meta/ (default: the host name, with a\nregion hash when --region is given)"},
    {"region", "X0,Y0,Z0,X1,Y1,Z1", OPT_FILE, "0,0,0,1,1,1",
     "publish only blocks whose anchor lies in this box (world metres,\nhalf-open): disjoint regions on one PREFIX make one space"},
    {"config", "FILE", 0, NULL, "key = value lines with these long names; flags override it"},
    {"log-level", "L", OPT_FILE, "debug", "error, warn, info (default) or debug"},
    {"list-sources", NULL, 0, NULL, "list source backends and devices, then exit"},
    {"help", NULL, 0, NULL, "this text"},
    {"version", NULL, 0, NULL, "the version and the protocol versions spoken"},
};

const daemon_option *config_options(size_t *n)
{
    *n = sizeof OPTIONS / sizeof OPTIONS[0];
    return OPTIONS;
}

static const daemon_option *find_option(const char *key)
{
    for (size_t i = 0; i < sizeof OPTIONS / sizeof OPTIONS[0]; i++)
        if (!strcmp(key, OPTIONS[i].key))
            return &OPTIONS[i];
    return NULL;
}

/* Keys that take no value on the command line. */
static int is_switch(const char *key)
{
    const daemon_option *o = find_option(key);
    return o && !o->arg;
}

static int is_known(const char *key) { return find_option(key) != NULL; }

int config_set(daemon_config *c, const char *key, const char *v, char *err, size_t errlen)
{
    long l = 0;
    const daemon_option *o = find_option(key);
    if (!o || !(o->where & OPT_FILE))
        return fcc_err(err, errlen, "unknown option '%s'", key);
    if (broker_config_key(key)) /* issue 16: --publish, --region (broker_pub.c) */
        return broker_config_set(c, key, v, err, errlen);
    if (!strcmp(key, "source")) {
        if (c->n_source >= CONFIG_MAX_SOURCES)
            return fcc_err(err, errlen, "--source: at most %d sources", CONFIG_MAX_SOURCES);
        if (!*v)
            return fcc_err(err, errlen, "--source: empty URI");
        if (copy_str(c->source[c->n_source], sizeof c->source[0], v, key, err, errlen))
            return -1;
        c->n_source++;
    } else if (!strcmp(key, "listen")) {
        if (c->n_listen >= CONFIG_MAX_LISTEN)
            return fcc_err(err, errlen, "--listen: at most %d addresses", CONFIG_MAX_LISTEN);
        if (copy_str(c->listen_text[c->n_listen], sizeof c->listen_text[0], v, key, err, errlen))
            return -1;
        c->n_listen++;
    } else if (!strcmp(key, "method")) {
        if (!*v)
            return fcc_err(err, errlen, "--method: empty name");
        return copy_str(c->method, sizeof c->method, v, key, err, errlen);
    } else if (!strcmp(key, "lattice")) {
        if (strcmp(v, "fcc") && strcmp(v, "cubic"))
            return fcc_err(err, errlen, "--lattice: '%s' is not fcc or cubic", v);
        return copy_str(c->lattice, sizeof c->lattice, v, key, err, errlen);
    } else if (!strcmp(key, "spacing")) {
        if (parse_double(v, 1e-9, 1e6, &c->spacing, key, err, errlen))
            return -1;
    } else if (!strcmp(key, "volume")) {
        double b[6];
        char tail;
        if (sscanf(v, "%lf,%lf,%lf,%lf,%lf,%lf%c", &b[0], &b[1], &b[2], &b[3], &b[4], &b[5], &tail) != 6)
            return fcc_err(err, errlen, "--volume: '%s' is not X0,Y0,Z0,X1,Y1,Z1 (metres)", v);
        for (int i = 0; i < 3; i++)
            if (!isfinite(b[i]) || !isfinite(b[i + 3]) || !(b[i] < b[i + 3]))
                return fcc_err(err, errlen, "--volume: '%s' needs finite X0 < X1, Y0 < Y1, Z0 < Z1", v);
        memcpy(c->volume, b, sizeof b);
        c->has_volume = 1;
    } else if (!strcmp(key, "truncation")) {
        if (parse_double(v, 1e-6, 100, &c->truncation, key, err, errlen))
            return -1;
    } else if (!strcmp(key, "no-return-free")) {
        if (parse_double(v, 0, 1000, &c->no_return_free, key, err, errlen))
            return -1;
    } else if (!strcmp(key, "min-weight")) {
        if (parse_long(v, 1, 254, &l, key, err, errlen))
            return -1;
        c->min_weight = (int)l;
    } else if (!strcmp(key, "closure")) {
        if (strcmp(v, "hull") && strcmp(v, "volume"))
            return fcc_err(err, errlen, "--closure: '%s' is not hull or volume", v);
        c->closure = !strcmp(v, "hull") ? GRID_CLOSURE_HULL | GRID_CLOSURE_VOLUME : GRID_CLOSURE_VOLUME;
    } else if (!strcmp(key, "state")) {
        return copy_str(c->state, sizeof c->state, v, key, err, errlen);
    } else if (!strcmp(key, "token")) {
        return copy_str(c->token, sizeof c->token, v, key, err, errlen);
    } else if (!strcmp(key, "record")) {
        return copy_str(c->record, sizeof c->record, v, key, err, errlen);
    } else if (!strcmp(key, "http")) { /* web viewer (web_bridge.h) */
        return copy_str(c->http, sizeof c->http, v, key, err, errlen);
    } else if (!strcmp(key, "web-root")) {
        return copy_str(c->web_root, sizeof c->web_root, v, key, err, errlen);
    } else if (!strcmp(key, "threads")) {
        if (parse_long(v, 1, 64, &l, key, err, errlen))
            return -1;
        c->threads = (int)l;
    } else if (!strcmp(key, "hold-steps")) {
        if (parse_long(v, 0, 20, &l, key, err, errlen))
            return -1;
        c->hold_steps = (int)l;
    } else if (!strcmp(key, "max-clients")) {
        if (parse_long(v, 1, 100000, &l, key, err, errlen))
            return -1;
        c->max_clients = (int)l;
    } else if (!strcmp(key, "pose-wait")) {
        if (parse_long(v, 0, 600000, &l, key, err, errlen))
            return -1;
        c->pose_wait_ms = (int)l;
    } else if (!strcmp(key, "reorder-ms")) {
        if (parse_long(v, 0, 60000, &l, key, err, errlen))
            return -1;
        c->reorder_ms = (int)l;
    } else if (!strcmp(key, "max-message")) {
        if (parse_long(v, 4096, 16L << 20, &l, key, err, errlen))
            return -1;
        c->max_message = (uint32_t)l;
    } else if (!strcmp(key, "idle-timeout")) {
        if (parse_double(v, 0, 1e9, &c->idle_timeout, key, err, errlen))
            return -1;
    } else if (!strcmp(key, "handshake-timeout")) {
        if (parse_double(v, 0, 1e9, &c->handshake_timeout, key, err, errlen))
            return -1;
    } else if (!strcmp(key, "checkpoint-interval")) {
        if (parse_double(v, 0, 1e9, &c->checkpoint_interval, key, err, errlen))
            return -1;
    } else if (!strcmp(key, "http-origin")) {
        if (c->n_http_origin >= CONFIG_MAX_ORIGINS)
            return fcc_err(err, errlen, "--http-origin: at most %d origins", CONFIG_MAX_ORIGINS);
        if (strncmp(v, "http://", 7) && strncmp(v, "https://", 8))
            return fcc_err(err, errlen, "--http-origin: '%s' is not http://HOST[:PORT] or https://HOST[:PORT]", v);
        if (copy_str(c->http_origin[c->n_http_origin], sizeof c->http_origin[0], v, key, err, errlen))
            return -1;
        c->n_http_origin++;
    } else if (!strcmp(key, "stats-interval")) {
        if (parse_double(v, 0, 1e9, &c->stats_interval, key, err, errlen))
            return -1;
    } else if (!strcmp(key, "queue-frames")) {
        if (parse_long(v, 1, 4096, &l, key, err, errlen))
            return -1;
        c->queue_frames = (int)l;
    } else if (!strcmp(key, "client-buffer")) {
        if (parse_long(v, 4096, 1L << 30, &l, key, err, errlen))
            return -1;
        c->client_buffer = (uint32_t)l;
    } else if (!strcmp(key, "allow-remote")) {
        return parse_bool(v, &c->allow_remote, key, err, errlen);
    } else if (!strcmp(key, "log-level")) {
        if (log_level_parse(v, &c->log_level))
            return fcc_err(err, errlen, "--log-level: '%s' is not error, warn, info or debug", v);
    } else {
        return fcc_err(err, errlen, "unknown option '%s'", key);
    }
    return 0;
}

static char *trim(char *s)
{
    while (*s && isspace((unsigned char)*s))
        s++;
    char *e = s + strlen(s);
    while (e > s && isspace((unsigned char)e[-1]))
        *--e = 0;
    return s;
}

int config_parse_text(daemon_config *c, const char *text, const char *name, char *err, size_t errlen)
{
    int lineno = 0;
    const char *p = text;
    char line[1024];
    while (*p) {
        const char *nl = strchr(p, '\n');
        size_t n = nl ? (size_t)(nl - p) : strlen(p);
        lineno++;
        if (n >= sizeof line)
            return fcc_err(err, errlen, "%s:%d: line too long", name, lineno);
        memcpy(line, p, n);
        line[n] = 0;
        p += n + (nl ? 1 : 0);
        for (size_t i = 0; i < n; i++)
            if (line[i] == '\0' || (line[i] == '\r' && i + 1 != n))
                return fcc_err(err, errlen, "%s:%d: control character in line", name, lineno);
        char *hash = strchr(line, '#');
        if (hash)
            *hash = 0;
        char *s = trim(line);
        if (!*s)
            continue;
        char *eq = strchr(s, '=');
        if (!eq)
            return fcc_err(err, errlen, "%s:%d: expected 'key = value'", name, lineno);
        *eq = 0;
        char *key = trim(s), *val = trim(eq + 1);
        if (!*key)
            return fcc_err(err, errlen, "%s:%d: missing key", name, lineno);
        const daemon_option *opt = find_option(key);
        if (opt && !(opt->where & OPT_FILE))
            return fcc_err(err, errlen, "%s:%d: '%s' is not allowed in a config file", name, lineno, key);
        char e2[384];
        if (config_set(c, key, val, e2, sizeof e2))
            return fcc_err(err, errlen, "%s:%d: %s", name, lineno, e2);
    }
    return 0;
}

int config_load_file(daemon_config *c, const char *path, char *err, size_t errlen)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return fcc_err(err, errlen, "%s: %s", path, strerror(errno));
    size_t cap = 4096, n = 0;
    char *buf = malloc(cap);
    if (!buf) {
        fclose(f);
        return fcc_err(err, errlen, "%s: out of memory", path);
    }
    for (;;) {
        if (n + 1 >= cap) {
            if (cap >= (1u << 20)) {
                free(buf);
                fclose(f);
                return fcc_err(err, errlen, "%s: larger than 1 MiB", path);
            }
            char *nb = realloc(buf, cap * 2);
            if (!nb) {
                free(buf);
                fclose(f);
                return fcc_err(err, errlen, "%s: out of memory", path);
            }
            buf = nb;
            cap *= 2;
        }
        size_t r = fread(buf + n, 1, cap - 1 - n, f);
        if (r == 0)
            break;
        n += r;
    }
    int rerr = ferror(f);
    fclose(f);
    if (rerr) {
        free(buf);
        return fcc_err(err, errlen, "%s: read error", path);
    }
    if (memchr(buf, 0, n)) {
        free(buf);
        return fcc_err(err, errlen, "%s: not a text file (NUL byte)", path);
    }
    buf[n] = 0;
    int rc = config_parse_text(c, buf, path, err, errlen);
    free(buf);
    return rc;
}

/* Split "--key=value" / "--key value"; returns the number of argv entries used, 0 on error. */
static int take_flag(int argc, char **argv, int i, char *key, size_t keylen, const char **val, char *err,
                     size_t errlen)
{
    const char *a = argv[i];
    if (strncmp(a, "--", 2) != 0 || !a[2]) {
        fcc_err(err, errlen, "unexpected argument '%s'", a);
        return 0;
    }
    a += 2;
    const char *eq = strchr(a, '=');
    size_t kl = eq ? (size_t)(eq - a) : strlen(a);
    if (kl >= keylen) {
        fcc_err(err, errlen, "unknown option '%s'", argv[i]);
        return 0;
    }
    memcpy(key, a, kl);
    key[kl] = 0;
    if (!is_known(key)) {
        fcc_err(err, errlen, "unknown option '%s'", argv[i]);
        return 0;
    }
    if (eq) {
        *val = eq + 1;
        return 1;
    }
    if (is_switch(key)) {
        *val = "true";
        return 1;
    }
    if (i + 1 >= argc) {
        fcc_err(err, errlen, "--%s needs a value", key);
        return 0;
    }
    *val = argv[i + 1];
    return 2;
}

int config_from_args(daemon_config *c, int argc, char **argv, char *err, size_t errlen)
{
    config_defaults(c);
    char key[64];
    const char *val;
    /* pass 1: --config and the actions */
    for (int i = 1; i < argc;) {
        if (!strcmp(argv[i], "-h")) {
            c->want_help = 1;
            i++;
            continue;
        }
        int used = take_flag(argc, argv, i, key, sizeof key, &val, err, errlen);
        if (!used)
            return -1;
        if (!strcmp(key, "config")) {
            if (copy_str(c->config_file, sizeof c->config_file, val, key, err, errlen))
                return -1;
        }
        i += used;
    }
    if (c->config_file[0] && config_load_file(c, c->config_file, err, errlen))
        return -1;
    /* pass 2: flags override; a list on the command line replaces the file's */
    int cli_source = 0, cli_listen = 0, cli_origin = 0, cli_publish = 0;
    for (int i = 1; i < argc;) {
        if (!strcmp(argv[i], "-h")) {
            i++;
            continue;
        }
        int used = take_flag(argc, argv, i, key, sizeof key, &val, err, errlen);
        i += used;
        if (!strcmp(key, "config"))
            continue;
        if (!strcmp(key, "help")) {
            c->want_help = 1;
            continue;
        }
        if (!strcmp(key, "version")) {
            c->want_version = 1;
            continue;
        }
        if (!strcmp(key, "list-sources")) {
            c->want_list_sources = 1;
            continue;
        }
        if (!strcmp(key, "source") && !cli_source++)
            c->n_source = 0;
        if (!strcmp(key, "listen") && !cli_listen++)
            c->n_listen = 0;
        if (!strcmp(key, "http-origin") && !cli_origin++)
            c->n_http_origin = 0;
        if (!strcmp(key, "publish") && !cli_publish++) /* issue 16 */
            c->n_publish = 0;
        if (config_set(c, key, val, err, errlen))
            return -1;
    }
    return 0;
}

static int is_loopback(int family, const void *addr)
{
    if (family == AF_INET) {
        const uint8_t *b = addr;
        return b[0] == 127;
    }
    const struct in6_addr *a6 = addr;
    return IN6_IS_ADDR_LOOPBACK(a6) || (IN6_IS_ADDR_V4MAPPED(a6) && a6->s6_addr[12] == 127);
}

int listen_addr_parse(const char *text, int allow_remote, listen_addr *out, char *err, size_t errlen)
{
    memset(out, 0, sizeof *out);
    addr_parts a;
    char why[128];
    if (addr_split(text, &a, why, sizeof why))
        return fcc_err(err, errlen, "listen address '%s': %s", text, why);
    if (a.kind == ADDR_UNIX) {
        _Static_assert(sizeof out->path == sizeof a.path, "one socket path size");
        out->kind = LISTEN_UNIX;
        memcpy(out->path, a.path, sizeof out->path);
        return 0;
    }
    char host[64];
    size_t hl = strlen(a.host);
    if (hl >= sizeof host)
        return fcc_err(err, errlen, "listen address '%s': host too long", text);
    memcpy(host, a.host, hl + 1);
    char *end;
    errno = 0;
    long port = strtol(a.port, &end, 10);
    if (!*a.port || *end || errno || port < 0 || port > 65535)
        return fcc_err(err, errlen, "listen address '%s': port must be 0..65535", text);
    if (!strcmp(host, "localhost"))
        snprintf(host, sizeof host, "127.0.0.1");
    uint8_t buf[16];
    int fam;
    if (inet_pton(AF_INET, host, buf) == 1)
        fam = AF_INET;
    else if (inet_pton(AF_INET6, host, buf) == 1)
        fam = AF_INET6;
    else
        return fcc_err(err, errlen, "listen address '%s': host must be a numeric address or localhost", text);
    if (!allow_remote && !is_loopback(fam, buf))
        return fcc_err(err, errlen, "listen address '%s' is not loopback; pass --allow-remote to bind it", text);
    out->kind = LISTEN_TCP;
    out->family = fam;
    out->port = (int)port;
    snprintf(out->host, sizeof out->host, "%s", host);
    return 0;
}

void listen_addr_format(const listen_addr *a, char *out, size_t n)
{
    if (a->kind == LISTEN_UNIX)
        snprintf(out, n, "unix:%s", a->path);
    else if (a->family == AF_INET6)
        snprintf(out, n, "tcp://[%s]:%d", a->host, a->port);
    else
        snprintf(out, n, "tcp://%s:%d", a->host, a->port);
}

int config_validate(daemon_config *c, char *err, size_t errlen)
{
    if (c->n_source == 0)
        return fcc_err(err, errlen, "no source: give --source URI (see --list-sources)");
    if (c->n_listen == 0) {
        snprintf(c->listen_text[0], sizeof c->listen_text[0], "tcp://127.0.0.1:7878");
        c->n_listen = 1;
    }
    for (int i = 0; i < c->n_listen; i++)
        if (listen_addr_parse(c->listen_text[i], c->allow_remote, &c->listen[i], err, errlen))
            return -1;
    if (c->client_buffer < c->max_message / 64 && c->client_buffer < 65536)
        return fcc_err(err, errlen, "--client-buffer %u is too small", c->client_buffer);
    if (c->http[0]) { /* web viewer address (web_bridge.h) */
        char host[64];
        int port;
        if (web_bridge_parse_addr(c->http, c->allow_remote ? WEB_BRIDGE_ALLOW_REMOTE : 0, host, sizeof host, &port, err,
                                  errlen))
            return -1;
    }
    return broker_config_validate(c, err, errlen); /* issue 16 */
}

void config_usage(FILE *out)
{
    fputs("usage: fccmeshd --source URI [options]\n"
          "Turns a volumetric sensor stream into a live fcc-lattice mesh and streams mesh deltas.\n\n",
          out);
    for (size_t i = 0; i < sizeof OPTIONS / sizeof OPTIONS[0]; i++) {
        const daemon_option *o = &OPTIONS[i];
        char head[64];
        int n = snprintf(head, sizeof head, "  --%s%s%s", o->key, o->arg ? " " : "", o->arg ? o->arg : "");
        fprintf(out, "%s%*s", head, n < 24 ? 24 - n : 2, "");
        for (const char *h = o->help; *h;) {
            size_t k = strcspn(h, "\n");
            fprintf(out, "%.*s\n", (int)k, h);
            h += k;
            if (*h == '\n') {
                h++;
                fprintf(out, "%24s", "");
            }
        }
    }
    fputs("\nExit status: 0 after a clean stop (SIGTERM/SIGINT), 1 on a runtime error (source, bind,\n"
          "state file), 2 on bad usage.\n",
          out);
}
