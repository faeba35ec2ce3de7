/* Camera trajectories for the simulated depth camera: the eye position for frame k of a path,
 * every camera but walk's looking at the path's centre (sim_camera_look_at).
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
 *   hemisphere: `views` = N eyes at distance r from the centre, only above the centre's
 *              horizontal plane: a golden-spiral set over the cap of elevations >= 15 degrees
 *              (SIM_PATH_HEMISPHERE_MIN_ELEVATION): view j has z/r = 1 - (1 - sin 15deg)(2j+1)/(2N)
 *              (equal-area bands of the cap, the first near the zenith, the last just above 15
 *              degrees) and azimuth j*pi*(3-sqrt(5)); frame k shows view k mod N. For tabletop
 *              the centre is 5 cm above the table top, so every view is above the table too.
 *   walk:      a camera carried through a room: the eye at height SIM_WALK_EYE_HEIGHT (1.5 m) goes
 *              round a rounded square centred on the centre's (x, y), half-side SIM_WALK_HALF
 *              (1 m; in the room scene that is 1 m from every wall) with corners of radius
 *              SIM_WALK_CORNER (0.5 m), counter-clockwise at constant speed, `turn` frames per
 *              loop (frame k at arc length L*frac(k/turn), L = 4+pi m; frame 0 at (+1 m, -0.5 m)
 *              from the centre, heading +y). It looks ahead, turned SIM_WALK_YAW (30 degrees)
 *              inwards and SIM_WALK_PITCH (20 degrees) down, so the view sweeps walls, floor and
 *              furniture; the tangent is continuous, so the view turns smoothly. Made for the
 *              room scene (the loop passes 0.75 m over its table and clear of everything else).
 *              The scene sets the loop (sim_scene walk_*): room is the loop above; floor's has
 *              half-side 2.5 m and corner radius 1 m (L = 12 + 2 pi = 18.28 m), so its straights
 *              cross the interior walls through the four doors, one room per corner, and its
 *              view looks around: the yaw is SIM_WALK_YAW + 40 degrees x sin(2 pi s / (L / 5)) at
 *              arc length s (five sweeps left and right a loop, one every 3.66 m walked). The option parser
 *              refuses walk for scenes without a loop; its default `turn` for floor is
 *              SIM_WALK_FLOOR_TURN (548 frames: 1 m/s at 30 fps).
 *
 * A path holds resolved values (sim_path_init takes the scene's suggestions for 0s); the
 * option parsing lives in drivers/sim_source.c. */
#ifndef FCCMESH_SIM_CAMERA_PATH_H
#define FCCMESH_SIM_CAMERA_PATH_H
#include <stdint.h>
#include "sim/depth_camera.h"
#include "sim/scene.h"

#define SIM_PATH_MAX_ELEVATIONS 32

#define SIM_PATH_HEMISPHERE_MIN_ELEVATION 15.0 /* degrees */
#define SIM_WALK_EYE_HEIGHT 1.5                /* m above z = 0 (the room's floor) */
#define SIM_WALK_HALF 1.0                      /* m: half-side of the loop */
#define SIM_WALK_CORNER 0.5                    /* m: corner radius of the loop */
#define SIM_WALK_YAW 30.0                      /* degrees: the view turned inwards from ahead */
#define SIM_WALK_PITCH 20.0                    /* degrees: the view tilted down */
#define SIM_WALK_FLOOR_TURN 548                /* floor: frames per loop, ~1 m/s at 30 fps */

typedef enum sim_path_kind {
    SIM_PATH_ORBIT,
    SIM_PATH_SPHERE,
    SIM_PATH_TURNTABLE,
    SIM_PATH_HEMISPHERE,
    SIM_PATH_WALK
} sim_path_kind;

typedef struct sim_path {
    sim_path_kind kind;
    double centre[3];     /* what every camera looks at */
    double radius;        /* orbit: horizontal radius; sphere, turntable, hemisphere: distance to
                           * the centre; walk: unused */
    double height;        /* orbit: height above the centre */
    double turn;          /* orbit, walk: frames per turn / loop; turntable: frames per ring (whole, >= 1) */
    uint64_t views;       /* sphere, hemisphere: number of views (>= 1) */
    int n_elevations;     /* turntable: 1..SIM_PATH_MAX_ELEVATIONS rings */
    double elevation[SIM_PATH_MAX_ELEVATIONS]; /* degrees */
    double walk_half, walk_corner;  /* walk: the loop (m), from the scene (default: the room's) */
    double walk_sweep, walk_sweep_len; /* walk: head sweep amplitude (degrees), m per sweep (0: none) */
} sim_path;

/* "orbit", "sphere", "turntable", "hemisphere", "walk" -> kind; -1 if unknown. */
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
/* The point frame k looks at: the centre, or (walk) the point 1 m from the eye along its view. */
void sim_path_target(const sim_path *p, uint64_t k, double target[3]);
/* Place camera c at the eye of frame k looking at its target. */
void sim_path_place(const sim_path *p, uint64_t k, sim_camera *c);

#endif
