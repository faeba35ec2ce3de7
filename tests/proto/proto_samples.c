#include "tests/proto/proto_samples.h"
#include <string.h>

const sample_spec SAMPLE_SPECS[SAMPLE_SPEC_COUNT] = {
    {.torus = 0, .c = {8.5, 7.25, 9}, .R = 6, .nu = 16, .nv = 8, .den = 2, .block = 16},
    {.torus = 1, .c = {20, 20, 12}, .R = 12, .r = 4, .nu = 40, .nv = 16, .den = 4, .block = 16},
    {.torus = 0, .c = {40, 41, 39}, .R = 30, .nu = 48, .nv = 24, .den = 840, .block = 1024},
    {.torus = 0, .c = {-30, -2, -17.5}, .R = 9, .nu = 24, .nv = 12, .den = 8, .block = 16},
};

int sample_message(int type, int variant, proto_msg *m)
{
    memset(m, 0, sizeof *m);
    m->h.type = (uint8_t)type;
    m->h.seq = 7 + (uint32_t)variant;
    switch (type) {
    case PROTO_HELLO:
        m->u.hello.version_min = 1;
        m->u.hello.version_max = 1;
        m->u.hello.codings = (1u << PROTO_CODING_RAW) | (1u << PROTO_CODING_MESHOPT) | (1u << PROTO_CODING_ZSTD);
        strcpy(m->u.hello.token, variant ? "" : "s3cret-token");
        strcpy(m->u.hello.name, "fccmesh-test/0.1");
        break;
    case PROTO_WELCOME: {
        proto_welcome *w = &m->u.welcome;
        w->version = 1;
        w->lattice = LATTICE_FCC;
        w->coding = (uint8_t)(variant % PROTO_CODING_COUNT);
        w->block_log2 = GRID_B_LOG2;
        w->vkey_den = VKEY_DEN;
        w->epoch = 0x1122334455667788ull;
        w->seq = 42;
        xf_identity(&w->xf);
        xf_set_rotation_deg(&w->xf, 10, 20, 30);
        w->xf.s = 0.005;
        w->xf.t[0] = -1.5;
        w->xf.t[1] = 0.25;
        w->xf.t[2] = 3;
        strcpy(w->method, "rd");
        strcpy(w->units, "m");
        strcpy(w->name, "fccmeshd 0.1.0");
        break;
    }
    case PROTO_SUBSCRIBE:
        m->u.subscribe.frame = variant ? PROTO_REGION_WORLD : PROTO_REGION_LATTICE;
        for (int i = 0; i < 3; i++) {
            m->u.subscribe.lo[i] = -10.5 + i;
            m->u.subscribe.hi[i] = 20 + 0.125 * i;
        }
        break;
    case PROTO_SNAPSHOT:
    case PROTO_DELTA: {
        proto_blocks *b = &m->u.blocks;
        if (sample_blocks(&SAMPLE_SPECS[variant % SAMPLE_SPEC_COUNT], 3 + (uint64_t)variant, &b->d))
            return -1;
        b->d.epoch = 99;
        b->d.seq = 12;
        if (type == PROTO_DELTA) {
            b->base_seq = 11;
            /* one removal, at an id above every block so the order holds */
            mesh empty = {0};
            if (mesh_delta_push(&b->d, block_id_pack(-1, -1, -1), 4, &empty))
                return -1;
        } else {
            m->h.flags = PROTO_FLAG_BEGIN | PROTO_FLAG_END;
        }
        break;
    }
    case PROTO_RESYNC:
        m->u.resync.epoch = 99;
        m->u.resync.seq = 10;
        break;
    case PROTO_STATS: {
        static const char *keys[] = {"frames_in", "frames_dropped", "dirty_blocks", "clients",
                                     "bytes_out", "triangles",      "blocks"};
        proto_stats *s = &m->u.stats;
        for (int i = 0; i < 7; i++) {
            strcpy(s->e[i].key, keys[i]);
            s->e[i].kind = PROTO_STAT_U64;
            s->e[i].v.u = 1000u * (unsigned)i + 7;
        }
        strcpy(s->e[7].key, "march_ms");
        s->e[7].kind = PROTO_STAT_F64;
        s->e[7].v.f = 3.25;
        s->n = 8;
        break;
    }
    case PROTO_PING:
    case PROTO_PONG:
        m->u.ping.nonce = 0xdeadbeefcafef00dull;
        m->u.ping.time_ns = 123456789012345ull;
        break;
    case PROTO_ERROR:
        m->u.error.code = PROTO_E_AUTH;
        strcpy(m->u.error.text, "bad token");
        break;
    case PROTO_BYE:
        m->u.error.code = 0;
        strcpy(m->u.error.text, "server shutting down");
        break;
    case PROTO_POSE: {
        proto_pose *x = &m->u.pose;
        x->timestamp_ns = 1305031102175304000ull + (uint64_t)variant * 10000000ull; /* a TUM-like time */
        x->p[0] = 1.25;
        x->p[1] = -0.5 + 0.125 * variant;
        x->p[2] = 0.75;
        x->q[0] = 0.6;   /* (0.6, 0, 0, 0.8): exactly unit */
        x->q[1] = 0;
        x->q[2] = 0;
        x->q[3] = 0.8;
        strcpy(x->source, variant ? "cam_left" : "source0");
        break;
    }
    default:
        return -1;
    }
    return 0;
}

