// The scene the integrators render: triangles with materials (in one BVH), media, lights, camera.
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>
#include <mutex>
#include <vector>

#include "lvox/bvh.h"
#include "lvox/camera.h"
#include "lvox/environment_light.h"
#include "lvox/lights.h"
#include "lvox/medium.h"

namespace lvox {

struct SurfaceInteraction {
    float t = kInfinity;
    Vec3f p;
    Vec3f ng;            // unit geometric normal (winding order), not flipped
    uint32_t prim = UINT32_MAX;
    uint32_t material = 0;
    bool valid() const { return prim != UINT32_MAX; }
};

// One medium's view of a world ray: the same t parameter in its voxel space.
struct MediumRay {
    const GridMedium *medium;
    Ray voxel_ray;
};

// A piece [t0, t1] of a ray where at least one medium may have sigma_t > 0.
struct ActiveSegment {
    float t0, t1;
};

// A piece of a ray with a constant majorant: the sum of the bounds of every medium there.
struct MajorantPiece {
    float t0, t1;
    float sigma_maj;
};

// Steps of a march over a piece of length `len` (world units) and majorant `sigma_maj`: no longer than
// `step`, no thicker than `optical_step` of the majorant (0: by length only), at least 1, at most 65536.
inline int march_steps(float len, float step, float sigma_maj, float optical_step) {
    const float by_length = len / step;
    const float by_depth = optical_step > 0.0f ? sigma_maj * len / optical_step : 0.0f;
    return int(std::min(65536.0f, std::ceil(std::max(1.0f, std::max(by_length, by_depth)))));
}

struct SceneStats {
    size_t triangles = 0, emissive_triangles = 0, degenerate_triangles_skipped = 0;
    size_t bvh_nodes = 0, bvh_bytes = 0, triangle_bytes = 0;
    size_t media = 0, voxel_bytes = 0, majorant_bytes = 0, majorant_blocks = 0, majorant_empty_blocks = 0;
    double build_seconds = 0.0;
};

class Scene {
  public:
    uint32_t add_material(const Material &m);
    // Adds an indexed triangle mesh transformed by world_from_object. Indices are checked;
    // degenerate or non-finite triangles are skipped and counted. Returns the triangles added.
    size_t add_mesh(const float *positions, size_t vertex_count, const int32_t *indices, size_t triangle_count,
                    uint32_t material, const Transform &world_from_object);
    // A one-sided rectangular emitter: corner + s*edge_u + t*edge_v, emitting toward edge_u x edge_v.
    void add_quad_light(const Vec3f &corner, const Vec3f &edge_u, const Vec3f &edge_v, const RGB &radiance);
    void add_delta_light(const DeltaLight &light);
    void add_medium(std::shared_ptr<const GridMedium> medium);
    void set_camera(const PinholeCamera &camera) { check_mutable(); camera_ = camera; }
    void set_background(const RGB &radiance) { check_mutable(); background_ = radiance; }
    // An environment light replaces the constant background for rays that leave the scene and is
    // sampled as a light (nullptr: none).
    // `visible` false: camera rays that leave the scene see the background instead (a dark viewer
    // behind a sky-lit scan); every other ray still sees, and every integrator still samples, the light.
    void set_environment(std::shared_ptr<const EnvironmentLight> environment, bool visible = true) {
        check_mutable();
        environment_ = std::move(environment);
        environment_visible_ = visible;
    }

    // Builds the BVH and the emitter distribution. Must be called before rendering.
    void build();
    bool built() const { return built_; }
    // Renders hold the scene read-only: while one runs, every mutator throws std::logic_error.
    void begin_render() const { renders_in_flight_.fetch_add(1); }
    void end_render() const { renders_in_flight_.fetch_sub(1); }

    SurfaceInteraction intersect(const Ray &ray, float tmax = kInfinity) const;
    // True when a triangle blocks the open segment (0, tmax) of the ray.
    bool occluded(const Ray &ray, float tmax) const { return bvh_.occluded(soup_, ray, 0.0f, tmax); }

