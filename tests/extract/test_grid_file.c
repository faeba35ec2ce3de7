/* Grid files: round trips on fcc and cubic grids, metadata, and every error path (missing,
 * empty, truncated at every offset, any flipped byte, bad magic, future version, structural
 * errors under a valid checksum). A failed load must hand out neither a grid nor metadata. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <xxhash.h>
#include "grid/grid_file.h"
#include "tests/extract/grid_equal.h"

static char tmpdir[256];

static int setup_dir(void **state)
{
    snprintf(tmpdir, sizeof tmpdir, "/tmp/fccmesh-grid-file-XXXXXX");
    if (!mkdtemp(tmpdir))
        return -1;
    return 0;
}

static int teardown_dir(void **state)
{
    char cmd[300];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
    return system(cmd) == 0 ? 0 : -1;
}

static void path_in_tmp(char *out, size_t n, const char *name) { snprintf(out, n, "%s/%s", tmpdir, name); }

/* A grid with a few blocks (negative coordinates included) and varied values. */
static grid_t *sample_grid(lattice_kind k, unsigned seed)
{
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = 0.0125;
    xf_set_rotation_deg(&xf, 10.5, -33.25, 71);
    xf.t[0] = -1.5;
    xf.t[1] = 2.25;
    xf.t[2] = 1e-3;
    grid_t *g = grid_new(k, &xf);
    assert_non_null(g);
    grid_set_clamp(g, -50, 77);
    srand(seed);
    for (int i = 0; i < 3000; i++) {
        int x = rand() % 70 - 35, y = rand() % 40 - 20, z = rand() % 50 - 10;
        if (!lattice_is_point(k, x, y, z))
            x++;
        assert_true(grid_set(g, x, y, z, (int8_t)(rand() % 255 - 127), NULL) >= 0);
    }
    /* one block touched but all zero, far away */
    assert_non_null(grid_get_block(g, 1000, -1000, 3));
    return g;
}

static void encode(const grid_t *g, const grid_meta *m, uint8_t **buf, size_t *len)
{
    assert_int_equal(grid_file_encode(g, m, buf, len), 0);
}

static void round_trip(lattice_kind k)
{
    grid_t *g = sample_grid(k, 7 + (unsigned)k);
    grid_meta *m = grid_meta_new();
    assert_int_equal(grid_meta_set(m, GRID_META_METHOD, "rd"), 0);
    assert_int_equal(grid_meta_set_u64(m, GRID_META_EPOCH, 3), 0);
    assert_int_equal(grid_meta_set_u64(m, GRID_META_SEQUENCE, UINT64_MAX), 0);
    assert_int_equal(grid_meta_set(m, GRID_META_SOURCE, "sim:scene=torus,fps=30"), 0);
    assert_int_equal(grid_meta_set(m, "empty", ""), 0);
    char path[300], err[512];
    path_in_tmp(path, sizeof path, k == LATTICE_FCC ? "fcc.grid" : "cubic.grid");
    assert_int_equal(grid_file_save(path, g, m, err, sizeof err), 0);
    grid_meta *m2 = NULL;
    grid_t *h = grid_file_load(path, &m2, err, sizeof err);
    assert_non_null(h);
    assert_non_null(m2);
    assert_true(grids_equal(g, h));
    int8_t lo, hi;
    grid_get_clamp(h, &lo, &hi);
    assert_int_equal(lo, -50);
    assert_int_equal(hi, 77);
    assert_int_equal(grid_meta_count(m2), 5);
    assert_string_equal(grid_meta_get(m2, GRID_META_METHOD), "rd");
    assert_string_equal(grid_meta_get(m2, GRID_META_SOURCE), "sim:scene=torus,fps=30");
    assert_string_equal(grid_meta_get(m2, "empty"), "");
    uint64_t v;
    assert_int_equal(grid_meta_get_u64(m2, GRID_META_EPOCH, &v), 0);
    assert_int_equal(v, 3);
    assert_int_equal(grid_meta_get_u64(m2, GRID_META_SEQUENCE, &v), 0);
    assert_true(v == UINT64_MAX);
    assert_int_equal(grid_meta_get_u64(m2, GRID_META_SOURCE, &v), -1);
    /* saving the loaded grid again gives the same bytes (blocks are written in id order) */
    uint8_t *b1, *b2;
    size_t l1, l2;
    encode(g, m, &b1, &l1);
    encode(h, m2, &b2, &l2);
    assert_int_equal(l1, l2);
    assert_memory_equal(b1, b2, l1);
    free(b1);
    free(b2);
    /* no temp files left beside the target */
    char cmd[400];
    snprintf(cmd, sizeof cmd, "ls '%s' | grep -q tmp-", tmpdir);
    assert_int_not_equal(system(cmd), 0);
    grid_free(g);
    grid_free(h);
    grid_meta_free(m);
    grid_meta_free(m2);
}

