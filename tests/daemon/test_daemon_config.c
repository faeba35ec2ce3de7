/* Config parsing: defaults, config file lines, flags overriding the file, lists, listen
 * addresses (loopback rule), and the errors. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "daemon/config.h"

static char err[512];

static int parse(daemon_config *c, int argc, const char **argv)
{
    return config_from_args(c, argc, (char **)argv, err, sizeof err);
}

static void test_defaults_and_flags(void **st)
{
    (void)st;
    daemon_config c;
    const char *a[] = {"fccmeshd", "--source", "sim:scene=torus", "--method=delaunay", "--spacing", "0.05",
                       "--max-clients", "3", "--token", "s3cret", "--allow-remote", "--idle-timeout", "2.5"};
    assert_int_equal(parse(&c, 13, a), 0);
    assert_int_equal(c.n_source, 1);
    assert_string_equal(c.source[0], "sim:scene=torus");
    assert_string_equal(c.method, "delaunay");
    assert_true(c.spacing == 0.05);
    assert_int_equal(c.max_clients, 3);
    assert_string_equal(c.token, "s3cret");
    assert_int_equal(c.allow_remote, 1);
    assert_true(c.idle_timeout == 2.5);
    assert_int_equal(config_validate(&c, err, sizeof err), 0);
    /* no --listen: the default loopback port */
    assert_int_equal(c.n_listen, 1);
    assert_int_equal(c.listen[0].kind, LISTEN_TCP);
    assert_string_equal(c.listen[0].host, "127.0.0.1");
    assert_int_equal(c.listen[0].port, 7878);

    assert_int_equal(c.reorder_ms, 50);   /* the default */
    const char *r[] = {"fccmeshd", "--source", "sim:", "--reorder-ms", "0"};
    assert_int_equal(parse(&c, 5, r), 0);
    assert_int_equal(c.reorder_ms, 0);

    const char *b[] = {"fccmeshd"};
    assert_int_equal(parse(&c, 1, b), 0);
    assert_string_equal(c.method, "delaunay");
    assert_int_equal(config_validate(&c, err, sizeof err), -1);
    assert_non_null(strstr(err, "--source"));
}

static void test_bad_flags(void **st)
{
    (void)st;
    daemon_config c;
    const char *cases[][3] = {
        {"fccmeshd", "--bogus", "1"},          {"fccmeshd", "--spacing", "abc"},   {"fccmeshd", "--spacing", "-1"},
        {"fccmeshd", "--max-clients", "0"},    {"fccmeshd", "--log-level", "loud"}, {"fccmeshd", "--lattice", "hex"},
        {"fccmeshd", "stray", "x"},            {"fccmeshd", "--max-message", "10"}, {"fccmeshd", "--idle-timeout", "1e400"},
        {"fccmeshd", "--reorder-ms", "-1"},    {"fccmeshd", "--reorder-ms", "x"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        err[0] = 0;
        assert_int_equal(parse(&c, 3, cases[i]), -1);
        assert_true(err[0] != 0);
    }
    const char *novalue[] = {"fccmeshd", "--source"};
    assert_int_equal(parse(&c, 2, novalue), -1);
    assert_non_null(strstr(err, "needs a value"));
}

static void test_listen_addresses(void **st)
{
    (void)st;
    listen_addr a;
    assert_int_equal(listen_addr_parse("tcp://127.0.0.1:0", 0, &a, err, sizeof err), 0);
    assert_int_equal(a.port, 0);
    assert_int_equal(listen_addr_parse("tcp://localhost:99", 0, &a, err, sizeof err), 0);
    assert_string_equal(a.host, "127.0.0.1");
    assert_int_equal(listen_addr_parse("tcp://[::1]:7878", 0, &a, err, sizeof err), 0);
    assert_int_equal(listen_addr_parse("tcp://127.8.9.10:1", 0, &a, err, sizeof err), 0);
    assert_int_equal(listen_addr_parse("unix:/run/fccmeshd.sock", 0, &a, err, sizeof err), 0);
    assert_int_equal(a.kind, LISTEN_UNIX);
    assert_string_equal(a.path, "/run/fccmeshd.sock");
    /* not loopback: refused unless allowed */
    assert_int_equal(listen_addr_parse("tcp://0.0.0.0:7878", 0, &a, err, sizeof err), -1);
    assert_non_null(strstr(err, "--allow-remote"));
    assert_int_equal(listen_addr_parse("tcp://0.0.0.0:7878", 1, &a, err, sizeof err), 0);
    assert_int_equal(listen_addr_parse("tcp://[::]:7878", 0, &a, err, sizeof err), -1);
    assert_int_equal(listen_addr_parse("tcp://192.168.1.2:7878", 0, &a, err, sizeof err), -1);
    const char *bad[] = {"tcp://127.0.0.1", "tcp://127.0.0.1:", "tcp://127.0.0.1:65536", "tcp://127.0.0.1:-1",
                         "tcp://host.example:1", "udp://127.0.0.1:1", "unix:", "tcp://[::1:5", "tcp://:5", ""};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++)
        assert_int_equal(listen_addr_parse(bad[i], 1, &a, err, sizeof err), -1);
    char longp[200];
    memset(longp, 'a', sizeof longp);
    memcpy(longp, "unix:", 5);
    longp[199] = 0;
    assert_int_equal(listen_addr_parse(longp, 0, &a, err, sizeof err), -1);
    char name[200];
    assert_int_equal(listen_addr_parse("tcp://[::1]:5", 0, &a, err, sizeof err), 0);
    listen_addr_format(&a, name, sizeof name);
    assert_string_equal(name, "tcp://[::1]:5");
}

