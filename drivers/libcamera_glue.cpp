// libcamera glue: the only C++ in fccmesh. See libcamera_glue.h.
#include "drivers/libcamera_glue.h"

#include <libcamera/libcamera.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

using namespace libcamera;

namespace {

// One CameraManager per process (libcamera allows only one).
std::mutex g_cm_mu;
std::unique_ptr<CameraManager> g_cm;
int g_cm_users;

CameraManager *cm_get(std::string &why)
{
    std::lock_guard<std::mutex> lk(g_cm_mu);
    if (!g_cm) {
        // libcamera logs INFO and WARN lines to stderr by default; keep only errors unless
        // the user set LIBCAMERA_LOG_LEVELS (read when libcamera's logger first starts)
        setenv("LIBCAMERA_LOG_LEVELS", "*:ERROR", 0);
        auto cm = std::make_unique<CameraManager>();
        int r = cm->start();
        if (r) {
            why = std::string("cannot start the camera manager: ") + strerror(-r);
            return nullptr;
        }
        g_cm = std::move(cm);
    }
    g_cm_users++;
    return g_cm.get();
}

void cm_put()
{
    std::lock_guard<std::mutex> lk(g_cm_mu);
    if (--g_cm_users == 0) {
        g_cm->stop();
        g_cm.reset();
    }
}

void set_err(char *err, size_t errlen, const std::string &m)
{
    snprintf(err, errlen, "%s", m.c_str());
}

struct Mapping {
    void *addr;
    size_t len;
};

}  // namespace

struct lcg {
    CameraManager *cm = nullptr;
    std::shared_ptr<Camera> cam;
    bool acquired = false, configured = false, running = false;
    std::unique_ptr<CameraConfiguration> config;
    Stream *stream = nullptr;
    std::unique_ptr<FrameBufferAllocator> alloc;
    std::vector<std::unique_ptr<Request>> requests;
    std::map<const FrameBuffer *, Mapping> maps;  // per buffer: its mapped plane 0
    std::vector<Mapping> mmaps;                   // every mmap, for unmapping
    std::mutex mu;
    std::deque<Request *> done;                   // completed, not yet handed out
    Request *held = nullptr;                      // handed out by lcg_next
    int efd = -1;
    uint32_t w = 0, h = 0, stride = 0;

    void completed(Request *r)
    {
        if (r->status() == Request::RequestCancelled) return;
        {
            std::lock_guard<std::mutex> lk(mu);
            done.push_back(r);
        }
        uint64_t one = 1;
        ssize_t n = write(efd, &one, sizeof one);
        (void)n;
    }
};

static void requeue(lcg *g, Request *r)
{
    r->reuse(Request::ReuseBuffers);
    if (g->running) g->cam->queueRequest(r);
}

extern "C" int lcg_list(FILE *out)
{
    std::string why;
    CameraManager *cm = cm_get(why);
    if (!cm) {
        fprintf(out, "  (%s)\n", why.c_str());
        return 0;
    }
    auto cams = cm->cameras();
    for (auto &c : cams) fprintf(out, "  libcamera:%s\n", c->id().c_str());
    if (cams.empty()) fprintf(out, "  (no cameras; libcamera %s)\n", CameraManager::version().c_str());
    int n = (int)cams.size();
    cm_put();
    return n;
}

extern "C" lcg *lcg_open(const char *id, frame_format fmt, uint32_t width, uint32_t height, char *err, size_t errlen)
{
    std::string why;
    auto g = std::make_unique<lcg>();
    g->cm = cm_get(why);
    if (!g->cm) {
        set_err(err, errlen, why);
        return nullptr;
    }
    g->cam = g->cm->get(id);
    if (!g->cam) {
        std::string seen;
        for (auto &c : g->cm->cameras()) seen += (seen.empty() ? "" : ", ") + c->id();
        set_err(err, errlen, std::string("no camera with id ") + id + "; cameras seen: " +
                                 (seen.empty() ? "(none)" : seen));
        lcg_close(g.release());
        return nullptr;
    }
    if (g->cam->acquire()) {
        set_err(err, errlen, std::string("camera ") + id + " is busy");
        lcg_close(g.release());
        return nullptr;
    }
    g->acquired = true;
    g->config = g->cam->generateConfiguration({StreamRole::Raw});
    if (!g->config || g->config->size() != 1) g->config = g->cam->generateConfiguration({StreamRole::Viewfinder});
    if (!g->config || g->config->empty()) {
        set_err(err, errlen, std::string("camera ") + id + " offers no stream configuration");
        lcg_close(g.release());
        return nullptr;
    }
    StreamConfiguration &sc = g->config->at(0);
    std::vector<PixelFormat> wants;
    if (fmt == FRAME_GREY) wants = {formats::R8};
    else wants = {formats::R12, formats::R10};
    bool ok = false;
    for (const PixelFormat &pf : wants) {
        sc.pixelFormat = pf;
        if (width && height) sc.size = Size(width, height);
        if (g->config->validate() != CameraConfiguration::Invalid && sc.pixelFormat == pf) {
            ok = true;
            break;
        }
    }
    if (!ok) {
        std::string offers;
        for (const PixelFormat &pf : sc.formats().pixelformats()) offers += (offers.empty() ? "" : ", ") + pf.toString();
        set_err(err, errlen, std::string("camera ") + id + " has no mono stream for " +
                                 frame_format_name(fmt) + "; it offers " + (offers.empty() ? "nothing" : offers) +
                                 "; supported: R8 (GREY), R12/R10 (Y16, Z16)");
        lcg_close(g.release());
        return nullptr;
    }
    int bpp = sc.pixelFormat == formats::R8 ? 1 : 2;
    if (sc.stride < sc.size.width * (unsigned)bpp) sc.stride = sc.size.width * (unsigned)bpp;
    if (g->cam->configure(g->config.get()) < 0) {
        set_err(err, errlen, std::string("cannot configure camera ") + id);
        lcg_close(g.release());
        return nullptr;
    }
    g->configured = true;
    g->stream = sc.stream();
    g->w = sc.size.width;
    g->h = sc.size.height;
    g->stride = sc.stride;
    g->efd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    if (g->efd < 0) {
        set_err(err, errlen, std::string("eventfd: ") + strerror(errno));
        lcg_close(g.release());
        return nullptr;
    }
    return g.release();
}