static void test_round_trip_fcc(void **state) { round_trip(LATTICE_FCC); }
static void test_round_trip_cubic(void **state) { round_trip(LATTICE_CUBIC); }

static void test_round_trip_empty_grid(void **state)
{
    grid_t *g = grid_new(LATTICE_CUBIC, NULL);
    uint8_t *b;
    size_t l;
    encode(g, NULL, &b, &l);
    assert_int_equal(l, 184);
    char err[256];
    grid_meta *m = NULL;
    grid_t *h = grid_file_decode(b, l, "mem", &m, err, sizeof err);
    assert_non_null(h);
    assert_int_equal(grid_block_count(h), 0);
    assert_int_equal(grid_meta_count(m), 0);
    assert_int_equal(grid_lattice(h), LATTICE_CUBIC);
    free(b);
    grid_free(g);
    grid_free(h);
    grid_meta_free(m);
}

static void test_meta_api(void **state)
{
    grid_meta *m = grid_meta_new();
    assert_int_equal(grid_meta_set(m, "", "x"), -1);
    assert_int_equal(grid_meta_set(m, "bad key", "x"), -1);
    assert_int_equal(grid_meta_set(m, "k=v", "x"), -1);
    char longkey[GRID_META_KEY_MAX + 2];
    memset(longkey, 'a', sizeof longkey - 1);
    longkey[sizeof longkey - 1] = 0;
    assert_int_equal(grid_meta_set(m, longkey, "x"), -1);
    longkey[GRID_META_KEY_MAX] = 0;
    assert_int_equal(grid_meta_set(m, longkey, "x"), 0);
    char *longval = malloc(GRID_META_VALUE_MAX + 2);
    memset(longval, 'v', GRID_META_VALUE_MAX + 1);
    longval[GRID_META_VALUE_MAX + 1] = 0;
    assert_int_equal(grid_meta_set(m, "v", longval), -1);
    longval[GRID_META_VALUE_MAX] = 0;
    assert_int_equal(grid_meta_set(m, "v", longval), 0);
    free(longval);
    assert_int_equal(grid_meta_set(m, "a", "1"), 0);
    assert_int_equal(grid_meta_set(m, "a", "2"), 0);
    assert_int_equal(grid_meta_count(m), 3);
    assert_string_equal(grid_meta_get(m, "a"), "2");
    assert_null(grid_meta_get(m, "b"));
    assert_int_equal(grid_meta_remove(m, "a"), 0);
    assert_int_equal(grid_meta_remove(m, "a"), -1);
    assert_int_equal(grid_meta_count(m), 2);
    assert_int_equal(grid_meta_set(m, "n", "18446744073709551616"), 0); /* 2^64 */
    uint64_t v = 5;
    assert_int_equal(grid_meta_get_u64(m, "n", &v), -1);
    assert_int_equal(grid_meta_set(m, "n", "12x"), 0);
    assert_int_equal(grid_meta_get_u64(m, "n", &v), -1);
    assert_int_equal(v, 5);
    grid_meta_free(m);
}

