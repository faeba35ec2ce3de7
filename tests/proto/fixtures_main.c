/* fccmesh-proto-fixtures DIR: write the protocol fixture set (tests/proto/fixtures.h) into DIR,
 * normally tests/data/proto-fixtures/ (committed; the JS decoder is tested on it). */
#include <stdio.h>
#include <string.h>
#include "tests/proto/fixtures.h"

int main(int argc, char **argv)
{
    if (argc != 2 || !strcmp(argv[1], "--help")) {
        fprintf(stderr, "usage: fccmesh-proto-fixtures DIR\n  writes NAME.bin, NAME.json and index.json into DIR\n");
        return argc == 2 ? 0 : 2;
    }
    fixture_set s;
    if (fixtures_build(&s)) {
        fprintf(stderr, "fccmesh-proto-fixtures: out of memory\n");
        return 1;
    }
    int r = fixtures_write(&s, argv[1]);
    if (r)
        fprintf(stderr, "fccmesh-proto-fixtures: cannot write into %s\n", argv[1]);
    else
        printf("%d fixtures written to %s\n", s.n, argv[1]);
    fixtures_free(&s);
    return r ? 1 : 0;
}
