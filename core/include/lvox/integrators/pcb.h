// `pcb` and `pcbex`: point-based color bleeding (Christensen 2008) and its extension with lvoxels
// (Gibson 2011). A preprocess samples the opaque geometry into surfels lit by direct light and, for
// `pcbex`, the media into lvoxels with cached direct light, all in one octree. Camera rays then get
// direct light by shadow rays plus one indirect bounce gathered by casting rays into the cloud:
//  - at surfaces, stratified cosine-weighted hemisphere samples, averaged without a second cosine
//    or 1/t^2 (the consistent estimator; the thesis' Eq. 4.1 is an option);
//  - in media (`pcbex`), at each march step, phase-sampled rays over the sphere drawn from one of
//    eight interleaved sub-samplers of one stratified spherical sampler per camera ray.
// `pcb` leaves the media out of the cloud: rays through them get direct light only, as the thesis'
// "traditional PCB". Both match `mc` with max_depth = 2 as the cloud gets denser.
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "lvox/integrator.h"
#include "lvox/integrators/direct.h"
#include "lvox/pointcloud/gather_cache.h"
#include "lvox/pointcloud/octree.h"

namespace lvox {

// Each setting's doc, range and the reason for its default: pcb_settings_table() in pcb.cpp. The
// defaults were chosen by time to equal error over the race preset's scenes (demo, Mitsuba Cornell
// box, atrium + bunny, head CT alone, the 512^2-slice head), 2026-12-16 and 2026-12-22.
struct PcbSettings {
    int spp = 2;
    int pass_spp = 1;
    double time_budget = 0.0;  // seconds; 0: none
    int gather_samples = 192;
    int gather_spacing = 0;    // pixels per axis; 0: by the film
    float gather_refine = 0.2f;
    int volume_gather_samples = 1;
    float cluster_cut = 0.5f;
    float near_field = 3.0f;   // surfel radii
    bool thesis_eq41 = false;
    float thesis_attenuation = 1.0f;
    std::string volume_direct = "shadow";
    std::string volume_indirect = "cache";
    std::string volume_estimator = "march";
    bool lvoxel_filter = true;
    float step_size = 0.5f;
    float optical_step = 2.0f;
    float shadow_step_size = 1.0f;
    std::string shadow_estimator = "march";
    float shadow_optical_step = 0.5f;
    float cache_shadow_optical_step = 2.0f;
    float volume_light_threshold = 0.1f;
    int light_samples = 4;
    float min_transmittance = 1e-3f;
    // Surfels.
    std::string surfel_sampler = "uniform";
    float surfel_radius = 0.0f;  // world units; 0: 0.4% of the scene radius
    float screen_footprint = 0.0f;
    float view_pullback = 0.1f;
    float view_fov = 60.0f;
    float view_rate = 2.0f;
    int surfel_light_samples = 1;
    // Lvoxels (pcbex).
    std::string lvoxel_shadow_estimator = "march";
    float lvoxel_footprint = 2.0f;  // pixels; 0: off (the thesis)
    float lvoxel_size = 4.0f;  // voxels
    float lvoxel_min_size = 1.0f;
    bool lvoxel_adaptive = true;
    int lvoxel_samples = 16;
    float lvoxel_split = 1.0f;
    float lvoxel_max_optical_size = 2.0f;
    int lvoxel_light_samples = 1;

    void validate() const;
    SurfelSettings surfels() const;
    LvoxelSettings lvoxels() const;
    DirectSettings direct() const;
};

// `pcbex`'s table with lvoxels; `pcb`'s is the same less the settings of lvoxels and media gathers.
const SettingTable<PcbSettings> &pcb_settings_table(bool with_lvoxels);
IntegratorInfo pcb_integrator_info(bool with_lvoxels);

// What preprocessing builds that does not depend on the camera: the surfels and lvoxels with their
// cached light, the octree over them, and the lazily gathered indirect light of the lvoxels. A
// camera-only change finds it in the point-cloud cache (keyed by the scene's content, the settings
// that shape the cloud, and the seed) and renders the very image a fresh cloud would give.
struct PointCloud {
    std::vector<Surfel> surfels;
    std::vector<Lvoxel> lvoxels;
    PointOctree octree;  // refers to the two vectors above: a PointCloud never moves once built
    LvoxelStats lvoxel_stats;
    std::vector<uint32_t> indirect_group;  // the lvoxel whose indirect light each one shares
    std::vector<LvoxelOrigin> lvoxel_origins;  // for a recolour (empty: not possible)
    std::unique_ptr<std::atomic<uint8_t>[]> indirect_ready;
    std::unique_ptr<std::atomic<float>[]> indirect_value;
};

// The point-cloud cache: the last cloud made in this process, kept for the next render with the same
// key (the app re-rendering after an orbit). clear() drops it (the bench does, so that every run it
// times builds its own cloud).
void clear_point_cloud_cache();
size_t point_cloud_cache_bytes();

class PcbIntegrator : public Integrator {
  public:
    // `with_lvoxels`: pcbex; otherwise pcb.
    PcbIntegrator(const PcbSettings &settings, bool with_lvoxels);
    std::string name() const override { return with_lvoxels_ ? "pcbex" : "pcb"; }
    bool with_lvoxels() const { return with_lvoxels_; }
    int samples_per_pixel() const override { return settings_.spp; }
    int samples_per_pass() const override { return settings_.pass_spp; }
    double time_budget() const override { return settings_.time_budget; }
    std::vector<std::pair<std::string, double>> preprocess(const Scene &scene, const PreprocessContext &ctx) override;
    std::vector<std::pair<std::string, double>> statistics() const override;
    PixelSample sample(const Scene &scene, const Ray &ray, PCG32 &rng, RayCounters &counters) const override;

