/* The fixture set: every fixture decodes (whole and one byte at a time) to its messages and
 * ends with its error; the committed copy in tests/data/proto-fixtures/ is the current one
 * byte for byte (regenerate with `build/bin/fccmesh-proto-fixtures tests/data/proto-fixtures`
 * after an intended format change). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "tests/proto/fixtures.h"
#include "tests/proto/proto_samples.h"

static void run(const fixture *f, size_t chunk)
{
    proto_decoder *d = proto_decoder_new(0);
    proto_decoder_check_seq(d, 0);
    int k = 0, r = 0;
    for (size_t pos = 0; pos < f->bytes.n && r >= 0;) {
        size_t n = chunk < f->bytes.n - pos ? chunk : f->bytes.n - pos;
        const uint8_t *p = f->bytes.p + pos;
        pos += n;
        proto_msg m;
        while ((r = proto_decoder_next(d, &p, &n, &m)) == 1) {
            assert_true(k < f->nmsgs);
            if (!msg_equal(&m, &f->msgs[k]))
                fail_msg("fixture %s: message %d differs", f->name, k);
            proto_msg_free(&m);
            k++;
        }
    }
    if (f->error == PROTO_E_TRUNCATED) {
        assert_int_equal(r, 0);
        assert_true(proto_decoder_pending(d) > 0);
    } else {
        if (r != -f->error)
            fail_msg("fixture %s: got %s, want %s", f->name, proto_err_name(r), proto_err_name(f->error));
        if (!f->error)
            assert_int_equal(proto_decoder_pending(d), 0);
    }
    assert_int_equal(k, f->nmsgs);
    proto_decoder_free(d);
}

static void test_fixtures_decode(void **st)
{
    (void)st;
    fixture_set s;
    assert_int_equal(fixtures_build(&s), 0);
    assert_true(s.n > 60);
    int errors = 0;
    for (int i = 0; i < s.n; i++) {
        run(&s.f[i], s.f[i].bytes.n ? s.f[i].bytes.n : 1);
        run(&s.f[i], 1);
        run(&s.f[i], 7);
        errors += s.f[i].error != 0;
    }
    assert_true(errors >= 30);
    fixtures_free(&s);
}

static char *slurp(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long len = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *p = malloc((size_t)len + 1);
    if (p && fread(p, 1, (size_t)len, f) != (size_t)len) {
        free(p);
        p = NULL;
    }
    fclose(f);
    *n = (size_t)len;
    return p;
}

static void test_committed_fixtures_current(void **st)
{
    (void)st;
    const char *src = getenv("FCCMESH_SOURCE_DIR");
    assert_non_null(src);
    fixture_set s;
    assert_int_equal(fixtures_build(&s), 0);
    for (int i = 0; i < s.n; i++) {
        char path[4096];
        size_t n;
        snprintf(path, sizeof path, "%s/tests/data/proto-fixtures/%s.bin", src, s.f[i].name);
        char *p = slurp(path, &n);
        if (!p)
            fail_msg("missing %s: regenerate the fixtures", path);
        if (n != s.f[i].bytes.n || memcmp(p, s.f[i].bytes.p, n))
            fail_msg("%s differs from the encoder's output: regenerate the fixtures", path);
        free(p);
        snprintf(path, sizeof path, "%s/tests/data/proto-fixtures/%s.json", src, s.f[i].name);
        p = slurp(path, &n);
        char *j = fixture_json(&s.f[i]);
        if (!p || n != strlen(j) || memcmp(p, j, n))
            fail_msg("%s is stale: regenerate the fixtures", path);
        free(p);
        free(j);
    }
    fixtures_free(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fixtures_decode),
        cmocka_unit_test(test_committed_fixtures_current),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
