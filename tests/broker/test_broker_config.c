/* Broker mapping without a broker: URL and topic parsing, the --publish/--region flags, and
 * the ownership rule being a partition (disjoint half-open regions never share a block,
 * regions that share faces leave none out). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <string.h>
#include "daemon/broker_pub.h"
#include "daemon/config.h"
#include "proto/broker.h"

static void test_url(void **state)
{
    (void)state;
    broker_url u;
    char err[256];
    assert_int_equal(broker_url_parse("mqtt://127.0.0.1:1884/site/a", &u, err, sizeof err), 0);
    assert_string_equal(u.host, "127.0.0.1");
    assert_int_equal(u.port, 1884);
    assert_string_equal(u.prefix, "site/a");
    assert_int_equal(u.tls, 0);
    assert_int_equal(broker_url_parse("mqtts://broker.example/x?ca=/etc/ca.pem&user=v1&password_file=/p", &u, err, sizeof err), 0);
    assert_int_equal(u.tls, 1);
    assert_int_equal(u.port, 8883);
    assert_string_equal(u.prefix, "x");
    assert_string_equal(u.ca, "/etc/ca.pem");
    assert_string_equal(u.user, "v1");
    assert_string_equal(u.password_file, "/p");
    assert_int_equal(broker_url_parse("mqtt://[::1]:1883/p", &u, err, sizeof err), 0);
    assert_string_equal(u.host, "::1");
    assert_int_equal(broker_url_parse("mqtt://h/p", &u, err, sizeof err), 0);
    assert_int_equal(u.port, 1883);
    const char *bad[] = {"tcp://h:1/p", "mqtt://h:1", "mqtt://h:1/", "mqtt://h:0/p", "mqtt://h:70000/p", "mqtt://:1/p",
                         "mqtt://h:1/a/+/b", "mqtt://h:1/a/#", "mqtt://h:1/a//b", "mqtt://h:1/$SYS/x", "mqtt://h:1/a/",
                         "mqtt://h:x/p", "mqtt://[::1/p", NULL};
    for (int i = 0; bad[i]; i++) {
        err[0] = 0;
        assert_int_equal(broker_url_parse(bad[i], &u, err, sizeof err), -1);
        assert_true(err[0] != 0);
    }
    assert_true(broker_url_is("mqtt://x/y"));
    assert_true(broker_url_is("mqtts://x/y"));
    assert_false(broker_url_is("tcp://x:1"));
}

static void test_topics(void **state)
{
    (void)state;
    char t[BROKER_MAX_TOPIC];
    block_id id = block_id_pack(-3, 5, -70000 % (1 << 20));
    broker_topic_block(t, sizeof t, "site/a", id);
    assert_int_equal(strlen(t), strlen("site/a/blocks/") + 16);
    block_id back = 0;
    assert_int_equal(broker_topic_block_id(t, "site/a", &back), 0);
    assert_true(back == id);
    assert_int_equal(broker_topic_block_id("site/a/blocks/00000000000000AB", "site/a", &back), -1);  /* upper case */
    assert_int_equal(broker_topic_block_id("site/a/blocks/8000000000000000", "site/a", &back), -1);  /* bit 63 */
    assert_int_equal(broker_topic_block_id("site/a/blocks/000000000000001", "site/a", &back), -1);   /* 15 digits */
    assert_int_equal(broker_topic_block_id("site/b/blocks/0000000000000001", "site/a", &back), -1);
    assert_int_equal(broker_topic_block_id("site/a/meta", "site/a", &back), -1);
}

static int parse(daemon_config *c, const char *const *argv, char *err, size_t n)
{
    int argc = 0;
    while (argv[argc])
        argc++;
    if (config_from_args(c, argc, (char **)argv, err, n))
        return -1;
    return config_validate(c, err, n);
}

