// Unbiased estimators along rays through heterogeneous media, against the majorant grid:
// free-flight (delta) tracking with null collisions, and ratio tracking for transmittance.
//
// sigma_t is RGB; the majorant is one bound over all channels, so free flights are sampled once for
// all channels. At a tentative collision the event (absorb, scatter, null) is chosen with the
// channel-averaged probabilities and the throughput is reweighted per channel by
// sigma_x / (sigma_maj * P_x): unbiased for every channel (the null-scattering formulation of
// Miller et al. 2019 with a shared majorant).
#pragma once

#include "lvox/integrator.h"

namespace lvox {

enum class MediumEvent { Escaped, Scattered, Absorbed };

struct MediumInteraction {
    MediumEvent event = MediumEvent::Escaped;
    float t = 0.0f;
    MediumSample sample;
    const GridMedium *medium = nullptr;  // the medium that scattered (for its phase function)
};

// Samples the first real collision on ray (unit direction) within (0, tmax). On Scattered, `beta`
// holds the throughput weight of reaching and scattering there; on Escaped, of passing through.
MediumInteraction sample_medium_interaction(const Scene &scene, const Ray &ray, float tmax, PCG32 &rng,
                                            RGB &beta, RayCounters &counters);

// Samples the first real collision (absorbing or scattering alike) on ray within (0, tmax): Scattered
// there, with `beta` the weight of reaching it and colliding, times sigma_t / (its average over RGB)
// so that beta * albedo * L_in estimates what the collision sends back; Escaped with the weight of
// passing through otherwise. A point estimator needs no absorption event: the albedo weighs it.
MediumInteraction sample_medium_collision(const Scene &scene, const Ray &ray, float tmax, PCG32 &rng, RGB &beta,
                                          RayCounters &counters);

// Ratio-tracking estimate of the media's transmittance over (0, tmax) of ray (surfaces ignored).
// Russian roulette ends nearly opaque paths without bias.
RGB ratio_tracking_transmittance(const Scene &scene, const Ray &ray, float tmax, PCG32 &rng,
                                 RayCounters &counters);

// Delta-tracking estimate of the same transmittance (the escape weight of free-flight sampling):
// a binary-like estimator, exposed to check the tracking against exp(-tau).
RGB delta_tracking_transmittance(const Scene &scene, const Ray &ray, float tmax, PCG32 &rng,
                                 RayCounters &counters);

}  // namespace lvox
