/* The libcamera backend without a camera: the real CameraManager starts (it needs no
 * device), an unknown id is a clear error naming the cameras seen, bad options are refused.
 * Built in both configurations: without libcamera, open() must say "not built in". */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdlib.h>
#include <string.h>
#include "drivers/libcamera_source.h"

static void unknown_camera_is_a_clear_error(void **state)
{
    (void)state;
    source s;
    memset(&s, 0, sizeof s);
    s.ops = &SOURCE_LIBCAMERA;
    assert_int_equal(s.ops->open(&s, "/base/soc/i2c0mux/i2c@1/imx296@1a"), SOURCE_ERR);
    assert_null(s.apidata);
#ifdef FCCMESH_HAVE_LIBCAMERA
    /* these machines have no camera, so the list seen is empty */
    assert_string_equal(s.err, "no camera with id /base/soc/i2c0mux/i2c@1/imx296@1a; cameras seen: (none)");
#else
    assert_non_null(strstr(s.err, "not built in"));
#endif
}

static void bad_options_refused(void **state)
{
    (void)state;
#ifdef FCCMESH_HAVE_LIBCAMERA
    const char *bad[] = {"", ",format=GREY", "cam0,format=RGB", "cam0,width=-3", "cam0,exposure=3", "cam0,fx"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        source s;
        memset(&s, 0, sizeof s);
        s.ops = &SOURCE_LIBCAMERA;
        assert_int_equal(s.ops->open(&s, bad[i]), SOURCE_ERR);
        assert_true(s.err[0] != 0);
        assert_null(strstr(s.err, "no camera with id")); /* refused before looking for cameras */
    }
#else
    skip();
#endif
}

static void list_without_cameras(void **state)
{
    (void)state;
    char *buf;
    size_t len;
    FILE *out = open_memstream(&buf, &len);
    assert_int_equal(SOURCE_LIBCAMERA.list(out), 0);
    fclose(out);
#ifdef FCCMESH_HAVE_LIBCAMERA
    assert_true(strncmp(buf, "  (no cameras; libcamera ", 25) == 0);
#else
    assert_string_equal(buf, "  (not built in: no libcamera at build time)\n");
#endif
    free(buf);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(unknown_camera_is_a_clear_error),
        cmocka_unit_test(bad_options_refused),
        cmocka_unit_test(list_without_cameras),
    };
    return cmocka_run_group_tests_name("libcamera", tests, NULL, NULL);
}
