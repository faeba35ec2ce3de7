/* The registry of extractors. Each method defines its `const extractor EXTRACTOR_<NAME>`
 * in its own file; add it here. */
#include <string.h>
#include "march/extractor.h"

extern const extractor EXTRACTOR_SHARP, EXTRACTOR_DMC; /* cubic (march/cubic/cubic_sharp.c, cubic_dmc.c) */

extern const extractor EXTRACTOR_DELAUNAY, EXTRACTOR_TETRA, EXTRACTOR_RD, EXTRACTOR_RD_E2; /* fcc */

static const extractor *const ALL[] = {
    NULL, /* keeps the array non-empty */
    &EXTRACTOR_SHARP,
    &EXTRACTOR_DMC,
    &EXTRACTOR_DELAUNAY, &EXTRACTOR_TETRA, &EXTRACTOR_RD, &EXTRACTOR_RD_E2, /* fcc */
};

size_t extractor_count(void) { return sizeof ALL / sizeof ALL[0] - 1; }
const extractor *extractor_at(size_t i) { return i < extractor_count() ? ALL[i + 1] : NULL; }

const extractor *extractor_find(const char *name)
{
    for (size_t i = 0; i < extractor_count(); i++)
        if (!strcmp(extractor_at(i)->name, name))
            return extractor_at(i);
    return NULL;
}
