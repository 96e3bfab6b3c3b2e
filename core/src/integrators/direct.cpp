#include "lvox/integrators/direct.h"

#include "lvox/integrators/camera_march.h"
#include "lvox/sampling.h"
#include "lvox/volume_tracking.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace lvox {

const SettingTable<DirectSettings> &direct_settings_table() {
    using D = DirectSettings;
    static const SettingTable<D> table = [] {
        SettingTable<D> t;
        t.add("spp", &D::spp, "camera samples per pixel", SettingRange::closed(1, 1 << 20))
            .add("light_samples", &D::light_samples, "area-light samples, and environment sample pairs (one from the map, one from the BSDF or phase), per shading point and camera sample",
                 SettingRange::closed(1, 1024));
        add_march_settings(t);
        return t;
    }();
    return table;
}

void DirectSettings::validate() const { direct_settings_table().check(*this); }

IntegratorInfo direct_integrator_info() {
    return make_integrator_info<DirectSettings>(
        "direct", "direct light only: shadow rays at surfaces, single scattering of direct light in media",
        direct_settings_table(), [](const DirectSettings &s) { return std::make_shared<DirectIntegrator>(s); });
}

DirectIntegrator::DirectIntegrator(const DirectSettings &settings) : settings_(settings) { settings_.validate(); }

RGB DirectIntegrator::shadow_transmittance(const Scene &scene, const Vec3f &p, const Vec3f &wi, float dist,
                                             PCG32 &rng, RayCounters &counters) const {
    counters.shadow_rays++;
    // Surfaces block completely; the emitter itself sits at `dist` and is excluded by the shrink.
    if (scene.occluded(Ray{p, wi}, dist * (1.0f - 1e-4f))) return RGB(0.0f);
    if (!scene.has_media()) return RGB(1.0f);
    if (settings_.shadow_estimator == "ratio") return ratio_tracking_transmittance(scene, Ray{p, wi}, dist, rng, counters);
    size_t steps = 0;
    RGB tr = scene.medium_transmittance(p, p + wi * dist, settings_.shadow_step_size * scene.min_voxel_size(),
                                          rng.next_float(), 1e-4f, &steps, settings_.shadow_optical_step,
                                          rng.next_float());
    counters.shadow_medium_steps += steps;
    return tr;
}

RGB DirectIntegrator::direct_light(const Scene &scene, const Vec3f &p, const Vec3f &n, const Vec3f &wo,
                                   bool is_surface, float g, PCG32 &rng, RayCounters &counters) const {
    RGB L(0.0f);
    // `wo` points from p back toward the viewer; f is the BSDF or phase value for direction wi.
    auto scattering = [&](const Vec3f &wi) -> float {
        if (is_surface) return std::max(0.0f, dot(n, wi)) * kInvPi;
        return phase_hg(dot(wi, -wo), g);
    };

    // Delta lights: one deterministic sample each.
    for (const DeltaLight &light : scene.delta_lights()) {
        LightSample ls = sample_delta_light(light, p, scene.scene_radius());
        if (max_component(ls.L) <= 0.0f) continue;
        float f = scattering(ls.wi);
        if (f <= 0.0f) continue;
        RGB tr = shadow_transmittance(scene, p, ls.wi, ls.dist, rng, counters);
        L += ls.L * tr * f;
    }

    // Area emitters: `light_samples` samples chosen by emitted power.
    const AreaLights &area = scene.area_lights();
    if (!area.empty()) {
        RGB acc(0.0f);
        const int n_samples = settings_.light_samples;
        for (int s = 0; s < n_samples; ++s) {
            double u0 = rng.next_double();
            float u1 = rng.next_float(), u2 = rng.next_float();
            LightSample ls = area.sample(scene.triangles(), scene.materials(), p, u0, u1, u2);
            if (!(ls.pdf > 0.0f)) continue;
            float f = scattering(ls.wi);
            if (f <= 0.0f) continue;
            RGB tr = shadow_transmittance(scene, p, ls.wi, ls.dist, rng, counters);
            acc += ls.L * tr * (f / ls.pdf);
        }
        L += acc * (1.0f / float(n_samples));
    }

    // The environment: `light_samples` pairs of one direction sampled from its map and one from the
    // BSDF (cosine) or the phase function, combined by the power heuristic. The map alone wastes the
    // samples it draws below a surface (a sky's ground is a quarter of its light) and the BSDF alone
    // misses a small sun; together each covers what the other samples badly. This also lights
    // pcb/pcbex's surfels and lvoxels.
    const EnvironmentLight *env = scene.environment();
    if (env && !env->black()) {
        const float radius = scene.scene_radius();
        auto scattering_pdf = [&](const Vec3f &wi) -> float {
            if (is_surface) return std::max(0.0f, dot(n, wi)) * kInvPi;
            return phase_hg(dot(wi, -wo), g);
        };
        RGB acc(0.0f);
        const int n_samples = settings_.light_samples;
        for (int s = 0; s < n_samples; ++s) {
            // ---- From the map
            float u1 = rng.next_float(), u2 = rng.next_float();
            LightSample ls = env->sample(u1, u2, radius);
            if (ls.pdf > 0.0f && max_component(ls.L) > 0.0f) {
                float f = scattering(ls.wi);
                if (f > 0.0f) {
                    float w = power_heuristic(ls.pdf, scattering_pdf(ls.wi));
                    RGB tr = shadow_transmittance(scene, p, ls.wi, ls.dist, rng, counters);
                    acc += ls.L * tr * (f * w / ls.pdf);
                }
            }
            // ---- From the BSDF or the phase function (f / pdf = 1 for both)
            float v1 = rng.next_float(), v2 = rng.next_float();
            Vec3f wi = is_surface ? sample_cosine_hemisphere(n, v1, v2) : sample_hg(-wo, g, v1, v2);
            float pdf_scatter = scattering_pdf(wi);
            if (!(pdf_scatter > 0.0f)) continue;
            RGB Le = env->Le(wi);
            if (!(max_component(Le) > 0.0f)) continue;
            float w = power_heuristic(pdf_scatter, env->pdf(wi));
            RGB tr = shadow_transmittance(scene, p, wi, 4.0f * radius, rng, counters);
            acc += Le * tr * (w * scattering(wi) / pdf_scatter);
        }
        L += acc * (1.0f / float(n_samples));
    }
    return L;
}

