/* The man pages and the programs agree: every flag a program's --help lists is in its page
 * and every flag its page documents is in --help; each page has the standard sections; every
 * page a SEE ALSO names exists (docs/NAME.SECTION). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "base/version.h"

static const struct { const char *prog, *page; } PAGES[] = {
    {"fccmeshd", "fccmeshd.8"},           {"fccmesh-cat", "fccmesh-cat.1"},
    {"fccmesh-extract", "fccmesh-extract.1"}, {"fccmesh-source", "fccmesh-source.1"},
    {"fccmesh-pose", "fccmesh-pose.1"},
};

static char *slurp_stream(FILE *f)
{
    size_t n = 0, cap = 1 << 16;
    char *p = malloc(cap);
    size_t got;
    while (p && (got = fread(p + n, 1, cap - n - 1, f)) > 0) {
        n += got;
        if (cap - n < 4096) {
            char *q = realloc(p, cap *= 2);
            if (!q) {
                free(p);
                return NULL;
            }
            p = q;
        }
    }
    if (p)
        p[n] = 0;
    return p;
}

static char *read_path(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    char *p = slurp_stream(f);
    fclose(f);
    return p;
}

static char *help_of(const char *prog)
{
    char cmd[1200];
    snprintf(cmd, sizeof cmd, "'%s/%s' --help 2>&1", getenv("FCCMESH_BIN_DIR"), prog);
    FILE *f = popen(cmd, "r");
    assert_non_null(f);
    char *p = slurp_stream(f);
    assert_int_equal(pclose(f), 0);
    return p;
}

static int flag_char(char c) { return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-'; }

/* The flags "--name" in text (plain: "--"; roff: "\-\-" with "\-" inside). */
static int next_flag(const char **pp, int roff, char *out, size_t cap)
{
    const char *p = *pp;
    const char *dd = roff ? "\\-\\-" : "--";
    size_t ddl = strlen(dd);
    while ((p = strstr(p, dd))) {
        const char *q = p + ddl;
        size_t k = 0;
        while (*q && k + 1 < cap) {
            if (roff && q[0] == '\\' && q[1] == '-') {
                out[k++] = '-';
                q += 2;
            } else if (!roff && flag_char(*q)) {
                out[k++] = *q++;
            } else if (roff && *q >= 'a' && *q <= 'z') {
                out[k++] = *q++;
            } else if (roff && *q >= '0' && *q <= '9') {
                out[k++] = *q++;
            } else {
                break;
            }
        }
        out[k] = 0;
        p = q;
        if (k >= 2 && out[0] >= 'a' && out[0] <= 'z' && out[k - 1] != '-') {
            *pp = p;
            return 1;
        }
    }
    return 0;
}

static int has_flag(const char *text, int roff, const char *flag)
{
    char f[96];
    const char *p = text;
    while (next_flag(&p, roff, f, sizeof f))
        if (!strcmp(f, flag))
            return 1;
    return 0;
}

static void test_flags_both_ways(void **st)
{
    (void)st;
    const char *src = getenv("FCCMESH_SOURCE_DIR");
    for (size_t i = 0; i < sizeof PAGES / sizeof PAGES[0]; i++) {
        char path[1024];
        snprintf(path, sizeof path, "%s/docs/%s", src, PAGES[i].page);
        char *man = read_path(path);
        if (!man)
            fail_msg("no man page %s", path);
        char *help = help_of(PAGES[i].prog);
        char f[96];
        int n = 0;
        for (const char *p = help; next_flag(&p, 0, f, sizeof f); n++)
            if (!has_flag(man, 1, f))
                fail_msg("%s --help lists --%s, docs/%s does not", PAGES[i].prog, f, PAGES[i].page);
        assert_true(n >= 4);
        /* the page's OPTIONS and later sections (the examples may use other programs' flags) */
        const char *opts = strstr(man, ".SH OPTIONS");
        const char *stop = opts ? strstr(opts, ".SH EXIT STATUS") : NULL;
        if (!opts || !stop)
            fail_msg("docs/%s: no OPTIONS or EXIT STATUS section", PAGES[i].page);
        for (const char *p = opts; next_flag(&p, 1, f, sizeof f) && p < stop;)
            if (!has_flag(help, 0, f))
                fail_msg("docs/%s documents --%s, %s --help does not list it", PAGES[i].page, f, PAGES[i].prog);
        free(help);
        free(man);
    }
}

static void test_sections_and_references(void **st)
{
    (void)st;
    const char *src = getenv("FCCMESH_SOURCE_DIR");
    const char *sections[] = {".SH NAME", ".SH SYNOPSIS", ".SH DESCRIPTION", ".SH OPTIONS", ".SH EXIT STATUS",
                              ".SH SEE ALSO"};
    for (size_t i = 0; i < sizeof PAGES / sizeof PAGES[0]; i++) {
        char path[1024];
        snprintf(path, sizeof path, "%s/docs/%s", src, PAGES[i].page);
        char *man = read_path(path);
        assert_non_null(man);
        for (size_t k = 0; k < sizeof sections / sizeof sections[0]; k++)
            if (!strstr(man, sections[k]))
                fail_msg("docs/%s has no '%s'", PAGES[i].page, sections[k]);
        /* every ".BR name (N)" after SEE ALSO is a page of ours that exists */
        for (const char *p = strstr(man, ".SH SEE ALSO"); p && (p = strstr(p, ".BR ")); p += 4) {
            char name[64];
            int sec;
            if (sscanf(p, ".BR %63s (%d)", name, &sec) != 2)
                continue;
            char ref[1200];
            snprintf(ref, sizeof ref, "%s/docs/%s.%d", src, name, sec);
            FILE *f = fopen(ref, "r");
            if (!f)
                fail_msg("docs/%s cites %s(%d), which does not exist", PAGES[i].page, name, sec);
            fclose(f);
        }
        free(man);
    }
}

/* Every program answers --version with its name and the project's version. */
static void test_versions(void **st)
{
    (void)st;
    for (size_t i = 0; i < sizeof PAGES / sizeof PAGES[0]; i++) {
        char cmd[1200], want[128], got[256] = "";
        snprintf(cmd, sizeof cmd, "'%s/%s' --version 2>&1", getenv("FCCMESH_BIN_DIR"), PAGES[i].prog);
        FILE *f = popen(cmd, "r");
        assert_non_null(f);
        if (!fgets(got, sizeof got, f))
            got[0] = 0;
        assert_int_equal(pclose(f), 0);
        snprintf(want, sizeof want, "%s %s", PAGES[i].prog, FCCMESH_VERSION);
        if (strncmp(got, want, strlen(want)) || (got[strlen(want)] != '\n' && got[strlen(want)] != ' '))
            fail_msg("%s --version says '%s', want '%s'", PAGES[i].prog, got, want);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_flags_both_ways),
        cmocka_unit_test(test_sections_and_references),
        cmocka_unit_test(test_versions),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