static void test_config_file(void **st)
{
    (void)st;
    char path[] = "/tmp/fccmeshd-conf-XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    const char *text = "# fccmeshd config\n"
                       "source = sim:scene=ball,mode=depth   # trailing comment\n"
                       "\n"
                       "  listen=unix:/tmp/a.sock\n"
                       "listen = tcp://127.0.0.1:9000\n"
                       "method = tetra\n"
                       "max-clients = 7\n"
                       "allow-remote = false\r\n"
                       "token = abc\n";
    assert_int_equal(write(fd, text, strlen(text)), (ssize_t)strlen(text));
    close(fd);
    daemon_config c;
    const char *a[] = {"fccmeshd", "--config", path};
    assert_int_equal(parse(&c, 3, a), 0);
    assert_int_equal(c.n_source, 1);
    assert_string_equal(c.source[0], "sim:scene=ball,mode=depth");
    assert_int_equal(c.n_listen, 2);
    assert_string_equal(c.method, "tetra");
    assert_int_equal(c.max_clients, 7);
    assert_string_equal(c.token, "abc");
    assert_int_equal(config_validate(&c, err, sizeof err), 0);
    assert_int_equal(c.listen[0].kind, LISTEN_UNIX);
    assert_int_equal(c.listen[1].port, 9000);

    /* flags override, wherever they stand; a list on the command line replaces the file's */
    const char *b[] = {"fccmeshd", "--method", "rd", "--listen", "tcp://127.0.0.1:1", "--config", path, "--max-clients=9"};
    assert_int_equal(parse(&c, 8, b), 0);
    assert_string_equal(c.method, "rd");
    assert_int_equal(c.max_clients, 9);
    assert_int_equal(c.n_listen, 1);
    assert_string_equal(c.listen_text[0], "tcp://127.0.0.1:1");
    assert_int_equal(c.n_source, 1);
    unlink(path);

    const char *missing[] = {"fccmeshd", "--config", "/nonexistent/fccmeshd.conf"};
    assert_int_equal(parse(&c, 3, missing), -1);
    assert_non_null(strstr(err, "/nonexistent/fccmeshd.conf"));
}

static void test_config_text_errors(void **st)
{
    (void)st;
    daemon_config c;
    const char *bad[] = {"listen\n", "= x\n", "nokey = 1\n", "spacing = x\n", "config = other.conf\n",
                         "help = true\n", "allow-remote = maybe\n"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        config_defaults(&c);
        assert_int_equal(config_parse_text(&c, bad[i], "t.conf", err, sizeof err), -1);
        assert_non_null(strstr(err, "t.conf:1:"));
    }
    config_defaults(&c);
    assert_int_equal(config_parse_text(&c, "method = rd\n\nspacing = nope\n", "t.conf", err, sizeof err), -1);
    assert_non_null(strstr(err, "t.conf:3:"));
    config_defaults(&c);
    assert_int_equal(config_parse_text(&c, "", "t.conf", err, sizeof err), 0);
    char many[2048] = "";
    for (int i = 0; i <= CONFIG_MAX_LISTEN; i++)
        strcat(many, "listen = unix:/tmp/x\n");
    assert_int_equal(config_parse_text(&c, many, "t.conf", err, sizeof err), -1);
}

/* The flags of issue 12: defaults, values, the repeatable --http-origin (the command line
 * replaces the file's list), and their errors. */