PixelSample DirectIntegrator::sample(const Scene &scene, const Ray &ray, PCG32 &rng, RayCounters &counters) const {
    PixelSample out;
    counters.camera_rays++;
    SurfaceInteraction si = scene.intersect(ray);
    CameraMarch march;
    march.depth = si.valid() ? si.t : 0.0f;

    // March the media in front of the first surface (or to where the ray leaves them).
    if (scene.has_media()) {
        thread_local std::vector<MediumRay> mrays;
        thread_local std::vector<MajorantPiece> pieces;
        scene.medium_rays(ray, mrays);
        if (!mrays.empty()) {
            scene.majorant_pieces(mrays, 0.0f, si.t, pieces);
            const float step = settings_.step_size * scene.min_voxel_size();
            const float jitter = rng.next_float();
            march_camera_ray(scene, mrays, pieces, step, settings_.optical_step, jitter, settings_.min_transmittance,
                             false, rng, counters, out, march,
                             [&](float t_step, float t, float dt, const MediumSample &ms, const RGB &T, const RGB &,
                                 float wmax) {
                // Russian roulette on lighting faint steps keeps the cost down without bias.
                constexpr float kLightThreshold = 0.02f;
                float p_light = std::min(1.0f, wmax / kLightThreshold);
                if (!(wmax > 0.0f && (p_light >= 1.0f || rng.next_float() < p_light))) return;
                // Light the step at a point drawn in proportion to its transmittance.
                StepPoint sp = sample_step_point(T, ms.sigma_t, dt, rng.next_float());
                const GridMedium *medium = scene.scattering_medium(mrays, t, rng.next_float());
                float g = medium ? medium->phase_g() : 0.0f;
                RGB Ls = direct_light(scene, ray.at(t_step + sp.s), Vec3f(0.0f), -ray.d, false, g, rng, counters);
                out.L += sp.weight * ms.albedo * Ls * (1.0f / p_light);
            });
        }
    }
    shade_camera_hit(
        scene, ray, si, march, out,
        [&](const Vec3f &p, const Vec3f &n, const Vec3f &wo) { return direct_light(scene, p, n, wo, true, 0.0f, rng, counters); },
        [](const Vec3f &, const Vec3f &, const RGB &, RGB &) {});  // direct light only
    return out;
}

}  // namespace lvox
