/* The `sim` backend: simulated depth camera or slice scanner over a sim/ scene.
 *   sim:scene=NAME,mode=depth|slices,fps=N,frames=N,seed=N,noise=SIGMA|kinect,dropout=P,
 *       width=W,height=H,radius=R,tube=r,range=M,      (depth)
 *       path=orbit|sphere|turntable|hemisphere|walk,orbit_radius=M (not walk),
 *         orbit=FRAMES_PER_TURN,orbit_height=M          (path=orbit, the default)
 *         views=N                                       (path=sphere, hemisphere, default 60)
 *         orbit=FRAMES_PER_RING,elevations=DEG:DEG:...  (path=turntable, default -40:0:40)
 *         orbit=FRAMES_PER_LOOP                         (path=walk, scene=room or floor;
 *                                                        floor's default 548: ~1 m/s at 30 fps)
 *       spacing=S,lattice=fcc|cubic,format=grey|y16   (slices; lattice defaults to the
 *                                                      consumer's, source.lattice_hint, else fcc)
 *       malformed=K   (fault injection: every K-th frame is malformed, for tests)
 * Depth frames: Z16 millimetres, pinhole intrinsics, the pose of frame k on the camera path
 * (sim/camera_path.h; every camera looks at the scene centre): orbit = one horizontal circle
 * (orbit_radius, orbit_height above the centre; 0 = the scene's suggestion); sphere = `views`
 * golden-spiral views at distance orbit_radius covering the whole sphere, cycled; turntable =
 * circles at distance orbit_radius at each elevation (degrees, ':' separated, since ',' ends
 * an option), `orbit` frames each (a whole number), then over again; hemisphere = `views`
 * golden-spiral views above the centre's horizontal plane (elevation >= 15 degrees); walk = a
 * camera carried at 1.5 m round the room, looking ahead, or (floor) through the apartment's
 * four rooms and doors at walking speed, looking around. frames=0 is endless.
 * noise=kinect: the sensor model of sim/depth_noise.h (depth-dependent noise, mm steps, flying
 * pixels, dropout 0.01 unless dropout= says otherwise); noise=SIGMA: Gaussian noise alone.
 * A miss is reported as free space (no_return_free = range) only for perfect frames: no
 * dropout and not noise=kinect, as a real sensor's 0 means "no return", not "nothing there".
 * An option of another path than the chosen one is an error.
 * Slice frames: layer k of the digitised scene, frames = the number of layers (or fewer). */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "drivers/pacer.h"
#include "base/clock.h"
#include "drivers/source.h"
#include "drivers/source_args.h"
#include "sim/camera_path.h"
#include "sim/depth_camera.h"
#include "sim/depth_noise.h"
#include "sim/slice_scanner.h"

typedef struct sim_state {
    sim_scene scene;
    int slices;
    sim_camera cam;
    int kinect;              /* noise=kinect: the sensor model, through truez */
    double *truez;           /* kinect: the true depths of a frame */
    sim_path path;
    sim_slicer slicer;
    int bpp;                 /* slices: 1 (GREY) or 2 (Y16) */
    double fps, orbit, orbit_radius, orbit_height;
    uint64_t frames, malformed_every, seq;
    uint64_t period_ns, start_ns;
    pacer pace;
    uint8_t *buf;
    size_t bufsize;
} sim_state;

#define SIM_KNOWN "scene, mode, fps, frames, seed, noise, dropout, width, height, radius, tube, path, orbit, " \
                  "orbit_radius, orbit_height, views, elevations, range, spacing, lattice, format, malformed"

/* The depth edge filter's default for the simulator (docs/drivers.md "Depth edge filter"): on
 * (the sensor model) with noise=kinect, whose frames have flying pixels as a real sensor's do;
 * off otherwise, because those frames have none and their noise (noise=SIGMA, one sigma at
 * every depth) is not a sensor's, and other tests compare their meshes bit for bit.
 * edge_filter= in the URI overrides it either way. */
static double sim_edge_filter_default(const sim_state *st)
{
    return st->kinect ? SOURCE_EDGE_SENSOR : 0;
}

static int given(const source_args *a, const char *key)
{
    for (int i = 0; i < a->n; i++)
        if (!strcmp(a->kv[i].key, key))
            return 1;
    return 0;
}

