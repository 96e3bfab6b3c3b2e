// The march of a camera ray through the media in front of its first surface, shared by `direct`
// and `pcb`/`pcbex`: over the pieces of constant majorant (empty space skipped), steps of equal length
// per piece, no longer than `step` and no thicker than `optical_step` of the majorant (the bias of
// lighting a step by one sample of sigma_t grows with its optical depth), one jitter per ray (no
// banding, still stratified), the exact per-step weight T (1 - e^{-sigma_t dt}) for a step of
// constant sigma_t, the albedo AOV, the depth where T first falls under 1/2, and Russian roulette once
// the ray is nearly extinct. What lights a step is the integrator's own: `light_step` adds to the radiance.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "lvox/integrator.h"
#include "lvox/rng.h"
#include "lvox/scene.h"

namespace lvox {

// What the march leaves for the surface behind the media.
struct CameraMarch {
    RGB T{1.0f};             // transmittance from the camera to the end of the march
    float depth = 0.0f;      // where T first fell under 1/2 ...
    bool depth_set = false;  // ... if it did
};

// light_step(t_step, t, dt, ms, T, w, wmax) is called for every step with sigma_t > 0, before T is
// updated: t_step is the step's start, t = t_step + jitter dt its sample point, w the step's weight and
// wmax = max(w * albedo). `depth_at_step_start` reports the depth at t_step rather than at t.
// `pieces` are the ray's majorant pieces in front of the surface (Scene::majorant_pieces); an
// `optical_step` of 0 steps by length only.
template <class LightStep>
void march_camera_ray(const Scene &scene, const std::vector<MediumRay> &mrays,
                      const std::vector<MajorantPiece> &pieces, float step, float optical_step, float jitter,
                      float min_transmittance, bool depth_at_step_start, PCG32 &rng, RayCounters &counters,
                      PixelSample &out, CameraMarch &march, LightStep &&light_step) {
    RGB &T = march.T;
    bool alive = true;
    for (const MajorantPiece &piece : pieces) {
        if (!alive) break;
        const float len = piece.t1 - piece.t0;  // rays are unit: t is distance
        int n = march_steps(len, step, piece.sigma_maj, optical_step);
        float dt = len / float(n);
        for (int k = 0; k < n && alive; ++k) {
            float t_step = piece.t0 + float(k) * dt;
            float t = t_step + jitter * dt;
            MediumSample ms = scene.sample_media(mrays, t);
            counters.medium_steps++;
            if (max_component(ms.sigma_t) <= 0.0f) continue;
            RGB step_tr = exp(-ms.sigma_t * dt);
            RGB w = T * (RGB(1.0f) - step_tr);
            light_step(t_step, t, dt, ms, T, w, max_component(w * ms.albedo));
            out.albedo += w * ms.albedo;
            T *= step_tr;
            if (!march.depth_set && max_component(T) < 0.5f) {
                march.depth = depth_at_step_start ? t_step : t;
                march.depth_set = true;
            }
            if (max_component(T) < min_transmittance) {
                constexpr float kSurvive = 0.5f;
                if (rng.next_float() < kSurvive) T *= 1.0f / kSurvive;
                else { T = RGB(0.0f); alive = false; }
            }
        }
    }
}

// What a camera ray sees behind the media (transmittance march.T): the first surface's emission
// (one-sided), its direct light `direct(p, n, wo)` and, for point-based integrators, its indirect
// light `indirect(p, n)` (both times the albedo, at p offset off the surface), or what it escapes to
// (Scene::escaped: the environment or the background);
// then the AOVs: normal, alpha, albedo guide, depth, and the media's normal where they hold the depth.
template <class Direct, class Indirect>
void shade_camera_hit(const Scene &scene, const Ray &ray, const SurfaceInteraction &si, const CameraMarch &march,
                      PixelSample &out, Direct &&direct, Indirect &&indirect) {
    const RGB &T = march.T;
    if (si.valid()) {
        const Material &m = scene.materials()[si.material];
        Vec3f wo = -ray.d;
        Vec3f n = dot(si.ng, wo) >= 0.0f ? si.ng : -si.ng;  // two-sided shading
        out.normal = n;
        out.alpha = 1.0f;
        if (max_component(T) > 0.0f) {
            RGB Lo(0.0f);
            if (dot(si.ng, wo) > 0.0f) {  // one-sided emitters
                Lo += m.emission;
                out.emission = T * m.emission;
            }
            if (max_component(m.albedo) > 0.0f) {
                Vec3f p = scene.offset_point(si.p, si.ng, wo);
                Lo += m.albedo * direct(p, n, wo);
                indirect(p, n, m.albedo, Lo);
            }
            out.L += T * Lo;
            out.albedo += T * guide_albedo(m, dot(si.ng, wo) > 0.0f);
        }
    } else {
        // Escaped: the environment (or the constant background) along the ray, through the media.
        const RGB Le = scene.camera_escaped(ray.d);
        out.L += T * Le;
        out.emission = T * Le;
        out.alpha = 1.0f - (T.x + T.y + T.z) / 3.0f;
    }
    out.depth = (si.valid() || march.depth_set) ? march.depth : 0.0f;
    // The normal guide is that of what sits at the depth: the media's gradient where they took the
    // transmittance under 1/2 before any surface.
    if (march.depth_set) out.normal = scene.media_normal(ray.at(march.depth), -ray.d);
}

}  // namespace lvox
