/* Camera trajectories for the simulated depth camera: the eye position for frame k of a path,
 * every camera looking at the path's centre (sim_camera_look_at).
 *
 *   orbit:     one circle of horizontal radius r at height h above the centre, `turn` frames
 *              per turn, frame k at azimuth 2*pi*k/turn (the original sim trajectory, bit for
 *              bit: sim_camera_orbit).
 *   sphere:    `views` = N eyes on the sphere of radius r around the centre, a Fibonacci
 *              (golden-spiral) set: view j has z = 1 - (2j+1)/N and azimuth j*pi*(3-sqrt(5)),
 *              i.e. equal-area bands, so the views spread evenly over the whole sphere and the
 *              first and last lie within 1/N (in z/r) of the poles. Frame k shows view k mod N,
 *              so an endless stream cycles through the views. Consecutive views are ~137.5
 *              degrees apart in azimuth (the poses are exact; nothing tracks the camera).
 *   turntable: rings at elevations e_0 .. e_{m-1} degrees (angle of the eye above the centre's
 *              horizontal plane, at distance r from the centre), each of `turn` frames: frame k
 *              is on ring (k / turn) mod m at azimuth 2*pi*(k mod turn)/turn; after the last
 *              ring it starts over. Elevations of +-90 are allowed (look_at handles the poles).
 *
 * A path holds resolved values (sim_path_init takes the scene's suggestions for 0s); the
 * option parsing lives in drivers/sim_source.c. */
#ifndef FCCMESH_SIM_CAMERA_PATH_H
#define FCCMESH_SIM_CAMERA_PATH_H
#include <stdint.h>
#include "sim/depth_camera.h"
#include "sim/scene.h"

#define SIM_PATH_MAX_ELEVATIONS 32

typedef enum sim_path_kind { SIM_PATH_ORBIT, SIM_PATH_SPHERE, SIM_PATH_TURNTABLE } sim_path_kind;

typedef struct sim_path {
    sim_path_kind kind;
    double centre[3];     /* what every camera looks at */
    double radius;        /* orbit: horizontal radius; sphere, turntable: distance to the centre */
    double height;        /* orbit: height above the centre */
    double turn;          /* orbit: frames per turn; turntable: frames per ring (whole, >= 1) */
    uint64_t views;       /* sphere: number of views (>= 1) */
    int n_elevations;     /* turntable: 1..SIM_PATH_MAX_ELEVATIONS rings */
    double elevation[SIM_PATH_MAX_ELEVATIONS]; /* degrees */
} sim_path;

/* "orbit", "sphere", "turntable" -> kind; -1 if unknown. */
int sim_path_parse_kind(const char *name, sim_path_kind *out);
/* Path names, '|' separated, for messages. */
const char *sim_path_names(void);
/* Fill p for scene sc: radius <= 0 and (orbit) height == 0 take the scene's suggestion, like
 * sim_camera_orbit. turn, views and the elevations are copied as given (the caller checks
 * them: turn >= 1, whole for turntable; views >= 1; 1..SIM_PATH_MAX_ELEVATIONS elevations in
 * [-90, 90]). */
void sim_path_init(sim_path *p, const sim_scene *sc, sim_path_kind kind, double radius, double height, double turn,
                   uint64_t views, const double *elevations, int n_elevations);
/* The eye of frame k. */
void sim_path_eye(const sim_path *p, uint64_t k, double eye[3]);
/* Place camera c at the eye of frame k looking at the centre. */
void sim_path_place(const sim_path *p, uint64_t k, sim_camera *c);

#endif
