// The interface every integrator implements, and what one camera sample returns.
#pragma once

#include <atomic>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "lvox/rng.h"
#include "lvox/scene.h"

namespace lvox {

// What one camera ray contributes: radiance and the auxiliary outputs (AOVs).
struct PixelSample {
    RGB L{0.0f};        // linear radiance
    RGB albedo{0.0f};   // expected albedo along the ray (volume samples and surface)
    Vec3f normal{0.0f}; // surface normal facing the camera (0 when no surface)
    RGB emission{0.0f}; // the part of L emitted by what the camera sees directly (lights, background), as
                        // attenuated on the way: a denoiser leaves it out (sharp HDR edges it would smear)
    float depth = 0.0f; // distance to the first surface, or to where transmittance drops below 1/2
    float alpha = 0.0f; // 1 - transmittance to the background
};

// Work counters, kept per thread and summed at the end (no atomics in the hot loop).
struct RayCounters {
    uint64_t camera_rays = 0;  // one per path
    uint64_t bounce_rays = 0;  // rays after the first scattering (path tracing)
    uint64_t shadow_rays = 0;
    uint64_t medium_steps = 0;
    uint64_t shadow_medium_steps = 0;
    // Point-based gathering: rays cast into the point cloud, what answered them, and the rays
    // traced exactly against the triangles because they start next to a surface (near field).
    uint64_t cloud_rays = 0;
    uint64_t cloud_cluster_hits = 0;  // octree nodes used whole (far field)
    uint64_t cloud_leaf_hits = 0;     // single surfels and lvoxels
    uint64_t near_field_rays = 0;
    uint64_t gather_fallbacks = 0;    // camera hits no shared gather covered, gathered on their own
    void add(const RayCounters &o) {
        gather_fallbacks += o.gather_fallbacks;
        cloud_rays += o.cloud_rays;
        cloud_cluster_hits += o.cloud_cluster_hits;
        cloud_leaf_hits += o.cloud_leaf_hits;
        near_field_rays += o.near_field_rays;
        camera_rays += o.camera_rays;
        bounce_rays += o.bounce_rays;
        shadow_rays += o.shadow_rays;
        medium_steps += o.medium_steps;
        shadow_medium_steps += o.shadow_medium_steps;
    }
};

// What an integrator's preprocessing may know of the render: the film, the seed, the thread count,
// and the render's cancel flag (long preprocessing polls it and returns early).
// A point cloud (or other preprocessing result) would need more memory than the render may use.
class MemoryBudgetError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

struct PreprocessContext {
    int width = 1, height = 1;
    uint64_t seed = 0;
    int threads = 1;
    const std::atomic<bool> *cancel = nullptr;
    size_t memory_budget = 0;  // bytes preprocessing may allocate; 0: no limit
    bool cancelled() const { return cancel && cancel->load(std::memory_order_relaxed); }
    // Throws MemoryBudgetError when `count` items of `item_bytes` would exceed the budget (checked
    // before the allocation, with the item count in the message so the user knows what to coarsen).
    void check_budget(size_t count, size_t item_bytes, const char *what, const char *remedy) const {
        if (memory_budget == 0) return;
        const double need = double(count) * double(item_bytes);
        if (need > double(memory_budget))
            throw MemoryBudgetError(std::string("the point cloud needs ") + std::to_string(count) + " " + what +
                                    " (" + std::to_string(int64_t(need / 1048576.0)) + " MiB), above the " +
                                    std::to_string(int64_t(double(memory_budget) / 1048576.0)) +
                                    " MiB this render may use; " + remedy);
    }
};

class Integrator {
  public:
    virtual ~Integrator() = default;
    virtual std::string name() const = 0;
    virtual int samples_per_pixel() const = 0;
    // Progressive rendering: samples per pixel in each pass over the image, and an optional time
    // budget in seconds (0: none) after which no new pass starts. One pass by default.
    virtual int samples_per_pass() const { return samples_per_pixel(); }
    virtual double time_budget() const { return 0.0; }
    // Work done once before the pixels (point clouds, caches); returns named phase timings.
    virtual std::vector<std::pair<std::string, double>> preprocess(const Scene &, const PreprocessContext &) {
        return {};
    }
    // Named counts and sizes of what preprocessing built (point-cloud elements, bytes).
    virtual std::vector<std::pair<std::string, double>> statistics() const { return {}; }
    // Radiance and AOVs along one camera ray.
    virtual PixelSample sample(const Scene &scene, const Ray &ray, PCG32 &rng, RayCounters &counters) const = 0;
};

}  // namespace lvox