/* Decoding must fail with a message containing want (if not NULL), and hand out nothing. */
static void expect_fail(const uint8_t *b, size_t l, const char *want)
{
    char err[512] = "";
    grid_meta *sentinel = (grid_meta *)(uintptr_t)0x1234, *m = sentinel;
    grid_t *g = grid_file_decode(b, l, "F.grid", &m, err, sizeof err);
    if (g)
        fail_msg("decoded a bad file (%zu bytes, expecting \"%s\")", l, want ? want : "any error");
    assert_ptr_equal(m, sentinel);
    assert_true(strncmp(err, "F.grid: ", 8) == 0);
    if (want && !strstr(err, want))
        fail_msg("error \"%s\" does not mention \"%s\"", err, want);
}

static void fix_checksum(uint8_t *b, size_t l)
{
    uint64_t s = XXH64(b, l - 8, 0);
    for (int i = 0; i < 8; i++)
        b[l - 8 + i] = (uint8_t)(s >> (8 * i));
}

static void test_missing_and_empty(void **state)
{
    char path[300], err[512];
    grid_meta *m = NULL;
    path_in_tmp(path, sizeof path, "does-not-exist.grid");
    assert_null(grid_file_load(path, &m, err, sizeof err));
    assert_null(m);
    assert_non_null(strstr(err, path));
    assert_non_null(strstr(err, "No such file"));
    path_in_tmp(path, sizeof path, "empty.grid");
    FILE *f = fopen(path, "wb");
    fclose(f);
    assert_null(grid_file_load(path, &m, err, sizeof err));
    assert_null(m);
    assert_non_null(strstr(err, path));
    assert_non_null(strstr(err, "empty"));
    /* a folder is not a grid file */
    assert_null(grid_file_load(tmpdir, &m, err, sizeof err));
    assert_non_null(strstr(err, "not a regular file"));
    /* save into a folder that does not exist */
    grid_t *g = grid_new(LATTICE_FCC, NULL);
    path_in_tmp(path, sizeof path, "no/such/dir/x.grid");
    assert_int_equal(grid_file_save(path, g, NULL, err, sizeof err), -1);
    assert_non_null(strstr(err, path));
    grid_free(g);
}

static void test_truncated_everywhere(void **state)
{
    grid_t *g = sample_grid(LATTICE_FCC, 3);
    grid_meta *m = grid_meta_new();
    grid_meta_set(m, "source", "test");
    uint8_t *b;
    size_t l;
    encode(g, m, &b, &l);
    for (size_t cut = 1; cut < l; cut++)
        expect_fail(b, cut, cut < 184 ? "truncated" : "truncated");
    /* the loaded-file path names the file too */
    char path[300], err[512];
    path_in_tmp(path, sizeof path, "trunc.grid");
    FILE *f = fopen(path, "wb");
    fwrite(b, 1, l / 2, f);
    fclose(f);
    assert_null(grid_file_load(path, NULL, err, sizeof err));
    assert_non_null(strstr(err, path));
    assert_non_null(strstr(err, "truncated"));
    free(b);
    grid_free(g);
    grid_meta_free(m);
}

static void test_flipped_byte_anywhere(void **state)
{
    grid_t *g = sample_grid(LATTICE_CUBIC, 4);
    grid_meta *m = grid_meta_new();
    grid_meta_set(m, "method", "sharp");
    uint8_t *b;
    size_t l;
    encode(g, m, &b, &l);
    uint8_t *c = malloc(l);
    for (size_t i = 0; i < l; i++) {
        for (int bit = 0; bit < 8; bit += 3) {
            memcpy(c, b, l);
            c[i] ^= (uint8_t)(1u << bit);
            /* past the fixed fields every flip is caught by the checksum */
            expect_fail(c, l, i >= 24 ? "checksum" : NULL);
        }
    }
    free(c);
    free(b);
    grid_free(g);
    grid_meta_free(m);
}

