#include "lvox/integrators/pcb.h"

#include <chrono>
#include <cmath>
#include <mutex>
#include <stdexcept>

#include "lvox/content_hash.h"

#include "lvox/integrators/camera_march.h"
#include "lvox/sampling.h"
#include "lvox/volume_tracking.h"

namespace lvox {

namespace {

SettingTable<PcbSettings> pcbex_table() {
    using P = PcbSettings;
    SettingTable<P> t;
    t.add("spp", &P::spp,
          "camera samples per pixel (gathers are shared); 2: with 4 light samples FLIP 0.038 in 2.7 s on the demo, "
          "where 4 x 1 gave 0.041 in 3.3 s",
          SettingRange::closed(1, 1 << 20))
        .add("pass_spp", &P::pass_spp, "camera samples per pixel in each progressive pass",
             SettingRange::closed(1, 1 << 24))
        .add("time_budget", &P::time_budget, "seconds after which no new pass starts (0: none)",
             SettingRange::at_least(0.0))
        .add("gather_samples", &P::gather_samples,
             "stratified hemisphere rays cast into the cloud per surface gather; 192 at a 4-pixel spacing gave the FLIP "
             "of 128 at 2 pixels (demo 0.0380 against 0.0381, Cornell box 0.0316 against 0.0314) in a third of the "
             "gather time",
             SettingRange::closed(1, 65536))
        .add("gather_spacing", &P::gather_spacing,
             "gather once per this many pixels per axis, interpolated on the surface between (1: every pixel, the "
             "thesis; 0: by the film, one per 40 rows up to 8: 6 at 240 rows, where against 4 the demo took 1.07 / 1.48 s "
             "at FLIP 0.0403 / 0.0386 and the Cornell box 0.70 / 0.96 s at 0.0342 / 0.0323, 1.2x sooner to its error "
             "(the atrium at 320x240 the same); 8 at 480, where the atrium reached its error 4.9x sooner than mc, "
             "against 4.3x at 4)",
             SettingRange::closed(0, 64))
        .add("gather_refine", &P::gather_refine,
             "error-driven gather placement: a corner between coarse ones that agree within this fraction of their "
             "light is interpolated (0: gather every corner); 0.2 halves the gather time for +0.0005 FLIP (demo, "
             "Cornell box)",
             SettingRange::closed(0.0, 10.0))
        .add("volume_gather_samples", &P::volume_gather_samples,
             "sphere rays per march step in media (x8 per cached lvoxel; the thesis: 16); 1 (with the tent-filtered "
             "cache read, which averages neighbours' gathers): against 2 the 2 mm head CT rendered 40 % faster at its "
             "FLIP (skin 0.0075 / 0.0074, bone 0.0053 / 0.0053), the demo 0.0382 / 0.0385 in 0.5 s less, the "
             "atrium's bunny at 320x240 0.0460 / 0.0463, the thesis head at 64^3 0.0594 / 0.0599 (against 256 spp)",
             SettingRange::closed(1, 4096))
        .add("cluster_cut", &P::cluster_cut,
             "octree nodes under this fraction of one gather ray's solid angle are used whole (0: never)",
             SettingRange::closed(0.0, 100.0))
        .add("near_field", &P::near_field, "gather rays trace the triangles exactly for this many surfel radii",
             SettingRange::closed(0.0, 1000.0))
        .add("thesis_eq41", &P::thesis_eq41,
             "the thesis' estimator (K_vol + Tr K_amb/(atten t^2)) N.w instead of the consistent one")
        .add("thesis_attenuation", &P::thesis_attenuation, "the thesis' atten factor (thesis_eq41 only)",
             SettingRange::above(0.0))
        .add("volume_direct", &P::volume_direct, "direct light in media: shadow rays, or the lvoxel cache (read through the tent filter; shadow rays "
             "still in optically thick boxes, outside every lvoxel and in media with g != 0)",
             {"shadow", "cache"})
        .add("volume_indirect", &P::volume_indirect,
             "indirect light in media: gather at every march step (the thesis) or the lazily gathered lvoxel cache "
             "(isotropic: media with g != 0 are gathered per step either way)",
             {"gather", "cache"})
        .add("volume_estimator", &P::volume_estimator,
             "camera rays in media: march (the thesis: every step lit, low noise per sample, a shadow ray per lit "
             "step) or track (delta tracking to one collision per sample, lit there: mc's first vertex with the "
             "cached indirect light)",
             {"march", "track"});
    add_march_settings(t);
    t.add("volume_light_threshold", &P::volume_light_threshold,
          "march steps weighing less than this are lit with probability weight / threshold (unbiased Russian "
          "roulette); 0.02 lit 1.7 s more steps in the atrium for 0.0006 FLIP",
          SettingRange::above_to(0.0, 1.0))
        .add("light_samples", &P::light_samples,
             "area-light samples (and environment sample pairs) per camera hit (the penumbra noise is the camera samples')",
             SettingRange::closed(1, 1024))
        .add("surfel_sampler", &P::surfel_sampler,
             "uniform on the triangles (view-independent: the cloud survives camera moves) or view (the thesis' "
             "sampling camera)",
             {"uniform", "view"})
        .add("surfel_radius", &P::surfel_radius, "wanted surfel radius [world units] (0: 0.4% of the scene radius)",
             SettingRange::at_least(0.0))
        .add("screen_footprint", &P::screen_footprint,
             "uniform sampler: the radius follows this many pixels' footprint (0: off)", SettingRange::closed(0.0, 1000.0))
        .add("view_pullback", &P::view_pullback, "view sampler: sampling camera moved back [scene radii]",
             SettingRange::closed(0.0, 10.0))
        .add("view_fov", &P::view_fov, "view sampler: smallest field of view [degrees]", SettingRange::open(1.0, 179.0))
        .add("view_rate", &P::view_rate, "view sampler: rays per pixel per axis", SettingRange::closed(0.25, 8.0))
        .add("surfel_light_samples", &P::surfel_light_samples,
             "area-light samples (and environment pairs) per surfel side; 1: a gather averages hundreds of surfels, and 4 cost the demo 0.5 s for "
             "no change in FLIP (0.0383 against 0.0381; Cornell box 0.0313 against 0.0314)",
             SettingRange::closed(1, 1024))
        .add("lvoxel_size", &P::lvoxel_size,
             "largest lvoxel edge [voxels: edges of a cube of one voxel's volume, so that anisotropic scans get one "
             "lvoxel per voxel at size 1], or lvoxel_footprint's edge where larger; also the cells whose optically "
             "thin lvoxels share one indirect gather",
             SettingRange::closed(0.5, 256.0))
        .add("lvoxel_footprint", &P::lvoxel_footprint,
             "no lvoxel finer than this many pixels of the film where the camera can come nearest to it while "
             "orbiting its look-at point (so an orbit keeps the cloud; each box by its own distance, so a scan that "
             "reaches toward the camera keeps its core coarse: the 512^2-slice head in the atrium 0.40 M lvoxels, "
             "1.42 M by the nearest the medium comes to the orbiting camera; the camera's distance rounded down to an "
             "eighth of an octave, so a small dolly keeps the cloud, a pan does not); "
             "the top cells grow to the coarsest, and split where a box allows less; 0: off, the thesis); 2, by time "
             "to error at 320x240 (one "
             "process, medians of 3, measured to the nearest block): against 0 the demo "
             "1.31 / 2.12 s at FLIP 0.0386 / 0.0387, the 2 mm bone head 0.47 / 0.95 s at 0.0072 / 0.0058, the skin "
             "head 0.64 / 1.66 s at 0.0105 / 0.0074 (mc's time to error the same); the 512^2-slice head 2.1 s against "
             "3.8 s at 1 pixel and 7.4 s at 0, FLIP 0.0091 / 0.0091 / 0.0096",
             SettingRange::closed(0.0, 64.0))
        .add("lvoxel_min_size", &P::lvoxel_min_size,
             "smallest lvoxel edge of the adaptive split [voxels], at most lvoxel_size", SettingRange::closed(0.25, 256.0))
        .add("lvoxel_adaptive", &P::lvoxel_adaptive, "split lvoxels where the optical depth varies (false: a fixed grid of lvoxel_size, or of lvoxel_footprint's "
             "edge where coarser)")
        .add("lvoxel_samples", &P::lvoxel_samples, "sub-samples averaged per lvoxel", SettingRange::closed(1, 512))
        .add("lvoxel_split", &P::lvoxel_split,
             "split while sigma_t may vary by more than this optical depth across an lvoxel", SettingRange::above(0.0))
        .add("lvoxel_max_optical_size", &P::lvoxel_max_optical_size,
             "split lvoxels optically thicker than this; those still thicker at lvoxel_min_size are gathered per step, "
             "not cached (their centre is self-shadowed)",
             SettingRange::above(0.0))
        .add("lvoxel_filter", &P::lvoxel_filter,
             "read the lvoxels' cached light (indirect; direct with volume_direct = cache) through a tent of the box's width (trilinear in the mean); true: "
             "the thesis head at 64^3 lost its blocks (FLIP 0.065 to 0.058), demo and bone head unchanged, the skin "
             "head 0.0064 to 0.0075 at 2 spp (the jitter's noise)")
        .add("lvoxel_shadow_estimator", &P::lvoxel_shadow_estimator,
             "shadow rays of the lvoxels' cached direct light: march (as the camera's) or ratio tracking",
             {"march", "ratio"})
        .add("cache_shadow_optical_step", &P::cache_shadow_optical_step,
             "the most optical depth per step of the shadow marches of the cached light (surfels and lvoxels; the "
             "camera's: shadow_optical_step); 2: against 0.5 the demo took 2.02 / 2.42 s at FLIP 0.0387 both, the "
             "2 mm bone head 0.79 / 0.96 s at 0.0058 / 0.0056, the skin head 1.45 / 1.71 s at 0.0074 / 0.0071 "
             "(gathers average many points' light; 4 lost accuracy on the heads; 0: by length only)",
             SettingRange::closed(0.0, 100.0))
        .add("lvoxel_light_samples", &P::lvoxel_light_samples,
             "area-light samples (and environment pairs) when caching an lvoxel's light; 1: 4 cost the demo 1.1 s for no change (gathers "
             "average many lvoxels)",
             SettingRange::closed(1, 1024));
    return t;
}

// What only `pcbex` has: its lvoxels and the gathers and caches of light in media.
bool pcbex_only(const std::string &name) {
    return name.rfind("lvoxel_", 0) == 0 || name == "volume_gather_samples" || name == "volume_direct" ||
           name == "volume_indirect";
}

}  // namespace

const SettingTable<PcbSettings> &pcb_settings_table(bool with_lvoxels) {
    static const SettingTable<PcbSettings> pcbex = pcbex_table();
    static const SettingTable<PcbSettings> pcb = pcbex.without(pcbex_only);
    return with_lvoxels ? pcbex : pcb;
}

void PcbSettings::validate() const {
    pcb_settings_table(true).check(*this);
    if (!(lvoxel_min_size <= lvoxel_size))
        throw std::invalid_argument("lvoxel_min_size must be in [0.25, lvoxel_size] voxels");
}

IntegratorInfo pcb_integrator_info(bool with_lvoxels) {
    auto build = [with_lvoxels](const PcbSettings &s) { return std::make_shared<PcbIntegrator>(s, with_lvoxels); };
    IntegratorInfo info =
        with_lvoxels
            ? make_integrator_info<PcbSettings>(
                  "pcbex",
                  "point-based color bleeding extended with lvoxels (Gibson 2011): one indirect bounce on surfaces "
                  "and in media",
                  pcb_settings_table(true), build)
            : make_integrator_info<PcbSettings>(
                  "pcb", "point-based color bleeding (Christensen 2008): one indirect bounce on surfaces, media lit directly",
                  pcb_settings_table(false), build);
    info.point_cloud = true;
    return info;
}

SurfelSettings PcbSettings::surfels() const {
    SurfelSettings s;
    s.sampler = surfel_sampler == "view" ? SurfelSampler::View : SurfelSampler::Uniform;
    s.radius = surfel_radius;
    s.screen_footprint = screen_footprint;
    s.view_pullback = view_pullback;
    s.view_fov = view_fov;
    s.view_rate = view_rate;
    s.light_samples = surfel_light_samples;
    return s;
}

LvoxelSettings PcbSettings::lvoxels() const {
    LvoxelSettings s;
    s.size = lvoxel_size;
    s.min_size = lvoxel_min_size;
    s.adaptive = lvoxel_adaptive;
    s.samples = lvoxel_samples;
    s.split_threshold = lvoxel_split;
    s.max_optical_size = lvoxel_max_optical_size;
    s.light_samples = lvoxel_light_samples;
    return s;
}

DirectSettings PcbSettings::direct() const {
    DirectSettings d;
    d.spp = 1;
    d.light_samples = light_samples;
    d.step_size = step_size;
    d.optical_step = optical_step;
    d.shadow_step_size = shadow_step_size;
    d.shadow_estimator = shadow_estimator;
    d.shadow_optical_step = shadow_optical_step;
    d.min_transmittance = min_transmittance;
    return d;
}

namespace {
PcbSettings validated(const PcbSettings &s) {
    s.validate();
    return s;
}
double seconds_since(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}
}  // namespace

PcbIntegrator::PcbIntegrator(const PcbSettings &settings, bool with_lvoxels)
    : settings_(validated(settings)), with_lvoxels_(with_lvoxels),
      direct_cache_(with_lvoxels && settings.volume_direct == "cache"),
      indirect_cache_(with_lvoxels && settings.volume_indirect == "cache"),
      track_(settings.volume_estimator == "track"), surfel_settings_(settings.surfels()),
      direct_(settings.direct()) {}

namespace {

// The point-cloud cache: one entry (a cloud may be hundreds of MiB; the app's next render is the
// one that reuses it).
struct PointCloudCache {
    std::mutex mutex;
    uint64_t key = 0;
    uint64_t extinction_key = 0;  // the key without the media's albedo: a recolour's base
    std::shared_ptr<PointCloud> cloud;
    static PointCloudCache &instance() {
        static PointCloudCache cache;
        return cache;
    }
};

size_t cloud_bytes(const PointCloud &c) {
    return c.surfels.capacity() * sizeof(Surfel) + c.lvoxels.capacity() * sizeof(Lvoxel) + c.octree.bytes() +
           c.lvoxels.size() * (sizeof(std::atomic<uint8_t>) + 3 * sizeof(std::atomic<float>)) +
           c.indirect_group.capacity() * sizeof(uint32_t) + c.lvoxel_origins.capacity() * sizeof(LvoxelOrigin);
}

}  // namespace

void clear_point_cloud_cache() {
    PointCloudCache &cache = PointCloudCache::instance();
    std::lock_guard<std::mutex> lock(cache.mutex);
    cache.cloud.reset();
    cache.key = 0;
}

size_t point_cloud_cache_bytes() {
    PointCloudCache &cache = PointCloudCache::instance();
    std::lock_guard<std::mutex> lock(cache.mutex);
    return cache.cloud ? cloud_bytes(*cache.cloud) : 0;
}

uint64_t PcbIntegrator::cloud_key(const Scene &scene, const PreprocessContext &ctx, bool with_albedo) const {
    // Everything the cloud's making reads: the scene's content, the seed, and every setting but those
    // that only the camera samples and the film-space gathers use.
    ContentHasher h;
    h.value(with_albedo ? scene.content_hash() : scene.extinction_hash());
    h.value(ctx.seed);
    h.value(with_lvoxels_);
    const PcbSettings &s = settings_;
    for (const std::string *str :
         {&s.volume_direct, &s.volume_indirect, &s.surfel_sampler, &s.shadow_estimator, &s.lvoxel_shadow_estimator})
        h.string(*str);
    for (float f : {s.cluster_cut, s.near_field, s.shadow_step_size, s.shadow_optical_step, s.cache_shadow_optical_step,
                    s.min_transmittance,
                    s.surfel_radius, s.screen_footprint, s.view_pullback, s.view_fov, s.view_rate, s.lvoxel_size,
                    s.lvoxel_min_size, s.lvoxel_split, s.lvoxel_max_optical_size, s.step_size, s.optical_step})
        h.value(f);
    for (int i : {s.volume_gather_samples, s.surfel_light_samples, s.lvoxel_samples, s.lvoxel_light_samples,
                  s.light_samples, int(s.lvoxel_adaptive)})
        h.value(i);
    // The lvoxels' edges follow the film's footprint about the look-at point (an orbit keeps it).
    if (with_lvoxels_) {
        h.value(footprint_.pivot);
        for (float f : {footprint_.radius, footprint_.slope, footprint_.top_edge, footprint_.min_edge}) h.value(f);
    }
    // The view sampler and the footprint-following radius place surfels by the camera and film.
    if (s.surfel_sampler == "view" || s.screen_footprint > 0.0f) {
        h.value(scene.camera().position());
        h.value(scene.camera().forward());
        h.value(scene.camera().tan_half_fov());
        h.value(ctx.width);
        h.value(ctx.height);
    }
    return h.digest();
}

namespace {
// What every new cloud ends with: its lvoxels' indirect-light cache, empty (filled lazily), and the octree.
void finish_cloud(PointCloud &cloud, const PreprocessContext &ctx, std::vector<std::pair<std::string, double>> &phases) {
    const size_t n = cloud.lvoxels.size();
    cloud.indirect_ready.reset(new std::atomic<uint8_t>[n]);
    cloud.indirect_value.reset(new std::atomic<float>[3 * n]);
    for (size_t i = 0; i < n; ++i) cloud.indirect_ready[i].store(0, std::memory_order_relaxed);
    auto t = std::chrono::steady_clock::now();
    if (!ctx.cancelled()) cloud.octree.build(cloud.surfels, cloud.lvoxels, ctx.threads, 8, ctx.cancel);
    phases.emplace_back("octree_build", seconds_since(t));
}
}  // namespace

DirectSettings PcbIntegrator::cached_direct() const {
    DirectSettings d = settings_.direct();
    d.shadow_optical_step = settings_.cache_shadow_optical_step;
    return d;
}

DirectSettings PcbIntegrator::lvoxel_direct() const {
    DirectSettings d = cached_direct();
    d.shadow_estimator = settings_.lvoxel_shadow_estimator;
    return d;
}

LvoxelSettings PcbIntegrator::lvoxel_settings(const Scene &scene, const PreprocessContext &ctx) const {
    LvoxelSettings s = settings_.lvoxels();
    s.footprint = footprint_;
    return s;
}

std::shared_ptr<PointCloud> PcbIntegrator::build_cloud(const Scene &scene, const PreprocessContext &ctx,
                                                       std::vector<std::pair<std::string, double>> &phases) const {
    auto cloud = std::make_shared<PointCloud>();
    // Surfels: placed, then lit (direct light with shadow rays through the media).
    auto t0 = std::chrono::steady_clock::now();
    cloud->surfels = sample_surfels(scene, surfel_settings_, ctx);
    if (!ctx.cancelled()) light_surfels(scene, cloud->surfels, surfel_settings_, cached_direct(), ctx);
    phases.emplace_back("surfel_sampling", seconds_since(t0));
    // Lvoxels (pcbex only): "traditional PCB" keeps the media out of the cloud.
    auto t1 = std::chrono::steady_clock::now();
    if (with_lvoxels_ && !ctx.cancelled())
        cloud->lvoxels = sample_lvoxels(scene, lvoxel_settings(scene, ctx), lvoxel_direct(), ctx, &cloud->lvoxel_stats,
                                        &cloud->indirect_group, &cloud->lvoxel_origins);
    phases.emplace_back("lvoxel_sampling", seconds_since(t1));
    finish_cloud(*cloud, ctx, phases);
    return cloud;
}

std::shared_ptr<PointCloud> PcbIntegrator::recolour_cloud(const Scene &scene, const PointCloud &base,
                                                           const PreprocessContext &ctx,
                                                           std::vector<std::pair<std::string, double>> &phases) const {
    if (base.lvoxel_origins.size() != base.lvoxels.size()) return nullptr;
    auto t0 = std::chrono::steady_clock::now();
    auto cloud = std::make_shared<PointCloud>();
    cloud->surfels = base.surfels;  // lit through the media's extinction, which is unchanged
    cloud->lvoxels = base.lvoxels;
    if (!recolour_lvoxels(scene, lvoxel_settings(scene, ctx), ctx, base.lvoxel_origins, cloud->lvoxels))
        return nullptr;
    cloud->lvoxel_stats = base.lvoxel_stats;
    cloud->indirect_group = base.indirect_group;
    cloud->lvoxel_origins = base.lvoxel_origins;
    phases.emplace_back("lvoxel_recolour", seconds_since(t0));
    // The indirect light cached per lvoxel is what the others scatter: gathered anew, lazily.
    finish_cloud(*cloud, ctx, phases);
    return cloud;
}

std::vector<std::pair<std::string, double>> PcbIntegrator::preprocess(const Scene &scene,
                                                                      const PreprocessContext &ctx) {
    ctx_ = ctx;
    ctx_.cancel = nullptr;  // only preprocessing may poll it; sample() never does
    std::vector<std::pair<std::string, double>> phases;
    // Once per render: it scans the majorant blocks (the cloud's key and its lvoxels both read it).
    footprint_ = with_lvoxels_ ? lvoxel_footprint(scene, ctx.height, settings_.lvoxel_footprint) : LvoxelFootprint{};
    // pcb's cloud holds surfels alone, lit through the media's extinction: their albedo is not in it.
    const uint64_t key = cloud_key(scene, ctx, with_lvoxels_);
    const uint64_t extinction_key = with_lvoxels_ ? cloud_key(scene, ctx, false) : key;
    PointCloudCache &cache = PointCloudCache::instance();
    std::shared_ptr<PointCloud> recolour_base;
    {
        std::lock_guard<std::mutex> lock(cache.mutex);
        if (cache.cloud && cache.key == key) cloud_ = cache.cloud;
        else if (cache.cloud && cache.extinction_key == extinction_key) recolour_base = cache.cloud;
    }
    cloud_reused_ = bool(cloud_);
    cloud_recoloured_ = false;
    if (cloud_reused_) {
        phases.emplace_back("point_cloud_reused", 0.0);
    } else {
        if (recolour_base) {
            cloud_ = recolour_cloud(scene, *recolour_base, ctx, phases);
            cloud_recoloured_ = bool(cloud_);
            if (!cloud_) phases.clear();
        }
        if (!cloud_) cloud_ = build_cloud(scene, ctx, phases);
        if (!ctx.cancelled()) {  // a cut-short cloud is this render's only
            std::lock_guard<std::mutex> lock(cache.mutex);
            cache.key = key;
            cache.extinction_key = extinction_key;
            cache.cloud = cloud_;
        }
    }
    if (with_lvoxels_) lvoxel_cells_ = LvoxelCells(scene, lvoxel_settings(scene, ctx));
    ready_ = true;
    // Gathers shared by neighbouring pixels (film-space irradiance interpolation): made for this view.
    const int spacing = settings_.gather_spacing > 0 ? settings_.gather_spacing : std::clamp(ctx.height / 40, 1, 8);
    if (spacing > 1 && !ctx.cancelled()) {
        auto t3 = std::chrono::steady_clock::now();
        gather_cache_.build(scene, ctx_, spacing,
                            [&](const Vec3f &p, const Vec3f &n, PCG32 &rng, RayCounters &c) {
                                return gather_surface(scene, p, n, rng, c);
                            },
                            cache_counters_, settings_.gather_refine);
        phases.emplace_back("gather_cache", seconds_since(t3));
    }
    return phases;
}

namespace {
// The lvoxel gathers the indirect cache can make: one per group of lvoxels sharing one.
size_t shared_gathers(const PointCloud &c) {
    size_t n = 0;
    for (size_t i = 0; i < c.indirect_group.size(); ++i) n += c.indirect_group[i] == i;
    return n;
}
}  // namespace

std::vector<std::pair<std::string, double>> PcbIntegrator::statistics() const {
    if (!cloud_) return {};
    const PointCloud &c = *cloud_;
    double surfel_bytes = double(c.surfels.capacity() * sizeof(Surfel));
    double lvoxel_bytes = double(c.lvoxels.capacity() * sizeof(Lvoxel));
    double octree_bytes = double(c.octree.bytes());
    return {
        {"surfels", double(c.surfels.size())},
        {"lvoxels", double(c.lvoxels.size())},
        {"octree_nodes", double(c.octree.node_count())},
        {"octree_depth", double(c.octree.depth())},
        {"occupied_voxels", double(c.lvoxel_stats.occupied_voxels)},
        {"lvoxel_cells_visited", double(c.lvoxel_stats.cells_visited)},
        {"lvoxels_buried", double(c.lvoxel_stats.buried)},
        {"lvoxel_indirect_gathers", double(shared_gathers(c))},
        {"point_cloud_reused", cloud_reused_ ? 1.0 : 0.0},
        {"point_cloud_recoloured", cloud_recoloured_ ? 1.0 : 0.0},
        {"bytes_surfels", surfel_bytes},
        {"bytes_lvoxels", lvoxel_bytes},
        {"bytes_octree", octree_bytes},
        {"gather_records", double(gather_cache_.size())},
        {"gather_records_gathered", double(gather_cache_.gathered())},
        {"gather_records_interpolated", double(gather_cache_.interpolated())},
        {"gather_records_edge", double(gather_cache_.edge_gathered())},
        {"gather_cache_rays", double(cache_counters_.cloud_rays)},
        {"bytes_point_cloud", surfel_bytes + lvoxel_bytes + octree_bytes},
    };
}

float PcbIntegrator::near_distance(const Scene &scene, const Vec3f &p) const {
    return settings_.near_field * surfel_target_radius(scene, surfel_settings_, ctx_, p);
}

// The radiance a gather ray arriving along `dir` gets from a surface it met exactly: the direct light
// the surface reflects (its diffuse albedo times the irradiance / pi), as a surfel caches it.
RGB PcbIntegrator::lit_exactly(const Scene &scene, const SurfaceInteraction &hit, const Vec3f &dir, PCG32 &rng,
                               RayCounters &counters) const {
    const Material &m = scene.materials()[hit.material];
    if (!(max_component(m.albedo) > 0.0f)) return RGB(0.0f);
    Vec3f n = dot(hit.ng, dir) < 0.0f ? hit.ng : -hit.ng;  // the side the ray sees
    return m.albedo * direct_.direct_light(scene, scene.offset_point(hit.p, hit.ng, n), n, n, true, 0.0f, rng, counters);
}

CloudResult PcbIntegrator::cast(const Scene &scene, const Vec3f &p, const Vec3f &dir, float cut, float t_near,
                                PCG32 &rng, RayCounters &counters) const {
    CloudQuery q;
    q.cut_solid_angle = cut;
    q.lvoxels = with_lvoxels_;
    q.min_transmittance = settings_.min_transmittance;
    // Near field: discs next to the origin would leak or over-occlude at creases, so the first
    // few surfel radii are traced against the triangles, and a surface found there is lit exactly.
    SurfaceInteraction near;
    if (t_near > 0.0f) {
        q.surfel_tmin = t_near;
        near = scene.intersect(Ray{p, dir}, t_near);
        counters.near_field_rays++;
        if (near.valid()) q.tmax = near.t;
    }
    CloudResult r = cloud_->octree.trace(Ray{p, dir}, q, counters);
    // A disc that pokes through another surface (at a crease, or where a wall crosses a floor) shows
    // the light of its centre's side on the other side too. When geometry separates the hit from the
    // disc's centre, the ray is traced against the triangles instead and what it really meets first
    // is lit exactly (usually the disc's own plane there; at a corner, the wall the cloud let it through).
    if (!near.valid() && r.surfel != UINT32_MAX) {
        const Surfel &s = cloud_->surfels[r.surfel];
        Vec3f side = dot(s.n, dir) < 0.0f ? s.n : -s.n;  // the side the ray sees
        Vec3f hit = p + dir * r.t_surface;
        float eps = 1e-3f * s.radius;
        Vec3f from = s.p + side * eps;
        counters.shadow_rays++;
        if (scene.occluded(Ray{from, hit + side * eps - from}, 1.0f - 1e-4f)) {
            SurfaceInteraction exact = scene.intersect(Ray{p, dir}, r.t_surface + 2.0f * s.radius);
            r.L_surface = exact.valid() ? lit_exactly(scene, exact, dir, rng, counters) : RGB(0.0f);
        }
    }
    if (near.valid()) {
        r.L_surface = lit_exactly(scene, near, dir, rng, counters);
        r.hit_surface = true;
        r.t_surface = near.t;
    }
    return r;
}

RGB PcbIntegrator::gather_surface(const Scene &scene, const Vec3f &p, const Vec3f &n, PCG32 &rng,
                                  RayCounters &counters) const {
    const int N = settings_.gather_samples;
    const int nx = std::max(1, int(std::sqrt(double(N)))), ny = N / nx, strat = nx * ny;
    const float cut = settings_.cluster_cut * (2.0f * kPi / float(N));
    const float t_near = near_distance(scene, p);
    RGB sum(0.0f);
    for (int k = 0; k < N; ++k) {
        float u1, u2;
        if (k < strat) {
            u1 = (float(k % nx) + rng.next_float()) / float(nx);
            u2 = (float(k / nx) + rng.next_float()) / float(ny);
        } else {
            u1 = rng.next_float();
            u2 = rng.next_float();
        }
        // Cosine-weighted: the estimator of E/pi is the plain mean of the radiances.
        Vec3f wi = sample_cosine_hemisphere(n, std::min(u1, 0.99999994f), u2);
        CloudResult r = cast(scene, p, wi, cut, t_near, rng, counters);
        if (!settings_.thesis_eq41) {
            // A ray that leaves the cloud adds no environment: direct_light's shadow rays count it already.
            sum += r.L();
        } else {
            // The thesis: K_vol + Tr K_amb / (atten t^2), weighted by N.w once more.
            float cos_theta = std::max(0.0f, dot(n, wi));
            RGB amb = r.hit_surface ? r.L_surface * (1.0f / (settings_.thesis_attenuation * r.t_surface * r.t_surface))
                                    : RGB(0.0f);
            sum += (r.L_volume + r.T * amb) * cos_theta;
        }
    }
    return sum * (1.0f / float(N));
}

// One stratified set of 8 x n directions per camera ray, in 8 interleaved sub-samplers of n: each
// sub-sampler alone covers the whole sphere (one stratum per band of u1), and every 8 march steps
// use all 8 x n strata once. A random rotation (Cranley-Patterson) per camera ray decorrelates pixels.
struct PcbIntegrator::SphereSampler {
    float shift1 = 0, shift2 = 0;
    uint8_t order[8] = {0, 1, 2, 3, 4, 5, 6, 7};
    int step = 0;
    explicit SphereSampler(PCG32 &rng) {
        shift1 = rng.next_float();
        shift2 = rng.next_float();
        for (int i = 7; i > 0; --i) std::swap(order[i], order[rng.next_u32() % uint32_t(i + 1)]);
    }
};

RGB PcbIntegrator::gather_volume(const Scene &scene, const Vec3f &p, const Vec3f &dir, float g,
                                 SphereSampler &sampler, PCG32 &rng, RayCounters &counters) const {
    const int n = settings_.volume_gather_samples;
    const int sub = sampler.order[sampler.step++ % 8];
    const float cut = settings_.cluster_cut * (4.0f * kPi / float(8 * n));
    const float t_near = near_distance(scene, p);
    RGB sum(0.0f);
    for (int i = 0; i < n; ++i) {
        int j = (3 * i + sub) % 8;
        float u1 = (float(i) + rng.next_float()) / float(n) + sampler.shift1;
        float u2 = (float(j) + rng.next_float()) / 8.0f + sampler.shift2;
        u1 -= std::floor(u1);
        u2 -= std::floor(u2);
        // Phase-function sampling: the in-scattered radiance is the plain mean.
        Vec3f wi = sample_hg(dir, g, u1, u2);
        sum += cast(scene, p, wi, cut, t_near, rng, counters).L();
    }
    return sum * (1.0f / float(n));
}

RGB PcbIntegrator::lvoxel_indirect(const Scene &scene, size_t i, RayCounters &counters) const {
    PointCloud &c = *cloud_;
    if (i < c.indirect_group.size()) i = c.indirect_group[i];
    if (c.indirect_ready[i].load(std::memory_order_acquire))
        return {c.indirect_value[3 * i].load(std::memory_order_relaxed),
                c.indirect_value[3 * i + 1].load(std::memory_order_relaxed),
                c.indirect_value[3 * i + 2].load(std::memory_order_relaxed)};
    // 8 x n stratified directions over the sphere from the lvoxel's centre (isotropic phase).
    const int n = 8 * settings_.volume_gather_samples;
    const int nz = std::max(1, int(std::sqrt(double(n) / 2.0))), nphi = std::max(1, n / nz);
    const float cut = settings_.cluster_cut * (4.0f * kPi / float(nz * nphi));
    PCG32 rng(mix64(ctx_.seed ^ 0xbb67ae8584caa73bull), i);
    const Vec3f p = c.lvoxels[i].center;
    const float t_near = near_distance(scene, p);
    RGB sum(0.0f);
    for (int a = 0; a < nz; ++a)
        for (int b = 0; b < nphi; ++b) {
            float u1 = (float(a) + rng.next_float()) / float(nz), u2 = (float(b) + rng.next_float()) / float(nphi);
            Vec3f wi = sample_hg(Vec3f(0, 0, 1), 0.0f, u1, u2);
            sum += cast(scene, p, wi, cut, t_near, rng, counters).L();
        }
    RGB L = sum * (1.0f / float(nz * nphi));
    for (int k = 0; k < 3; ++k) c.indirect_value[3 * i + k].store(L[k], std::memory_order_relaxed);
    c.indirect_ready[i].store(1, std::memory_order_release);
    return L;
}

RGB PcbIntegrator::light_in_medium(const Scene &scene, const Ray &ray, const Vec3f &ps, float g, float weight,
                                   SphereSampler &sphere, PCG32 &rng, RayCounters &counters) const {
    const bool direct_cache = direct_cache_, indirect_cache = indirect_cache_;
    const Lvoxel *lv = (direct_cache || indirect_cache) ? cloud_->octree.lvoxel_at(ps) : nullptr;
    // The cache holds what an lvoxel gathers at its centre: right where the box is optically
    // thin, black inside a thick one (a box of bone that the split could not make thinner,
    // whose lit skin is a fraction of it). Thick boxes are lit and gathered where the ray scatters.
    auto thin_box = [&](const Lvoxel *l) {
        return l && max_component(l->sigma_t) * 2.0f * l->half <= settings_.lvoxel_max_optical_size;
    };
    // The caches are constant over a box (the indirect one over a whole cell where its lvoxels share
    // one gather): they are read at a point jittered by a tent of that width per axis, which in the
    // mean interpolates them trilinearly between neighbours (blocks showed on coarse scans). A point
    // that falls outside the media, or into a thick box, reads its own box.
    auto tent_jittered = [&](float width) -> const Lvoxel * {
        auto tent = [&rng]() {
            float u = rng.next_float();
            return u < 0.5f ? std::sqrt(2.0f * u) - 1.0f : 1.0f - std::sqrt(2.0f - 2.0f * u);
        };
        const float tx = tent(), ty = tent(), tz = tent();  // in this order: deterministic
        const Lvoxel *near = cloud_->octree.lvoxel_at(ps + Vec3f(tx, ty, tz) * width);
        return thin_box(near) ? near : lv;
    };
    RGB L(0.0f);
    if (direct_cache && std::fabs(g) < 1e-3f && thin_box(lv)) {  // cached as isotropic
        L = (settings_.lvoxel_filter ? tent_jittered(2.0f * lv->half) : lv)->S;
    } else {
        L = direct_.direct_light(scene, ps, Vec3f(0.0f), -ray.d, false, g, rng, counters);
    }
    if (indirect_cache && std::fabs(g) < 1e-3f && (thin_box(lv) || !lv)) {
        if (lv) {
            size_t i = size_t(lv - cloud_->lvoxels.data());
            if (settings_.lvoxel_filter) {
                const bool shared = i < cloud_->indirect_group.size() && cloud_->indirect_group[i] != i;
                i = size_t(tent_jittered(shared ? lvoxel_cells_.group_edge_at(lv->center) : 2.0f * lv->half) - cloud_->lvoxels.data());
            }
            L += lvoxel_indirect(scene, i, counters);
        }
    } else if (with_lvoxels_) {
        // Russian roulette on faint points for the (dear) gather.
        constexpr float kGatherThreshold = 0.05f;
        float p_gather = std::min(1.0f, weight / kGatherThreshold);
        if (p_gather >= 1.0f || rng.next_float() < p_gather)
            L += gather_volume(scene, ps, ray.d, g, sphere, rng, counters) * (1.0f / p_gather);
    }
    return L;
}

PixelSample PcbIntegrator::sample(const Scene &scene, const Ray &ray, PCG32 &rng, RayCounters &counters) const {
    if (!ready_) throw std::logic_error("pcb integrator used before preprocess()");
    PixelSample out;
    counters.camera_rays++;
    SurfaceInteraction si = scene.intersect(ray);
    CameraMarch march;
    march.depth = si.valid() ? si.t : 0.0f;

    if (scene.has_media() && track_) {
        // ---- Free flight along the camera ray: one collision per camera sample, lit there ----
        // (mc's first vertex, with the cached indirect light in place of the rest of the path)
        RGB beta(1.0f);
        MediumInteraction mi = sample_medium_collision(scene, ray, si.t, rng, beta, counters);
        if (mi.event == MediumEvent::Scattered) {
            const MediumSample &ms = mi.sample;
            const float g = mi.medium ? mi.medium->phase_g() : 0.0f;
            SphereSampler sphere(rng);
            const RGB w = beta * ms.albedo;
            out.L += w * light_in_medium(scene, ray, ray.at(mi.t), g, max_component(w), sphere, rng, counters);
            out.albedo += beta * ms.albedo;
            march.T = RGB(0.0f);
            march.depth = mi.t;
            march.depth_set = true;
        } else {
            march.T = beta;
        }
    } else if (scene.has_media()) {
        // ---- Volume integration along the camera ray (thesis 4.5.4, step 5) ----
        thread_local std::vector<MediumRay> mrays;
        thread_local std::vector<MajorantPiece> pieces;
        scene.medium_rays(ray, mrays);
        if (!mrays.empty()) {
            scene.majorant_pieces(mrays, 0.0f, si.t, pieces);
            const float step = settings_.step_size * scene.min_voxel_size();
            const float jitter = rng.next_float();
            SphereSampler sphere(rng);
            march_camera_ray(scene, mrays, pieces, step, settings_.optical_step, jitter, settings_.min_transmittance,
                             true, rng, counters, out, march,
                             [&](float t_step, float, float dt, const MediumSample &ms, const RGB &T, const RGB &,
                                 float wmax) {
                // Russian roulette on faint steps.
                const float p_light = std::min(1.0f, wmax / settings_.volume_light_threshold);
                if (!(wmax > 0.0f && (p_light >= 1.0f || rng.next_float() < p_light))) return;
                // The step is lit at a point drawn in proportion to its transmittance (as `direct`).
                StepPoint sp = sample_step_point(T, ms.sigma_t, dt, rng.next_float());
                const GridMedium *medium = scene.scattering_medium(mrays, t_step + sp.s, rng.next_float());
                const float g = medium ? medium->phase_g() : 0.0f;
                out.L += sp.weight * ms.albedo *
                         light_in_medium(scene, ray, ray.at(t_step + sp.s), g, wmax, sphere, rng, counters) *
                         (1.0f / p_light);
            });
        }
    }
    // ---- The surface: emission, direct light, and the gather from the cloud ----
    shade_camera_hit(
        scene, ray, si, march, out,
        [&](const Vec3f &p, const Vec3f &n, const Vec3f &wo) {
            return direct_.direct_light(scene, p, n, wo, true, 0.0f, rng, counters);
        },
        [&](const Vec3f &p, const Vec3f &n, const RGB &albedo, RGB &Lo) {
            RGB E;
            if (!gather_cache_.lookup(scene, ray, si.p, n, E)) {
                if (!gather_cache_.empty()) counters.gather_fallbacks++;
                E = gather_surface(scene, p, n, rng, counters);
                gather_cache_.remember(scene, ray, si.p, n, E);
            }
            Lo += albedo * E;
        });
    return out;
}

}  // namespace lvox
