/* fccmeshd --publish's options and the region partition (see broker_pub.h, docs/broker.md). */
#include "daemon/broker_pub.h"
#include <math.h>
#include <string.h>
#include "base/err.h"
#include "proto/broker.h"

/* ---- configuration ---- */

int broker_config_key(const char *k)
{
    return !strcmp(k, "publish") || !strcmp(k, "publish-ca") || !strcmp(k, "publish-user") ||
           !strcmp(k, "publish-password-file") || !strcmp(k, "publish-id") || !strcmp(k, "region");
}

static int copy(char *dst, size_t n, const char *v, const char *key, char *err, size_t errlen)
{
    size_t l = strlen(v);
    if (l >= n)
        return fcc_err(err, errlen, "--%s: value too long (at most %zu bytes)", key, n - 1);
    memcpy(dst, v, l + 1);
    return 0;
}

int broker_config_set(daemon_config *c, const char *key, const char *v, char *err, size_t errlen)
{
    if (!strcmp(key, "publish")) {
        if (c->n_publish >= CONFIG_MAX_PUBLISH)
            return fcc_err(err, errlen, "--publish: at most %d brokers", CONFIG_MAX_PUBLISH);
        broker_url u;
        if (broker_url_parse(v, &u, err, errlen))
            return -1;
        if (copy(c->publish[c->n_publish], sizeof c->publish[0], v, key, err, errlen))
            return -1;
        c->n_publish++;
        return 0;
    }
    if (!strcmp(key, "publish-ca"))
        return copy(c->publish_ca, sizeof c->publish_ca, v, key, err, errlen);
    if (!strcmp(key, "publish-user"))
        return copy(c->publish_user, sizeof c->publish_user, v, key, err, errlen);
    if (!strcmp(key, "publish-password-file"))
        return copy(c->publish_password_file, sizeof c->publish_password_file, v, key, err, errlen);
    if (!strcmp(key, "publish-id")) {
        if (!broker_name_ok(v))
            return fcc_err(err, errlen, "--publish-id: '%s' must be 1..%d of [A-Za-z0-9._-]", v, BROKER_MAX_NAME);
        return copy(c->publish_id, sizeof c->publish_id, v, key, err, errlen);
    }
    /* region */
    double b[6];
    char tail;
    if (sscanf(v, "%lf,%lf,%lf,%lf,%lf,%lf%c", &b[0], &b[1], &b[2], &b[3], &b[4], &b[5], &tail) != 6)
        return fcc_err(err, errlen, "--region: '%s' is not X0,Y0,Z0,X1,Y1,Z1 (metres)", v);
    for (int i = 0; i < 3; i++)
        if (!isfinite(b[i]) || !isfinite(b[i + 3]) || !(b[i] < b[i + 3]))
            return fcc_err(err, errlen, "--region: '%s' needs finite X0 < X1, Y0 < Y1, Z0 < Z1", v);
    memcpy(c->region, b, sizeof b);
    c->has_region = 1;
    return 0;
}

int broker_config_validate(daemon_config *c, char *err, size_t errlen)
{
    if (!c->n_publish && (c->publish_ca[0] || c->publish_user[0] || c->publish_password_file[0] || c->has_region))
        return fcc_err(err, errlen, "--publish-ca, --publish-user, --publish-password-file and --region need --publish");
    if (c->publish_password_file[0] && !c->publish_user[0])
        return fcc_err(err, errlen, "--publish-password-file needs --publish-user");
    for (int i = 0; i < c->n_publish; i++) {
        broker_url u;
        if (broker_url_parse(c->publish[i], &u, err, errlen))
            return -1;
        if (c->publish_ca[0] && !u.tls)
            return fcc_err(err, errlen, "--publish-ca is for mqtts:// targets; %s is plain mqtt://", c->publish[i]);
    }
    return 0;
}

/* ---- ownership ---- */

/* The partition rule: the anchor of block id (lattice point id's block coordinates x 16) in
 * world coordinates lies in the half-open box r. */
int broker_region_owns(int has, const double r[6], const lattice_xf *xf, block_id id)
{
    if (!has)
        return 1;
    int c[3];
    block_id_unpack(id, c);
    double p[3] = {(double)c[0] * GRID_B, (double)c[1] * GRID_B, (double)c[2] * GRID_B};
    for (int a = 0; a < 3; a++) {
        const double *R = xf->R + 3 * a;
        double w = xf->t[a] + xf->s * (R[0] * p[0] + R[1] * p[1] + R[2] * p[2]);
        if (!(w >= r[a] && w < r[a + 3]))
            return 0;
    }
    return 1;
}

