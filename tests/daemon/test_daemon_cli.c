/* fccmeshd's command line: bad flags exit 2 with the usage on stderr; unreachable sources,
 * unusable state files and taken addresses exit 1 with a message naming the problem;
 * --help, --version and --list-sources exit 0. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include "harness.h"

static char dir[256], out_path[300], err_path[300], bin[512];

static int run(const char *const *args, char **out, char **errtext)
{
    const char *argv[32];
    int n = 0;
    argv[n++] = harness_bin("fccmeshd", bin, sizeof bin);
    for (int i = 0; args[i]; i++)
        argv[n++] = args[i];
    argv[n] = NULL;
    int rc = run_cmd(argv, 20000, out_path, err_path);
    *out = read_file_all(out_path, NULL);
    *errtext = read_file_all(err_path, NULL);
    return rc;
}

static void expect(const char *const *args, int code, const char *in_err, const char *in_out)
{
    char *o, *e;
    int rc = run(args, &o, &e);
    if (rc != code || (in_err && !strstr(e, in_err)) || (in_out && !strstr(o, in_out)))
        fprintf(stderr, "args[0]=%s: rc %d (want %d)\nstdout: %s\nstderr: %s\n", args[0], rc, code, o, e);
    assert_int_equal(rc, code);
    if (in_err)
        assert_non_null(strstr(e, in_err));
    if (in_out)
        assert_non_null(strstr(o, in_out));
    free(o);
    free(e);
}

static void test_bad_flags_exit_2(void **st)
{
    (void)st;
    const char *a1[] = {"--bogus", NULL};
    expect(a1, 2, "usage:", NULL);
    const char *a2[] = {"--source", "sim:scene=torus", "--spacing", "zero", NULL};
    expect(a2, 2, "--spacing", NULL);
    const char *a3[] = {"--source", "sim:scene=torus", "--method", "nosuch", NULL};
    expect(a3, 2, "unknown --method", NULL);
    const char *a4[] = {"--source", "sim:scene=torus", "--listen", "tcp://0.0.0.0:7000", NULL};
    expect(a4, 2, "--allow-remote", NULL);
    const char *a5[] = {NULL};
    expect(a5, 2, "no source", NULL);
    const char *a6[] = {"--source", "sim:scene=torus", "--lattice", "cubic", NULL};
    expect(a6, 2, "lattice", NULL);
    const char *a7[] = {"--source", NULL};
    expect(a7, 2, "needs a value", NULL);
}

static void test_runtime_errors_exit_1(void **st)
{
    (void)st;
    char sock[300], state[300];
    snprintf(sock, sizeof sock, "unix:%s/x.sock", dir);
    const char *a1[] = {"--source", "nosuch:thing", "--listen", sock, NULL};
    expect(a1, 1, "nosuch:thing", NULL);
    const char *a2[] = {"--source", "v4l2:/dev/fccmesh-no-such-device", "--listen", sock, NULL};
    expect(a2, 1, "/dev/fccmesh-no-such-device", NULL);
    const char *a3[] = {"--source", "sim:scene=nosuchscene", "--listen", sock, NULL};
    expect(a3, 1, "nosuchscene", NULL);
    const char *a4[] = {"--source", "replay:/nonexistent/rec.fccr", "--listen", sock, NULL};
    expect(a4, 1, "/nonexistent/rec.fccr", NULL);
    /* a state file that is not one */
    snprintf(state, sizeof state, "%s/bad.state", dir);
    FILE *f = fopen(state, "wb");
    fputs("not a grid file", f);
    fclose(f);
    const char *a5[] = {"--source", "sim:scene=torus", "--listen", sock, "--state", state, NULL};
    expect(a5, 1, "bad.state", NULL);
    /* slices on another lattice than the method's: refused, naming both */
    const char *a7[] = {"--source", "sim:scene=lshape,mode=slices,lattice=fcc", "--method", "sharp", "--listen", sock, NULL};
    expect(a7, 1, "slices on the fcc lattice; --method sharp works on the cubic lattice", NULL);
    const char *a8[] = {"--source", "sim:scene=lshape,mode=slices,lattice=cubic", "--method", "rd", "--listen", sock, NULL};
    expect(a8, 1, "slices on the cubic lattice; --method rd works on the fcc lattice", NULL);
    /* an address in use */
    daemon_proc d;
    const char *da[] = {"--source", "sim:scene=torus,mode=slices", "--listen", sock, "--log-level", "warn", NULL};
    assert_int_equal(daemon_start(&d, dir, da), 0);
    const char *a6[] = {"--source", "sim:scene=torus", "--listen", sock, NULL};
    expect(a6, 1, "another server", NULL);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
}

