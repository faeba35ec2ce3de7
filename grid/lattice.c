#include "grid/lattice.h"
#include <math.h>
#include <string.h>

const int FCC_NEIGHBOURS[12][3] = {
    {1, 1, 0}, {1, -1, 0}, {-1, 1, 0}, {-1, -1, 0},
    {1, 0, 1}, {1, 0, -1}, {-1, 0, 1}, {-1, 0, -1},
    {0, 1, 1}, {0, 1, -1}, {0, -1, 1}, {0, -1, -1},
};

const char *lattice_name(lattice_kind k) { return k == LATTICE_CUBIC ? "cubic" : "fcc"; }

int lattice_parse(const char *name, lattice_kind *out)
{
    if (!strcmp(name, "fcc"))
        *out = LATTICE_FCC;
    else if (!strcmp(name, "cubic"))
        *out = LATTICE_CUBIC;
    else
        return -1;
    return 0;
}

void xf_identity(lattice_xf *xf)
{
    memset(xf, 0, sizeof *xf);
    xf->s = 1.0;
    xf->R[0] = xf->R[4] = xf->R[8] = 1.0;
}

static void mat_mul(const double a[9], const double b[9], double out[9])
{
    double r[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            r[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
    memcpy(out, r, sizeof r);
}

void xf_set_rotation_deg(lattice_xf *xf, double ax, double ay, double az)
{
    const double d = M_PI / 180.0;
    double cx = cos(ax * d), sx = sin(ax * d), cy = cos(ay * d), sy = sin(ay * d);
    double cz = cos(az * d), sz = sin(az * d);
    double rx[9] = {1, 0, 0, 0, cx, -sx, 0, sx, cx};
    double ry[9] = {cy, 0, sy, 0, 1, 0, -sy, 0, cy};
    double rz[9] = {cz, -sz, 0, sz, cz, 0, 0, 0, 1};
    double t[9];
    mat_mul(ry, rx, t);
    mat_mul(rz, t, xf->R);
}

void xf_rotate(const lattice_xf *xf, const double v[3], double out[3])
{
    double r[3];
    for (int i = 0; i < 3; i++)
        r[i] = xf->R[3 * i] * v[0] + xf->R[3 * i + 1] * v[1] + xf->R[3 * i + 2] * v[2];
    memcpy(out, r, sizeof r);
}

void xf_to_world(const lattice_xf *xf, const double p[3], double w[3])
{
    double r[3];
    xf_rotate(xf, p, r);
    for (int i = 0; i < 3; i++)
        w[i] = xf->t[i] + xf->s * r[i];
}

void xf_to_lattice(const lattice_xf *xf, const double w[3], double p[3])
{
    double d[3], r[3];
    for (int i = 0; i < 3; i++)
        d[i] = (w[i] - xf->t[i]) / xf->s;
    for (int i = 0; i < 3; i++) /* R^T d */
        r[i] = xf->R[i] * d[0] + xf->R[3 + i] * d[1] + xf->R[6 + i] * d[2];
    memcpy(p, r, sizeof r);
}