static void test_abuse_flags(void **st)
{
    (void)st;
    daemon_config c;
    const char *a[] = {"fccmeshd", "--source", "sim:scene=torus"};
    assert_int_equal(parse(&c, 3, a), 0);
    assert_true(c.handshake_timeout == 5);
    assert_true(c.checkpoint_interval == 60);
    assert_int_equal(c.n_http_origin, 0);
    const char *b[] = {"fccmeshd", "--source", "x", "--handshake-timeout", "0.5", "--checkpoint-interval=0",
                       "--http-origin", "http://a.example:8080", "--http-origin", "https://b.example"};
    assert_int_equal(parse(&c, 10, b), 0);
    assert_true(c.handshake_timeout == 0.5);
    assert_true(c.checkpoint_interval == 0);
    assert_int_equal(c.n_http_origin, 2);
    assert_string_equal(c.http_origin[1], "https://b.example");
    daemon_config f;
    config_defaults(&f);
    assert_int_equal(config_parse_text(&f, "http-origin = http://x.example:1\nhandshake-timeout = 2\n", "t", err,
                                       sizeof err),
                     0);
    assert_int_equal(f.n_http_origin, 1);
    assert_true(f.handshake_timeout == 2);
    const char *bad1[] = {"fccmeshd", "--handshake-timeout", "-1"};
    assert_int_equal(parse(&c, 3, bad1), -1);
    assert_non_null(strstr(err, "--handshake-timeout"));
    const char *bad2[] = {"fccmeshd", "--checkpoint-interval", "soon"};
    assert_int_equal(parse(&c, 3, bad2), -1);
    assert_non_null(strstr(err, "--checkpoint-interval"));
    const char *bad3[] = {"fccmeshd", "--http-origin", "evil.example"};
    assert_int_equal(parse(&c, 3, bad3), -1);
    assert_non_null(strstr(err, "--http-origin"));
}

/* The option table is the one truth: every entry is understood by config_set (its example
 * value accepted, from a config file and as a flag), the actions are refused in a config file,
 * a key outside the table is refused everywhere, and --help lists every entry. */
static void test_option_table(void **st)
{
    (void)st;
    size_t n;
    const daemon_option *o = config_options(&n);
    assert_true(n >= 30);
    for (size_t i = 0; i < n; i++) {
        daemon_config c;
        config_defaults(&c);
        char text[512];
        if (o[i].where & 1) {
            assert_non_null(o[i].example);
            if (config_set(&c, o[i].key, o[i].example, err, sizeof err))
                fail_msg("config_set does not take the table's --%s %s: %s", o[i].key, o[i].example, err);
            snprintf(text, sizeof text, "%s = %s\n", o[i].key, o[i].example);
            config_defaults(&c);
            if (config_parse_text(&c, text, "t.conf", err, sizeof err))
                fail_msg("a config file line '%s' is refused: %s", o[i].key, err);
            char flag[128];
            snprintf(flag, sizeof flag, "--%s=%s", o[i].key, o[i].example);
            const char *argv[] = {"fccmeshd", flag, NULL};
            if (parse(&c, 2, argv))
                fail_msg("the flag %s is refused: %s", flag, err);
        } else {
            assert_int_not_equal(config_set(&c, o[i].key, "true", err, sizeof err), 0);
            snprintf(text, sizeof text, "%s = x\n", o[i].key);
            assert_int_not_equal(config_parse_text(&c, text, "t.conf", err, sizeof err), 0);
            assert_non_null(strstr(err, "not allowed in a config file"));
        }
        assert_non_null(o[i].help);
    }
    daemon_config c;
    config_defaults(&c);
    assert_int_not_equal(config_set(&c, "no-such-option", "1", err, sizeof err), 0);
    assert_int_not_equal(config_parse_text(&c, "no-such-option = 1\n", "t.conf", err, sizeof err), 0);
    /* --help lists every entry */
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    assert_non_null(f);
    config_usage(f);
    fclose(f);
    for (size_t i = 0; i < n; i++) {
        char flag[80];
        snprintf(flag, sizeof flag, "  --%s", o[i].key);
        if (!strstr(buf, flag))
            fail_msg("--help does not list --%s", o[i].key);
    }
    free(buf);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_and_flags), cmocka_unit_test(test_bad_flags),
        cmocka_unit_test(test_listen_addresses),   cmocka_unit_test(test_config_file),
        cmocka_unit_test(test_config_text_errors), cmocka_unit_test(test_abuse_flags),
        cmocka_unit_test(test_option_table),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
