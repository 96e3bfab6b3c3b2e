// Bindings of the point cloud that `pcb` and `pcbex` build: its surfels, lvoxels and octree nodes as
// numpy arrays (for debug views and tests), and gather rays cast into it.
#include <memory>

#include "common.h"
#include "released_gil.h"
#include "make_integrator.h"
#include "lvox/integrators/pcb.h"
#include "lvox/render.h"

namespace lvox::bindings {

namespace {

// A point cloud built by a pcb/pcbex integrator's preprocessing, kept with its scene.
struct PointCloudHandle {
    std::shared_ptr<const Scene> scene;
    std::shared_ptr<PcbIntegrator> integrator;
    std::vector<std::pair<std::string, double>> phases;
};

PointCloudHandle build_cloud(std::shared_ptr<const Scene> scene, const std::string &name, const py::dict &settings,
                             int width, int height, uint64_t seed, int threads) {
    if (!scene->built()) throw py::value_error("build() the scene before building its point cloud");
    if (width < 1 || height < 1 || width > kMaxFilmSize || height > kMaxFilmSize)
        throw py::value_error("film width and height must be in [1, " + std::to_string(kMaxFilmSize) + "]");
    if (threads < 0 || threads > kMaxThreads)
        throw py::value_error("threads must be in [0, " + std::to_string(kMaxThreads) + "]");
    auto integrator = std::dynamic_pointer_cast<PcbIntegrator>(make_integrator(name, settings));
    if (!integrator) throw py::value_error("integrator '" + name + "' builds no point cloud (pcb and pcbex do)");
    PreprocessContext ctx;
    ctx.width = width;
    ctx.height = height;
    ctx.seed = seed;
    ctx.threads = threads > 0 ? threads : int(std::max(1u, std::thread::hardware_concurrency()));
    PointCloudHandle h{scene, integrator, {}};
    scene->begin_render();
    struct End {
        const Scene *s;
        ~End() { s->end_render(); }
    } end{scene.get()};
    ReleasedGil release;
    h.phases = integrator->preprocess(*scene, ctx);
    return h;
}

template <typename T, typename F>
py::array_t<float> gather_field(const std::vector<T> &items, int width, F &&get) {
    std::vector<float> out(items.size() * size_t(width));
    for (size_t i = 0; i < items.size(); ++i) get(items[i], &out[i * width]);
    if (width == 1) return vector_to_array(std::move(out), {py::ssize_t(items.size())});
    return vector_to_array(std::move(out), {py::ssize_t(items.size()), py::ssize_t(width)});
}

void put3(float *o, const Vec3f &v) {
    o[0] = v.x;
    o[1] = v.y;
    o[2] = v.z;
}

}  // namespace

void bind_pointcloud(py::module_ &m) {
    py::class_<PointCloudHandle>(m, "PointCloud",
                                 "The surfels, lvoxels and octree that pcb/pcbex build for a scene and film.")
        .def(py::init(&build_cloud), py::arg("scene").none(false), py::arg("integrator"),
             py::arg("settings") = py::dict(), py::arg("width") = 320, py::arg("height") = 240, py::arg("seed") = 0,
             py::arg("threads") = 0)
        .def_property_readonly("stats", [](const PointCloudHandle &h) {
            py::dict d, phases;
            for (const auto &p : h.integrator->statistics()) d[py::str(p.first)] = p.second;
            for (const auto &p : h.phases) phases[py::str(p.first)] = p.second;
            d["phase_seconds"] = phases;
            return d;
        })
        .def("surfels", [](const PointCloudHandle &h) {
            const auto &s = h.integrator->surfels();
            py::dict d;
            d["position"] = gather_field(s, 3, [](const Surfel &x, float *o) { put3(o, x.p); });
            d["normal"] = gather_field(s, 3, [](const Surfel &x, float *o) { put3(o, x.n); });
            d["radius"] = gather_field(s, 1, [](const Surfel &x, float *o) { o[0] = x.radius; });
            d["area"] = gather_field(s, 1, [](const Surfel &x, float *o) { o[0] = x.area; });
            d["radiance_front"] = gather_field(s, 3, [](const Surfel &x, float *o) { put3(o, x.L_front); });
            d["radiance_back"] = gather_field(s, 3, [](const Surfel &x, float *o) { put3(o, x.L_back); });
            return d;
        }, "Surfel arrays: position, normal, radius, area, radiance_front, radiance_back.")
        .def("lvoxels", [](const PointCloudHandle &h) {
            const auto &s = h.integrator->lvoxels();
            py::dict d;
            d["center"] = gather_field(s, 3, [](const Lvoxel &x, float *o) { put3(o, x.center); });
            d["half_size"] = gather_field(s, 1, [](const Lvoxel &x, float *o) { o[0] = x.half; });
            d["sigma_t"] = gather_field(s, 3, [](const Lvoxel &x, float *o) { put3(o, x.sigma_t); });
            d["sigma_s"] = gather_field(s, 3, [](const Lvoxel &x, float *o) { put3(o, x.sigma_s); });
            d["light"] = gather_field(s, 3, [](const Lvoxel &x, float *o) { put3(o, x.S); });
            return d;
        }, "Lvoxel arrays: center, half_size, sigma_t, sigma_s, light (cached direct in-scattered radiance).")
        .def("nodes", [](const PointCloudHandle &h) {
            const auto &nodes = h.integrator->octree().nodes();
            // Depth of each node, from the parent links (children are stored after their parent).
            std::vector<float> depth(nodes.size(), 0.0f);
            for (size_t i = 0; i < nodes.size(); ++i)
                if (!nodes[i].leaf)
                    for (uint32_t c = nodes[i].first; c < nodes[i].first + nodes[i].count; ++c) depth[c] = depth[i] + 1;
            py::dict d;
            d["lower"] = gather_field(nodes, 3, [](const OctreeNode &x, float *o) { put3(o, x.bounds.lo); });
            d["upper"] = gather_field(nodes, 3, [](const OctreeNode &x, float *o) { put3(o, x.bounds.hi); });
            d["leaf"] = gather_field(nodes, 1, [](const OctreeNode &x, float *o) { o[0] = float(x.leaf); });
            d["cover_lower"] = gather_field(nodes, 3, [](const OctreeNode &x, float *o) { put3(o, x.cover.lo); });
            d["cover_upper"] = gather_field(nodes, 3, [](const OctreeNode &x, float *o) { put3(o, x.cover.hi); });
            d["area_cube"] = gather_field(nodes, 6, [](const OctreeNode &x, float *o) {
                for (int k = 0; k < 6; ++k) o[k] = x.area_cube[k];
            });
            d["sigma_t"] = gather_field(nodes, 3, [](const OctreeNode &x, float *o) { put3(o, x.sigma_t); });
            d["depth"] = vector_to_array(std::move(depth), {py::ssize_t(nodes.size())});
            return d;
        }, "Octree node arrays: lower, upper (bounds), leaf (0/1), depth, cover_lower/upper (surfel tiles), area_cube, sigma_t.")
        .def(
            "cast",
            [](const PointCloudHandle &h, py::array_t<float, py::array::c_style | py::array::forcecast> origins,
               py::array_t<float, py::array::c_style | py::array::forcecast> directions, float cluster_cut,
               bool near_field, uint64_t seed) {
                if (origins.ndim() != 2 || origins.shape(1) != 3 || directions.ndim() != 2 ||
                    directions.shape(1) != 3 || origins.shape(0) != directions.shape(0))
                    throw py::value_error("origins and directions must be (N, 3) arrays of the same N");
                size_t n = size_t(origins.shape(0));
                std::vector<float> L(3 * n), T(3 * n), Ls(3 * n), t(n);
                auto o = origins.unchecked<2>();
                auto d = directions.unchecked<2>();
                RayCounters counters;
                for (size_t i = 0; i < n; ++i) {
                    Vec3f dir(d(i, 0), d(i, 1), d(i, 2));
                    float len = length(dir);
                    if (!(len > 0.0f)) throw py::value_error("direction " + std::to_string(i) + " is zero");
                    dir = dir / len;
                    Vec3f p(o(i, 0), o(i, 1), o(i, 2));
                    PCG32 rng(seed, i);
                    CloudResult r;
                    if (near_field) {
                        r = h.integrator->cast(*h.scene, p, dir, cluster_cut, h.integrator->near_distance(*h.scene, p), rng,
                                                counters);
                    } else {
                        CloudQuery q;
                        q.cut_solid_angle = cluster_cut;
                        q.lvoxels = h.integrator->with_lvoxels();
                        r = h.integrator->octree().trace(Ray{p, dir}, q, counters);
                    }
                    RGB total = r.L();
                    put3(&L[3 * i], total);
                    put3(&T[3 * i], r.hit_surface ? RGB(0.0f) : r.T);
                    put3(&Ls[3 * i], r.L_surface);
                    t[i] = r.hit_surface ? r.t_surface : std::numeric_limits<float>::infinity();
                }
                py::dict out;
                py::ssize_t sn = py::ssize_t(n);
                out["radiance"] = vector_to_array(std::move(L), {sn, 3});
                out["transmittance"] = vector_to_array(std::move(T), {sn, 3});
                out["surface_radiance"] = vector_to_array(std::move(Ls), {sn, 3});
                out["t_surface"] = vector_to_array(std::move(t), {sn});
                out["cluster_hits"] = counters.cloud_cluster_hits;
                out["leaf_hits"] = counters.cloud_leaf_hits;
                return out;
            },
            py::arg("origins"), py::arg("directions"), py::arg("cluster_cut") = 0.0f, py::arg("near_field") = false,
            py::arg("seed") = 0,
            "Casts gather rays into the cloud: radiance, transmittance (0 when a surface ended the ray), the radiance "
            "of that surface and its distance (inf if none). cluster_cut is a solid angle [sr] (0: leaves only).");
}

}  // namespace lvox::bindings
