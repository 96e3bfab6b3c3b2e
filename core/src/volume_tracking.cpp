#include "lvox/volume_tracking.h"

#include <cmath>

namespace lvox {

namespace {

// Exponential free-flight distance for a majorant; u in [0, 1).
inline float free_flight(float sigma_maj, float u) { return -std::log1p(-u) / sigma_maj; }

// Walks the tentative collisions of ray over (0, tmax) against the piecewise-constant majorant:
// calls at_collision(t, sample, sigma_maj) at each, in order, until it returns false. Free flights
// are memoryless, so one that runs past a piece simply restarts at the next piece.
template <typename F>
void for_each_tentative_collision(const Scene &scene, const Ray &ray, float tmax, PCG32 &rng, F &&at_collision) {
    if (!scene.has_media()) return;
    thread_local std::vector<MediumRay> rays;
    thread_local std::vector<MajorantPiece> pieces;
    scene.medium_rays(ray, rays);
    if (rays.empty()) return;
    scene.majorant_pieces(rays, 0.0f, tmax, pieces);
    for (const MajorantPiece &piece : pieces) {
        float t = piece.t0;
        while (true) {
            t += free_flight(piece.sigma_maj, rng.next_float());
            if (!(t < piece.t1)) break;
            if (!at_collision(t, scene.sample_media(rays, t), piece.sigma_maj, rays)) return;
        }
    }
}

}  // namespace

MediumInteraction sample_medium_interaction(const Scene &scene, const Ray &ray, float tmax, PCG32 &rng,
                                            RGB &beta, RayCounters &counters) {
    MediumInteraction mi;
    for_each_tentative_collision(scene, ray, tmax, rng, [&](float t, const MediumSample &ms, float sigma_maj,
                                                            const std::vector<MediumRay> &rays) {
        counters.medium_steps++;
        RGB sigma_s = ms.sigma_t * ms.albedo;
        RGB sigma_a = ms.sigma_t - sigma_s;
        RGB sigma_n = max(RGB(sigma_maj) - ms.sigma_t, RGB(0.0f));
        float p_absorb = average(sigma_a) / sigma_maj;
        float p_scatter = average(sigma_s) / sigma_maj;
        float p_null = std::max(0.0f, 1.0f - p_absorb - p_scatter);
        float u = rng.next_float() * (p_absorb + p_scatter + p_null);
        if (u < p_absorb) {
            // Absorption: no volume emission in lvox scenes, so the path ends with nothing.
            mi.event = MediumEvent::Absorbed;
            mi.t = t;
            mi.sample = ms;  // for the albedo and normal guides of a camera ray's first collision
            beta = RGB(0.0f);
            return false;
        }
        if (u < p_absorb + p_scatter) {
            beta *= sigma_s * (1.0f / (sigma_maj * p_scatter));
            mi.event = MediumEvent::Scattered;
            mi.t = t;
            mi.sample = ms;
            // The scattering medium: with several media, one picked by its share of sigma_s.
            mi.medium = scene.scattering_medium(rays, t, rng.next_float());
            return false;
        }
        beta *= sigma_n * (1.0f / (sigma_maj * p_null));
        return true;
    });
    return mi;
}

MediumInteraction sample_medium_collision(const Scene &scene, const Ray &ray, float tmax, PCG32 &rng, RGB &beta,
                                          RayCounters &counters) {
    MediumInteraction mi;
    for_each_tentative_collision(scene, ray, tmax, rng, [&](float t, const MediumSample &ms, float sigma_maj,
                                                            const std::vector<MediumRay> &rays) {
        counters.medium_steps++;
        RGB sigma_n = max(RGB(sigma_maj) - ms.sigma_t, RGB(0.0f));
        float p_real = std::min(1.0f, average(ms.sigma_t) / sigma_maj);
        if (rng.next_float() < p_real) {
            beta *= ms.sigma_t * (1.0f / (sigma_maj * p_real));
            mi.event = MediumEvent::Scattered;
            mi.t = t;
            mi.sample = ms;
            mi.medium = scene.scattering_medium(rays, t, rng.next_float());
            return false;
        }
        beta *= sigma_n * (1.0f / (sigma_maj * (1.0f - p_real)));
        return true;
    });
    return mi;
}

RGB ratio_tracking_transmittance(const Scene &scene, const Ray &ray, float tmax, PCG32 &rng,
                                 RayCounters &counters) {
    RGB T(1.0f);
    for_each_tentative_collision(scene, ray, tmax, rng, [&](float, const MediumSample &ms, float sigma_maj,
                                                            const std::vector<MediumRay> &) {
        counters.shadow_medium_steps++;
        T *= max(RGB(1.0f) - ms.sigma_t * (1.0f / sigma_maj), RGB(0.0f));
        // Russian roulette once the estimate is small: unbiased, and ends dense paths early.
        float m = max_component(T);
        if (m < 0.1f) {
            if (m <= 0.0f || rng.next_float() >= m) {
                T = RGB(0.0f);
                return false;
            }
            T = T / m;
        }
        return true;
    });
    return T;
}

RGB delta_tracking_transmittance(const Scene &scene, const Ray &ray, float tmax, PCG32 &rng,
                                 RayCounters &counters) {
    RGB beta(1.0f);
    MediumInteraction mi = sample_medium_interaction(scene, ray, tmax, rng, beta, counters);
    // Escaping carries the transmittance; any real collision (absorb or scatter) ends the estimate.
    return mi.event == MediumEvent::Escaped ? beta : RGB(0.0f);
}

}  // namespace lvox