/* "DEG:DEG:..." -> degrees in [-90, 90]; the count, or -1 with a message. */
static int parse_elevations(const char *list, double *deg, int max, char *e, size_t el)
{
    int n = 0;
    const char *p = list;
    for (;;) {
        char *end;
        errno = 0;
        double d = strtod(p, &end);
        if (end == p || (*end && *end != ':') || errno || !isfinite(d) || d < -90 || d > 90) {
            snprintf(e, el, "elevations=%s: expected degrees in [-90, 90] separated by ':'", list);
            return -1;
        }
        if (n == max) {
            snprintf(e, el, "elevations=%s: more than %d elevations", list, max);
            return -1;
        }
        deg[n++] = d;
        if (!*end)
            return n;
        p = end + 1;
    }
}

static int sim_open(source *s, const char *arg)
{
    source_args a;
    if (source_args_parse(&a, arg, s->err, sizeof s->err))
        return -1;
    if (a.positional[0]) {
        snprintf(s->err, sizeof s->err, "unexpected '%.60s' (sim takes KEY=VALUE options only)", a.positional);
        return -1;
    }
    sim_state *st = calloc(1, sizeof *st);
    if (!st) {
        snprintf(s->err, sizeof s->err, "out of memory");
        return -1;
    }
    st->pace.fd = -1;
    s->apidata = st;
    char *e = s->err;
    size_t el = sizeof s->err;
    const char *scene = source_args_str(&a, "scene", "ball");
    const char *mode = source_args_str(&a, "mode", "depth");
    uint64_t width, height, seed;
    sim_scene_params sp;
    double range, spacing;
    uint64_t views;
    st->kinect = !strcmp(source_args_str(&a, "noise", ""), "kinect");
    if (source_args_double(&a, "fps", 30, 0, 10000, &st->fps, e, el) ||
        source_args_u64(&a, "frames", 0, 0, UINT64_MAX, &st->frames, e, el) ||
        source_args_u64(&a, "seed", 1, 0, UINT64_MAX, &seed, e, el) ||
        (!st->kinect && source_args_double(&a, "noise", 0, 0, 1, &st->cam.noise, e, el)) ||
        source_args_double(&a, "dropout", st->kinect ? SIM_KINECT_DROPOUT : 0, 0, 1, &st->cam.dropout, e, el) ||
        source_args_u64(&a, "width", 640, 1, 16384, &width, e, el) ||
        source_args_u64(&a, "height", 480, 1, 16384, &height, e, el) ||
        source_args_double(&a, "radius", 0, 0, 100, &sp.radius, e, el) ||
        source_args_double(&a, "tube", 0, 0, 100, &sp.tube, e, el) ||
        source_args_double(&a, "orbit", 120, 1, 1e9, &st->orbit, e, el) ||
        source_args_double(&a, "orbit_radius", 0, 0, 1000, &st->orbit_radius, e, el) ||
        source_args_double(&a, "orbit_height", 0, -1000, 1000, &st->orbit_height, e, el) ||
        source_args_u64(&a, "views", 60, 1, 1000000000, &views, e, el) ||
        source_args_double(&a, "range", 10, 0.1, 65.535, &range, e, el) ||
        source_args_double(&a, "spacing", 0.02, 1e-4, 100, &spacing, e, el) ||
        source_args_u64(&a, "malformed", 0, 0, UINT64_MAX, &st->malformed_every, e, el)) {
        if (!strncmp(e, "option noise=", 13)) /* name the other value noise= takes */
            snprintf(e + strlen(e), el - strlen(e), " or kinect");
        return -1;
    }
    s->unpaced = st->fps == 0;
    /* slices: the consumer's lattice (the daemon's method) unless lattice= says otherwise */
    const char *lat = source_args_str(&a, "lattice", s->lattice_hint >= 0 ? lattice_name((lattice_kind)s->lattice_hint) : "fcc");
    const char *fmt = source_args_str(&a, "format", "grey");
    const char *path = source_args_str(&a, "path", "orbit");
    const char *elev = source_args_str(&a, "elevations", "-40:0:40");
    if (source_args_check_unused(&a, SIM_KNOWN, e, el))
        return -1;
    sim_path_kind pk;
    if (sim_path_parse_kind(path, &pk)) {
        snprintf(e, el, "path=%s: expected %s", path, sim_path_names());
        return -1;
    }
    static const struct {
        const char *key;
        unsigned paths; /* bit per sim_path_kind */
    } only[] = {{"orbit", 1u << SIM_PATH_ORBIT | 1u << SIM_PATH_TURNTABLE | 1u << SIM_PATH_WALK},
                {"orbit_height", 1u << SIM_PATH_ORBIT},
                {"orbit_radius", ~(1u << SIM_PATH_WALK)},
                {"views", 1u << SIM_PATH_SPHERE | 1u << SIM_PATH_HEMISPHERE},
                {"elevations", 1u << SIM_PATH_TURNTABLE}};
    for (size_t i = 0; i < sizeof only / sizeof only[0]; i++)
        if (given(&a, only[i].key) && !(only[i].paths & 1u << pk)) {
            snprintf(e, el, "option %s does not apply to path=%s", only[i].key, path);
            return -1;
        }
    double elevations[SIM_PATH_MAX_ELEVATIONS];
    int n_elev = parse_elevations(elev, elevations, SIM_PATH_MAX_ELEVATIONS, e, el);
    if (n_elev < 0)
        return -1;
    if (pk == SIM_PATH_TURNTABLE && st->orbit != floor(st->orbit)) {
        snprintf(e, el, "orbit=%g: path=turntable needs a whole number of frames per ring", st->orbit);
        return -1;
    }
    if (!strcmp(mode, "slices"))
        st->slices = 1;
    else if (strcmp(mode, "depth")) {
        snprintf(e, el, "mode=%s: expected depth or slices", mode);
        return -1;
    }
    if (sim_scene_make(&st->scene, scene, &sp, e, el))
        return -1;
    if (pk == SIM_PATH_WALK && !st->slices && !(st->scene.walk_half > 0)) {
        snprintf(e, el, "path=walk walks through scene=room or floor only, not scene=%s", scene);
        return -1;
    }
    if (pk == SIM_PATH_WALK && !given(&a, "orbit") && !strcmp(st->scene.name, "floor"))
        st->orbit = SIM_WALK_FLOOR_TURN; /* walking speed, ~1 m/s at 30 fps */
    if (!st->slices) { /* suggested working volume: the scene's box, 10 % + 5 cm larger per side */
        s->has_volume = 1;
        for (int i = 0; i < 3; i++) {
            double m = 0.05 + 0.1 * (st->scene.hi[i] - st->scene.lo[i]);
            s->volume[i] = st->scene.lo[i] - m;
            s->volume[i + 3] = st->scene.hi[i] + m;
        }
        /* a miss is a miss (nothing along the ray within range) only in perfect frames: a real
         * sensor's 0 (a dropout, noise=kinect) means "no return", which is no evidence */
        if (st->cam.dropout == 0 && !st->kinect)
            s->no_return_free = range;
    }
    s->edge_filter = sim_edge_filter_default(st);
    sim_path_init(&st->path, &st->scene, pk, st->orbit_radius, st->orbit_height, st->orbit, views, elevations, n_elev);
    if (st->slices) {
        lattice_kind k;
        if (lattice_parse(lat, &k)) {
            snprintf(e, el, "lattice=%s: expected fcc or cubic", lat);
            return -1;
        }
        s->slice_lattice = (int)k;
        if (!strcmp(fmt, "grey"))
            st->bpp = 1;
        else if (!strcmp(fmt, "y16"))
            st->bpp = 2;
        else {
            snprintf(e, el, "format=%s: expected grey or y16", fmt);
            return -1;
        }
        lattice_xf xf;
        xf_identity(&xf);
        xf.s = spacing;
        if (sim_slicer_init(&st->slicer, &st->scene, k, &xf)) {
            snprintf(e, el, "scene %s at spacing %g is too large to slice", scene, spacing);
            return -1;
        }
        uint64_t layers = (uint64_t)(st->slicer.hi[2] - st->slicer.lo[2]);
        if (!st->frames || st->frames > layers)
            st->frames = layers;
        st->bufsize = (size_t)st->slicer.width * st->slicer.height * (size_t)st->bpp;
    } else {
        sim_camera_default_intrinsics(&st->cam, (uint32_t)width, (uint32_t)height);
        st->cam.seed = seed;
        st->cam.max_range = range;
        st->bufsize = (size_t)width * height * 2;
        if (st->kinect && !(st->truez = malloc((size_t)width * height * sizeof *st->truez))) {
            snprintf(e, el, "out of memory for %llux%llu true depths", (unsigned long long)width,
                     (unsigned long long)height);
            return -1;
        }
    }
    st->buf = malloc(st->bufsize);
    if (!st->buf) {
        snprintf(e, el, "out of memory for %zu-byte frames", st->bufsize);
        return -1;
    }
    st->period_ns = st->fps > 0 ? (uint64_t)(1e9 / st->fps) : 0;
    if (pacer_init(&st->pace, st->fps > 0)) {
        snprintf(e, el, "cannot create the pacing fd");
        return -1;
    }
    return 0;
}

