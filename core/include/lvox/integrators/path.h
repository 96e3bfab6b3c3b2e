// `mc`: the reference. Unbiased volumetric path tracing of surfaces and heterogeneous media:
// delta tracking against the majorant grid for free flights, ratio tracking on shadow rays,
// next-event estimation to every light with MIS (power heuristic) for area emitters and the
// environment light, Lambertian surfaces, Henyey-Greenstein phase functions, Russian roulette after
// a few bounces.
//
// max_depth counts scattering events (surface or medium) on a path: 1 is direct light only (what
// `direct` computes), 2 is direct light plus one indirect bounce (what point-based color bleeding
// computes), -1 is unlimited. Emitters seen straight from the camera count at every depth.
#pragma once

#include "lvox/integrator.h"
#include "lvox/integrator_registry.h"
#include "lvox/settings.h"

namespace lvox {

// Each setting's doc, range and the reason for its default: path_settings_table() in path.cpp.
struct PathSettings {
    int spp = 64;
    int pass_spp = 4;
    double time_budget = 0.0;  // seconds; 0: none (stop at spp)
    int max_depth = -1;        // scattering events per path; -1: unlimited
    int rr_depth = 3;
    int light_samples = 1;

    void validate() const;
};

const SettingTable<PathSettings> &path_settings_table();
IntegratorInfo path_integrator_info();

class PathIntegrator : public Integrator {
  public:
    explicit PathIntegrator(const PathSettings &settings);
    std::string name() const override { return "mc"; }
    int samples_per_pixel() const override { return settings_.spp; }
    int samples_per_pass() const override { return settings_.pass_spp; }
    double time_budget() const override { return settings_.time_budget; }
    PixelSample sample(const Scene &scene, const Ray &ray, PCG32 &rng, RayCounters &counters) const override;

  private:
    // Next-event estimation at a scattering vertex: direct radiance toward -wo, with MIS weights
    // for area emitters and the environment. `is_surface` selects the Lambertian lobe (normal n) or the HG phase (g).
    RGB next_event(const Scene &scene, const Vec3f &p, const Vec3f &n, const Vec3f &wo, bool is_surface, float g,
                   PCG32 &rng, RayCounters &counters) const;
    RGB visibility(const Scene &scene, const Vec3f &p, const Vec3f &wi, float dist, PCG32 &rng,
                   RayCounters &counters) const;
    PathSettings settings_;
};

}  // namespace lvox
