// Bindings of the camera-ray march (for the debug overlays): a ray's majorant pieces and the steps
// the renderer's own march_camera_ray takes along it, so Python lays out the very steps pcb/pcbex and
// direct take instead of re-deriving their rule.
#include <cmath>
#include <cstdint>
#include <vector>

#include "common.h"
#include "lvox/integrators/camera_march.h"
#include "lvox/rng.h"
#include "lvox/scene.h"

namespace lvox::bindings {

namespace {

Ray unit_ray(const std::vector<float> &origin, const std::vector<float> &direction) {
    Vec3f o = to_vec3(origin, "origin"), d = to_vec3(direction, "direction");
    const float len = length(d);
    if (!(len > 0.0f) || !std::isfinite(len)) throw py::value_error("direction must be a finite non-zero vector");
    return Ray{o, d / len};
}

}  // namespace

void bind_march(py::module_ &m) {
    auto scene = py::reinterpret_borrow<py::class_<Scene, std::shared_ptr<Scene>>>(m.attr("Scene"));
    scene
        .def(
            "majorant_pieces",
            [](const Scene &s, const std::vector<float> &origin, const std::vector<float> &direction, float tmax) {
                if (!s.built()) throw py::value_error("build() the scene first");
                Ray r = unit_ray(origin, direction);
                std::vector<MediumRay> rays;
                std::vector<MajorantPiece> pieces;
                s.medium_rays(r, rays);
                if (!rays.empty()) s.majorant_pieces(rays, 0.0f, tmax, pieces);
                std::vector<float> out;
                out.reserve(3 * pieces.size());
                for (const MajorantPiece &p : pieces) out.insert(out.end(), {p.t0, p.t1, p.sigma_maj});
                return vector_to_array(std::move(out), {py::ssize_t(pieces.size()), 3});
            },
            py::arg("origin"), py::arg("direction"), py::arg("tmax") = kInfinity,
            "The (K, 3) pieces (t0, t1, sigma_maj) of constant majorant of a ray (direction normalized) in "
            "[0, tmax], as the camera march steps them (Scene::majorant_pieces).")
        .def(
            "camera_march",
            [](const Scene &s, const std::vector<float> &origin, const std::vector<float> &direction, float tmax,
               float step_voxels, float optical_step, float jitter, float min_transmittance, uint64_t seed) {
                if (!s.built()) throw py::value_error("build() the scene first");
                if (!(step_voxels > 0.0f)) throw py::value_error("step_size must be > 0");
                if (!(optical_step >= 0.0f)) throw py::value_error("optical_step must be >= 0");
                if (!(jitter >= 0.0f && jitter < 1.0f)) throw py::value_error("jitter must be in [0, 1)");
                Ray r = unit_ray(origin, direction);
                std::vector<MediumRay> rays;
                std::vector<MajorantPiece> pieces;
                s.medium_rays(r, rays);
                if (!rays.empty()) s.majorant_pieces(rays, 0.0f, tmax, pieces);
                const float step = step_voxels * s.min_voxel_size();  // as pcb/pcbex/direct scale it
                // The steps of each piece (all of them, lit or not): what march_camera_ray loops over.
                std::vector<float> all_start, all_dt, all_maj;
                for (const MajorantPiece &p : pieces) {
                    const float len = p.t1 - p.t0;
                    const int n = march_steps(len, step, p.sigma_maj, optical_step);
                    const float dt = len / float(n);
                    for (int k = 0; k < n; ++k) {
                        all_start.push_back(p.t0 + float(k) * dt);
                        all_dt.push_back(dt);
                        all_maj.push_back(p.sigma_maj);
                    }
                }
                // The renderer's march itself, recording every step it lights (sigma_t > 0).
                std::vector<float> t_step, t, dt, sigma_t, albedo, T_before, weight, wmax;
                PCG32 rng(seed, 0);
                RayCounters counters;
                PixelSample px;
                CameraMarch march;
                march_camera_ray(s, rays, pieces, step, optical_step, jitter, min_transmittance, true, rng, counters,
                                 px, march,
                                 [&](float ts, float tt, float d, const MediumSample &ms, const RGB &T, const RGB &w,
                                     float wm) {
                                     t_step.push_back(ts);
                                     t.push_back(tt);
                                     dt.push_back(d);
                                     for (int c = 0; c < 3; ++c) {
                                         sigma_t.push_back(ms.sigma_t[c]);
                                         albedo.push_back(ms.albedo[c]);
                                         T_before.push_back(T[c]);
                                         weight.push_back(w[c]);
                                     }
                                     wmax.push_back(wm);
                                 });
                const py::ssize_t n = py::ssize_t(t.size()), na = py::ssize_t(all_start.size());
                std::vector<float> pc;
                for (const MajorantPiece &p : pieces) pc.insert(pc.end(), {p.t0, p.t1, p.sigma_maj});
                py::dict out;
                out["step"] = step;
                out["pieces"] = vector_to_array(std::move(pc), {py::ssize_t(pieces.size()), 3});
                out["all_t_start"] = vector_to_array(std::move(all_start), {na});
                out["all_dt"] = vector_to_array(std::move(all_dt), {na});
                out["all_sigma_maj"] = vector_to_array(std::move(all_maj), {na});
                out["steps_taken"] = counters.medium_steps;
                out["t_start"] = vector_to_array(std::move(t_step), {n});
                out["t"] = vector_to_array(std::move(t), {n});
                out["dt"] = vector_to_array(std::move(dt), {n});
                out["sigma_t"] = vector_to_array(std::move(sigma_t), {n, 3});
                out["albedo"] = vector_to_array(std::move(albedo), {n, 3});
                out["T_before"] = vector_to_array(std::move(T_before), {n, 3});
                out["weight"] = vector_to_array(std::move(weight), {n, 3});
                out["wmax"] = vector_to_array(std::move(wmax), {n});
                out["T_end"] = py::make_tuple(march.T.x, march.T.y, march.T.z);
                out["depth"] = march.depth_set ? py::object(py::float_(march.depth)) : py::object(py::none());
                return out;
            },
            py::arg("origin"), py::arg("direction"), py::arg("tmax") = kInfinity, py::arg("step_size") = 0.5f,
            py::arg("optical_step") = 2.0f, py::arg("jitter") = 0.5f, py::arg("min_transmittance") = 0.0f,
            py::arg("seed") = 0,
            "The camera march of pcb/pcbex/direct (march_camera_ray) along a ray (direction normalized) up to tmax, "
            "step by step: step_size in voxels of the smallest voxel, optical_step of the majorant (0: by length), "
            "one jitter in [0, 1) for the ray, Russian roulette under min_transmittance (0: never; it draws from "
            "a PCG32 of seed). Returns a dict: step (world units), pieces (K, 3: t0, t1, sigma_maj), all_t_start / "
            "all_dt / all_sigma_maj (every step of every piece), steps_taken (the steps the march took), and per "
            "step it lit (sigma_t > 0): t_start, t (its sample point), dt, sigma_t, albedo, T_before (the "
            "transmittance to the step's start), weight (T_before (1 - exp(-sigma_t dt))), wmax "
            "(max(weight * albedo)); T_end and depth (where max(T) first fell under 1/2, at the step's start; "
            "None if it did not).");
}

}  // namespace lvox::bindings
