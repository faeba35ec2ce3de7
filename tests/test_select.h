/* Run a subset of a cmocka test array, chosen on the command line, so that ctest can run the
 * parts of a long test file as separate tests (fccmesh_test(... PARTS ...), CMakeLists.txt):
 *   test_x                     every test
 *   test_x NAME,NAME           only these
 *   test_x -NAME,NAME          every test but these
 * A name that is not in the array is an error (exit 1), so a renamed test cannot drop out of
 * its part unnoticed; every test not named in another part belongs to the "-" part. */
#ifndef FCCMESH_TESTS_TEST_SELECT_H
#define FCCMESH_TESTS_TEST_SELECT_H
#include <stdio.h>
#include <string.h>

/* 1 if name is in the comma-separated list */
static inline int test_select_listed(const char *list, const char *name)
{
    size_t n = strlen(name);
    for (const char *p = list; *p;) {
        size_t k = strcspn(p, ",");
        if (k == n && !strncmp(p, name, n))
            return 1;
        p += k;
        if (*p == ',')
            p++;
    }
    return 0;
}

/* Run the tests of t[0..n) selected by argv[1]; the exit status of cmocka's run, or 1. */
static inline int test_select_run(const struct CMUnitTest *t, size_t n, int argc, char **argv)
{
    if (argc < 2 || !argv[1][0])
        return _cmocka_run_group_tests("tests", t, n, NULL, NULL);
    const int except = argv[1][0] == '-';
    const char *list = argv[1] + except;
    /* every listed name must exist */
    for (const char *p = list; *p;) {
        size_t k = strcspn(p, ","), found = 0;
        for (size_t i = 0; i < n; i++)
            found |= strlen(t[i].name) == k && !strncmp(t[i].name, p, k);
        if (!found) {
            fprintf(stderr, "no test named '%.*s'\n", (int)k, p);
            return 1;
        }
        p += k;
        if (*p == ',')
            p++;
    }
    struct CMUnitTest sel[256];
    size_t m = 0;
    for (size_t i = 0; i < n && m < sizeof sel / sizeof sel[0]; i++)
        if (test_select_listed(list, t[i].name) != except)
            sel[m++] = t[i];
    if (!m) {
        fprintf(stderr, "no test selected by '%s'\n", argv[1]);
        return 1;
    }
    return _cmocka_run_group_tests(argv[1], sel, m, NULL, NULL);
}

#endif