    // Media: per-ray voxel-space views and the pieces of [tmin, tmax] with non-zero majorant.
    void medium_rays(const Ray &ray, std::vector<MediumRay> &out) const;
    void active_segments(const std::vector<MediumRay> &rays, float tmin, float tmax,
                         std::vector<ActiveSegment> &out) const;
    // The pieces of [tmin, tmax] with their combined majorant (> 0), sorted and disjoint.
    void majorant_pieces(const std::vector<MediumRay> &rays, float tmin, float tmax,
                         std::vector<MajorantPiece> &out) const;
    // With several media overlapping at t, one of them chosen in proportion to its share of
    // sigma_s (u in [0, 1)): whose phase function scatters there.
    const GridMedium *scattering_medium(const std::vector<MediumRay> &rays, float t, float u) const;
    // Sum of sigma_t and the sigma_s-weighted albedo of all media at parameter t (per channel).
    MediumSample sample_media(const std::vector<MediumRay> &rays, float t) const;
    // The normal guide of a point in the media (the denoiser's normal AOV): minus the gradient of
    // the summed sigma_t, normalized and turned toward `toward`; zero where sigma_t is flat.
    Vec3f media_normal(const Vec3f &p_world, const Vec3f &toward) const;
    // Ray-marched transmittance exp(-integral sigma_t) between p0 and p1 through the media only
    // (surfaces ignored), over the pieces of non-zero majorant. Steps are at most `step` long (world
    // units) and, when `optical_step` > 0, at most that optical depth of the majorant thick; `jitter`
    // in [0,1) offsets the samples. `roulette_u` in [0,1) plays Russian roulette once the ray is nearly
    // dark (negative: never).
    RGB medium_transmittance(const Vec3f &p0, const Vec3f &p1, float step, float jitter,
                               float min_transmittance, size_t *steps_taken = nullptr, float optical_step = 0.0f,
                               float roulette_u = -1.0f) const;

    // Offsets a point along the geometric normal to avoid self-intersection.
    Vec3f offset_point(const Vec3f &p, const Vec3f &n, const Vec3f &toward) const {
        float eps = 1e-4f * (1.0f + max_component(max(Vec3f(std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)),
                                                       Vec3f(scene_radius_ * 1e-3f))));
        return p + n * (dot(n, toward) >= 0.0f ? eps : -eps);
    }

    const PinholeCamera &camera() const { return camera_; }
    const RGB &background() const { return background_; }
    const EnvironmentLight *environment() const { return environment_.get(); }
    // What a ray leaving the scene in unit direction dir sees: the environment's radiance when there
    // is one, else the constant background.
    RGB escaped(const Vec3f &dir) const { return environment_ ? environment_->Le(dir) : background_; }
    // What a camera ray that leaves the scene without scattering sees (Scene::escaped, unless the
    // environment is hidden from the camera).
    RGB camera_escaped(const Vec3f &dir) const {
        return environment_ && environment_visible_ ? environment_->Le(dir) : background_;
    }
    bool environment_visible() const { return environment_visible_; }
    const std::vector<Material> &materials() const { return materials_; }
    const std::vector<DeltaLight> &delta_lights() const { return delta_lights_; }
    const AreaLights &area_lights() const { return area_lights_; }
    const TriangleSoup &triangles() const { return soup_; }
    const BVH &bvh() const { return bvh_; }
    const std::vector<std::shared_ptr<const GridMedium>> &media() const { return media_; }
    // Media that can scatter or absorb anywhere (a transfer function of zero opacity makes a medium
    // inert: it is then skipped everywhere, so the image equals the one without it).
    bool has_media() const { return !active_media_.empty(); }
    const std::vector<const GridMedium *> &active_media() const { return active_media_; }
    // Smallest voxel edge of all media (world units); 1 when there are none.
    float min_voxel_size() const { return min_voxel_size_; }
    float scene_radius() const { return scene_radius_; }
    Bounds3f bounds() const { return bounds_; }
    const SceneStats &stats() const { return stats_; }
    // A hash of everything but the camera: triangles, materials, media (voxels, transfer functions,
    // placement), lights, background and environment. Computed on first use after build(), then kept.
    uint64_t content_hash() const;
    // The same but for the media's albedo: what shapes the point cloud's lvoxels, its surfels and all
    // their direct light (a colour-only transfer-function edit keeps it).
    uint64_t extinction_hash() const;

  private:
    std::vector<Material> materials_;
    TriangleSoup soup_;
    BVH bvh_;
    AreaLights area_lights_;
    std::vector<DeltaLight> delta_lights_;
    std::vector<std::shared_ptr<const GridMedium>> media_;
    std::vector<const GridMedium *> active_media_;
    PinholeCamera camera_;
    RGB background_{0.0f};
    std::shared_ptr<const EnvironmentLight> environment_;
    bool environment_visible_ = true;
    Bounds3f bounds_;
    float scene_radius_ = 1.0f;
    float min_voxel_size_ = 1.0f;
    bool built_ = false;
    SceneStats stats_;
    mutable std::atomic<int> renders_in_flight_{0};
    mutable std::once_flag hash_once_;
    mutable uint64_t content_hash_ = 0, extinction_hash_ = 0;
    void compute_hashes() const;
    void check_mutable() const;
};

}  // namespace lvox
