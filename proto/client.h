/* libfccmesh's in-tree extras: the public client (proto/fccmesh.h) plus access to its store
 * and WELCOME as the codec's own types, for the tools, benches and tests built with the tree.
 * Not installed. */
#ifndef FCCMESH_PROTO_CLIENT_H
#define FCCMESH_PROTO_CLIENT_H
#include "mesh/delta.h"
#include "proto/fccmesh.h"
#include "proto/proto.h"

const proto_welcome *fccmesh_welcome(const fccmesh_client *c);
const mesh_store *fccmesh_store(const fccmesh_client *c);
/* The public block view of one store mesh. */
void fccmesh_block_view(fccmesh_block_id id, uint64_t revision, const mesh *m, fccmesh_block *out);

#endif