static void test_flags(void **state)
{
    (void)state;
    daemon_config c;
    char err[512];
    const char *ok[] = {"fccmeshd", "--source", "sim:", "--publish", "mqtt://127.0.0.1:1/a", "--publish",
                        "mqtts://b:8883/a", "--publish-ca", "/ca.pem", "--publish-user", "u", "--publish-password-file",
                        "/pw", "--publish-id", "tile-3", "--region", "0,-1,-2,1.5,1,2", NULL};
    /* --publish-ca with a plain mqtt:// target is refused */
    assert_int_equal(parse(&c, ok, err, sizeof err), -1);
    assert_non_null(strstr(err, "--publish-ca"));
    const char *ok2[] = {"fccmeshd", "--source", "sim:", "--publish", "mqtts://a:8883/a", "--publish",
                         "mqtts://b:8883/a", "--publish-ca", "/ca.pem", "--publish-user", "u", "--publish-password-file",
                         "/pw", "--publish-id", "tile-3", "--region", "0,-1,-2,1.5,1,2", NULL};
    assert_int_equal(parse(&c, ok2, err, sizeof err), 0);
    assert_int_equal(c.n_publish, 2);
    assert_string_equal(c.publish_id, "tile-3");
    assert_int_equal(c.has_region, 1);
    assert_true(c.region[3] == 1.5 && c.region[2] == -2);
    const char *bad[][8] = {
        {"fccmeshd", "--source", "sim:", "--region", "0,0,0,1,1,1", NULL},                      /* no --publish */
        {"fccmeshd", "--source", "sim:", "--publish", "mqtt://h:1/a", "--region", "0,0,0,0,1,1", NULL}, /* empty */
        {"fccmeshd", "--source", "sim:", "--publish", "mqtt://h:1/a", "--region", "0,0,0,1,1", NULL},
        {"fccmeshd", "--source", "sim:", "--publish", "mqtt://h:1/a+", NULL},
        {"fccmeshd", "--source", "sim:", "--publish", "mqtt://h:1/a", "--publish-id", "a/b", NULL},
        {"fccmeshd", "--source", "sim:", "--publish", "mqtt://h:1/a", "--publish-password-file", "/p", NULL},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        err[0] = 0;
        assert_int_equal(parse(&c, bad[i], err, sizeof err), -1);
        assert_true(err[0] != 0);
    }
    /* a config file's publish lines accumulate */
    config_defaults(&c);
    assert_int_equal(config_parse_text(&c, "publish = mqtt://h:1/a\npublish = mqtt://h:2/a\nregion = 0,0,0,1,1,1\n",
                                       "f", err, sizeof err),
                     0);
    assert_int_equal(c.n_publish, 2);
}

/* 2 x 2 x 2 boxes sharing faces (split at block anchors and between them), a transform with a
 * rotation, translation and spacing: every block is owned by exactly one box. */
static void test_partition(void **state)
{
    (void)state;
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = 0.02;
    const double R[9] = {0, -1, 0, 1, 0, 0, 0, 0, 1};   /* 90 degrees about z */
    memcpy(xf.R, R, sizeof R);
    xf.t[0] = 0.1;
    xf.t[1] = -0.25;
    xf.t[2] = 0.03;
    /* anchors: world x = 0.1 - 0.32 by, y = -0.25 + 0.32 bx, z = 0.03 + 0.32 bz; the x and y
     * cuts lie on anchors (by = 0, bx = 3), the z cut between two */
    const double cut[3] = {0.1, -0.25 + 0.32 * 3, 0.2};
    int owners_hist[3] = {0, 0, 0};
    for (int bx = -12; bx <= 12; bx++)
        for (int by = -12; by <= 12; by++)
            for (int bz = -12; bz <= 12; bz++) {
                block_id id = block_id_pack(bx, by, bz);
                int owners = 0;
                for (int k = 0; k < 8; k++) {
                    double r[6];
                    for (int a = 0; a < 3; a++) {
                        int hi = (k >> a) & 1;
                        r[a] = hi ? cut[a] : -1000;
                        r[a + 3] = hi ? 1000 : cut[a];
                    }
                    owners += broker_region_owns(1, r, &xf, id);
                }
                assert_int_equal(owners, 1);
                owners_hist[owners]++;
            }
    assert_int_equal(owners_hist[1], 25 * 25 * 25);
    /* no region: everything */
    assert_true(broker_region_owns(0, NULL, &xf, block_id_pack(7, -7, 7)));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_url),
        cmocka_unit_test(test_topics),
        cmocka_unit_test(test_flags),
        cmocka_unit_test(test_partition),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
