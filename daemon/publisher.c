/* Publisher (see publisher.h). */
#include "daemon/publisher.h"
#include <errno.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <sys/eventfd.h>
#include <unistd.h>

typedef struct inbox_item {
    mesh_delta d;
    uint64_t t_in_ns;
    proto_buf *pre[PROTO_CODING_COUNT];   /* records the worker encoded, NULL or d.n each */
} inbox_item;

static void pre_free(proto_buf **pre, size_t n)
{
    for (int c = 0; c < PROTO_CODING_COUNT; c++) {
        if (!pre[c])
            continue;
        for (size_t i = 0; i < n; i++)
            proto_buf_free(&pre[c][i]);
        free(pre[c]);
        pre[c] = NULL;
    }
}

struct publisher {
    pthread_mutex_t mu;
    pthread_cond_t room;
    inbox_item *box;
    int cap, head, len;
    int shut;
    int efd;
    feed *feed;             /* network thread only */
    pub_fanout_fn obs;      /* issue 16: publisher_set_observer */
    void *obs_ud;
};

publisher *publisher_new(uint64_t epoch, uint64_t start_seq, int inbox_capacity)
{
    publisher *p = calloc(1, sizeof *p);
    if (!p)
        return NULL;
    p->cap = inbox_capacity > 0 ? inbox_capacity : 4;
    p->box = calloc((size_t)p->cap, sizeof *p->box);
    p->feed = feed_new(epoch, start_seq);
    p->efd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    if (!p->box || !p->feed || p->efd < 0) {
        if (p->efd >= 0)
            close(p->efd);
        free(p->box);
        feed_free(p->feed);
        free(p);
        return NULL;
    }
    pthread_mutex_init(&p->mu, NULL);
    pthread_cond_init(&p->room, NULL);
    return p;
}

void publisher_free(publisher *p)
{
    if (!p)
        return;
    for (int i = 0; i < p->len; i++) {
        inbox_item *it = &p->box[(p->head + i) % p->cap];
        pre_free(it->pre, it->d.n);
        mesh_delta_free(&it->d);
    }
    free(p->box);
    close(p->efd);
    feed_free(p->feed);
    pthread_mutex_destroy(&p->mu);
    pthread_cond_destroy(&p->room);
    free(p);
}

int publisher_wake_fd(const publisher *p) { return p->efd; }

int publisher_post(publisher *p, mesh_delta *d, uint64_t t_in_ns, proto_buf *pre[PROTO_CODING_COUNT])
{
    pthread_mutex_lock(&p->mu);
    while (p->len == p->cap && !p->shut)
        pthread_cond_wait(&p->room, &p->mu);
    if (p->shut) {
        pthread_mutex_unlock(&p->mu);
        pre_free(pre, d->n);
        mesh_delta_free(d);
        return -1;
    }
    inbox_item *it = &p->box[(p->head + p->len) % p->cap];
    it->d = *d;
    it->t_in_ns = t_in_ns;
    for (int c = 0; c < PROTO_CODING_COUNT; c++) {
        it->pre[c] = pre[c];
        pre[c] = NULL;
    }
    memset(d, 0, sizeof *d);
    p->len++;
    pthread_mutex_unlock(&p->mu);
    uint64_t one = 1;
    ssize_t w = write(p->efd, &one, sizeof one);
    (void)w;
    return 0;
}

void publisher_shut(publisher *p)
{
    pthread_mutex_lock(&p->mu);
    p->shut = 1;
    pthread_cond_broadcast(&p->room);
    pthread_mutex_unlock(&p->mu);
}

static int take(publisher *p, inbox_item *out)
{
    pthread_mutex_lock(&p->mu);
    int got = 0;
    if (p->len) {
        *out = p->box[p->head];
        p->head = (p->head + 1) % p->cap;
        p->len--;
        got = 1;
        pthread_cond_signal(&p->room);
    }
    pthread_mutex_unlock(&p->mu);
    return got;
}

int publisher_drain(publisher *p, pub_fanout_fn fan, void *ud)
{
    uint64_t cnt;
    ssize_t r = read(p->efd, &cnt, sizeof cnt);
    (void)r;
    int applied = 0;
    inbox_item it;
    while (take(p, &it)) {
        pub_delta pd;
        size_t n = it.d.n;
        int rc = feed_apply(p->feed, &it.d, it.t_in_ns, &pd, it.pre);
        pre_free(it.pre, n);
        if (rc < 0)
            return -1;
        fan(&pd, ud);
        if (p->obs) /* issue 16: the broker publisher */
            p->obs(&pd, p->obs_ud);
        feed_end_delta(p->feed);
        applied++;
    }
    return applied;
}

feed *publisher_feed(publisher *p) { return p->feed; }

void publisher_set_observer(publisher *p, pub_fanout_fn obs, void *ud)
{
    p->obs = obs;
    p->obs_ud = ud;
}
