/* Simulated scenes: unions of solids with exact signed distance (world metres, z up,
 * negative inside), possibly time-varying.
 *   ball, torus, box, lshape, genus2: one sim/shape.h solid centred at the origin
 *   moving: a floor slab and a box, with a ball circling over them (one turn per `period`
 *           frames)
 *   room:   a 4 m x 4 m x 3 m room (floor, ceiling, four walls, furniture-like boxes, a ball);
 *           interior x, y in [-2, 2], z in [0, 3]
 *   tabletop: a 1 m x 1 m table (a 3 cm slab, top surface at z = SIM_TABLE_TOP = 0.75 m, on four
 *           4 cm square legs standing on z = 0) carrying a ball (r 0.1 m, or `radius`), a box
 *           turned 30 degrees about z and a torus lying flat (R 0.08, r 0.03 m); every object
 *           rests on the table top (its lowest point is on it), so the scene is one connected
 *           solid. The camera centre is 5 cm above the table's middle; orbit 1.2 m, 0.7 m up.
 *   floor:  a 10 m x 10 m x 3 m apartment: interior x, y in [-5, 5], z in [0, 3] (floor, ceiling,
 *           four outer walls 10 cm thick), cut into four 5 m x 5 m rooms by two interior walls
 *           (10 cm thick, along x = 0 and y = 0, crossing at the origin), each half-wall with a
 *           door opening SIM_FLOOR_DOOR_WIDTH (0.9 m) wide and SIM_FLOOR_DOOR_HEIGHT (2.1 m)
 *           high centred 2.5 m from the crossing: doors at (+-2.5, 0) and (0, +-2.5), so the
 *           rooms form a ring (-x-y, +x-y, +x+y, -x+y). Furniture-like boxes (a counter, tables,
 *           a sofa, a bed, a wardrobe, a desk, a shelf; one box turned) and round objects (three
 *           balls, a torus lying on the bed), all off the walk loop. Its walk (path=walk) is
 *           the rounded square of half-side 2.5 m through the four doors (corner radius 1 m),
 *           looking around; the orbit circle (radius 2.5 m, eye at 1.5 m) also passes the
 *           walls only through the doors.
 * Each scene also suggests where a camera should orbit (centre, radius, height) and bounds
 * its solids (for the slice scanner). The distance of a union is the minimum of exact
 * distances, exact outside and a lower bound inside - what sphere tracing needs.
 */
#ifndef FCCMESH_SIM_SCENE_H
#define FCCMESH_SIM_SCENE_H
#include <stddef.h>
#include "sim/shape.h"

#define SIM_SCENE_MAX_PARTS 48 /* floor uses 33 */

#define SIM_TABLE_TOP 0.75 /* tabletop: height of the table's top surface (m) */
#define SIM_FLOOR_DOOR_WIDTH 0.9  /* floor: door openings (m) */
#define SIM_FLOOR_DOOR_HEIGHT 2.1

typedef struct sim_part {
    int is_cuboid;     /* 1: cuboid (c, h); 0: the shape sh */
    shape sh;
    double c[3], h[3]; /* cuboid centre and half-extents (along its own axes) */
    int turned;        /* cuboid: 0 axis-aligned; 1 turned by yaw about the vertical through c */
    double yaw;        /* radians, counter-clockwise seen from above */
    double cy, sy;     /* cos(yaw), sin(yaw) */
} sim_part;

typedef struct sim_scene_params {
    double radius;     /* main size of a single-shape scene (ball/box: R; torus: major R); 0 = default */
    double tube;       /* torus / genus2 tube radius r; 0 = default */
} sim_scene_params;

typedef struct sim_scene {
    char name[16];
    sim_part part[SIM_SCENE_MAX_PARTS];
    int n;
    int moving;              /* index of the moving ball, or -1 */
    double move_radius, move_height;
    double period;           /* frames per turn of the moving ball */
    double centre[3];        /* what the camera looks at */
    double orbit_radius, orbit_height; /* suggested camera orbit (height above centre) */
    double lo[3], hi[3];     /* world bounding box of all solids */
    /* path=walk (sim/camera_path.h), 0 for a scene it does not walk through: the loop's
     * half-side and corner radius (m), the amplitude (degrees) of the head's sweep about
     * SIM_WALK_YAW and the walked length (m) of one sweep (0: no sweep) */
    double walk_half, walk_corner, walk_sweep, walk_sweep_len;
} sim_scene;

/* Build a named scene; -1 with a message in err if the name or a parameter is bad. */
int sim_scene_make(sim_scene *sc, const char *name, const sim_scene_params *p, char *err, size_t errlen);
/* Scene names, comma separated, for messages. */
const char *sim_scene_names(void);
/* Signed distance at world point w at time `frame` (only the moving scene depends on it). */
double sim_scene_sdf(const sim_scene *sc, const double w[3], double frame);
/* Freeze the scene at time `frame`: the moving ball is placed and the scene becomes static,
 * so a renderer evaluates no trigonometry per distance query. */
void sim_scene_pose(sim_scene *sc, double frame);
/* The single shape of a one-shape scene (ball..genus2), for digitisation; -1 otherwise. */
int sim_scene_shape(const sim_scene *sc, shape *out);

#endif
