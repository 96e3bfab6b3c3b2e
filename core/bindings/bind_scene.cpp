// Bindings for scene construction: materials, meshes, lights (the environment light too), media, camera.
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "common.h"
#include "released_gil.h"
#include "lvox/environment_light.h"
#include "lvox/rng.h"
#include "lvox/scene.h"
#include "lvox/volume_tracking.h"

namespace lvox::bindings {

namespace {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;

TransferFunction make_transfer_function(const FloatArray &opacity, const FloatArray &color, float density_scale,
                                        int lut_size, const std::vector<float> &extinction_color) {
    if (opacity.ndim() != 2 || opacity.shape(1) != 2) throw py::value_error("opacity must be an (N, 2) array of (hu, opacity)");
    if (color.ndim() != 2 || color.shape(1) != 4) throw py::value_error("color must be an (M, 4) array of (hu, r, g, b)");
    std::vector<OpacityPoint> op;
    std::vector<ColorPoint> cp;
    auto o = opacity.unchecked<2>();
    auto c = color.unchecked<2>();
    for (py::ssize_t i = 0; i < o.shape(0); ++i) op.push_back({o(i, 0), o(i, 1)});
    for (py::ssize_t i = 0; i < c.shape(0); ++i) cp.push_back({c(i, 0), {c(i, 1), c(i, 2), c(i, 3)}});
    try {
        return TransferFunction(std::move(op), std::move(cp), density_scale, lut_size,
                                to_vec3(extinction_color, "extinction_color"));
    } catch (const std::invalid_argument &e) {
        throw py::value_error(e.what());
    }
}

// Keeps a numpy array alive for as long as the core grid points into it (no copy of the scan).
std::shared_ptr<const void> keep_alive(py::array array) {
    auto *holder = new py::object(std::move(array));
    return std::shared_ptr<const void>(holder, [](const void *p) {
        py::gil_scoped_acquire gil;
        delete static_cast<const py::object *>(p);
    });
}

py::dict scene_stats(const Scene &s) {
    const SceneStats &st = s.stats();
    py::dict d;
    d["triangles"] = st.triangles;
    d["emissive_triangles"] = st.emissive_triangles;
    d["degenerate_triangles_skipped"] = st.degenerate_triangles_skipped;
    d["bvh_nodes"] = st.bvh_nodes;
    d["bvh_bytes"] = st.bvh_bytes;
    d["triangle_bytes"] = st.triangle_bytes;
    d["media"] = st.media;
    d["voxel_bytes"] = st.voxel_bytes;
    d["majorant_bytes"] = st.majorant_bytes;
    d["majorant_blocks"] = st.majorant_blocks;
    d["majorant_empty_blocks"] = st.majorant_empty_blocks;
    d["build_seconds"] = st.build_seconds;
    return d;
}

template <typename F>
auto invalid_as_value_error(F &&f) -> decltype(f()) {
    try {
        return f();
    } catch (const std::invalid_argument &e) {
        throw py::value_error(e.what());
    }
}

// ---- The environment light: numpy in, numpy out; every bad input a ValueError naming it.
std::shared_ptr<EnvironmentLight> make_environment_light(const FloatArray &texels,
                                                         const py::array_t<double, py::array::c_style | py::array::forcecast> &world_from_local,
                                                         const std::vector<float> &scale) {
    if (texels.ndim() != 3 || texels.shape(2) != 3)
        throw py::value_error("environment texels must be an (H, W, 3) array of linear RGB radiance");
    if (texels.shape(0) < 1 || texels.shape(1) < 1)
        throw py::value_error("environment texels must have height and width >= 1, got height " +
                              std::to_string(texels.shape(0)) + ", width " + std::to_string(texels.shape(1)));
    if (texels.shape(0) > (1 << 20) || texels.shape(1) > (1 << 20))
        throw py::value_error("environment texels are larger than 2^20 texels on a side");
    if (world_from_local.ndim() != 2 || world_from_local.shape(0) != 3 || world_from_local.shape(1) != 3)
        throw py::value_error("environment world_from_local must be a 3x3 rotation matrix");
    const int height = int(texels.shape(0)), width = int(texels.shape(1));
    std::vector<RGB> t(size_t(width) * height);
    const float *src = texels.data();
    for (size_t i = 0; i < t.size(); ++i) t[i] = RGB(src[3 * i], src[3 * i + 1], src[3 * i + 2]);
    std::array<float, 9> R;
    auto r = world_from_local.unchecked<2>();
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) R[3 * i + j] = float(r(i, j));
    const RGB sc = to_vec3(scale, "environment scale");
    return invalid_as_value_error([&] {
        ReleasedGil release;  // building the distribution of a large map takes a moment
        return std::make_shared<EnvironmentLight>(width, height, std::move(t), R, sc);
    });
}

// Directions from an (N, 3) array, any length but zero. Not normalised here: the light's lookups do
// not depend on the length, so a direction sample() returned evaluates to exactly its L and pdf.
std::vector<Vec3f> directions(const Points &dirs) {
    check_points(dirs, "dirs");
    const size_t n = size_t(dirs.shape(0));
    std::vector<Vec3f> out(n);
    const float *d = dirs.data();
    for (size_t i = 0; i < n; ++i) {
        Vec3f v(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
        float len = length(v);
        if (!is_finite(v) || !(len > 0.0f) || !std::isfinite(len))
            throw py::value_error("dirs row " + std::to_string(i) + " must be a finite non-zero direction");
        out[i] = v;
    }
    return out;
}

// A CT volume classified by its transfer function, with its majorant grid: built once, held by any
// number of scenes (a camera-only change assembles a new scene around the same medium).
struct MediumHandle {
    std::shared_ptr<const GridMedium> medium;
};

MediumHandle make_medium(py::array voxels, std::shared_ptr<TransferFunction> tf,
                         const py::array_t<double, py::array::c_style | py::array::forcecast> &world_from_voxel,
                         float phase_g, int majorant_block, const std::vector<std::array<float, 4>> &clip,
                         const py::object &albedo) {
    if (voxels.ndim() != 3) throw py::value_error("voxels must be a 3D array (nz, ny, nx)");
    std::vector<ClipPlane> planes;
    for (const auto &c : clip) planes.push_back({Vec3f(c[0], c[1], c[2]), c[3]});
    VoxelType type;
    if (py::isinstance<py::array_t<int16_t>>(voxels)) type = VoxelType::Int16;
    else if (py::isinstance<py::array_t<float>>(voxels)) type = VoxelType::Float32;
    else throw py::value_error("voxels must be int16 or float32");
    if (!(voxels.flags() & py::array::c_style)) throw py::value_error("voxels must be C-contiguous");
    int nz = int(voxels.shape(0)), ny = int(voxels.shape(1)), nx = int(voxels.shape(2));
    Transform t = to_transform(world_from_voxel, "world_from_voxel");
    AlbedoGrid albedo_grid;
    if (!albedo.is_none()) {
        // float32, C order: other types are converted (a copy), float32 C arrays referenced.
        auto a = FloatArray::ensure(albedo);
        if (!a) throw py::value_error("albedo must be a float array of shape (nz, ny, nx, 3)");
        if (a.ndim() != 4 || a.shape(3) != 3 || a.shape(0) != nz || a.shape(1) != ny || a.shape(2) != nx) {
            std::string got = "(";
            for (py::ssize_t d = 0; d < a.ndim(); ++d) got += (d ? ", " : "") + std::to_string(a.shape(d));
            throw py::value_error("albedo must have shape (nz, ny, nx, 3) = (" + std::to_string(nz) + ", " +
                                  std::to_string(ny) + ", " + std::to_string(nx) + ", 3), the voxels' "
                                  "dimensions, got " + got + (a.ndim() == 1 ? ",)" : ")"));
        }
        albedo_grid.data = a.data();
        albedo_grid.nx = nx, albedo_grid.ny = ny, albedo_grid.nz = nz;
        albedo_grid.owner = keep_alive(a);
    }
    const void *data = voxels.data();
    auto owner = keep_alive(voxels);
    return invalid_as_value_error([&] {
        VoxelGrid grid(type, data, nx, ny, nz, owner);
        ReleasedGil release;
        return MediumHandle{std::make_shared<GridMedium>(std::move(grid), *tf, t, phase_g, majorant_block, planes,
                                                         std::move(albedo_grid))};
    });
}

// Adds a medium to a scene; returns its index.
size_t add_medium(Scene &s, const MediumHandle &h) {
    return invalid_as_value_error([&] {
        s.add_medium(h.medium);
        return s.media().size() - 1;
    });
}

void bind_environment_light(py::module_ &m) {
    py::class_<EnvironmentLight, std::shared_ptr<EnvironmentLight>>(
        m, "EnvironmentLight",
        "Radiance from every direction, from a lat-long map of linear RGB radiance (H, W, 3; top row first) "
        "times `scale`, rotated by `world_from_local` (3x3). Mitsuba 3's `envmap` convention: in the local "
        "frame d = (sin phi sin theta, cos theta, -cos phi sin theta), u = phi / 2pi, v = theta / pi; bilinear, "
        "texel-centred and periodic in phi, align-corners in theta (row 0 is +Y). Importance sampled.")
        .def(py::init(&make_environment_light), py::arg("texels"), py::arg("world_from_local"), py::arg("scale"))
        .def(
            "eval",
            [](const EnvironmentLight &env, const Points &dirs) {
                std::vector<Vec3f> d = directions(dirs);
                std::vector<float> out(3 * d.size());
                {
                    ReleasedGil release;
                    for (size_t i = 0; i < d.size(); ++i) {
                        RGB L = env.Le(d[i]);
                        out[3 * i] = L.x;
                        out[3 * i + 1] = L.y;
                        out[3 * i + 2] = L.z;
                    }
                }
                return vector_to_array(std::move(out), {py::ssize_t(d.size()), 3});
            },
            py::arg("dirs"), "Le (N, 3) float32 arriving from each world direction in dirs (N, 3) (toward the sky).")
        .def(
            "sample",
            [](const EnvironmentLight &env, const py::array_t<float, py::array::c_style | py::array::forcecast> &u) {
                if (u.ndim() != 2 || u.shape(1) != 2) throw py::value_error("u must be an (N, 2) array");
                const size_t n = size_t(u.shape(0));
                const float *uv = u.data();
                for (size_t i = 0; i < 2 * n; ++i)
                    if (!(uv[i] >= 0.0f && uv[i] <= 1.0f))
                        throw py::value_error("u row " + std::to_string(i / 2) + " must be in [0, 1]");
                std::vector<float> dirs(3 * n), L(3 * n), pdf(n);
                {
                    ReleasedGil release;
                    for (size_t i = 0; i < n; ++i) {
                        LightSample ls = env.sample(uv[2 * i], uv[2 * i + 1], 1.0f);
                        for (int c = 0; c < 3; ++c) {
                            dirs[3 * i + c] = ls.wi[c];
                            L[3 * i + c] = ls.L[c];
                        }
                        pdf[i] = ls.pdf;
                    }
                }
                return py::make_tuple(vector_to_array(std::move(dirs), {py::ssize_t(n), 3}),
                                      vector_to_array(std::move(L), {py::ssize_t(n), 3}),
                                      vector_to_array(std::move(pdf), {py::ssize_t(n)}));
            },
            py::arg("u"),
            "Importance-sampled directions for u (N, 2) in [0, 1): (dirs (N, 3), L (N, 3), solid-angle pdf (N,)); "
            "pdf 0 (a black map) marks no sample.")
        .def(
            "pdf",
            [](const EnvironmentLight &env, const Points &dirs) {
                std::vector<Vec3f> d = directions(dirs);
                std::vector<float> out(d.size());
                {
                    ReleasedGil release;
                    for (size_t i = 0; i < d.size(); ++i) out[i] = env.pdf(d[i]);
                }
                return vector_to_array(std::move(out), {py::ssize_t(d.size())});
            },
            py::arg("dirs"), "The solid-angle density (N,) of sample() at each world direction in dirs (N, 3).")
        .def_property_readonly("width", &EnvironmentLight::width)
        .def_property_readonly("height", &EnvironmentLight::height)
        .def_property_readonly("black", &EnvironmentLight::black, "True when the map (times scale) is black everywhere.");
}

}  // namespace

void bind_scene(py::module_ &m) {
    bind_environment_light(m);
    py::class_<TransferFunction, std::shared_ptr<TransferFunction>>(
        m, "TransferFunction", "HU -> (sigma_t [1/mm], RGB albedo), piecewise linear, baked into a lookup table.")
        .def(py::init(&make_transfer_function), py::arg("opacity"), py::arg("color"), py::arg("density_scale"),
             py::arg("lut_size") = 4096, py::arg("extinction_color") = std::vector<float>{1, 1, 1})
        .def(
            "evaluate",
            [](const TransferFunction &tf, const FloatArray &hu, bool exact) {
                size_t n = size_t(hu.size());
                std::vector<float> sigma(n), albedo(3 * n);
                const float *h = hu.data();
                for (size_t i = 0; i < n; ++i) {
                    TFSample s = exact ? tf.evaluate_exact(h[i]) : tf.evaluate(h[i]);
                    sigma[i] = s.sigma_t;
                    albedo[3 * i] = s.albedo.x;
                    albedo[3 * i + 1] = s.albedo.y;
                    albedo[3 * i + 2] = s.albedo.z;
                }
                return py::make_tuple(vector_to_array(std::move(sigma), {py::ssize_t(n)}),
                                      vector_to_array(std::move(albedo), {py::ssize_t(n), 3}));
            },
            py::arg("hu"), py::arg("exact") = false,
            "(gray sigma_t, albedo) at each HU value; the table by default, the exact curves with exact=True. "
            "A medium's extinction per channel is this times extinction_color.")
        .def_property_readonly("extinction_color", [](const TransferFunction &tf) {
            const RGB &c = tf.extinction_color();
            return std::vector<float>{c.x, c.y, c.z};
        })
        .def("max_sigma_t", &TransferFunction::max_sigma_t, py::arg("hu0"), py::arg("hu1"),
             "Upper bound of sigma_t over [hu0, hu1] (what the majorant grid uses).");

    py::class_<MediumHandle>(m, "Medium",
                             "A CT volume as a medium: the array is referenced, not copied, and the majorant grid is "
                             "built from it now (do not change the array afterwards). `clip`: world half-spaces (nx, ny, "
                             "nz, d) keeping n . x <= d; the medium is empty outside their intersection. `albedo`: an "
                             "optional (nz, ny, nx, 3) array of per-voxel RGB albedo in [0, 1], interpolated like the "
                             "voxels, in place of the transfer function's albedo (sigma_t still comes from the transfer "
                             "function). Scenes hold it by reference: one medium can be added to several scenes.")
        .def(py::init(&make_medium), py::arg("voxels"), py::arg("transfer_function").none(false),
             py::arg("world_from_voxel"), py::arg("phase_g") = 0.0f, py::arg("majorant_block") = 8,
             py::arg("clip") = std::vector<std::array<float, 4>>{}, py::arg("albedo") = py::none())
        .def(
            "with_transfer_function",
            [](const MediumHandle &h, std::shared_ptr<TransferFunction> tf) {
                ReleasedGil release;
                return MediumHandle{h.medium->with_transfer_function(*tf)};
            },
            py::arg("transfer_function").none(false),
            "The same voxels, placement, phase g and clip under another transfer function; the majorant grid is "
            "shared when the extinction is the same (a colour-only edit), else built anew.");

    py::class_<Scene, std::shared_ptr<Scene>>(m, "Scene", "A scene as the core renders it.")
        .def(py::init<>())
        .def(
            "add_material",
            [](Scene &s, const std::vector<float> &albedo, const std::vector<float> &emission) {
                return invalid_as_value_error(
                    [&] { return s.add_material({to_vec3(albedo, "albedo"), to_vec3(emission, "emission")}); });
            },
            py::arg("albedo"), py::arg("emission") = std::vector<float>{0, 0, 0})
        .def(
            "add_mesh",
            [](Scene &s, const Points &vertices, py::array_t<int32_t, py::array::c_style | py::array::forcecast> faces,
               uint32_t material, const py::array_t<double, py::array::c_style | py::array::forcecast> &transform) {
                check_points(vertices, "vertices");
                if (faces.ndim() != 2 || faces.shape(1) != 3) throw py::value_error("faces must be an (M, 3) array");
                Transform t = to_transform(transform, "world_from_object");
                return invalid_as_value_error([&] {
                    return s.add_mesh(vertices.data(), size_t(vertices.shape(0)), faces.data(), size_t(faces.shape(0)),
                                      material, t);
                });
            },
            py::arg("vertices"), py::arg("faces"), py::arg("material"), py::arg("world_from_object"),
            "Adds triangles; returns how many were kept (degenerate ones are skipped and counted).")
        .def(
            "add_quad_light",
            [](Scene &s, const std::vector<float> &corner, const std::vector<float> &u, const std::vector<float> &v,
               const std::vector<float> &radiance) {
                invalid_as_value_error([&] {
                    s.add_quad_light(to_vec3(corner, "corner"), to_vec3(u, "edge_u"), to_vec3(v, "edge_v"),
                                     to_vec3(radiance, "radiance"));
                    return 0;
                });
            },
            py::arg("corner"), py::arg("edge_u"), py::arg("edge_v"), py::arg("radiance"))
        .def(
            "add_point_light",
            [](Scene &s, const std::vector<float> &position, const std::vector<float> &intensity) {
                DeltaLight l;
                l.type = DeltaLightType::Point;
                l.position = to_vec3(position, "position");
                l.intensity = to_vec3(intensity, "intensity");
                invalid_as_value_error([&] { s.add_delta_light(l); return 0; });
            },
            py::arg("position"), py::arg("intensity"))
        .def(
            "add_spot_light",
            [](Scene &s, const std::vector<float> &position, const std::vector<float> &direction,
               const std::vector<float> &intensity, float cone_angle_deg, float falloff_start_deg) {
                if (!(cone_angle_deg > 0 && cone_angle_deg <= 180)) throw py::value_error("cone_angle must be in (0, 180]");
                if (!(falloff_start_deg >= 0 && falloff_start_deg <= cone_angle_deg))
                    throw py::value_error("falloff_start must be in [0, cone_angle]");
                DeltaLight l;
                l.type = DeltaLightType::Spot;
                l.position = to_vec3(position, "position");
                l.direction = to_vec3(direction, "direction");
                l.intensity = to_vec3(intensity, "intensity");
                l.cos_cone = std::cos(cone_angle_deg * kPi / 180.0f);
                l.cos_falloff = std::cos(falloff_start_deg * kPi / 180.0f);
                invalid_as_value_error([&] { s.add_delta_light(l); return 0; });
            },
            py::arg("position"), py::arg("direction"), py::arg("intensity"), py::arg("cone_angle"),
            py::arg("falloff_start"))
        .def(
            "add_directional_light",
            [](Scene &s, const std::vector<float> &direction, const std::vector<float> &irradiance) {
                DeltaLight l;
                l.type = DeltaLightType::Directional;
                l.direction = to_vec3(direction, "direction");
                l.intensity = to_vec3(irradiance, "irradiance");
                invalid_as_value_error([&] { s.add_delta_light(l); return 0; });
            },
            py::arg("direction"), py::arg("irradiance"))
        .def(
            "add_medium",
            [](Scene &s, py::array voxels, std::shared_ptr<TransferFunction> tf,
               const py::array_t<double, py::array::c_style | py::array::forcecast> &world_from_voxel, float phase_g,
               int majorant_block, const std::vector<std::array<float, 4>> &clip, const py::object &albedo) {
                return add_medium(s, make_medium(std::move(voxels), std::move(tf), world_from_voxel, phase_g,
                                                 majorant_block, clip, albedo));
            },
            py::arg("voxels"), py::arg("transfer_function").none(false), py::arg("world_from_voxel"),
            py::arg("phase_g") = 0.0f, py::arg("majorant_block") = 8, py::arg("clip") = std::vector<std::array<float, 4>>{},
            py::arg("albedo") = py::none(),
            "Adds a CT volume as a medium and returns its index: add_medium(Medium(...)) in one call (see Medium).")
        .def(
            "add_medium",
            [](Scene &s, const MediumHandle &h) { return add_medium(s, h); },
            py::arg("medium"),
            "Adds a medium built before (other scenes may hold it too) and returns its index.")
        .def(
            "set_camera",
            [](Scene &s, const std::vector<float> &position, const std::vector<float> &look_at,
               const std::vector<float> &up, float fov_y) {
                invalid_as_value_error([&] {
                    s.set_camera(PinholeCamera(to_vec3(position, "position"), to_vec3(look_at, "look_at"),
                                               to_vec3(up, "up"), fov_y));
                    return 0;
                });
            },
            py::arg("position"), py::arg("look_at"), py::arg("up"), py::arg("fov_y"))
        .def(
            "set_background",
            [](Scene &s, const std::vector<float> &rgb) { s.set_background(to_vec3(rgb, "background")); },
            py::arg("radiance"))
        .def(
            "set_environment",
            [](Scene &s, std::shared_ptr<EnvironmentLight> env, bool visible) {
                s.set_environment(std::move(env), visible);
            },
            py::arg("env").none(false), py::arg("visible") = true,
            "Lights the scene with an environment light; rays that leave the scene see it instead of the background "
            "(camera rays see the background when visible is false).")
        .def(
            "build", [](Scene &s) { ReleasedGil release; s.build(); },
            "Builds the BVH and the emitter distribution.")
        .def_property_readonly("stats", &scene_stats)
        .def(
            "content_hash",
            [](const Scene &s) {
                if (!s.built()) throw py::value_error("build() the scene first");
                return s.content_hash();
            },
            "A 64-bit hash of the scene's content without the camera (what a point cloud is made from).")
        .def(
            "extinction_hash",
            [](const Scene &s) {
                if (!s.built()) throw py::value_error("build() the scene first");
                return s.extinction_hash();
            },
            "content_hash without the media's albedo: what a colour-only transfer-function edit keeps.")
        .def(
            "medium_majorant",
            [](const Scene &s, size_t index) {
                if (index >= s.media().size()) throw py::index_error("no medium with that index");
                const MajorantGrid &g = s.media()[index]->majorant();
                std::vector<float> values(size_t(g.bx()) * g.by() * g.bz());
                for (int k = 0; k < g.bz(); ++k)
                    for (int j = 0; j < g.by(); ++j)
                        for (int i = 0; i < g.bx(); ++i) values[(size_t(k) * g.by() + j) * g.bx() + i] = g.at(i, j, k);
                return vector_to_array(std::move(values), {g.bz(), g.by(), g.bx()});
            },
            py::arg("index"), "The majorant grid of one medium, shape (bz, by, bx), in 1/mm.")
        .def(
            "active_segments",
            [](const Scene &s, const std::vector<float> &origin, const std::vector<float> &direction, float tmax) {
                std::vector<MediumRay> rays;
                std::vector<ActiveSegment> segs;
                Ray r{to_vec3(origin, "origin"), to_vec3(direction, "direction")};
                s.medium_rays(r, rays);
                s.active_segments(rays, 0.0f, tmax, segs);
                py::list out;
                for (auto &sg : segs) out.append(py::make_tuple(sg.t0, sg.t1));
                return out;
            },
            py::arg("origin"), py::arg("direction"), py::arg("tmax") = kInfinity,
            "The (t0, t1) pieces of a ray where some medium may have sigma_t > 0.")
        .def(
            "intersect",
            [](const Scene &s, const Points &origins, const Points &directions) {
                check_points(origins, "origins");
                check_points(directions, "directions");
                size_t n = size_t(origins.shape(0));
                std::vector<float> t(n);
                std::vector<int64_t> mat(n);
                auto o = origins.unchecked<2>();
                auto d = directions.unchecked<2>();
                for (size_t i = 0; i < n; ++i) {
                    SurfaceInteraction si = s.intersect(Ray{{o(i, 0), o(i, 1), o(i, 2)}, {d(i, 0), d(i, 1), d(i, 2)}});
                    t[i] = si.valid() ? si.t : kInfinity;
                    mat[i] = si.valid() ? int64_t(si.material) : -1;
                }
                return py::make_tuple(vector_to_array(std::move(t), {py::ssize_t(n)}),
                                      vector_to_array(std::move(mat), {py::ssize_t(n)}));
            },
            py::arg("origins"), py::arg("directions"), "Closest surface hits: (t, material index or -1).")
        .def(
            "transmittance",
            [](const Scene &s, const Points &p0, const Points &p1, float step_voxels, py::object jitter) {
                check_points(p0, "p0");
                check_points(p1, "p1");
                if (p0.shape(0) != p1.shape(0)) throw py::value_error("p0 and p1 differ in length");
                if (!s.built()) throw py::value_error("build() the scene first");
                size_t n = size_t(p0.shape(0));
                std::vector<float> tr(3 * n);
                auto a = p0.unchecked<2>();
                auto b = p1.unchecked<2>();
                float j = jitter.is_none() ? 0.5f : jitter.cast<float>();
                float step = step_voxels * s.min_voxel_size();
                {
                    ReleasedGil release;
                    for (size_t i = 0; i < n; ++i) {
                        RGB t = s.medium_transmittance({a(i, 0), a(i, 1), a(i, 2)}, {b(i, 0), b(i, 1), b(i, 2)},
                                                       step, j, 0.0f);
                        tr[3 * i] = t.x;
                        tr[3 * i + 1] = t.y;
                        tr[3 * i + 2] = t.z;
                    }
                }
                return vector_to_array(std::move(tr), {py::ssize_t(n), 3});
            },
            py::arg("p0"), py::arg("p1"), py::arg("step") = 1.0f, py::arg("jitter") = py::none(),
            "RGB transmittance (N, 3) through the media between point pairs, ray marched as the direct "
            "integrator's shadow rays are (step in voxels, jitter in [0, 1)).")
        .def(
            "transmittance_estimate",
            [](const Scene &s, const Points &p0, const Points &p1, const std::string &method, int samples,
               uint64_t seed) {
                check_points(p0, "p0");
                check_points(p1, "p1");
                if (p0.shape(0) != p1.shape(0)) throw py::value_error("p0 and p1 differ in length");
                if (!s.built()) throw py::value_error("build() the scene first");
                if (method != "ratio" && method != "delta")
                    throw py::value_error("method must be 'ratio' or 'delta', got '" + method + "'");
                if (samples < 2) throw py::value_error("samples must be >= 2");
                size_t n = size_t(p0.shape(0));
                std::vector<float> mean(3 * n), stderr_(3 * n);
                auto a = p0.unchecked<2>();
                auto b = p1.unchecked<2>();
                {
                    ReleasedGil release;
                    RayCounters counters;
                    for (size_t i = 0; i < n; ++i) {
                        Vec3f o(a(i, 0), a(i, 1), a(i, 2)), e(b(i, 0), b(i, 1), b(i, 2));
                        float dist = length(e - o);
                        Ray ray{o, dist > 0.0f ? (e - o) / dist : Vec3f(0, 0, 1)};
                        PCG32 rng = pixel_rng(seed, i);
                        double sum[3] = {0, 0, 0}, sum2[3] = {0, 0, 0};
                        for (int k = 0; k < samples; ++k) {
                            RGB t = method == "ratio" ? ratio_tracking_transmittance(s, ray, dist, rng, counters)
                                                      : delta_tracking_transmittance(s, ray, dist, rng, counters);
                            for (int c = 0; c < 3; ++c) { sum[c] += t[c]; sum2[c] += double(t[c]) * t[c]; }
                        }
                        for (int c = 0; c < 3; ++c) {
                            double m = sum[c] / samples;
                            double var = std::max(0.0, (sum2[c] - m * sum[c]) / (samples - 1));
                            mean[3 * i + c] = float(m);
                            stderr_[3 * i + c] = float(std::sqrt(var / samples));
                        }
                    }
                }
                return py::make_tuple(vector_to_array(std::move(mean), {py::ssize_t(n), 3}),
                                      vector_to_array(std::move(stderr_), {py::ssize_t(n), 3}));
            },
            py::arg("p0"), py::arg("p1"), py::arg("method") = "ratio", py::arg("samples") = 64, py::arg("seed") = 0,
            "Monte Carlo transmittance between point pairs by ratio or delta tracking (what `mc` uses): "
            "(mean (N, 3), standard error (N, 3)) over `samples` estimates each.");
}

}  // namespace lvox::bindings
