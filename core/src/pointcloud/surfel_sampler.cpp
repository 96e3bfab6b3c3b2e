#include <cmath>
#include <stdexcept>
#include <string>

#include "lvox/parallel.h"
#include "lvox/pointcloud/direct_cache.h"
#include "lvox/pointcloud/surfel.h"

namespace lvox {

namespace {

constexpr uint64_t kSurfelSalt = 0x5c1f7a3e9b24d861ull;
constexpr uint64_t kLightSalt = 0x9d3e0b7c2a61f485ull;

float auto_radius(const Scene &scene, const SurfelSettings &s) {
    return s.radius > 0.0f ? s.radius : 0.004f * scene.scene_radius();
}

// Angle subtended by one pixel of the view camera (vertical).
float pixel_angle(const Scene &scene, const PreprocessContext &ctx) {
    return 2.0f * scene.camera().tan_half_fov() / float(std::max(1, ctx.height));
}

// Places N stratified points on triangle i: a 2D Kronecker (R2) sequence with a random shift,
// warped from the unit square onto the triangle.
void place_on_triangle(const TriangleSoup &soup, size_t i, int count, PCG32 &rng, float radius_scale,
                       Surfel *out) {
    constexpr double kA1 = 0.7548776662466927, kA2 = 0.5698402909980532;  // 1/g, 1/g^2, g the plastic number
    double x0 = rng.next_double(), y0 = rng.next_double();
    const float area = soup.area(i) / float(count);
    const float radius = radius_scale * kSurfelCover * std::sqrt(area * kInvPi);
    const Vec3f n = soup.geometric_normal(i);
    for (int k = 0; k < count; ++k) {
        double x = x0 + kA1 * k, y = y0 + kA2 * k;
        x -= std::floor(x);
        y -= std::floor(y);
        float su = float(std::sqrt(x));
        float b1 = su * float(1.0 - y), b2 = su * float(y);
        Surfel &s = out[k];
        s.p = soup.v0[i] + soup.e1[i] * b1 + soup.e2[i] * b2;
        s.n = n;
        s.area = area;
        s.radius = radius;
        s.material = soup.material[i];
    }
}

std::vector<Surfel> sample_uniform(const Scene &scene, const SurfelSettings &st, const PreprocessContext &ctx) {
    const TriangleSoup &soup = scene.triangles();
    const size_t n = soup.size();
    std::vector<int> counts(n, 0);
    std::vector<float> radius_scale(n, 1.0f);
    // Pass 1: how many surfels each triangle gets (stochastic rounding keeps the expected density
    // on triangles smaller than one surfel).
    parallel_for(n, ctx.threads, 4096, [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i) {
            float area = soup.area(i);
            if (!(area > 0.0f)) continue;
            Vec3f centroid = soup.v0[i] + (soup.e1[i] + soup.e2[i]) * (1.0f / 3.0f);
            float r = surfel_target_radius(scene, st, ctx, centroid);
            float tile = kPi * r * r / (kSurfelCover * kSurfelCover);
            PCG32 rng(mix64(ctx.seed ^ kSurfelSalt), i);
            double expected = double(area) / double(tile);
            double c = std::floor(expected + rng.next_double());
            counts[i] = int(std::min(c, 1e6));
            // A triangle smaller than its one surfel still gets a disc of the wanted size, so that
            // fine tessellations stay closed.
            if (counts[i] == 1 && expected < 1.0) radius_scale[i] = float(std::sqrt(1.0 / std::max(expected, 1e-6)));
        }
    });
    std::vector<size_t> offset(n + 1, 0);
    for (size_t i = 0; i < n; ++i) offset[i + 1] = offset[i] + size_t(counts[i]);
    ctx.check_budget(offset[n], kSurfelCloudBytes, "surfels", "raise surfel_radius");
    std::vector<Surfel> surfels(offset[n]);
    // Pass 2: place them (each triangle writes its own slots: deterministic).
    parallel_for(n, ctx.threads, 4096, [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i) {
            if (counts[i] == 0) continue;
            PCG32 rng(mix64(ctx.seed ^ kSurfelSalt ^ 0x1234567ull), i);
            place_on_triangle(soup, i, counts[i], rng, radius_scale[i], &surfels[offset[i]]);
            if (radius_scale[i] != 1.0f) {
                // The disc is larger, but the area it stands for stays the triangle's expected share.
                float tile = kPi * surfels[offset[i]].radius * surfels[offset[i]].radius / (kSurfelCover * kSurfelCover);
                surfels[offset[i]].area = tile;
            }
        }
    });
    return surfels;
}

