// `direct`: direct light only. Surfaces get light from every emitter (delta, area and environment
// lights) with shadow rays; volumes are ray marched with single scattering of direct light. Shadow
// rays through the media use ratio tracking (unbiased, skipping empty space by the majorant grid)
// or, as an option, a jittered march.
#pragma once

#include <string>

#include "lvox/integrator.h"
#include "lvox/integrator_registry.h"
#include "lvox/settings.h"

namespace lvox {

// Each setting's doc, range and the reason for its default: direct_settings_table() in direct.cpp.
struct DirectSettings {
    int spp = 16;
    int light_samples = 1;
    float step_size = 0.5f;         // [voxels of the finest medium]
    float optical_step = 2.0f;      // camera march: largest majorant optical depth per step (0: by length)
    float shadow_step_size = 1.0f;  // [voxels]
    std::string shadow_estimator = "march";
    float shadow_optical_step = 0.5f;
    float min_transmittance = 1e-3f;

    // Throws std::invalid_argument naming the setting and its allowed range.
    void validate() const;
};

const SettingTable<DirectSettings> &direct_settings_table();
IntegratorInfo direct_integrator_info();

// The camera-march and shadow-ray settings `direct` shares with `pcb`/`pcbex` (same names, ranges
// and docs in both tables).
template <typename S>
void add_march_settings(SettingTable<S> &t) {
    t.add("step_size", &S::step_size,
          "camera-ray march step [voxels of the finest medium]; 0.5: coarser steps bias the thin shells of coarse scans",
          SettingRange::closed(0.01, 16.0))
        .add("optical_step", &S::optical_step,
             "camera-ray march: largest optical depth of the majorant per step (0: by length only); 2: by "
             "0.5-voxel steps alone the thesis head at 64^3 came out 2.2% too bright (0.3% at 2, 0.8% at 4; 0.5 "
             "doubled its march)",
             SettingRange::closed(0.0, 100.0))
        .add("shadow_step_size", &S::shadow_step_size, "longest shadow-ray march step [voxels] (shadow_estimator march)",
             SettingRange::closed(0.01, 16.0))
        .add("shadow_estimator", &S::shadow_estimator,
             "shadow rays through media: march in optical-depth steps over the majorant grid (the default: on a head "
             "CT's thin bone within 0.2% of mc, smooth, nothing spent in empty space) or ratio tracking (unbiased, noisier)",
             {"march", "ratio"})
        .add("shadow_optical_step", &S::shadow_optical_step,
             "march: largest optical depth of the majorant per step (0: by length only); 0.5 keeps the Jensen bias of "
             "a step under 1% (a 1-voxel march without it made a head CT's bone 13% too bright)",
             SettingRange::closed(0.0, 100.0))
        .add("min_transmittance", &S::min_transmittance,
             "rays end with Russian roulette below this transmittance (unbiased)", SettingRange::from_below(0.0, 1.0));
}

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
