/* The project's version, once (CMake checks it against project(VERSION); the public header
 * proto/fccmesh.h restates it for users as FCCMESH_VERSION_STRING, checked the same way). */
#ifndef FCCMESH_BASE_VERSION_H
#define FCCMESH_BASE_VERSION_H
#define FCCMESH_VERSION "0.1.0"
#endif
