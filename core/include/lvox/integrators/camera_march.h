// The march of a camera ray through the media in front of its first surface, shared by `direct`
// and `pcb`/`pcbex`: steps of equal length per active segment, one jitter per ray (no banding, still
// stratified), the exact per-step weight T (1 - e^{-sigma_t dt}) for a step of constant sigma_t, the
// albedo AOV, the depth where T first falls under 1/2, and Russian roulette once the ray is nearly
// extinct. What lights a step is the integrator's own: `light_step` adds to the radiance.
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
template <class LightStep>
void march_camera_ray(const Scene &scene, const std::vector<MediumRay> &mrays,
                      const std::vector<ActiveSegment> &segments, float step, float jitter, float min_transmittance,
                      bool depth_at_step_start, PCG32 &rng, RayCounters &counters, PixelSample &out,
                      CameraMarch &march, LightStep &&light_step) {
    RGB &T = march.T;
    bool alive = true;
    for (const ActiveSegment &seg : segments) {
        if (!alive) break;
        int n = std::max(1, int(std::ceil((seg.t1 - seg.t0) / step)));
        float dt = (seg.t1 - seg.t0) / float(n);  // rays are unit: t is distance
        for (int k = 0; k < n && alive; ++k) {
            float t_step = seg.t0 + float(k) * dt;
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

}  // namespace lvox
