// The direct light a point cloud caches: surfels their reflected light on both sides, lvoxels the
// light they scatter. One loop for both: in parallel, each point with its own random generator
// (seed, salt, index), so the cache is the same whatever the thread count.
#pragma once

#include <cstddef>
#include <cstdint>

#include "lvox/integrators/direct.h"
#include "lvox/parallel.h"
#include "lvox/rng.h"

namespace lvox {

// light(i, direct, rng, counters) stores point i's light; `direct` uses `light_samples` area-light
// samples and the shadow settings of `direct_settings`.
template <class Light>
void cache_direct_light(size_t count, const DirectSettings &direct_settings, int light_samples, uint64_t salt,
                        size_t grain, const PreprocessContext &ctx, Light &&light) {
    DirectSettings ds = direct_settings;
    ds.light_samples = light_samples;
    DirectIntegrator direct(ds);
    parallel_for(count, ctx.threads, grain, [&](size_t b, size_t e) {
        if (ctx.cancelled()) return;
        RayCounters counters;
        for (size_t i = b; i < e; ++i) {
            PCG32 rng(mix64(ctx.seed ^ salt), i);
            light(i, direct, rng, counters);
        }
    });
}

}  // namespace lvox
