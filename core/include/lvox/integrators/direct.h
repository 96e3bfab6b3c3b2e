// `direct`: direct light only. Surfaces get light from every emitter with shadow rays; volumes are
// ray marched with single scattering of direct light. Shadow rays through the media use ratio
// tracking (unbiased, skipping empty space by the majorant grid) or, as an option, a jittered march.
#pragma once

#include <string>

#include "lvox/integrator.h"

namespace lvox {

struct DirectSettings {
    int spp = 16;                 // camera samples per pixel
    int light_samples = 1;        // area-light samples per shading point and camera sample
    float step_size = 0.5f;       // camera-ray marching step, in units of the smallest voxel
    float shadow_step_size = 1.0f;  // shadow-ray marching step (shadow_estimator "march"), in voxels
    // "march": exp(-tau) of a jittered march over the majorant grid's pieces in steps of at most
    // shadow_optical_step of optical depth (and shadow_step_size voxels): unbiased to the Jensen gap of one
    // step (a 1-voxel march without the optical limit made a head CT's bone 13% too bright; 0.5 gives
    // 1.002 of mc), smooth, and nothing spent in empty space. "ratio": ratio tracking, unbiased, noisier.
    std::string shadow_estimator = "march";
    float shadow_optical_step = 0.5f;  // march: largest optical depth (of the majorant) per step
    float min_transmittance = 1e-3f;  // below this, Russian roulette ends the camera march

    // Throws std::invalid_argument naming the setting and its allowed range.
    void validate() const;
};

class DirectIntegrator : public Integrator {
  public:
    explicit DirectIntegrator(const DirectSettings &settings);
    std::string name() const override { return "direct"; }
    int samples_per_pixel() const override { return settings_.spp; }
    PixelSample sample(const Scene &scene, const Ray &ray, PCG32 &rng, RayCounters &counters) const override;

    // Direct radiance scattered toward -wo at a point: a surface (albedo/pi, normal n) when
    // `is_surface`, else a medium point with phase parameter g. Shadow rays include media.
    RGB direct_light(const Scene &scene, const Vec3f &p, const Vec3f &n, const Vec3f &wo, bool is_surface, float g,
                     PCG32 &rng, RayCounters &counters) const;

  private:
    RGB shadow_transmittance(const Scene &scene, const Vec3f &p, const Vec3f &wi, float dist, PCG32 &rng,
                               RayCounters &counters) const;
    DirectSettings settings_;
};

}  // namespace lvox
