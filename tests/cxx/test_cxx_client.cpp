// libfccmesh from C++17: the public header alone (<fccmesh.h>, extern "C"), linked against the
// shared library. Starts the real fccmeshd on the torus slice scene, reads the whole mesh, and
// checks it against the header's own counts: a closed manifold (every edge in exactly two
// triangles, V - E + F = 0 for the torus) in finite world coordinates.
#include <fccmesh.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

static int fail(const char *what)
{
    std::fprintf(stderr, "test_cxx_client: %s\n", what);
    return 1;
}

int main()
{
    const char *bin = std::getenv("FCCMESH_BIN_DIR");
    if (!bin)
        return fail("FCCMESH_BIN_DIR not set");
    char dir[] = "/tmp/fccmesh-cxx-XXXXXX";
    if (!mkdtemp(dir))
        return fail("mkdtemp");
    std::string sock = std::string(dir) + "/d.sock", daemon = std::string(bin) + "/fccmeshd";
    std::string listen = "unix:" + sock;
    std::vector<std::string> args = {daemon, "--source", "sim:scene=torus,mode=slices,fps=0", "--listen", listen,
                                     "--log-level", "warn"};
    std::vector<char *> argv;
    for (auto &a : args)
        argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid;
    if (posix_spawn(&pid, daemon.c_str(), nullptr, nullptr, argv.data(), environ))
        return fail("cannot start fccmeshd");
    fccmesh_client *c = nullptr;
    fccmesh_options o{};
    o.codings = FCCMESH_CODINGS_ALL;
    o.name = "test_cxx_client";
    int rc = -FCCMESH_E_ADDR;
    for (int i = 0; i < 300 && rc; i++) {   // up to 15 s for the daemon to listen
        rc = fccmesh_connect(listen.c_str(), &o, &c);
        if (rc)
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    int status = 1;
    if (rc) {
        std::fprintf(stderr, "test_cxx_client: connect: %s\n", fccmesh_strerror(rc));
    } else if ((rc = fccmesh_wait_idle(c, 1500, 60000)) != 0) {
        std::fprintf(stderr, "test_cxx_client: wait_idle: %s\n", fccmesh_strerror(rc));
    } else {
        fccmesh_info info;
        fccmesh_get_info(c, &info);
        fccmesh_mesh m;
        if (fccmesh_get_mesh(c, 1, &m) == 0) {
            std::map<std::pair<uint32_t, uint32_t>, int> edges;
            for (size_t t = 0; t < m.nt; t++)
                for (int k = 0; k < 3; k++) {
                    uint32_t a = m.triangles[3 * t + k], b = m.triangles[3 * t + (k + 1) % 3];
                    edges[{a < b ? a : b, a < b ? b : a}]++;
                }
            bool manifold = true;
            for (auto &e : edges)
                manifold = manifold && e.second == 2;
            bool finite = true;
            for (size_t i = 0; i < 3 * m.nv; i++)
                finite = finite && std::isfinite(m.vertices[i]);
            long euler = (long)m.nv - (long)edges.size() + (long)m.nt;
            std::printf("cxx client: %zu vertices, %zu triangles, %zu blocks, method %s, euler %ld\n", m.nv, m.nt,
                        fccmesh_block_count(c), info.method, euler);
            if (m.nt > 1000 && m.nt == fccmesh_triangle_count(c) && m.nv == fccmesh_vertex_count(c) && manifold &&
                finite && euler == 0 && fccmesh_get_state(c) == FCCMESH_LIVE)
                status = 0;
            else
                std::fprintf(stderr, "test_cxx_client: the mesh is not the closed torus the header promises\n");
            fccmesh_mesh_free(&m);
        }
    }
    fccmesh_close(c);
    kill(pid, SIGTERM);
    int ws = 0;
    for (int i = 0; i < 100 && waitpid(pid, &ws, WNOHANG) == 0; i++)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (waitpid(pid, &ws, WNOHANG) == 0) {
        kill(pid, SIGKILL);
        waitpid(pid, &ws, 0);
    }
    unlink(sock.c_str());
    rmdir(dir);
    if (status == 0)
        std::printf("1 passed, 0 failed\n");
    return status;
}