static void test_help_version_list(void **st)
{
    (void)st;
    const char *a1[] = {"--help", NULL};
    expect(a1, 0, NULL, "--source URI");
    const char *a2[] = {"--version", NULL};
    expect(a2, 0, NULL, "fccmeshd ");
    const char *a3[] = {"--list-sources", NULL};
    expect(a3, 0, NULL, "sim");
    expect(a1, 0, NULL, "--handshake-timeout SEC");
    expect(a1, 0, NULL, "--checkpoint-interval SEC");
    expect(a1, 0, NULL, "--http-origin ORIGIN");
}

/* Every long flag of --help is described in the man page (docs/fccmeshd.8). */
static void test_help_flags_in_man_page(void **st)
{
    (void)st;
    const char *a[] = {"--help", NULL};
    expect(a, 0, NULL, "--source URI");
    char *help = read_file_all(out_path, NULL);
    const char *src = getenv("FCCMESH_SOURCE_DIR");
    char man_path[1024];
    snprintf(man_path, sizeof man_path, "%s/docs/fccmeshd.8", src && *src ? src : "..");
    char *man = read_file_all(man_path, NULL);
    assert_non_null(help);
    assert_non_null(man);
    int checked = 0;
    for (const char *p = help; (p = strstr(p, "  --")); p += 4) {
        char flag[64], roff[160];
        size_t n = strspn(p + 4, "abcdefghijklmnopqrstuvwxyz-");
        if (!n || n >= sizeof flag)
            continue;
        memcpy(flag, p + 4, n);
        flag[n] = 0;
        /* roff writes each '-' as "\-" */
        size_t k = 0;
        k += (size_t)snprintf(roff + k, sizeof roff - k, "\\-\\-");
        for (size_t i = 0; i < n && k + 3 < sizeof roff; i++) {
            if (flag[i] == '-') {
                roff[k++] = '\\';
                roff[k++] = '-';
            } else {
                roff[k++] = flag[i];
            }
        }
        roff[k] = 0;
        if (!strstr(man, roff))
            fail_msg("--%s is in --help but not in docs/fccmeshd.8", flag);
        checked++;
    }
    assert_true(checked > 15);
    free(help);
    free(man);
}

/* The Unix socket is created with mode 0660 (owner and group only), whatever the umask. */
static void test_unix_socket_mode(void **st)
{
    (void)st;
    mode_t old = umask(0);
    daemon_proc d;
    const char *args[] = {"--source", "sim:scene=ball,mode=slices,fps=0,frames=4", "--log-level", "warn", NULL};
    int r = daemon_start(&d, NULL, args);
    umask(old);
    assert_int_equal(r, 0);
    assert_int_equal(strncmp(d.addr, "unix:", 5), 0);
    struct stat sb;
    assert_int_equal(stat(d.addr + 5, &sb), 0);
    assert_true(S_ISSOCK(sb.st_mode));
    assert_int_equal(sb.st_mode & 0777, 0660);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
}

int main(void)
{
    assert_int_equal(harness_tmpdir(dir, sizeof dir), 0);
    snprintf(out_path, sizeof out_path, "%s/out.txt", dir);
    snprintf(err_path, sizeof err_path, "%s/err.txt", dir);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bad_flags_exit_2),
        cmocka_unit_test(test_runtime_errors_exit_1),
        cmocka_unit_test(test_help_version_list),
        cmocka_unit_test(test_help_flags_in_man_page),
        cmocka_unit_test(test_unix_socket_mode),
    };
    signal(SIGPIPE, SIG_IGN);
    return cmocka_run_group_tests(tests, NULL, NULL);
}