extern "C" int lcg_start(lcg *g, char *err, size_t errlen)
{
    if (g->running) return 0;
    g->alloc = std::make_unique<FrameBufferAllocator>(g->cam);
    if (g->alloc->allocate(g->stream) < 0) {
        set_err(err, errlen, "cannot allocate buffers");
        return -1;
    }
    for (const std::unique_ptr<FrameBuffer> &b : g->alloc->buffers(g->stream)) {
        // map every dmabuf plane once; the frame is plane 0 (mono formats have one plane)
        const FrameBuffer::Plane &p = b->planes()[0];
        size_t len = p.offset + p.length;
        void *a = mmap(nullptr, len, PROT_READ, MAP_SHARED, p.fd.get(), 0);
        if (a == MAP_FAILED) {
            set_err(err, errlen, std::string("mmap of a buffer: ") + strerror(errno));
            return -1;
        }
        g->mmaps.push_back({a, len});
        g->maps[b.get()] = {static_cast<uint8_t *>(a) + p.offset, p.length};
        std::unique_ptr<Request> r = g->cam->createRequest();
        if (!r || r->addBuffer(g->stream, b.get()) < 0) {
            set_err(err, errlen, "cannot create a request");
            return -1;
        }
        g->requests.push_back(std::move(r));
    }
    g->cam->requestCompleted.connect(g, &lcg::completed);
    if (g->cam->start() < 0) {
        set_err(err, errlen, "cannot start the camera");
        return -1;
    }
    g->running = true;
    for (auto &r : g->requests)
        if (g->cam->queueRequest(r.get()) < 0) {
            set_err(err, errlen, "cannot queue a request");
            lcg_stop(g);
            return -1;
        }
    return 0;
}

extern "C" int lcg_fd(lcg *g) { return g->efd; }

extern "C" int lcg_next(lcg *g, lcg_frame *out)
{
    uint64_t v;
    ssize_t n = read(g->efd, &v, sizeof v);
    (void)n;
    if (g->held) {
        requeue(g, g->held);
        g->held = nullptr;
    }
    Request *r;
    {
        std::lock_guard<std::mutex> lk(g->mu);
        if (g->done.empty()) return 0;
        r = g->done.front();
        g->done.pop_front();
        if (!g->done.empty()) {  // keep the fd readable while frames wait
            uint64_t one = 1;
            n = write(g->efd, &one, sizeof one);
        }
    }
    g->held = r;
    FrameBuffer *b = r->buffers().begin()->second;
    const FrameMetadata &md = b->metadata();
    const Mapping &m = g->maps[b];
    out->data = static_cast<const uint8_t *>(m.addr);
    out->bytesused = md.planes().empty() ? 0 : md.planes()[0].bytesused;
    if (out->bytesused > m.len) out->bytesused = 0;  // a lying driver: treat as failed
    out->width = g->w;
    out->height = g->h;
    out->stride = g->stride;
    out->timestamp_ns = md.timestamp;
    out->sequence = md.sequence;
    out->ok = md.status == FrameMetadata::FrameSuccess && r->status() == Request::RequestComplete;
    return 1;
}

extern "C" void lcg_stop(lcg *g)
{
    if (!g->running) return;
    g->running = false;
    g->cam->stop();  // completes every queued request as cancelled
    g->cam->requestCompleted.disconnect(g, &lcg::completed);
    std::lock_guard<std::mutex> lk(g->mu);
    g->done.clear();
    g->held = nullptr;
}

extern "C" void lcg_close(lcg *g)
{
    if (!g) return;
    lcg_stop(g);
    g->requests.clear();
    for (const Mapping &m : g->mmaps) munmap(m.addr, m.len);
    g->mmaps.clear();
    g->maps.clear();
    if (g->alloc && g->stream) g->alloc->free(g->stream);
    g->alloc.reset();
    g->config.reset();
    if (g->acquired) g->cam->release();
    g->cam.reset();
    if (g->efd >= 0) close(g->efd);
    if (g->cm) cm_put();
    delete g;
}