    const std::vector<Surfel> &surfels() const { return cloud_->surfels; }
    const std::vector<Lvoxel> &lvoxels() const { return cloud_->lvoxels; }
    const PointOctree &octree() const { return cloud_->octree; }
    // One gather ray from p: exact near field up to t_near (0: none), then the cloud. Public for tests
    // and debug views.
    CloudResult cast(const Scene &scene, const Vec3f &p, const Vec3f &dir, float cut, float t_near, PCG32 &rng,
                     RayCounters &counters) const;
    // How far gather rays from p are traced exactly: near_field surfel radii there.
    float near_distance(const Scene &scene, const Vec3f &p) const;
    // Indirect irradiance / pi at a surface point (what albedo multiplies): the gather.
    RGB gather_surface(const Scene &scene, const Vec3f &p, const Vec3f &n, PCG32 &rng, RayCounters &counters) const;

  private:
    struct SphereSampler;
    RGB lit_exactly(const Scene &scene, const SurfaceInteraction &hit, const Vec3f &dir, PCG32 &rng,
                    RayCounters &counters) const;
    RGB gather_volume(const Scene &scene, const Vec3f &p, const Vec3f &dir, float g, SphereSampler &sampler,
                      PCG32 &rng, RayCounters &counters) const;
    // The light a medium point ps on camera ray `ray` scatters back along it, before its albedo: direct
    // (shadow rays or the lvoxel cache) plus indirect (the lvoxel cache, or a gather, rouletted by
    // `weight`, the point's share of the pixel).
    RGB light_in_medium(const Scene &scene, const Ray &ray, const Vec3f &ps, float g, float weight,
                        SphereSampler &sphere, PCG32 &rng, RayCounters &counters) const;

    // The lazily gathered indirect in-scattered radiance of lvoxel i (volume_indirect = "cache"); the
    // value depends on i and the seed only, so whichever thread computes it first, the image is the same.
    RGB lvoxel_indirect(const Scene &scene, size_t i, RayCounters &counters) const;

    PcbSettings settings_;
    bool with_lvoxels_;
    bool direct_cache_, indirect_cache_;  // volume_direct / volume_indirect == "cache" (pcbex only)
    bool track_;                          // volume_estimator == "track"
    SurfelSettings surfel_settings_;
    DirectIntegrator direct_;
    PreprocessContext ctx_;
    std::shared_ptr<PointCloud> cloud_;
    bool cloud_reused_ = false;
    bool cloud_recoloured_ = false;  // made from the cached cloud by re-deriving its lvoxels' sigma_s
    GatherCache gather_cache_;
    RayCounters cache_counters_;
    bool ready_ = false;
    LvoxelCells lvoxel_cells_;       // the lvoxels' top-level and group cells (pcbex)
    LvoxelFootprint footprint_;      // lvoxel_footprint for this render's scene and film (pcbex)
    // `with_albedo` false: the key of what a recolour keeps (Scene::extinction_hash).
    uint64_t cloud_key(const Scene &scene, const PreprocessContext &ctx, bool with_albedo) const;
    // The lvoxel settings for this scene and film: the footprint's smallest edge added.
    LvoxelSettings lvoxel_settings(const Scene &scene, const PreprocessContext &ctx) const;
    DirectSettings cached_direct() const;  // the direct light of the surfels' and lvoxels' caches
    DirectSettings lvoxel_direct() const;  // the direct light of the lvoxels' cache
    std::shared_ptr<PointCloud> build_cloud(const Scene &scene, const PreprocessContext &ctx,
                                            std::vector<std::pair<std::string, double>> &phases) const;
    // A cloud of `base`'s scene after a change of the media's albedo alone: its surfels and lvoxels
    // with their light, sigma_s re-derived, the octree rebuilt; null when `base` cannot be recoloured.
    std::shared_ptr<PointCloud> recolour_cloud(const Scene &scene, const PointCloud &base, const PreprocessContext &ctx,
                                               std::vector<std::pair<std::string, double>> &phases) const;
};

}  // namespace lvox