std::vector<Surfel> sample_view(const Scene &scene, const SurfelSettings &st, const PreprocessContext &ctx) {
    const PinholeCamera &view = scene.camera();
    float fov = std::max(st.view_fov, std::min(view.fov_y_degrees() * 1.1f, 170.0f));
    Vec3f pos = view.position() - view.forward() * (st.view_pullback * scene.scene_radius());
    PinholeCamera sampler(pos, pos + view.forward(), view.up(), fov);
    const int w = std::max(1, int(std::ceil(ctx.width * st.view_rate)));
    const int h = std::max(1, int(std::ceil(ctx.height * st.view_rate)));
    const float pix = 2.0f * sampler.tan_half_fov() / float(h);
    std::vector<Surfel> grid(size_t(w) * h);
    std::vector<uint8_t> hit(size_t(w) * h, 0);
    parallel_for(size_t(h), ctx.threads, 8, [&](size_t b, size_t e) {
        for (size_t y = b; y < e; ++y)
            for (int x = 0; x < w; ++x) {
                size_t idx = y * size_t(w) + x;
                PCG32 rng(mix64(ctx.seed ^ kSurfelSalt ^ 0xabcdefull), idx);
                Ray ray = sampler.generate_ray(float(x) + rng.next_float(), float(y) + rng.next_float(), w, h);
                SurfaceInteraction si = scene.intersect(ray);
                if (!si.valid()) continue;
                float cos_theta = std::max(std::fabs(dot(si.ng, ray.d)), 0.1f);
                float footprint = si.t * pix;  // side of the pixel's footprint facing the ray
                Surfel &s = grid[idx];
                s.p = si.p;
                s.n = si.ng;
                s.area = footprint * footprint / cos_theta;
                s.radius = kSurfelCover * std::sqrt(s.area * kInvPi);
                s.material = si.material;
                hit[idx] = 1;
            }
    });
    std::vector<Surfel> surfels;
    for (size_t i = 0; i < grid.size(); ++i)
        if (hit[i]) surfels.push_back(grid[i]);
    return surfels;
}

}  // namespace

float surfel_target_radius(const Scene &scene, const SurfelSettings &settings, const PreprocessContext &ctx,
                           const Vec3f &p) {
    float r = auto_radius(scene, settings);
    if (settings.sampler == SurfelSampler::View || settings.screen_footprint > 0.0f) {
        float px = settings.sampler == SurfelSampler::View ? 0.5f / settings.view_rate : settings.screen_footprint;
        float d = length(p - scene.camera().position());
        float rs = 0.5f * px * pixel_angle(scene, ctx) * d;
        r = settings.sampler == SurfelSampler::View ? rs : std::max(0.25f * r, rs);
    }
    return std::max(r, 1e-6f);
}

std::vector<Surfel> sample_surfels(const Scene &scene, const SurfelSettings &settings, const PreprocessContext &ctx) {
    return settings.sampler == SurfelSampler::View ? sample_view(scene, settings, ctx)
                                                   : sample_uniform(scene, settings, ctx);
}

void light_surfels(const Scene &scene, std::vector<Surfel> &surfels, const SurfelSettings &settings,
                   const DirectSettings &direct_settings, const PreprocessContext &ctx) {
    cache_direct_light(surfels.size(), direct_settings, settings.light_samples, kLightSalt, 1024, ctx,
                       [&](size_t i, const DirectIntegrator &direct, PCG32 &rng, RayCounters &counters) {
                           Surfel &s = surfels[i];
                           const RGB &albedo = scene.materials()[s.material].albedo;
                           if (max_component(albedo) <= 0.0f) return;
                           for (int side = 0; side < 2; ++side) {
                               Vec3f n = side == 0 ? s.n : -s.n;
                               Vec3f p = scene.offset_point(s.p, n, n);
                               RGB E = direct.direct_light(scene, p, n, n, true, 0.0f, rng, counters);
                               (side == 0 ? s.L_front : s.L_back) = albedo * E;
                           }
                       });
}

}  // namespace lvox
