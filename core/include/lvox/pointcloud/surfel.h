// Surfels: discs that stand for small pieces of opaque surface in the point cloud, carrying the
// outgoing radiance of each side after direct light (with shadows, through the media).
#pragma once

#include <vector>

#include "lvox/integrator.h"
#include "lvox/integrators/direct.h"

namespace lvox {

struct Surfel {
    Vec3f p;           // centre, on the surface
    Vec3f n;           // unit geometric normal (winding order)
    float radius = 0;  // disc radius, inflated over `area` so that neighbouring discs overlap
    float area = 0;    // surface area the surfel stands for (sums to the surface's area)
    uint32_t material = 0;
    RGB L_front{0.0f};  // outgoing radiance on the side n points to
    RGB L_back{0.0f};   // outgoing radiance on the other side
};

enum class SurfelSampler {
    Uniform,  // view-independent: area-uniform, stratified on each triangle
    View,     // the thesis: cast from a sampling camera pulled back behind the view camera
};

struct SurfelSettings {
    SurfelSampler sampler = SurfelSampler::Uniform;
    // Uniform sampler: wanted disc radius [world units]. 0 picks 0.4 % of the scene radius.
    float radius = 0.0f;
    // Uniform sampler: when > 0, the radius follows the footprint of this many pixels at the
    // distance from the camera (never below radius/4): dense near the camera, sparse far away.
    float screen_footprint = 0.0f;
    // View sampler: how far the sampling camera moves back [fraction of the scene radius], its
    // smallest vertical field of view [degrees], and its sampling rate [rays per pixel per axis].
    float view_pullback = 0.1f;
    float view_fov = 60.0f;
    float view_rate = 2.0f;
    int light_samples = 4;  // area-light samples when lighting a surfel
    // Validated as pcbex's settings (pcb_settings_table in pcb.cpp), where their ranges are declared.
};

// Disc radius over the radius of a disc of the surfel's own area: overlapping discs leave no holes
// between stratified neighbours.
constexpr float kSurfelCover = 1.5f;
// A surfel's bytes in a point cloud: itself and its share of the octree (measured: ~136 B a point in all
// on the demo, so three times the surfel bounded it; ~179 B since the octree keeps a 32-byte leaf item
// of each element, hence the 32 more).
constexpr size_t kSurfelCloudBytes = 3 * sizeof(Surfel) + 32;

// The radius the uniform sampler aims for at point p (the near field is scaled by it too).
float surfel_target_radius(const Scene &scene, const SurfelSettings &settings, const PreprocessContext &ctx,
                           const Vec3f &p);

// Places surfels on the scene's triangles (no lighting yet). Deterministic for a seed.
std::vector<Surfel> sample_surfels(const Scene &scene, const SurfelSettings &settings, const PreprocessContext &ctx);

// Lights both sides of every surfel with direct light (shadow rays through the media).
// Deterministic for a seed, in parallel.
void light_surfels(const Scene &scene, std::vector<Surfel> &surfels, const SurfelSettings &settings,
                   const DirectSettings &direct, const PreprocessContext &ctx);

}  // namespace lvox