static void test_bad_magic_future_version_trailing(void **state)
{
    grid_t *g = sample_grid(LATTICE_FCC, 5);
    uint8_t *b;
    size_t l;
    encode(g, NULL, &b, &l);
    uint8_t *c = malloc(l + 1);
    memcpy(c, b, l);
    memcpy(c, "PK\3\4", 4);
    expect_fail(c, l, "bad magic");
    expect_fail((const uint8_t *)"ply\n", 4, "bad magic");
    memcpy(c, b, l);
    c[8] = 3; /* version 3, checksum fixed: still refused as newer */
    fix_checksum(c, l);
    expect_fail(c, l, "version 3 is newer");
    memcpy(c, b, l);
    c[8] = 1; /* version 1 (log-odds only): refused as older, naming the version */
    fix_checksum(c, l);
    expect_fail(c, l, "format version 1 is older");
    memcpy(c, b, l);
    c[8] = 0;
    fix_checksum(c, l);
    expect_fail(c, l, "version 0");
    memcpy(c, b, l);
    c[l] = 0;
    expect_fail(c, l + 1, "trailing");
    free(c);
    free(b);
    grid_free(g);
}

/* Structural errors that a buggy writer could produce with a valid checksum and length. */
static void test_structure_errors_under_valid_checksum(void **state)
{
    grid_t *g = grid_new(LATTICE_FCC, NULL);
    grid_set(g, 0, 0, 0, 10, NULL);
    grid_set(g, 20, 0, 0, 10, NULL); /* second block (1,0,0) */
    grid_meta *m = grid_meta_new();
    grid_meta_set(m, "k", "v");
    uint8_t *b;
    size_t l;
    encode(g, m, &b, &l);
    uint8_t *c = malloc(l);
    const size_t meta_at = 176, blk0 = meta_at + 6 + 1 + 1;
#define MUTATE(stmt, want)                                                                            \
    do {                                                                                              \
        memcpy(c, b, l);                                                                              \
        stmt;                                                                                         \
        fix_checksum(c, l);                                                                           \
        expect_fail(c, l, want);                                                                      \
    } while (0)
    MUTATE(c[12] = 1, "flags");
    MUTATE(c[24] = 7, "lattice kind");
    MUTATE(c[25] = 5, "block edge");
    MUTATE((c[26] = 10, c[27] = 5), "clamp");
    MUTATE(memset(c + 40, 0, 8), "transform");                 /* spacing 0 */
    MUTATE(memset(c + 48, 0xff, 8), "transform");              /* NaN in R */
    MUTATE(c[144] = 2, "volume fields");                       /* volume flag not 0/1 */
    MUTATE(c[145] = 0, "volume fields");                       /* min weight 0 */
    MUTATE(c[160] = 1, "volume fields");                       /* volume box without the flag */
    MUTATE((c[144] = 1, c[152] = 5), "working volume");        /* lo > hi */
    MUTATE(c[144] = 1, "non-lattice"); /* volume (0,0,0): its odd positions must read observed background */
    MUTATE(c[28] = 2, "metadata entry 1");                     /* claims 2 entries */
    MUTATE(c[meta_at + 6] = ' ', "invalid key");
    MUTATE(c[meta_at + 7] = 0, "invalid key or value");        /* NUL in value */
    MUTATE(c[meta_at + 2] = 0xff, "metadata entry 0 runs past");
    MUTATE(c[32] = 3, "block 2 runs past");                    /* claims 3 blocks */
    MUTATE(c[32] = 0xff, "blocks");                            /* 255 blocks cannot fit */
    MUTATE(c[32] = 1, "unexplained");                          /* 1 block, leftover bytes */
    MUTATE(c[blk0] = 1, "out of order");                       /* both blocks (1,0,0) */
    MUTATE((c[blk0 + 3] = 0x7f), "out of range");
    MUTATE(c[blk0 + 12] ^= 1, "zstd");
    MUTATE(c[blk0 + 16] ^= 0x40, "zstd");                      /* frame magic */
    free(c);
    free(b);

    /* a value on a non-lattice position of an fcc block */
    grid_t *cub = grid_new(LATTICE_CUBIC, NULL);
    grid_set(cub, 1, 0, 0, 10, NULL);
    encode(cub, NULL, &b, &l);
    b[24] = LATTICE_FCC;
    fix_checksum(b, l);
    expect_fail(b, l, "non-lattice");
    free(b);
    grid_free(cub);
    grid_free(g);
    grid_meta_free(m);
}