static int sim_start(source *s)
{
    sim_state *st = s->apidata;
    st->start_ns = fcc_now_ns();
    st->seq = 0;
    return pacer_arm(&st->pace, st->start_ns);
}

static int sim_next(source *s, frame *f, int timeout_ms)
{
    sim_state *st = s->apidata;
    if (st->frames && st->seq >= st->frames)
        return SOURCE_EOF;
    int w = pacer_wait(&st->pace, timeout_ms);
    if (w < 0) {
        snprintf(s->err, sizeof s->err, "pacing fd failed");
        return SOURCE_ERR;
    }
    if (!w)
        return 0;
    memset(f, 0, sizeof *f);
    f->sequence = st->seq;
    f->timestamp_ns = fcc_now_ns();
    if (st->slices) {
        int k = st->slicer.lo[2] + (int)st->seq;
        sim_slicer_render(&st->slicer, &st->scene, k, st->bpp, st->bpp == 1 ? 255 : 65535, st->buf);
        f->format = st->bpp == 1 ? FRAME_GREY : FRAME_Y16;
        f->width = st->slicer.width;
        f->height = st->slicer.height;
        f->layer = k;
        f->threshold = st->bpp == 1 ? 128 : 32768;
        f->pose.R[0] = f->pose.R[4] = f->pose.R[8] = 1;
        f->pose.t[0] = st->slicer.lo[0];
        f->pose.t[1] = st->slicer.lo[1];
    } else {
        sim_path_place(&st->path, st->seq, &st->cam);
        if (st->kinect)
            sim_camera_render_kinect(&st->cam, &st->scene, (double)st->seq, st->seq, st->truez, (uint16_t *)st->buf);
        else
            sim_camera_render(&st->cam, &st->scene, (double)st->seq, st->seq, (uint16_t *)st->buf);
        f->format = FRAME_Z16;
        f->width = st->cam.width;
        f->height = st->cam.height;
        f->K = (frame_intrinsics){st->cam.fx, st->cam.fy, st->cam.cx, st->cam.cy};
        memcpy(f->pose.R, st->cam.R, sizeof f->pose.R);
        memcpy(f->pose.t, st->cam.t, sizeof f->pose.t);
        f->layer = -1;
    }
    f->stride = f->width * (uint32_t)frame_format_bpp(f->format);
    f->data = st->buf;
    f->size = st->bufsize;
    if (st->malformed_every && st->seq % st->malformed_every == st->malformed_every - 1)
        f->size = f->size / 2; /* a short buffer: frame_validate rejects it */
    st->seq++;
    pacer_arm(&st->pace, st->start_ns + st->seq * st->period_ns);
    return 1;
}