static bool blocks_equal(const proto_blocks *a, const proto_blocks *b)
{
    if (a->d.epoch != b->d.epoch || a->d.seq != b->d.seq || a->base_seq != b->base_seq || a->part != b->part ||
        a->d.n != b->d.n)
        return false;
    for (size_t i = 0; i < a->d.n; i++)
        if (a->d.u[i].id != b->d.u[i].id || a->d.u[i].revision != b->d.u[i].revision ||
            !mesh_equal(&a->d.u[i].m, &b->d.u[i].m))
            return false;
    return true;
}

bool msg_equal(const proto_msg *a, const proto_msg *b)
{
    if (a->h.type != b->h.type || a->h.flags != b->h.flags || a->h.seq != b->h.seq)
        return false;
    switch (a->h.type) {
    case PROTO_SNAPSHOT:
    case PROTO_DELTA:
        return blocks_equal(&a->u.blocks, &b->u.blocks);
    case PROTO_HELLO:
        return a->u.hello.version_min == b->u.hello.version_min && a->u.hello.version_max == b->u.hello.version_max &&
               a->u.hello.codings == b->u.hello.codings && !strcmp(a->u.hello.token, b->u.hello.token) &&
               !strcmp(a->u.hello.name, b->u.hello.name);
    case PROTO_WELCOME: {
        const proto_welcome *x = &a->u.welcome, *y = &b->u.welcome;
        return x->version == y->version && x->lattice == y->lattice && x->coding == y->coding &&
               x->block_log2 == y->block_log2 && x->vkey_den == y->vkey_den && x->epoch == y->epoch &&
               x->seq == y->seq && !memcmp(&x->xf, &y->xf, sizeof x->xf) && !strcmp(x->method, y->method) &&
               !strcmp(x->units, y->units) && !strcmp(x->name, y->name);
    }
    case PROTO_SUBSCRIBE:
        return a->u.subscribe.frame == b->u.subscribe.frame &&
               !memcmp(a->u.subscribe.lo, b->u.subscribe.lo, sizeof a->u.subscribe.lo) &&
               !memcmp(a->u.subscribe.hi, b->u.subscribe.hi, sizeof a->u.subscribe.hi);
    case PROTO_RESYNC:
        return a->u.resync.epoch == b->u.resync.epoch && a->u.resync.seq == b->u.resync.seq;
    case PROTO_STATS:
        if (a->u.stats.n != b->u.stats.n)
            return false;
        for (unsigned i = 0; i < a->u.stats.n; i++)
            if (strcmp(a->u.stats.e[i].key, b->u.stats.e[i].key) || a->u.stats.e[i].kind != b->u.stats.e[i].kind ||
                a->u.stats.e[i].v.u != b->u.stats.e[i].v.u)
                return false;
        return true;
    case PROTO_PING:
    case PROTO_PONG:
        return a->u.ping.nonce == b->u.ping.nonce && a->u.ping.time_ns == b->u.ping.time_ns;
    case PROTO_ERROR:
    case PROTO_BYE:
        return a->u.error.code == b->u.error.code && !strcmp(a->u.error.text, b->u.error.text);
    case PROTO_POSE:
        return a->u.pose.timestamp_ns == b->u.pose.timestamp_ns && !memcmp(a->u.pose.p, b->u.pose.p, sizeof a->u.pose.p) &&
               !memcmp(a->u.pose.q, b->u.pose.q, sizeof a->u.pose.q) && !strcmp(a->u.pose.source, b->u.pose.source);
    }
    return false;
}