/* Random mutations (with and without a repaired checksum): never a crash, and whatever loads
 * is a complete, self-consistent grid. */
static void test_random_mutations(void **state)
{
    grid_t *g = sample_grid(LATTICE_FCC, 6);
    grid_meta *m = grid_meta_new();
    grid_meta_set(m, "method", "rd");
    grid_meta_set(m, "epoch", "9");
    uint8_t *b;
    size_t l;
    encode(g, m, &b, &l);
    int rounds = getenv("FCCMESH_SANITIZED") ? 1500 : 15000;
    uint8_t *c = malloc(l + 64);
    srand(12345);
    int loaded = 0;
    for (int r = 0; r < rounds; r++) {
        memcpy(c, b, l);
        size_t n = l;
        int k = 1 + rand() % 4;
        for (int j = 0; j < k; j++) {
            switch (rand() % 4) {
            case 0: c[(size_t)rand() % n] ^= (uint8_t)(1 + rand() % 255); break;
            case 1: n = 1 + (size_t)rand() % n; break;
            case 2: c[(size_t)rand() % n] = (uint8_t)(rand() & 1 ? 0 : 0xff); break;
            default:
                if (n < l + 60) {
                    size_t at = (size_t)rand() % n;
                    memmove(c + at + 1, c + at, n - at);
                    c[at] = (uint8_t)rand();
                    n++;
                }
            }
        }
        int repair = rand() % 2 && n >= 184;
        if (repair) {
            for (int i = 0; i < 8; i++)
                c[16 + i] = (uint8_t)((uint64_t)n >> (8 * i));
            fix_checksum(c, n);
        }
        char err[512] = "";
        grid_meta *mm = NULL;
        grid_t *h = grid_file_decode(c, n, "M", &mm, err, sizeof err);
        if (!h) {
            assert_null(mm);
            assert_true(strncmp(err, "M: ", 3) == 0 && strlen(err) > 3);
            continue;
        }
        loaded++;
        assert_non_null(mm);
        assert_true(grid_consistent(h));
        /* a loaded grid re-encodes and decodes to itself */
        uint8_t *b2;
        size_t l2;
        encode(h, mm, &b2, &l2);
        grid_t *h2 = grid_file_decode(b2, l2, "M2", NULL, err, sizeof err);
        assert_non_null(h2);
        assert_true(grids_equal(h, h2));
        grid_free(h2);
        free(b2);
        grid_free(h);
        grid_meta_free(mm);
    }
    print_message("random mutations: %d rounds, %d decoded to valid grids\n", rounds, loaded);
    free(c);
    free(b);
    grid_free(g);
    grid_meta_free(m);
}

/* The committed fuzz seed corpus decodes (it is made of valid files). */
static void test_seed_corpus_decodes(void **state)
{
    const char *src = getenv("FCCMESH_SOURCE_DIR");
    if (!src)
        skip();
    const char *names[] = {"ball-fcc.grid", "box-cubic.grid", "torus-rotated-fcc.grid"};
    for (size_t i = 0; i < 3; i++) {
        char path[1024], err[512];
        snprintf(path, sizeof path, "%s/tests/data/grid-corpus/%s", src, names[i]);
        grid_meta *m = NULL;
        grid_t *g = grid_file_load(path, &m, err, sizeof err);
        if (!g)
            fail_msg("%s", err);
        grid_free(g);
        grid_meta_free(m);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_round_trip_fcc),
        cmocka_unit_test(test_round_trip_cubic),
        cmocka_unit_test(test_round_trip_empty_grid),
        cmocka_unit_test(test_meta_api),
        cmocka_unit_test(test_missing_and_empty),
        cmocka_unit_test(test_truncated_everywhere),
        cmocka_unit_test(test_flipped_byte_anywhere),
        cmocka_unit_test(test_bad_magic_future_version_trailing),
        cmocka_unit_test(test_structure_errors_under_valid_checksum),
        cmocka_unit_test(test_random_mutations),
        cmocka_unit_test(test_seed_corpus_decodes),
    };
    return cmocka_run_group_tests(tests, setup_dir, teardown_dir);
}
