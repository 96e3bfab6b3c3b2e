#include "lvox/integrators/path.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "lvox/sampling.h"
#include "lvox/volume_tracking.h"

namespace lvox {

const SettingTable<PathSettings> &path_settings_table() {
    using P = PathSettings;
    static const SettingTable<P> table = [] {
        SettingTable<P> t;
        t.add("spp", &P::spp, "total samples per pixel", SettingRange::closed(1, 1 << 24))
            .add("pass_spp", &P::pass_spp,
                 "samples per pixel in each progressive pass (a pass larger than spp is one pass of spp)",
                 SettingRange::closed(1, 1 << 24))
            .add("time_budget", &P::time_budget, "seconds after which no new pass starts (0: none)",
                 SettingRange::at_least(0.0))
            .add("max_depth", &P::max_depth,
                 "scattering events per path: 1 direct light, 2 direct + one bounce (what PCB computes), -1 unlimited",
                 SettingRange::closed(-1, 1024))
            .add("rr_depth", &P::rr_depth, "scattering events before Russian roulette starts",
                 SettingRange::closed(1, 1024))
            .add("light_samples", &P::light_samples, "area-light and environment samples per scattering vertex",
                 SettingRange::closed(1, 1024));
        return t;
    }();
    return table;
}

void PathSettings::validate() const {
    path_settings_table().check(*this);
    if (max_depth == 0) throw std::invalid_argument("max_depth must be -1 (unlimited) or in [1, 1024], got 0");
}

IntegratorInfo path_integrator_info() {
    return make_integrator_info<PathSettings>(
        "mc", "the reference: unbiased volumetric path tracing (delta and ratio tracking, NEE with MIS)",
        path_settings_table(), [](const PathSettings &s) { return std::make_shared<PathIntegrator>(s); });
}

PathIntegrator::PathIntegrator(const PathSettings &settings) : settings_(settings) { settings_.validate(); }

RGB PathIntegrator::visibility(const Scene &scene, const Vec3f &p, const Vec3f &wi, float dist, PCG32 &rng,
                               RayCounters &counters) const {
    counters.shadow_rays++;
    float tmax = dist * (1.0f - 1e-4f);  // the emitter's own surface is not an occluder
    if (scene.occluded(Ray{p, wi}, tmax)) return RGB(0.0f);
    return ratio_tracking_transmittance(scene, Ray{p, wi}, tmax, rng, counters);
}

RGB PathIntegrator::next_event(const Scene &scene, const Vec3f &p, const Vec3f &n, const Vec3f &wo,
                               bool is_surface, float g, PCG32 &rng, RayCounters &counters) const {
    // f and its sampling pdf for direction wi (wo points back along the incoming path).
    auto f_and_pdf = [&](const Vec3f &wi, float &pdf) -> float {
        if (is_surface) {
            float c = dot(n, wi);
            pdf = c > 0.0f ? c * kInvPi : 0.0f;
            return pdf;  // albedo is applied by the caller: f * cos = albedo * cos / pi
        }
        pdf = phase_hg(dot(-wo, wi), g);
        return pdf;
    };
    RGB L(0.0f);
    for (const DeltaLight &light : scene.delta_lights()) {
        LightSample ls = sample_delta_light(light, p, scene.scene_radius());
        if (max_component(ls.L) <= 0.0f) continue;
        float pdf;
        float f = f_and_pdf(ls.wi, pdf);
        if (f <= 0.0f) continue;
        L += ls.L * visibility(scene, p, ls.wi, ls.dist, rng, counters) * f;
    }
    const AreaLights &area = scene.area_lights();
    if (!area.empty()) {
        RGB acc(0.0f);
        for (int s = 0; s < settings_.light_samples; ++s) {
            double u0 = rng.next_double();
            float u1 = rng.next_float(), u2 = rng.next_float();
            LightSample ls = area.sample(scene.triangles(), scene.materials(), p, u0, u1, u2);
            if (!(ls.pdf > 0.0f)) continue;
            float pdf_scatter;
            float f = f_and_pdf(ls.wi, pdf_scatter);
            if (f <= 0.0f) continue;
            // One light sample per vertex is MIS-combined with the one scattering sample.
            float w = power_heuristic(ls.pdf * float(settings_.light_samples), pdf_scatter);
            acc += ls.L * visibility(scene, p, ls.wi, ls.dist, rng, counters) * (f * w / ls.pdf);
        }
        L += acc * (1.0f / float(settings_.light_samples));
    }
    // The environment: `light_samples` directions from its map, MIS-combined (power heuristic) with
    // the scattering sample that may escape toward it, as the area lights are.
    const EnvironmentLight *env = scene.environment();
    if (env && !env->black()) {
        RGB acc(0.0f);
        for (int s = 0; s < settings_.light_samples; ++s) {
            float u1 = rng.next_float(), u2 = rng.next_float();
            LightSample ls = env->sample(u1, u2, scene.scene_radius());
            if (!(ls.pdf > 0.0f) || !(max_component(ls.L) > 0.0f)) continue;
            float pdf_scatter;
            float f = f_and_pdf(ls.wi, pdf_scatter);
            if (f <= 0.0f) continue;
            float w = power_heuristic(ls.pdf * float(settings_.light_samples), pdf_scatter);
            acc += ls.L * visibility(scene, p, ls.wi, ls.dist, rng, counters) * (f * w / ls.pdf);
        }
        L += acc * (1.0f / float(settings_.light_samples));
    }
    return L;
}

PixelSample PathIntegrator::sample(const Scene &scene, const Ray &camera_ray, PCG32 &rng,
                                   RayCounters &counters) const {
    PixelSample out;
    counters.camera_rays++;
    const int max_depth = settings_.max_depth < 0 ? (1 << 30) : settings_.max_depth;
    const AreaLights &area = scene.area_lights();
    RGB L(0.0f), beta(1.0f);
    Ray ray = camera_ray;
    int depth = 0;               // scattering events so far
    bool after_scatter = false;  // false for the camera ray
    float prev_pdf = 0.0f;       // pdf of the direction sampled at the last vertex
    Vec3f prev_p;
    bool first_vertex = true;

    for (int iteration = 0; iteration < 100000; ++iteration) {
        if (iteration > 0) counters.bounce_rays++;
        SurfaceInteraction si = scene.intersect(ray);

        // ---- Free flight through the media in front of the surface (delta tracking)
        MediumInteraction mi = sample_medium_interaction(scene, ray, si.t, rng, beta, counters);
        // The guides of a first collision in a medium, scattering or absorbing: its albedo and the
        // density gradient's normal (averaged over the pixel's samples, their expectation is that
        // over where camera rays first interact).
        if (first_vertex && mi.event != MediumEvent::Escaped) {
            out.alpha = 1.0f;
            out.albedo = mi.sample.albedo;
            out.normal = scene.media_normal(ray.at(mi.t), -ray.d);
            out.depth = mi.t;
            first_vertex = false;
        }
        if (mi.event == MediumEvent::Absorbed) break;
        if (mi.event == MediumEvent::Scattered) {
            if (++depth > max_depth) break;
            Vec3f p = ray.at(mi.t);
            float g = mi.medium ? mi.medium->phase_g() : 0.0f;
            L += beta * next_event(scene, p, Vec3f(0.0f), -ray.d, false, g, rng, counters);
            // Sample the phase function: f / pdf = 1.
            Vec3f wi = sample_hg(ray.d, g, rng.next_float(), rng.next_float());
            prev_pdf = phase_hg(dot(ray.d, wi), g);
            prev_p = p;
            after_scatter = true;
            ray = Ray{p, wi};
        } else {
            // ---- Surface hit or escape
            if (!si.valid()) {
                // Escaped: the environment, MIS-weighted against its light sampling once the path
                // has scattered; the constant background (never light-sampled) with weight 1.
                const RGB Le = after_scatter ? scene.escaped(ray.d) : scene.camera_escaped(ray.d);
                const EnvironmentLight *env = scene.environment();
                float w = 1.0f;
                if (after_scatter && env && !env->black())
                    w = power_heuristic(prev_pdf, env->pdf(ray.d) * float(settings_.light_samples));
                L += beta * Le * w;
                if (depth == 0 && !after_scatter) out.emission = beta * Le;
                break;
            }
            const Material &m = scene.materials()[si.material];
            Vec3f wo = -ray.d;
            bool front = dot(si.ng, wo) > 0.0f;
            if (first_vertex) {
                out.alpha = 1.0f;
                out.albedo = guide_albedo(m, front);
                out.normal = front ? si.ng : -si.ng;
                out.depth = si.t;
                first_vertex = false;
            }
            // Emission, MIS-weighted against light sampling once the path has scattered.
            if (front && max_component(m.emission) > 0.0f) {
                float w = 1.0f;
                if (after_scatter) w = power_heuristic(prev_pdf, area.pdf(scene.triangles(), si.prim, prev_p, si.p) *
                                                                    float(settings_.light_samples));
                L += beta * m.emission * w;
                if (depth == 0 && !after_scatter) out.emission = beta * m.emission;
            }
            if (max_component(m.albedo) <= 0.0f) break;
            if (++depth > max_depth) break;
            Vec3f n = front ? si.ng : -si.ng;
            Vec3f p = scene.offset_point(si.p, si.ng, wo);
            L += beta * m.albedo * next_event(scene, p, n, wo, true, 0.0f, rng, counters);
            // Cosine-weighted sampling of the Lambertian lobe: f cos / pdf = albedo.
            Vec3f wi = sample_cosine_hemisphere(n, rng.next_float(), rng.next_float());
            float cos_wi = dot(n, wi);
            if (!(cos_wi > 0.0f)) break;
            beta *= m.albedo;
            prev_pdf = cos_wi * kInvPi;
            prev_p = si.p;
            after_scatter = true;
            ray = Ray{p, wi};
        }

        // ---- Russian roulette after a few bounces
        if (depth >= settings_.rr_depth) {
            float q = std::min(1.0f, max_component(beta));
            if (q < 1.0f) {
                if (rng.next_float() >= q) break;
                beta = beta / q;
            }
        }
        if (!(max_component(beta) > 0.0f)) break;
    }
    out.L = is_finite(L) ? L : RGB(0.0f);
    return out;
}

}  // namespace lvox