static int sim_fd(source *s) { return ((sim_state *)s->apidata)->pace.fd; }

static void sim_stop(source *s) { (void)s; }

static void sim_close(source *s)
{
    sim_state *st = s->apidata;
    if (!st)
        return;
    pacer_close(&st->pace);
    free(st->buf);
    free(st->truez);
    free(st);
    s->apidata = NULL;
}

static int sim_list(FILE *out)
{
    fprintf(out, "  scenes: %s; modes: depth, slices; depth paths: %s\n", sim_scene_names(), sim_path_names());
    fprintf(out, "  options (default): scene (ball), mode (depth), fps (30), frames (0 = endless; slices: all layers),\n"
                 "    seed (1), radius, tube (0 = the scene's), malformed (0; every K-th frame malformed)\n"
                 "  depth: width (640), height (480), noise (0 m; a sigma, or kinect: a Kinect-like sensor\n"
                 "    model with depth-dependent noise, mm steps, flying pixels at edges), dropout (0; 0.01 with\n"
                 "    noise=kinect), range (10 m), path (orbit),\n"
                 "    orbit_radius (0 = the scene's; not walk), orbit (120 frames per turn, ring or loop),\n"
                 "    orbit_height (0 m; orbit), views (60; sphere, hemisphere: above the centre, elevation\n"
                 "    >= 15 degrees), elevations (-40:0:40 degrees; turntable); walk: scene=room or floor,\n"
                 "    a camera carried at 1.5 m: room: round a loop 1 m from the walls; floor (a 10 x 10 x 3 m\n"
                 "    apartment, four rooms in a ring, 0.9 m doors): through every room and door, looking\n"
                 "    around, orbit 548 frames per loop by default (~1 m/s at 30 fps)\n"
                 "  slices: spacing (0.02 m), format (grey|y16), lattice (fcc|cubic; default: the method's\n"
                 "    lattice in fccmeshd, else fcc; fccmeshd refuses slices on another lattice than its method's)\n");
    return 0;
}

const source_ops SOURCE_SIM = {
    .scheme = "sim",
    .summary = "simulated depth camera or slice scanner (sim:scene=torus,mode=slices,fps=30,...)",
    .open = sim_open,
    .start = sim_start,
    .next = sim_next,
    .fd = sim_fd,
    .stop = sim_stop,
    .close = sim_close,
    .list = sim_list,
};
