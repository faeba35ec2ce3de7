/* fccmesh-bench SUBCOMMAND [options]: benchmarks of the hot paths.
 * Each subcommand prints one JSON object per line on stdout. */
#include <stdio.h>
#include <string.h>

struct bench_cmd {
    const char *name;
    int (*run)(int argc, char **argv);
};
#include "bench_table.h"

static void usage(FILE *f)
{
    fprintf(f, "usage: fccmesh-bench SUBCOMMAND [options]\nsubcommands:");
    for (const struct bench_cmd *c = BENCH_CMDS; c->name; c++)
        fprintf(f, " %s", c->name);
    fprintf(f, "\n");
}

int main(int argc, char **argv)
{
    if (argc < 2 || !strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) {
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    for (const struct bench_cmd *c = BENCH_CMDS; c->name; c++)
        if (!strcmp(c->name, argv[1]))
            return c->run(argc - 1, argv + 1);
    fprintf(stderr, "fccmesh-bench: unknown subcommand '%s'\n", argv[1]);
    usage(stderr);
    return 2;
}
